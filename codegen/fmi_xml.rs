//! Writes the FMI 2.0 `modelDescription.xml` of a [`Model`]: the variables in source order
//! with their 1-based indices computed here, `derivative=` of each state derivative, and the
//! ModelStructure (Outputs, Derivatives, InitialUnknowns) in index order.

use std::fmt::Write as _;
use std::ops::Bound;

use super::source::{Causality, Element, Initial, Model, Variable};

/// The tool name of the vendor annotation that carries the switch items.
pub const VENDOR_TOOL: &str = "qcar";
/// Replaced by the GUID, a name-based UUID of the text that carries it.
pub const GUID_PLACEHOLDER: &str = "@GUID@";

fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            c => out.push(c),
        }
    }
    out
}

fn attributes(pairs: &[(&str, &str)]) -> String {
    pairs
        .iter()
        .map(|(k, v)| format!(" {k}=\"{}\"", escape(v)))
        .collect()
}

fn write_element(out: &mut String, el: &Element, indent: usize) {
    let pairs: Vec<(&str, &str)> = el
        .attributes
        .iter()
        .map(|(k, v)| (k.as_str(), v.as_str()))
        .collect();
    let pad = " ".repeat(indent);
    if el.children.is_empty() {
        writeln!(out, "{pad}<{}{}/>", el.name, attributes(&pairs)).unwrap();
    } else {
        writeln!(out, "{pad}<{}{}>", el.name, attributes(&pairs)).unwrap();
        for child in &el.children {
            write_element(out, child, indent + 2);
        }
        writeln!(out, "{pad}</{}>", el.name).unwrap();
    }
}

/// The FMI element of one kind of FMU, with the modelIdentifier first.
fn interface(el: &Element, model_identifier: &str) -> Element {
    let mut attributes = vec![("modelIdentifier".to_string(), model_identifier.to_string())];
    attributes.extend(el.attributes.iter().cloned());
    Element {
        attributes,
        ..el.clone()
    }
}

fn bound_text(bound: &Bound<super::source::Number>) -> Option<&str> {
    match bound {
        Bound::Included(n) | Bound::Excluded(n) => Some(n.text.as_str()),
        Bound::Unbounded => None,
    }
}

fn scalar_variable(model: &Model, index: usize, v: &Variable) -> String {
    let vr = v.value_reference.to_string();
    let mut head = vec![
        ("name", v.name.as_str()),
        ("valueReference", vr.as_str()),
        ("causality", v.causality.fmi_name()),
        ("variability", v.variability.fmi_name()),
    ];
    if let Some(initial) = v.initial {
        // Outputs default to calculated; say it only where it is not the default.
        if !(v.causality == Causality::Output && initial == Initial::Calculated) {
            head.push(("initial", initial.fmi_name()));
        }
    }
    head.push(("description", v.description.as_str()));
    let (min, max) = match (&v.switch, &v.range) {
        (Some(s), _) => (Some(s.lowest().to_string()), Some(s.highest().to_string())),
        (None, Some(r)) => (
            bound_text(&r.min).map(str::to_string),
            bound_text(&r.max).map(str::to_string),
        ),
        (None, None) => (None, None),
    };
    let derivative = model
        .states
        .iter()
        .find(|s| s.derivative == index)
        .map(|s| (s.state + 1).to_string());
    let mut ty: Vec<(&str, &str)> = Vec::new();
    for (key, value) in [
        ("unit", v.unit.as_deref()),
        ("start", v.start.as_deref()),
        ("min", min.as_deref()),
        ("max", max.as_deref()),
        ("derivative", derivative.as_deref()),
    ] {
        if let Some(value) = value {
            ty.push((key, value));
        }
    }
    format!(
        "<!-- {} --><ScalarVariable{}><{}{}/></ScalarVariable>",
        index + 1,
        attributes(&head),
        v.ty.fmi_name(),
        attributes(&ty)
    )
}

fn unknown(index: usize, dependencies: Option<&[usize]>) -> String {
    match dependencies {
        Some(deps) => {
            let list: Vec<String> = deps.iter().map(|d| (d + 1).to_string()).collect();
            format!(
                "<Unknown index=\"{}\" dependencies=\"{}\"/>",
                index + 1,
                list.join(" ")
            )
        }
        None => format!("<Unknown index=\"{}\"/>", index + 1),
    }
}

/// The ModelStructure's lists as 0-based variable positions, each with its dependencies
/// (`None`: depends on every known).
pub struct Structure {
    pub outputs: Vec<(usize, Option<Vec<usize>>)>,
    pub derivatives: Vec<(usize, Option<Vec<usize>>)>,
    pub initial_unknowns: Vec<usize>,
}

/// Outputs in variable order (an output that is a state depends on itself, the others on
/// every known); derivatives in state order with their declared dependencies (sorted); initial
/// unknowns: the calculated parameters, and the outputs and state derivatives that are not
/// exact, in variable order.
pub fn structure(model: &Model) -> Structure {
    let vars = &model.variables;
    let outputs = vars
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .map(|(i, _)| (i, model.state_position(i).map(|_| vec![i])))
        .collect();
    // FMI 2.0: "the indices are ordered according to size, starting with the smallest".
    let derivatives = model
        .states
        .iter()
        .map(|s| {
            let mut deps = s.depends_on.clone();
            deps.sort_unstable();
            deps.dedup();
            (s.derivative, Some(deps))
        })
        .collect();
    let calculated = |v: &Variable| {
        matches!(
            v.effective_initial(),
            Some(Initial::Approx) | Some(Initial::Calculated)
        )
    };
    let initial_unknowns = vars
        .iter()
        .enumerate()
        .filter(|&(i, v)| {
            v.causality == Causality::CalculatedParameter
                || (v.causality == Causality::Output && calculated(v))
                || (model.states.iter().any(|s| s.derivative == i) && calculated(v))
        })
        .map(|(i, _)| i)
        .collect();
    Structure {
        outputs,
        derivatives,
        initial_unknowns,
    }
}

/// The FMI 2.0 model description, its guid still [`GUID_PLACEHOLDER`].
pub fn write(model: &Model, source_name: &str) -> String {
    let mut o = String::new();
    writeln!(o, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>").unwrap();
    writeln!(
        o,
        "<!-- Generated by build.rs from {source_name}: edit that file, not this one. -->"
    )
    .unwrap();
    let events = model.event_indicators.len().to_string();
    let mut head: Vec<(&str, &str)> = vec![
        ("fmiVersion", "2.0"),
        ("modelName", model.name.as_str()),
        ("guid", GUID_PLACEHOLDER),
    ];
    head.extend(
        model
            .attributes
            .iter()
            .map(|(k, v)| (k.as_str(), v.as_str())),
    );
    head.push(("variableNamingConvention", "flat"));
    head.push(("numberOfEventIndicators", events.as_str()));
    let head: Vec<String> = head
        .iter()
        .map(|(k, v)| format!("  {k}=\"{}\"", escape(v)))
        .collect();
    writeln!(o, "<fmiModelDescription\n{}>", head.join("\n")).unwrap();
    for el in [&model.model_exchange, &model.co_simulation]
        .into_iter()
        .flatten()
    {
        write_element(&mut o, &interface(el, &model.name), 2);
    }
    if let Some(units) = &model.unit_definitions {
        write_element(&mut o, units, 2);
    }
    if !model.log_categories.is_empty() {
        writeln!(o, "  <LogCategories>").unwrap();
        for c in &model.log_categories {
            let a = attributes(&[("name", &c.name), ("description", &c.description)]);
            writeln!(o, "    <Category{a}/>").unwrap();
        }
        writeln!(o, "  </LogCategories>").unwrap();
    }
    if let Some(experiment) = &model.default_experiment {
        write_element(&mut o, experiment, 2);
    }
    let switches: Vec<&Variable> = model
        .variables
        .iter()
        .filter(|v| v.switch.is_some())
        .collect();
    if !switches.is_empty() {
        writeln!(o, "  <VendorAnnotations>").unwrap();
        writeln!(o, "    <Tool name=\"{VENDOR_TOOL}\">").unwrap();
        writeln!(o, "      <Switches>").unwrap();
        for v in switches {
            let Some(s) = &v.switch else { continue };
            let a = attributes(&[
                ("variable", &v.name),
                ("type", &s.rust_type),
                ("description", &s.description),
            ]);
            writeln!(o, "        <Switch{a}>").unwrap();
            for item in &s.items {
                let a = attributes(&[
                    ("name", &item.name),
                    ("value", &item.value.to_string()),
                    ("description", &item.description),
                ]);
                writeln!(o, "          <Item{a}/>").unwrap();
            }
            writeln!(o, "        </Switch>").unwrap();
        }
        writeln!(o, "      </Switches>").unwrap();
        writeln!(o, "    </Tool>").unwrap();
        writeln!(o, "  </VendorAnnotations>").unwrap();
    }
    writeln!(o, "  <ModelVariables>").unwrap();
    for (i, v) in model.variables.iter().enumerate() {
        writeln!(o, "    {}", scalar_variable(model, i, v)).unwrap();
    }
    writeln!(o, "  </ModelVariables>").unwrap();
    let s = structure(model);
    writeln!(o, "  <ModelStructure>").unwrap();
    let lists = [("Outputs", &s.outputs), ("Derivatives", &s.derivatives)];
    for (name, list) in lists {
        if list.is_empty() {
            continue;
        }
        writeln!(o, "    <{name}>").unwrap();
        for (index, deps) in list {
            writeln!(o, "      {}", unknown(*index, deps.as_deref())).unwrap();
        }
        writeln!(o, "    </{name}>").unwrap();
    }
    if !s.initial_unknowns.is_empty() {
        writeln!(o, "    <InitialUnknowns>").unwrap();
        for &index in &s.initial_unknowns {
            writeln!(o, "      {}", unknown(index, None)).unwrap();
        }
        writeln!(o, "    </InitialUnknowns>").unwrap();
    }
    writeln!(o, "  </ModelStructure>").unwrap();
    writeln!(o, "</fmiModelDescription>").unwrap();
    o
}
