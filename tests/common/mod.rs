//! Shared by the integration tests that import the FMU: packaging the cdylib cargo built for
//! this test run, so plain `cargo test` works on a fresh clone without a packaging step.

use std::path::PathBuf;
use std::sync::OnceLock;

/// The directory holding `QuarterCarAirSuspension.fmu` (FMI 2.0) and `fmi3/` (FMI 3.0),
/// packaged once per test binary from the library this test run was built with.
pub fn packaged_fmu_dir() -> PathBuf {
    static PACKAGED: OnceLock<PathBuf> = OnceLock::new();
    PACKAGED.get_or_init(package).clone()
}

/// Packages the library's cdylib that cargo built for this test run. Cargo leaves it in
/// `<target>/<profile>/deps/` (it copies it up to `<target>/<profile>/` only for `cargo build`,
/// so that one may be stale); it is staged where `package-fmu` looks for it, under
/// `<target>/<profile>/fmu-tests/<test binary>/`, and packaged there.
fn package() -> PathBuf {
    // This test runs as <target>/<profile>/deps/fmi_import-<hash>.
    let exe = std::env::current_exe().expect("the test executable's path");
    let deps = exe.parent().expect("<target>/<profile>/deps");
    let profile_dir = deps.parent().expect("<target>/<profile>");
    let profile = profile_dir
        .file_name()
        .and_then(|p| p.to_str())
        .expect("a UTF-8 profile name");
    let library = "libquarter_car_air_suspension.so";
    // One staging directory per test binary (fmi_import-<hash>, fmi3_import-<hash>).
    let binary = exe
        .file_stem()
        .and_then(|n| n.to_str())
        .unwrap_or("import-test");
    let stage = profile_dir.join("fmu-tests").join(binary);
    std::fs::create_dir_all(stage.join(profile)).expect("the staging directory");
    std::fs::copy(deps.join(library), stage.join(profile).join(library))
        .expect("the cdylib cargo built for this test");
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_package-fmu"))
        .args(["--profile", profile, "--out"])
        .arg(stage.join("fmu"))
        .env("CARGO_TARGET_DIR", &stage)
        .status()
        .expect("package-fmu runs");
    assert!(status.success(), "package-fmu failed");
    stage.join("fmu")
}
