//! Generates the FMU's interface from its declarative source, `modelDescription/quarter_car.xml`
//! (see that file for the format and `codegen/` for the generator): writes
//! `$OUT_DIR/modelDescription.xml` (the shipped model description) and
//! `$OUT_DIR/model_description.rs` (the Rust variable table that `src/model_description.rs`
//! includes). A mistake in the source stops the build with a message naming the variable.
//!
//! Packaging into the `.fmu` needs the finished cdylib, which does not exist yet when cargo runs
//! this script; that step is the `package-fmu` binary (see README "How the FMU is built").

#[path = "codegen/mod.rs"]
mod codegen;

// The FMI 3.0 model description, generated from the FMI 2.0 one just generated (see that file).
mod build_fmi3;

use std::path::PathBuf;

const SOURCE: &str = "modelDescription/quarter_car.xml";

fn main() {
    println!("cargo:rerun-if-changed={SOURCE}");
    println!("cargo:rerun-if-changed=codegen");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=build_fmi3.rs");
    let text = std::fs::read_to_string(SOURCE).unwrap_or_else(|e| panic!("{SOURCE}: {e}"));
    let generated = codegen::generate(&text, SOURCE).unwrap_or_else(|e| panic!("{SOURCE}: {e}"));
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("OUT_DIR"));
    std::fs::write(
        out.join("modelDescription.xml"),
        &generated.model_description,
    )
    .expect("cannot write modelDescription.xml");
    std::fs::write(out.join("model_description.rs"), &generated.rust)
        .expect("cannot write model_description.rs");
    let fmi3 = build_fmi3::generate(&generated.model_description);
    std::fs::write(out.join("fmi3_model_description.rs"), fmi3)
        .expect("cannot write fmi3_model_description.rs");
}
