//! Reads `modelDescription/modelDescription.xml` (the single source of the FMU interface),
//! checks it, and generates `$OUT_DIR/model_description.rs`:
//! - the final model description text with its GUID (a v5 UUID of the source text),
//! - one Rust enum per switch (`VendorAnnotations/Tool[@name="qcar"]/Switches/Switch`: an
//!   Integer variable whose values name items; FMI 2.0 Enumerations are not used because
//!   engines such as libcosim and Ecos ignore them),
//! - typed structs `Parameters`, `CalculatedParameters`, `Inputs`, `Outputs` whose field names
//!   are the variable names, with the XML start values as defaults,
//! - the value references (`vr::NAME`), the variable table `VARIABLES` and the accessors
//!   `Variables::{get,set}_{real,integer,boolean}` that map a value reference onto a field.
//!
//! Packaging into the `.fmu` needs the finished cdylib, which does not exist yet when cargo runs
//! this script; that step is the `package-fmu` binary (see README "How the FMU is built").

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::PathBuf;

// FMI 3.0 model description from the generated FMI 2.0 one (see that file).
mod build_fmi3;

use quick_xml::events::{BytesStart, Event};
use quick_xml::reader::Reader;

const SOURCE: &str = "modelDescription/modelDescription.xml";
const GUID_PLACEHOLDER: &str = "@GUID@";

/// A switch: an Integer variable whose values are named items, a Rust enum in the model.
#[derive(Debug, Clone)]
struct EnumType {
    /// Name of the Rust enum.
    name: String,
    /// The Integer variable it types.
    variable: String,
    items: Vec<(String, i64, String)>,
}

#[derive(Debug, Clone)]
struct Variable {
    index: usize,
    name: String,
    vr: u32,
    causality: String,
    variability: String,
    initial: Option<String>,
    description: String,
    type_name: String, // Real, Integer, Boolean
    /// For a switch (an Integer with named items): the name of its Rust enum.
    switch: Option<String>,
    start: Option<String>,
    min: Option<String>,
    max: Option<String>,
    unit: Option<String>,
    /// For a state derivative: the index of its state.
    derivative: Option<usize>,
}

fn attrs(e: &BytesStart) -> BTreeMap<String, String> {
    e.attributes()
        .map(|a| {
            let a = a.expect("malformed attribute in modelDescription.xml");
            (
                a.key.as_ref().to_owned(),
                a.normalized_value(quick_xml::XmlVersion::Implicit1_0)
                    .expect("malformed attribute value")
                    .into_owned(),
            )
        })
        .collect()
}

struct Parsed {
    model_identifier: String,
    enums: Vec<EnumType>,
    variables: Vec<Variable>,
    outputs: Vec<usize>,
    initial_unknowns: Vec<usize>,
    derivatives: Vec<usize>,
    log_categories: Vec<String>,
}

fn parse(xml: &str) -> Parsed {
    let mut reader = Reader::from_str(xml);
    reader.config_mut().trim_text(true);
    let mut enums: Vec<EnumType> = Vec::new();
    let mut variables: Vec<Variable> = Vec::new();
    let mut outputs = Vec::new();
    let mut initial_unknowns = Vec::new();
    let mut derivatives = Vec::new();
    let mut log_categories = Vec::new();
    let mut model_identifier = String::new();
    let mut current_var: Option<Variable> = None;
    let mut section = String::new();
    loop {
        let event = reader
            .read_event()
            .expect("modelDescription.xml is not well-formed XML");
        let (start, is_empty) = match &event {
            Event::Start(e) => (Some(e.clone()), false),
            Event::Empty(e) => (Some(e.clone()), true),
            Event::End(e) => {
                let name = e.name().as_ref().to_owned();
                match name.as_str() {
                    "ScalarVariable" => variables.push(current_var.take().expect("variable")),
                    "Outputs" | "InitialUnknowns" | "Derivatives" => section.clear(),
                    _ => {}
                }
                (None, false)
            }
            Event::Eof => break,
            _ => (None, false),
        };
        let Some(e) = start else { continue };
        let name = e.name().as_ref().to_owned();
        let a = attrs(&e);
        match name.as_str() {
            "CoSimulation" => model_identifier = a["modelIdentifier"].clone(),
            "Enumeration" | "SimpleType" => panic!(
                "modelDescription.xml: {name} is not used (engines ignore FMI 2.0 Enumerations); \
                 declare a switch as an Integer variable with a Switch in VendorAnnotations"
            ),
            "Switch" => enums.push(EnumType {
                name: a["type"].clone(),
                variable: a["variable"].clone(),
                items: Vec::new(),
            }),
            "Item" => {
                let en = enums.last_mut().expect("Item outside Switch");
                en.items.push((
                    a["name"].clone(),
                    a["value"].parse().expect("Item value must be an integer"),
                    a.get("description").cloned().unwrap_or_default(),
                ));
            }
            "Category" => log_categories.push(a["name"].clone()),
            "ScalarVariable" => {
                let var = Variable {
                    index: variables.len() + 1,
                    name: a["name"].clone(),
                    vr: a["valueReference"]
                        .parse()
                        .expect("valueReference must be an unsigned integer"),
                    causality: a
                        .get("causality")
                        .cloned()
                        .unwrap_or_else(|| "local".into()),
                    variability: a
                        .get("variability")
                        .cloned()
                        .unwrap_or_else(|| "continuous".into()),
                    initial: a.get("initial").cloned(),
                    description: a.get("description").cloned().unwrap_or_default(),
                    type_name: String::new(),
                    switch: None,
                    start: None,
                    min: None,
                    max: None,
                    unit: None,
                    derivative: None,
                };
                assert!(
                    !var.description.is_empty(),
                    "variable {} has no description",
                    var.name
                );
                current_var = Some(var);
                if is_empty {
                    panic!("ScalarVariable {} has no type element", a["name"]);
                }
            }
            "Real" | "Integer" | "Boolean" | "String" if current_var.is_some() => {
                let var = current_var.as_mut().expect("variable");
                var.type_name = name.clone();
                var.start = a.get("start").cloned();
                var.min = a.get("min").cloned();
                var.max = a.get("max").cloned();
                var.unit = a.get("unit").cloned();
                var.derivative = a
                    .get("derivative")
                    .map(|d| d.parse().expect("derivative must be an index"));
            }
            "Outputs" | "InitialUnknowns" | "Derivatives" => section = name.clone(),
            "Unknown" => {
                let index: usize = a["index"]
                    .parse()
                    .expect("Unknown index must be an integer");
                match section.as_str() {
                    "Outputs" => outputs.push(index),
                    "InitialUnknowns" => initial_unknowns.push(index),
                    "Derivatives" => derivatives.push(index),
                    _ => {}
                }
            }
            _ => {}
        }
    }
    for en in &enums {
        let var = variables
            .iter_mut()
            .find(|v| v.name == en.variable)
            .unwrap_or_else(|| panic!("Switch for unknown variable {}", en.variable));
        var.switch = Some(en.name.clone());
    }
    Parsed {
        model_identifier,
        enums,
        variables,
        outputs,
        initial_unknowns,
        derivatives,
        log_categories,
    }
}

/// The checks that keep the hand-written parts of the XML (value references, ModelStructure)
/// consistent with the variable list: a mistake fails the build, not an importer.
fn check(p: &Parsed) {
    let mut seen = BTreeSet::new();
    for v in &p.variables {
        assert!(
            seen.insert(v.vr),
            "value reference {} used twice ({})",
            v.vr,
            v.name
        );
        assert!(!v.type_name.is_empty(), "variable {} has no type", v.name);
        if let Some(t) = &v.switch {
            check_switch(v, p.enums.iter().find(|e| &e.name == t).expect("switch"));
        }
        let needs_start = matches!(v.causality.as_str(), "parameter" | "input")
            || v.initial.as_deref() == Some("exact");
        assert_eq!(
            needs_start,
            v.start.is_some(),
            "start value of {} is wrong for its causality",
            v.name
        );
    }
    let outputs: Vec<usize> = p
        .variables
        .iter()
        .filter(|v| v.causality == "output")
        .map(|v| v.index)
        .collect();
    assert_eq!(
        outputs, p.outputs,
        "ModelStructure/Outputs must list every output, in order"
    );
    // Derivatives: exactly the variables with a derivative attribute, each of a continuous Real.
    let mut declared: Vec<usize> = p
        .variables
        .iter()
        .filter(|v| v.derivative.is_some())
        .map(|v| v.index)
        .collect();
    let mut listed = p.derivatives.clone();
    declared.sort_unstable();
    listed.sort_unstable();
    assert_eq!(
        declared, listed,
        "ModelStructure/Derivatives must list every variable with a derivative attribute"
    );
    for v in p.variables.iter().filter(|v| v.derivative.is_some()) {
        let state = &p.variables[v.derivative.unwrap_or(0) - 1];
        assert!(
            state.type_name == "Real" && state.variability == "continuous",
            "state of {} is no continuous Real",
            v.name
        );
    }
    let calculated = |v: &Variable| {
        matches!(
            v.initial.as_deref(),
            None | Some("approx") | Some("calculated")
        )
    };
    let expected_initial: Vec<usize> = p
        .variables
        .iter()
        .filter(|v| {
            v.causality == "calculatedParameter"
                || (v.causality == "output" && calculated(v))
                || (v.derivative.is_some() && calculated(v))
        })
        .map(|v| v.index)
        .collect();
    assert_eq!(
        expected_initial, p.initial_unknowns,
        "ModelStructure/InitialUnknowns must list the outputs, calculated parameters and state derivatives, in order"
    );
}

/// A switch is an Integer whose min/max span its items and whose description lists them
/// ("1 = A, 2 = B, ..."), so that an importer that shows only FMI attributes still tells the
/// user what each value means.
fn check_switch(v: &Variable, en: &EnumType) {
    assert_eq!(
        v.type_name, "Integer",
        "switch {} must be an Integer",
        v.name
    );
    let values: Vec<i64> = en.items.iter().map(|i| i.1).collect();
    let lowest = values.iter().min().expect("switch without items");
    let highest = values.iter().max().expect("switch without items");
    assert_eq!(
        v.min.as_deref().map(|m| m.parse::<i64>().expect("min")),
        Some(*lowest),
        "min of switch {} must be its lowest item",
        v.name
    );
    assert_eq!(
        v.max.as_deref().map(|m| m.parse::<i64>().expect("max")),
        Some(*highest),
        "max of switch {} must be its highest item",
        v.name
    );
    for (name, value, _) in &en.items {
        assert!(
            v.description.contains(&format!("{value} = {name}")),
            "description of switch {} must list \"{value} = {name}\"",
            v.name
        );
    }
}

/// Which variables a generated accessor covers.
type Filter = dyn Fn(&Variable) -> bool;

fn rust_type(v: &Variable) -> String {
    match v.type_name.as_str() {
        "Real" => "f64".into(),
        "Integer" => match &v.switch {
            Some(t) => t.clone(),
            None => "i32".into(),
        },
        "Boolean" => "bool".into(),
        other => panic!("type {other} of {} is not supported", v.name),
    }
}

fn rust_value(v: &Variable, enums: &[EnumType]) -> String {
    if let Some(t) = &v.switch {
        let en = enums.iter().find(|e| &e.name == t).expect("enum");
        let item = match v.start.as_deref() {
            Some(s) => {
                let value: i64 = s.parse().expect("switch start");
                en.items
                    .iter()
                    .find(|i| i.1 == value)
                    .expect("start is no item")
            }
            None => &en.items[0],
        };
        return format!("{t}::{}", item.0);
    }
    match (v.type_name.as_str(), v.start.as_deref()) {
        ("Real", Some(s)) => {
            let x: f64 = s.parse().expect("Real start");
            format!("{x:?}_f64")
        }
        ("Real", None) => "0.0".into(),
        ("Integer", Some(s)) => format!("{}_i32", s.parse::<i32>().expect("Integer start")),
        ("Integer", None) => "0".into(),
        ("Boolean", Some(s)) => (s == "true" || s == "1").to_string(),
        ("Boolean", None) => "false".into(),
        _ => unreachable!(),
    }
}

fn opt_f64(s: &Option<String>) -> String {
    match s {
        Some(s) => format!("Some({:?})", s.parse::<f64>().expect("min/max")),
        None => "None".into(),
    }
}

/// A Rust identifier for an FMI name: `der(wk_x1)` becomes `der_wk_x1`.
fn ident(name: &str) -> String {
    let mapped: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    mapped.trim_end_matches('_').to_string()
}

fn camel(s: &str) -> String {
    let mut out = String::new();
    let mut up = true;
    for c in s.chars() {
        if c == '_' || c == '-' {
            up = true;
        } else if up {
            out.extend(c.to_uppercase());
            up = false;
        } else {
            out.push(c);
        }
    }
    out
}

fn generate(p: &Parsed, final_xml: &str, guid: &str) -> String {
    let mut o = String::new();
    let vars = &p.variables;
    writeln!(o, "// @generated by build.rs from {SOURCE}: do not edit.").unwrap();
    writeln!(
        o,
        "pub const MODEL_IDENTIFIER: &str = {:?};",
        p.model_identifier
    )
    .unwrap();
    writeln!(o, "pub const GUID: &str = {guid:?};").unwrap();
    writeln!(o, "pub const MODEL_DESCRIPTION_XML: &str = {final_xml:?};").unwrap();
    writeln!(
        o,
        "pub const LOG_CATEGORIES: &[&str] = &{:?};",
        p.log_categories
    )
    .unwrap();

    for en in &p.enums {
        writeln!(
            o,
            "\n/// Switch `{}` of the model description (an Integer variable with named values).",
            en.variable
        )
        .unwrap();
        writeln!(
            o,
            "#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]\n#[repr(i32)]"
        )
        .unwrap();
        writeln!(o, "pub enum {} {{", en.name).unwrap();
        for (name, value, desc) in &en.items {
            writeln!(o, "    /// {desc}\n    {name} = {value},").unwrap();
        }
        writeln!(o, "}}\nimpl {} {{", en.name).unwrap();
        let allowed: Vec<String> = en
            .items
            .iter()
            .map(|i| format!("{} ({})", i.1, i.0))
            .collect();
        writeln!(
            o,
            "    pub const ALLOWED: &'static str = {:?};",
            allowed.join(", ")
        )
        .unwrap();
        writeln!(
            o,
            "    pub fn from_i32(value: i32) -> Option<Self> {{ match value {{"
        )
        .unwrap();
        for (name, value, _) in &en.items {
            writeln!(o, "        {value} => Some(Self::{name}),").unwrap();
        }
        writeln!(o, "        _ => None }} }}").unwrap();
        writeln!(o, "    pub fn name(self) -> &'static str {{ match self {{").unwrap();
        for (name, _, _) in &en.items {
            writeln!(o, "        Self::{name} => {name:?},").unwrap();
        }
        writeln!(o, "    }} }}\n}}").unwrap();
    }

    let groups = [
        ("Parameters", "parameter", "parameters"),
        ("CalculatedParameters", "calculatedParameter", "calculated"),
        ("Inputs", "input", "inputs"),
        ("Outputs", "output", "outputs"),
        ("Locals", "local", "locals"),
    ];
    for (ty, causality, _) in groups {
        writeln!(
            o,
            "\n/// Variables with causality `{causality}`; field names are the FMI names."
        )
        .unwrap();
        writeln!(
            o,
            "#[allow(non_snake_case)]\n#[derive(Clone, Debug, PartialEq)]\npub struct {ty} {{"
        )
        .unwrap();
        for v in vars.iter().filter(|v| v.causality == causality) {
            let unit = v
                .unit
                .as_deref()
                .map(|u| format!(" [{u}]"))
                .unwrap_or_default();
            writeln!(
                o,
                "    /// {}{unit}\n    pub {}: {},",
                v.description,
                ident(&v.name),
                rust_type(v)
            )
            .unwrap();
        }
        writeln!(
            o,
            "}}\nimpl Default for {ty} {{\n    fn default() -> Self {{ Self {{"
        )
        .unwrap();
        for v in vars.iter().filter(|v| v.causality == causality) {
            writeln!(
                o,
                "        {}: {},",
                ident(&v.name),
                rust_value(v, &p.enums)
            )
            .unwrap();
        }
        writeln!(o, "    }} }}\n}}").unwrap();
    }
    writeln!(
        o,
        "\n/// Every variable of the model, grouped by causality."
    )
    .unwrap();
    writeln!(
        o,
        "#[derive(Clone, Debug, Default, PartialEq)]\npub struct Variables {{"
    )
    .unwrap();
    for (ty, _, field) in groups {
        writeln!(o, "    pub {field}: {ty},").unwrap();
    }
    writeln!(o, "}}").unwrap();

    writeln!(o, "\n/// Value references, named as the variables.\n#[allow(non_upper_case_globals)]\npub mod vr {{").unwrap();
    for v in vars {
        writeln!(o, "    pub const {}: u32 = {};", ident(&v.name), v.vr).unwrap();
    }
    writeln!(o, "}}").unwrap();

    writeln!(
        o,
        "\n/// Continuous states and their derivatives (value references), in the order of"
    )
    .unwrap();
    writeln!(
        o,
        "/// ModelStructure/Derivatives: the Model Exchange state vector."
    )
    .unwrap();
    writeln!(o, "pub const STATES: &[(u32, u32)] = &[").unwrap();
    for &d in &p.derivatives {
        let der = &vars[d - 1];
        let state = &vars[der.derivative.unwrap_or(0) - 1];
        writeln!(o, "    ({}, {}),", state.vr, der.vr).unwrap();
    }
    writeln!(o, "];").unwrap();
    writeln!(o, "\npub static VARIABLES: &[VariableInfo] = &[").unwrap();
    for v in vars {
        let base = match v.type_name.as_str() {
            "Real" => "BaseType::Real",
            "Integer" => "BaseType::Integer",
            "Boolean" => "BaseType::Boolean",
            _ => "BaseType::String",
        };
        let allowed = match &v.switch {
            Some(t) => format!("Some({t}::ALLOWED)"),
            None => "None".into(),
        };
        writeln!(
            o,
            "    VariableInfo {{ name: {:?}, value_reference: {}, base_type: {base}, causality: Causality::{}, variability: Variability::{}, description: {:?}, unit: {:?}, min: {}, max: {}, enumeration_items: {allowed} }},",
            v.name, v.vr, camel(&v.causality), camel(&v.variability), v.description,
            v.unit.clone().unwrap_or_default(), opt_f64(&v.min), opt_f64(&v.max)
        )
        .unwrap();
    }
    writeln!(o, "];").unwrap();

    writeln!(
        o,
        "\n/// Position in `VARIABLES` of the variable with this base type and value reference."
    )
    .unwrap();
    writeln!(o, "pub fn variable_index(base_type: BaseType, value_reference: u32) -> Option<usize> {{\n    match (base_type, value_reference) {{").unwrap();
    for (i, v) in vars.iter().enumerate() {
        let base = match v.type_name.as_str() {
            "Real" => "BaseType::Real",
            "Integer" => "BaseType::Integer",
            "Boolean" => "BaseType::Boolean",
            _ => "BaseType::String",
        };
        writeln!(o, "        ({base}, {}) => Some({i}),", v.vr).unwrap();
    }
    writeln!(o, "        _ => None,\n    }}\n}}").unwrap();

    let field_of = |v: &Variable| {
        let g = groups
            .iter()
            .find(|g| g.1 == v.causality)
            .map(|g| g.2)
            .unwrap_or("locals");
        format!("self.{g}.{}", ident(&v.name))
    };
    let settable = |v: &Variable| matches!(v.causality.as_str(), "parameter" | "input");

    writeln!(
        o,
        "\n#[allow(clippy::match_single_binding)]\nimpl Variables {{"
    )
    .unwrap();
    let is_integer = |v: &Variable| v.type_name == "Integer";
    let getters: [(&str, &str, &Filter); 3] = [
        ("real", "f64", &|v| v.type_name == "Real"),
        ("integer", "i32", &is_integer),
        ("boolean", "bool", &|v| v.type_name == "Boolean"),
    ];
    for (kind, ty, include) in getters {
        writeln!(
            o,
            "    /// Value of a {kind} variable, `None` for an unknown value reference."
        )
        .unwrap();
        writeln!(o, "    pub fn get_{kind}(&self, value_reference: u32) -> Option<{ty}> {{ match value_reference {{").unwrap();
        for v in vars.iter().filter(|v| include(v)) {
            let cast = if v.switch.is_some() { " as i32" } else { "" };
            writeln!(o, "        {} => Some({}{cast}),", v.vr, field_of(v)).unwrap();
        }
        writeln!(o, "        _ => None }} }}").unwrap();
    }
    // Writers: `set_*` for what an importer may set (parameters, inputs), `restore_*` for every
    // variable (restoring a serialized FMU state).
    let everything = |_: &Variable| true;
    let writers: [(&str, &str, &Filter); 2] = [
        ("set", "a settable (parameter or input)", &settable),
        ("restore", "any", &everything),
    ];
    for (prefix, which, include) in writers {
        writeln!(
            o,
            "    /// Writes {which} Real variable; false if there is none with this reference."
        )
        .unwrap();
        writeln!(o, "    pub fn {prefix}_real(&mut self, value_reference: u32, value: f64) -> bool {{ match value_reference {{").unwrap();
        for v in vars.iter().filter(|v| v.type_name == "Real" && include(v)) {
            writeln!(o, "        {} => {{ {} = value; true }}", v.vr, field_of(v)).unwrap();
        }
        writeln!(o, "        _ => false }} }}").unwrap();
        writeln!(
            o,
            "    /// Writes {which} Integer variable: `Err(())` for a value that is no item of a switch,"
        )
        .unwrap();
        writeln!(
            o,
            "    /// `Ok(false)` if there is no such variable with this reference."
        )
        .unwrap();
        writeln!(o, "    #[allow(clippy::result_unit_err)]").unwrap();
        writeln!(o, "    pub fn {prefix}_integer(&mut self, value_reference: u32, value: i32) -> Result<bool, ()> {{ match value_reference {{").unwrap();
        for v in vars.iter().filter(|v| is_integer(v) && include(v)) {
            let value = match &v.switch {
                Some(t) => format!("{t}::from_i32(value).ok_or(())?"),
                None => "value".to_string(),
            };
            writeln!(
                o,
                "        {} => {{ {} = {value}; Ok(true) }}",
                v.vr,
                field_of(v)
            )
            .unwrap();
        }
        writeln!(o, "        _ => Ok(false) }} }}").unwrap();
        writeln!(
            o,
            "    /// Writes {which} Boolean variable; false if there is none with this reference."
        )
        .unwrap();
        writeln!(o, "    pub fn {prefix}_boolean(&mut self, value_reference: u32, value: bool) -> bool {{ match value_reference {{").unwrap();
        for v in vars
            .iter()
            .filter(|v| v.type_name == "Boolean" && include(v))
        {
            writeln!(o, "        {} => {{ {} = value; true }}", v.vr, field_of(v)).unwrap();
        }
        writeln!(o, "        _ => false }} }}").unwrap();
    }
    writeln!(o, "}}").unwrap();
    o
}

fn main() {
    println!("cargo:rerun-if-changed={SOURCE}");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=build_fmi3.rs");
    let source =
        std::fs::read_to_string(SOURCE).expect("cannot read modelDescription/modelDescription.xml");
    assert!(
        source.contains(GUID_PLACEHOLDER),
        "the source XML must carry guid=\"{GUID_PLACEHOLDER}\""
    );
    let parsed = parse(&source);
    check(&parsed);
    let guid = format!(
        "{{{}}}",
        uuid::Uuid::new_v5(&uuid::Uuid::NAMESPACE_OID, source.as_bytes())
    );
    let final_xml = source.replace(GUID_PLACEHOLDER, &guid);
    let code = generate(&parsed, &final_xml, &guid);
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("OUT_DIR"));
    std::fs::write(out.join("model_description.rs"), code).expect("cannot write generated code");
    let (_, fmi3_code) = build_fmi3::generate(&final_xml);
    std::fs::write(out.join("fmi3_model_description.rs"), fmi3_code)
        .expect("cannot write generated FMI 3.0 code");
}
