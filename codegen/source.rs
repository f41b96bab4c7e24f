//! The declarative model source (`modelDescription/*.xml`, root `<Model>`): variables by
//! name with their attributes, switches with their items, states with their derivatives and
//! dependencies by name, event indicators and log categories. [`parse`] reads it into a
//! [`Model`] and checks everything that does not need the generated code: a mistake is a build
//! error that names the variable, not an importer's complaint.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::ops::Bound;

use quick_xml::events::{BytesStart, Event};
use quick_xml::reader::Reader;

/// A generic XML element of the source (comments and text are dropped).
#[derive(Clone, Debug, PartialEq)]
pub struct Element {
    pub name: String,
    pub attributes: Vec<(String, String)>,
    pub children: Vec<Element>,
}

impl Element {
    pub fn attribute(&self, key: &str) -> Option<&str> {
        self.attributes
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    fn required(&self, key: &str) -> Result<&str, String> {
        self.attribute(key).ok_or_else(|| {
            let name = self.attribute("name").unwrap_or("");
            format!("<{} name=\"{name}\"> needs the attribute {key}", self.name)
        })
    }

    pub fn child(&self, name: &str) -> Option<&Element> {
        self.children.iter().find(|c| c.name == name)
    }

    fn only(&self, allowed: &[&str]) -> Result<(), String> {
        match self
            .attributes
            .iter()
            .find(|(k, _)| !allowed.contains(&k.as_str()))
        {
            Some((k, _)) => Err(format!(
                "<{} name=\"{}\">: unknown attribute {k} (allowed: {})",
                self.name,
                self.attribute("name").unwrap_or(""),
                allowed.join(", ")
            )),
            None => Ok(()),
        }
    }
}

fn element(start: &BytesStart) -> Result<Element, String> {
    let mut attributes = Vec::new();
    for a in start.attributes() {
        let a = a.map_err(|e| format!("malformed attribute: {e}"))?;
        let value = a
            .normalized_value(quick_xml::XmlVersion::Implicit1_0)
            .map_err(|e| format!("malformed attribute value: {e}"))?;
        attributes.push((a.key.as_ref().to_owned(), value.into_owned()));
    }
    Ok(Element {
        name: start.name().as_ref().to_owned(),
        attributes,
        children: Vec::new(),
    })
}

/// Reads XML text into its root element.
pub fn parse_xml(text: &str) -> Result<Element, String> {
    let mut reader = Reader::from_str(text);
    reader.config_mut().trim_text(true);
    let mut stack: Vec<Element> = Vec::new();
    loop {
        let event = reader
            .read_event()
            .map_err(|e| format!("not well-formed XML: {e}"))?;
        match event {
            Event::Start(e) => stack.push(element(&e)?),
            Event::Empty(e) => {
                let el = element(&e)?;
                match stack.last_mut() {
                    Some(parent) => parent.children.push(el),
                    None => return Ok(el),
                }
            }
            Event::End(_) => {
                let el = stack.pop().ok_or("unbalanced end tag")?;
                match stack.last_mut() {
                    Some(parent) => parent.children.push(el),
                    None => return Ok(el),
                }
            }
            Event::Eof => return Err("no root element".into()),
            _ => {}
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
}

impl Causality {
    pub const ALL: [Causality; 5] = [
        Causality::Parameter,
        Causality::CalculatedParameter,
        Causality::Input,
        Causality::Output,
        Causality::Local,
    ];

    /// The FMI attribute value.
    pub fn fmi_name(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
        }
    }

    /// The element of the source that holds the variables of this causality.
    pub fn section(self) -> &'static str {
        match self {
            Causality::Parameter => "Parameters",
            Causality::CalculatedParameter => "CalculatedParameters",
            Causality::Input => "Inputs",
            Causality::Output => "Outputs",
            Causality::Local => "Locals",
        }
    }

    /// Parameters and inputs are what an importer sets.
    pub fn is_settable(self) -> bool {
        matches!(self, Causality::Parameter | Causality::Input)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

impl Variability {
    pub fn fmi_name(self) -> &'static str {
        match self {
            Variability::Constant => "constant",
            Variability::Fixed => "fixed",
            Variability::Tunable => "tunable",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }

    fn parse(text: &str) -> Result<Variability, String> {
        Ok(match text {
            "constant" => Variability::Constant,
            "fixed" => Variability::Fixed,
            "tunable" => Variability::Tunable,
            "discrete" => Variability::Discrete,
            "continuous" => Variability::Continuous,
            other => return Err(format!("unknown variability {other}")),
        })
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Initial {
    Exact,
    Approx,
    Calculated,
}

impl Initial {
    pub fn fmi_name(self) -> &'static str {
        match self {
            Initial::Exact => "exact",
            Initial::Approx => "approx",
            Initial::Calculated => "calculated",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Type {
    Real,
    Integer,
    Boolean,
}

impl Type {
    pub fn fmi_name(self) -> &'static str {
        match self {
            Type::Real => "Real",
            Type::Integer => "Integer",
            Type::Boolean => "Boolean",
        }
    }
}

/// A number as written in the source (kept for the XML) and its value.
#[derive(Clone, Debug, PartialEq)]
pub struct Number {
    pub text: String,
    pub value: f64,
}

/// The interval of values the FMU accepts: `[a, b]`, `(a, b)`, `[a, inf)`, ...
#[derive(Clone, Debug, PartialEq)]
pub struct Range {
    pub min: Bound<Number>,
    pub max: Bound<Number>,
}

impl Range {
    pub fn parse(text: &str) -> Result<Range, String> {
        let bad =
            || format!("range \"{text}\" is not an interval such as \"[0, 1]\", \"(0, inf)\"");
        let t = text.trim();
        let (open, rest) = t.split_at(t.chars().next().map_or(0, char::len_utf8));
        let (inner, close) = rest.split_at(rest.len().saturating_sub(1));
        let (lo, hi) = inner.split_once(',').ok_or_else(bad)?;
        let bound = |s: &str, closed: bool, infinite: &str| -> Result<Bound<Number>, String> {
            let s = s.trim();
            if s == infinite {
                return if closed {
                    Err(bad())
                } else {
                    Ok(Bound::Unbounded)
                };
            }
            let value: f64 = s.parse().map_err(|_| bad())?;
            if !value.is_finite() {
                return Err(bad());
            }
            let n = Number {
                text: s.to_string(),
                value,
            };
            Ok(if closed {
                Bound::Included(n)
            } else {
                Bound::Excluded(n)
            })
        };
        let min = match open {
            "[" => bound(lo, true, "-inf")?,
            "(" => bound(lo, false, "-inf")?,
            _ => return Err(bad()),
        };
        let max = match close {
            "]" => bound(hi, true, "inf")?,
            ")" => bound(hi, false, "inf")?,
            _ => return Err(bad()),
        };
        let range = Range { min, max };
        if let (Some(a), Some(b)) = (range.min_value(), range.max_value())
            && a > b
        {
            return Err(format!("range \"{text}\" is empty"));
        }
        Ok(range)
    }

    pub fn min_value(&self) -> Option<f64> {
        match &self.min {
            Bound::Included(n) | Bound::Excluded(n) => Some(n.value),
            Bound::Unbounded => None,
        }
    }

    pub fn max_value(&self) -> Option<f64> {
        match &self.max {
            Bound::Included(n) | Bound::Excluded(n) => Some(n.value),
            Bound::Unbounded => None,
        }
    }

    pub fn contains(&self, x: f64) -> bool {
        let above_min = match &self.min {
            Bound::Included(n) => x >= n.value,
            Bound::Excluded(n) => x > n.value,
            Bound::Unbounded => true,
        };
        let below_max = match &self.max {
            Bound::Included(n) => x <= n.value,
            Bound::Excluded(n) => x < n.value,
            Bound::Unbounded => true,
        };
        above_min && below_max
    }
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.min {
            Bound::Included(n) => write!(f, "[{}", n.text)?,
            Bound::Excluded(n) => write!(f, "({}", n.text)?,
            Bound::Unbounded => write!(f, "(-inf")?,
        }
        match &self.max {
            Bound::Included(n) => write!(f, ", {}]", n.text),
            Bound::Excluded(n) => write!(f, ", {})", n.text),
            Bound::Unbounded => write!(f, ", inf)"),
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Item {
    pub name: String,
    pub value: i32,
    pub description: String,
}

/// An Integer variable whose values are named items: a Rust enum in the model, an Integer
/// with min/max in the FMI XML (engines such as libcosim ignore FMI 2.0 Enumerations).
#[derive(Clone, Debug, PartialEq)]
pub struct Switch {
    /// Name of the Rust enum.
    pub rust_type: String,
    pub description: String,
    pub items: Vec<Item>,
}

impl Switch {
    pub fn lowest(&self) -> i32 {
        self.items.iter().map(|i| i.value).min().unwrap_or(0)
    }

    pub fn highest(&self) -> i32 {
        self.items.iter().map(|i| i.value).max().unwrap_or(0)
    }

    /// "1 (Nonlinear), 2 (Linear)": the allowed values in an error message.
    pub fn allowed(&self) -> String {
        let items: Vec<String> = self
            .items
            .iter()
            .map(|i| format!("{} ({})", i.value, i.name))
            .collect();
        items.join(", ")
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Variable {
    pub name: String,
    pub value_reference: u32,
    pub causality: Causality,
    pub variability: Variability,
    /// `None` where FMI's default applies (parameters and inputs, outputs without start).
    pub initial: Option<Initial>,
    pub ty: Type,
    pub unit: Option<String>,
    /// The start value as written in the source.
    pub start: Option<String>,
    pub range: Option<Range>,
    pub description: String,
    pub switch: Option<Switch>,
}

impl Variable {
    /// The value of `initial` that applies, FMI's default included.
    pub fn effective_initial(&self) -> Option<Initial> {
        self.initial.or(match self.causality {
            Causality::Output | Causality::Local | Causality::CalculatedParameter => {
                Some(Initial::Calculated)
            }
            Causality::Parameter | Causality::Input => None,
        })
    }

    /// A Rust identifier for the FMI name: `der(wk_x1)` becomes `der_wk_x1`.
    pub fn ident(&self) -> String {
        let mapped: String = self
            .name
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
            .collect();
        mapped.trim_end_matches('_').to_string()
    }
}

/// A Model Exchange state: positions in [`Model::variables`].
#[derive(Clone, Debug, PartialEq)]
pub struct State {
    pub state: usize,
    pub derivative: usize,
    pub depends_on: Vec<usize>,
}

/// A named entry of a list (log categories, event indicators).
#[derive(Clone, Debug, PartialEq)]
pub struct Named {
    pub name: String,
    pub description: String,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    /// modelName and modelIdentifier.
    pub name: String,
    /// Further attributes of `fmiModelDescription`, in source order.
    pub attributes: Vec<(String, String)>,
    /// `<ModelExchange>` and `<CoSimulation>` (modelIdentifier is added), `<UnitDefinitions>`,
    /// `<DefaultExperiment>`: copied as written.
    pub model_exchange: Option<Element>,
    pub co_simulation: Option<Element>,
    pub unit_definitions: Option<Element>,
    pub default_experiment: Option<Element>,
    pub log_categories: Vec<Named>,
    pub event_indicators: Vec<Named>,
    /// In the order of the source, which is the order of the FMI XML.
    pub variables: Vec<Variable>,
    pub states: Vec<State>,
}

impl Model {
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.variables.iter().position(|v| v.name == name)
    }

    /// Position in the state vector of the variable at `index`, if it is a state.
    pub fn state_position(&self, index: usize) -> Option<usize> {
        self.states.iter().position(|s| s.state == index)
    }
}

const MODEL_ATTRIBUTES: &[&str] = &[
    "name",
    "description",
    "author",
    "version",
    "copyright",
    "license",
    "generationTool",
];
const VARIABLE_ATTRIBUTES: &[&str] = &[
    "name",
    "vr",
    "unit",
    "start",
    "range",
    "variability",
    "initial",
    "description",
    "enum",
    "enumDescription",
];

fn parse_start(v: &Variable) -> Result<(), String> {
    let Some(s) = &v.start else { return Ok(()) };
    let value = match v.ty {
        Type::Real => s.parse::<f64>().ok().filter(|x| x.is_finite()),
        Type::Integer => s.parse::<i32>().ok().map(f64::from),
        Type::Boolean => matches!(s.as_str(), "true" | "false").then_some(0.0),
    };
    let Some(value) = value else {
        return Err(format!(
            "{}: start \"{s}\" is no {}",
            v.name,
            v.ty.fmi_name()
        ));
    };
    if let Some(range) = &v.range
        && !range.contains(value)
    {
        return Err(format!(
            "{}: start {s} is outside its range {range}",
            v.name
        ));
    }
    Ok(())
}

fn parse_switch(el: &Element, v: &Variable) -> Result<Option<Switch>, String> {
    let Some(rust_type) = el.attribute("enum") else {
        if !el.children.is_empty() {
            return Err(format!("{}: <Item>s need enum=\"RustEnumName\"", v.name));
        }
        return Ok(None);
    };
    if v.ty != Type::Integer {
        return Err(format!("switch {} must be an Integer", v.name));
    }
    if v.range.is_some() {
        return Err(format!(
            "switch {}: no range, its items give min and max",
            v.name
        ));
    }
    let mut items = Vec::new();
    for item in &el.children {
        if item.name != "Item" {
            return Err(format!("switch {}: <{}> is no <Item>", v.name, item.name));
        }
        let value = item.required("value")?;
        items.push(Item {
            name: item.required("name")?.to_string(),
            value: value
                .parse()
                .map_err(|_| format!("switch {}: item value {value} is no integer", v.name))?,
            description: item.attribute("description").unwrap_or("").to_string(),
        });
    }
    if items.is_empty() {
        return Err(format!("switch {} has no items", v.name));
    }
    let names: BTreeSet<&str> = items.iter().map(|i| i.name.as_str()).collect();
    let values: BTreeSet<i32> = items.iter().map(|i| i.value).collect();
    if names.len() != items.len() || values.len() != items.len() {
        return Err(format!(
            "switch {}: item names and values must be unique",
            v.name
        ));
    }
    for item in &items {
        let listed = format!("{} = {}", item.value, item.name);
        if !v.description.contains(&listed) {
            return Err(format!(
                "the description of switch {} must list its values: \"{listed}\" is missing",
                v.name
            ));
        }
    }
    if let Some(start) = &v.start
        && !items.iter().any(|i| i.value.to_string() == *start)
    {
        return Err(format!("switch {}: start {start} is no item", v.name));
    }
    Ok(Some(Switch {
        rust_type: rust_type.to_string(),
        description: el.attribute("enumDescription").unwrap_or("").to_string(),
        items,
    }))
}

fn parse_variable(el: &Element, causality: Causality) -> Result<Variable, String> {
    el.only(VARIABLE_ATTRIBUTES)?;
    let ty = match el.name.as_str() {
        "Real" => Type::Real,
        "Integer" => Type::Integer,
        "Boolean" => Type::Boolean,
        other => {
            return Err(format!(
                "<{other}> in <{}>: a variable is <Real>, <Integer> or <Boolean>",
                causality.section()
            ));
        }
    };
    let name = el.required("name")?.to_string();
    let vr = el.required("vr")?;
    let value_reference = vr
        .parse()
        .map_err(|_| format!("{name}: vr \"{vr}\" is no unsigned integer"))?;
    let variability = match el.attribute("variability") {
        Some(text) => Variability::parse(text).map_err(|e| format!("{name}: {e}"))?,
        None => match (causality, ty) {
            (Causality::Parameter | Causality::CalculatedParameter, _) => Variability::Fixed,
            (_, Type::Real) => Variability::Continuous,
            _ => Variability::Discrete,
        },
    };
    if variability == Variability::Continuous && ty != Type::Real {
        return Err(format!("{name}: only a Real can be continuous"));
    }
    let start = el.attribute("start").map(str::to_string);
    let initial = match el.attribute("initial") {
        Some("exact") => Some(Initial::Exact),
        Some("approx") => Some(Initial::Approx),
        Some("calculated") => Some(Initial::Calculated),
        Some(other) => return Err(format!("{name}: unknown initial {other}")),
        None => match causality {
            Causality::CalculatedParameter => Some(Initial::Calculated),
            Causality::Local if start.is_some() => Some(Initial::Exact),
            Causality::Local => Some(Initial::Calculated),
            Causality::Output if start.is_some() => Some(Initial::Exact),
            _ => None,
        },
    };
    let needs_start =
        causality.is_settable() || matches!(initial, Some(Initial::Exact) | Some(Initial::Approx));
    if needs_start != start.is_some() {
        return Err(format!(
            "{name}: a start value is {} for a {} with initial {:?}",
            if needs_start { "needed" } else { "not allowed" },
            causality.fmi_name(),
            initial
        ));
    }
    let range = match el.attribute("range") {
        Some(text) if ty != Type::Boolean => {
            Some(Range::parse(text).map_err(|e| format!("{name}: {e}"))?)
        }
        Some(_) => return Err(format!("{name}: a Boolean has no range")),
        None => None,
    };
    let description = el.attribute("description").unwrap_or("").to_string();
    if description.is_empty() {
        return Err(format!("{name} has no description"));
    }
    let mut v = Variable {
        name,
        value_reference,
        causality,
        variability,
        initial,
        ty,
        unit: el.attribute("unit").map(str::to_string),
        start,
        range,
        description,
        switch: None,
    };
    v.switch = parse_switch(el, &v)?;
    parse_start(&v)?;
    Ok(v)
}

fn named_list(root: &Element, list: &str, entry: &str) -> Result<Vec<Named>, String> {
    let mut out: Vec<Named> = Vec::new();
    for el in root
        .child(list)
        .map(|l| l.children.as_slice())
        .unwrap_or(&[])
    {
        if el.name != entry {
            return Err(format!("<{}> in <{list}> is no <{entry}>", el.name));
        }
        let name = el.required("name")?.to_string();
        if out.iter().any(|n| n.name == name) {
            return Err(format!("{entry} {name} is listed twice"));
        }
        out.push(Named {
            name,
            description: el.attribute("description").unwrap_or("").to_string(),
        });
    }
    Ok(out)
}

fn parse_states(root: &Element, model: &Model) -> Result<Vec<State>, String> {
    let lookup = |name: &str, role: &str| {
        model
            .index_of(name)
            .ok_or_else(|| format!("<States>: {role} {name} is no variable"))
    };
    let mut states: Vec<State> = Vec::new();
    for el in root
        .child("States")
        .map(|l| l.children.as_slice())
        .unwrap_or(&[])
    {
        el.only(&["name", "derivative", "dependsOn"])?;
        let state = lookup(el.required("name")?, "state")?;
        let derivative = lookup(el.required("derivative")?, "derivative")?;
        for i in [state, derivative] {
            let v = &model.variables[i];
            if v.ty != Type::Real || v.variability != Variability::Continuous {
                return Err(format!("<States>: {} must be a continuous Real", v.name));
            }
        }
        if states
            .iter()
            .any(|s| s.state == state || s.derivative == derivative)
        {
            return Err(format!(
                "<States>: {} or its derivative is listed twice",
                model.variables[state].name
            ));
        }
        let mut depends_on = Vec::new();
        for name in el.attribute("dependsOn").unwrap_or("").split_whitespace() {
            depends_on.push(lookup(name, "dependency")?);
        }
        states.push(State {
            state,
            derivative,
            depends_on,
        });
    }
    // Derivatives depend on knowns only: states and inputs.
    for s in &states {
        for &d in &s.depends_on {
            let known = states.iter().any(|t| t.state == d)
                || model.variables[d].causality == Causality::Input;
            if !known {
                return Err(format!(
                    "<States>: the derivative of {} depends on {}, which is no state or input",
                    model.variables[s.state].name, model.variables[d].name
                ));
            }
        }
    }
    Ok(states)
}

fn check_unique(variables: &[Variable]) -> Result<(), String> {
    let mut names = BTreeSet::new();
    let mut idents = BTreeMap::new();
    let mut refs = BTreeMap::new();
    let next_free = variables
        .iter()
        .map(|v| v.value_reference)
        .max()
        .map_or(0, |m| m + 1);
    for v in variables {
        if !names.insert(v.name.as_str()) {
            return Err(format!("variable {} is declared twice", v.name));
        }
        if let Some(other) = idents.insert(v.ident(), v.name.as_str()) {
            return Err(format!(
                "{} and {other} have the same Rust name {}",
                v.name,
                v.ident()
            ));
        }
        if let Some(other) = refs.insert(v.value_reference, v.name.as_str()) {
            return Err(format!(
                "value reference {} of {} is taken by {other}; the next free one is {next_free}",
                v.value_reference, v.name
            ));
        }
    }
    Ok(())
}

/// Reads and checks a model source.
pub fn parse(text: &str) -> Result<Model, String> {
    let root = parse_xml(text)?;
    if root.name != "Model" {
        return Err(format!("the root element is <{}>, not <Model>", root.name));
    }
    root.only(MODEL_ATTRIBUTES)?;
    let known = [
        "ModelExchange",
        "CoSimulation",
        "UnitDefinitions",
        "LogCategories",
        "DefaultExperiment",
        "EventIndicators",
        "States",
    ];
    let mut variables = Vec::new();
    for el in &root.children {
        if let Some(causality) = Causality::ALL.into_iter().find(|c| c.section() == el.name) {
            for v in &el.children {
                variables.push(parse_variable(v, causality)?);
            }
        } else if !known.contains(&el.name.as_str()) {
            return Err(format!("unknown element <{}> in <Model>", el.name));
        }
    }
    check_unique(&variables)?;
    let mut model = Model {
        name: root.required("name")?.to_string(),
        attributes: root
            .attributes
            .iter()
            .filter(|(k, _)| k != "name")
            .cloned()
            .collect(),
        model_exchange: root.child("ModelExchange").cloned(),
        co_simulation: root.child("CoSimulation").cloned(),
        unit_definitions: root.child("UnitDefinitions").cloned(),
        default_experiment: root.child("DefaultExperiment").cloned(),
        log_categories: named_list(&root, "LogCategories", "Category")?,
        event_indicators: named_list(&root, "EventIndicators", "EventIndicator")?,
        variables,
        states: Vec::new(),
    };
    if model.model_exchange.is_none() && model.co_simulation.is_none() {
        return Err("the model needs <ModelExchange> or <CoSimulation>".into());
    }
    model.states = parse_states(&root, &model)?;
    Ok(model)
}
