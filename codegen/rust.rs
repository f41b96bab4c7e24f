//! Generates the Rust side of a [`Model`] with `quote` and formats it with `prettyplease`:
//! typed structs whose fields are the variable names, the switch enums, value references,
//! state and event-indicator positions, log categories, the variable table and the
//! accessors that map a value reference onto a field.

use std::ops::Bound;

use proc_macro2::{Literal, TokenStream};
use quote::{format_ident, quote};

use super::source::{Causality, Model, Number, Type, Variability, Variable};

/// Doc attributes for `text`, wrapped so that no generated line gets long.
fn doc(text: &str) -> TokenStream {
    let mut lines: Vec<String> = Vec::new();
    let mut line = String::new();
    for word in text.split_whitespace() {
        if !line.is_empty() && line.len() + word.len() > 80 {
            lines.push(std::mem::take(&mut line));
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    if !line.is_empty() {
        lines.push(line);
    }
    let lines = lines.iter().map(|l| format!(" {l}"));
    quote! { #( #[doc = #lines] )* }
}

/// A string literal; long ones as `concat!` of pieces, so that no generated line gets long.
fn text(s: &str) -> TokenStream {
    if s.len() <= 60 {
        return quote! { #s };
    }
    let mut pieces: Vec<String> = Vec::new();
    let mut piece = String::new();
    for word in s.split_inclusive(' ') {
        if piece.len() + word.len() > 60 && !piece.is_empty() {
            pieces.push(std::mem::take(&mut piece));
        }
        piece.push_str(word);
    }
    pieces.push(piece);
    quote! { concat!( #( #pieces ),* ) }
}

fn ident(v: &Variable) -> proc_macro2::Ident {
    format_ident!("{}", v.ident())
}

/// `logStatusWarning` becomes `StatusWarning`.
fn category_variant(name: &str) -> proc_macro2::Ident {
    let rest = name.strip_prefix("log").unwrap_or(name);
    let mut chars = rest.chars();
    let first = chars.next().map(|c| c.to_ascii_uppercase());
    format_ident!("{}", first.into_iter().chain(chars).collect::<String>())
}

/// `tyreLoad` becomes `TYRE_LOAD`; `int_Ft2` becomes `INT_FT2`.
fn constant_name(name: &str) -> proc_macro2::Ident {
    let mut out = String::new();
    let mut previous_lower = false;
    for c in name.chars() {
        if c.is_ascii_uppercase() && previous_lower {
            out.push('_');
        }
        previous_lower = c.is_ascii_lowercase() || c.is_ascii_digit();
        out.push(if c.is_ascii_alphanumeric() {
            c.to_ascii_uppercase()
        } else {
            '_'
        });
    }
    format_ident!("{}", out.trim_end_matches('_'))
}

fn rust_type(v: &Variable) -> TokenStream {
    match (&v.switch, v.ty) {
        (Some(s), _) => {
            let t = format_ident!("{}", s.rust_type);
            quote! { #t }
        }
        (None, Type::Real) => quote! { f64 },
        (None, Type::Integer) => quote! { i32 },
        (None, Type::Boolean) => quote! { bool },
    }
}

fn default_value(v: &Variable) -> TokenStream {
    let start = v.start.as_deref();
    if let Some(s) = &v.switch {
        let t = format_ident!("{}", s.rust_type);
        let value: i32 = start
            .and_then(|x| x.parse().ok())
            .unwrap_or(s.items[0].value);
        let item = s
            .items
            .iter()
            .find(|i| i.value == value)
            .unwrap_or(&s.items[0]);
        let item = format_ident!("{}", item.name);
        return quote! { #t::#item };
    }
    match v.ty {
        Type::Real => {
            let x = Literal::f64_unsuffixed(start.map_or(0.0, |x| x.parse().unwrap_or(0.0)));
            quote! { #x }
        }
        Type::Integer => {
            let x = Literal::i32_unsuffixed(start.map_or(0, |x| x.parse().unwrap_or(0)));
            quote! { #x }
        }
        Type::Boolean => {
            let x = start == Some("true");
            quote! { #x }
        }
    }
}

fn base_type(v: &Variable) -> TokenStream {
    match v.ty {
        Type::Real => quote! { BaseType::Real },
        Type::Integer => quote! { BaseType::Integer },
        Type::Boolean => quote! { BaseType::Boolean },
    }
}

fn bound(b: Option<&Bound<Number>>) -> TokenStream {
    match b {
        Some(Bound::Included(n)) => {
            let x = Literal::f64_unsuffixed(n.value);
            quote! { Bound::Included(#x) }
        }
        Some(Bound::Excluded(n)) => {
            let x = Literal::f64_unsuffixed(n.value);
            quote! { Bound::Excluded(#x) }
        }
        Some(Bound::Unbounded) | None => quote! { Bound::Unbounded },
    }
}

/// The struct field that holds a variable: `self.parameters.m_s`.
fn field(v: &Variable) -> TokenStream {
    let group = format_ident!("{}", group_field(v.causality));
    let name = ident(v);
    quote! { self.#group.#name }
}

fn group_field(causality: Causality) -> &'static str {
    match causality {
        Causality::Parameter => "parameters",
        Causality::CalculatedParameter => "calculated",
        Causality::Input => "inputs",
        Causality::Output => "outputs",
        Causality::Local => "locals",
    }
}

fn log_categories(model: &Model) -> TokenStream {
    let variants: Vec<_> = model
        .log_categories
        .iter()
        .map(|c| category_variant(&c.name))
        .collect();
    let docs = model.log_categories.iter().map(|c| doc(&c.description));
    let names: Vec<&str> = model
        .log_categories
        .iter()
        .map(|c| c.name.as_str())
        .collect();
    let count = Literal::usize_unsuffixed(variants.len());
    quote! {
        /// The `<LogCategories>` of the model description, in order.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        pub enum LogCategory {
            #( #docs #variants, )*
        }

        impl LogCategory {
            pub const ALL: [LogCategory; #count] = [ #( LogCategory::#variants ),* ];

            /// The name in the model description.
            pub fn name(self) -> &'static str {
                match self {
                    #( LogCategory::#variants => #names, )*
                }
            }

            pub fn from_name(name: &str) -> Option<LogCategory> {
                LogCategory::ALL.into_iter().find(|c| c.name() == name)
            }
        }

        /// The names of the log categories, in order.
        pub const LOG_CATEGORIES: &[&str] = &[ #( #names ),* ];
    }
}

fn event_indicators(model: &Model) -> TokenStream {
    let count = Literal::usize_unsuffixed(model.event_indicators.len());
    let names = model
        .event_indicators
        .iter()
        .map(|e| constant_name(&e.name));
    let docs = model.event_indicators.iter().map(|e| doc(&e.description));
    let positions = (0..model.event_indicators.len()).map(Literal::usize_unsuffixed);
    quote! {
        /// numberOfEventIndicators of the model description.
        pub const EVENT_INDICATORS: usize = #count;

        /// Positions of the event indicators in fmi2GetEventIndicators.
        pub mod event_indicator {
            #( #docs pub const #names: usize = #positions; )*
        }
    }
}

fn switches(model: &Model) -> TokenStream {
    let mut out = TokenStream::new();
    for v in &model.variables {
        let Some(s) = &v.switch else { continue };
        let t = format_ident!("{}", s.rust_type);
        let header = doc(&format!("{} (switch `{}`).", s.description, v.name));
        let items: Vec<_> = s
            .items
            .iter()
            .map(|i| format_ident!("{}", i.name))
            .collect();
        let values = s.items.iter().map(|i| Literal::i32_unsuffixed(i.value));
        let values2 = values.clone();
        let docs = s.items.iter().map(|i| doc(&i.description));
        let names = s.items.iter().map(|i| i.name.as_str());
        let allowed = text(&s.allowed());
        let count = Literal::usize_unsuffixed(items.len());
        out.extend(quote! {
            #header
            #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
            #[repr(i32)]
            pub enum #t {
                #( #docs #items = #values, )*
            }

            impl #t {
                /// The allowed values, for error messages.
                pub const ALLOWED: &'static str = #allowed;
                pub const ALL: [#t; #count] = [ #( #t::#items ),* ];

                pub fn from_i32(value: i32) -> Option<#t> {
                    match value {
                        #( #values2 => Some(#t::#items), )*
                        _ => None,
                    }
                }

                /// The item's name.
                pub fn name(self) -> &'static str {
                    match self {
                        #( #t::#items => #names, )*
                    }
                }
            }
        });
    }
    out
}

fn groups(model: &Model) -> TokenStream {
    let mut out = TokenStream::new();
    let mut group_fields = Vec::new();
    let mut group_types = Vec::new();
    for causality in Causality::ALL {
        let vars: Vec<&Variable> = model
            .variables
            .iter()
            .filter(|v| v.causality == causality)
            .collect();
        let ty = format_ident!("{}", causality.section());
        let header = format!(
            " Variables with causality `{}`; the field names are the FMI names.",
            causality.fmi_name()
        );
        let docs = vars.iter().map(|v| {
            let unit = v
                .unit
                .as_deref()
                .map(|u| format!(" [{u}]"))
                .unwrap_or_default();
            doc(&format!("{}{unit}", v.description))
        });
        let names: Vec<_> = vars.iter().map(|v| ident(v)).collect();
        let types = vars.iter().map(|v| rust_type(v));
        let defaults = vars.iter().map(|v| default_value(v));
        out.extend(quote! {
            #[doc = #header]
            #[allow(non_snake_case)]
            #[derive(Clone, Debug, PartialEq)]
            pub struct #ty {
                #( #docs pub #names: #types, )*
            }

            impl Default for #ty {
                /// The start values of the model source.
                fn default() -> Self {
                    #ty { #( #names: #defaults, )* }
                }
            }
        });
        group_fields.push(format_ident!("{}", group_field(causality)));
        group_types.push(ty);
    }
    out.extend(quote! {
        /// Every variable of the model, grouped by causality.
        #[derive(Clone, Debug, Default, PartialEq)]
        pub struct Variables {
            #( pub #group_fields: #group_types, )*
        }
    });
    out
}

fn value_references(model: &Model) -> TokenStream {
    let names: Vec<_> = model.variables.iter().map(ident).collect();
    let refs = model
        .variables
        .iter()
        .map(|v| Literal::u32_unsuffixed(v.value_reference));
    let rows = (0..model.variables.len()).map(Literal::usize_unsuffixed);
    quote! {
        /// Value references, named as the variables.
        #[allow(non_upper_case_globals)]
        pub mod vr {
            #( pub const #names: u32 = #refs; )*
        }

        /// Positions of the variables in [`VARIABLES`].
        #[allow(non_upper_case_globals)]
        pub mod row {
            #( pub const #names: usize = #rows; )*
        }
    }
}

fn states(model: &Model) -> TokenStream {
    let count = Literal::usize_unsuffixed(model.states.len());
    let names = model
        .states
        .iter()
        .map(|s| constant_name(&model.variables[s.state].name));
    let docs = model.states.iter().map(|s| {
        let v = &model.variables[s.state];
        doc(&format!(
            "`{}`, whose derivative is `{}`.",
            v.name, model.variables[s.derivative].name
        ))
    });
    let positions = (0..model.states.len()).map(Literal::usize_unsuffixed);
    let pairs = model.states.iter().map(|s| {
        let state = ident(&model.variables[s.state]);
        let derivative = ident(&model.variables[s.derivative]);
        quote! { (vr::#state, vr::#derivative) }
    });
    quote! {
        /// Number of continuous states (Model Exchange).
        pub const STATE_COUNT: usize = #count;

        /// Positions in the continuous state vector, in the order of ModelStructure/Derivatives.
        pub mod state {
            #( #docs pub const #names: usize = #positions; )*
        }

        /// Continuous states and their derivatives (value references), in the order of
        /// ModelStructure/Derivatives: the Model Exchange state vector.
        pub const STATES: &[(u32, u32)] = &[ #( #pairs ),* ];
    }
}

fn table(model: &Model) -> TokenStream {
    let rows = model.variables.iter().map(|v| {
        let name = &v.name;
        let vr = ident(v);
        let base = base_type(v);
        let causality = format_ident!("{}", format!("{:?}", v.causality));
        let variability = format_ident!("{}", variability_variant(v.variability));
        let description = text(&v.description);
        let unit = v.unit.as_deref().unwrap_or("");
        let (min, max) = match (&v.switch, &v.range) {
            (Some(s), _) => {
                let (lo, hi) = (f64::from(s.lowest()), f64::from(s.highest()));
                let (lo, hi) = (Literal::f64_unsuffixed(lo), Literal::f64_unsuffixed(hi));
                (
                    quote! { Bound::Included(#lo) },
                    quote! { Bound::Included(#hi) },
                )
            }
            (None, Some(r)) => (bound(Some(&r.min)), bound(Some(&r.max))),
            (None, None) => (bound(None), bound(None)),
        };
        let items = match &v.switch {
            Some(s) => {
                let t = format_ident!("{}", s.rust_type);
                quote! { Some(#t::ALLOWED) }
            }
            None => quote! { None },
        };
        quote! {
            VariableInfo {
                name: #name,
                value_reference: vr::#vr,
                base_type: #base,
                causality: Causality::#causality,
                variability: Variability::#variability,
                description: #description,
                unit: #unit,
                min: #min,
                max: #max,
                enumeration_items: #items,
            }
        }
    });
    let arms = model.variables.iter().map(|v| {
        let base = base_type(v);
        let vr = ident(v);
        quote! { (#base, vr::#vr) => Some(row::#vr), }
    });
    quote! {
        /// Every variable of the model description, in its order.
        pub static VARIABLES: &[VariableInfo] = &[ #( #rows ),* ];

        /// Position in [`VARIABLES`] of the variable with this base type and value reference.
        pub fn variable_index(base_type: BaseType, value_reference: u32) -> Option<usize> {
            match (base_type, value_reference) {
                #( #arms )*
                _ => None,
            }
        }
    }
}

fn variability_variant(v: Variability) -> &'static str {
    match v {
        Variability::Constant => "Constant",
        Variability::Fixed => "Fixed",
        Variability::Tunable => "Tunable",
        Variability::Discrete => "Discrete",
        Variability::Continuous => "Continuous",
    }
}

fn range_check(model: &Model) -> TokenStream {
    let checks = model
        .variables
        .iter()
        .filter(|v| v.causality == Causality::Parameter && v.switch.is_none())
        .filter_map(|v| {
            let name = ident(v);
            match v.ty {
                Type::Real => Some(quote! { VARIABLES[row::#name].check_range(self.#name)?; }),
                Type::Integer if v.range.is_some() => Some(quote! {
                    VARIABLES[row::#name].check_range(f64::from(self.#name))?;
                }),
                _ => None,
            }
        });
    quote! {
        impl Parameters {
            /// Checks every Real and Integer parameter against its range in the model source
            /// (switches are checked by their type, Reals also for being finite).
            pub fn check_ranges(&self) -> Result<(), String> {
                #( #checks )*
                Ok(())
            }
        }
    }
}

fn accessors(model: &Model) -> TokenStream {
    let of =
        |ty: Type| -> Vec<&Variable> { model.variables.iter().filter(|v| v.ty == ty).collect() };
    let getter = |vars: &[&Variable]| -> Vec<TokenStream> {
        vars.iter()
            .map(|v| {
                let vr = ident(v);
                let f = field(v);
                if v.switch.is_some() {
                    quote! { vr::#vr => Some(#f as i32), }
                } else {
                    quote! { vr::#vr => Some(#f), }
                }
            })
            .collect()
    };
    let writer = |vars: &[&Variable], settable_only: bool| -> Vec<TokenStream> {
        vars.iter()
            .filter(|v| !settable_only || v.causality.is_settable())
            .map(|v| {
                let vr = ident(v);
                let f = field(v);
                match (&v.switch, v.ty) {
                    (Some(s), _) => {
                        let t = format_ident!("{}", s.rust_type);
                        quote! { vr::#vr => #f = #t::from_i32(value).ok_or(())?, }
                    }
                    _ => quote! { vr::#vr => #f = value, },
                }
            })
            .collect()
    };
    let (reals, integers, booleans) = (of(Type::Real), of(Type::Integer), of(Type::Boolean));
    let (get_r, get_i, get_b) = (getter(&reals), getter(&integers), getter(&booleans));
    // Each Real's reference and the byte offset of its field: a reader by reference can then
    // load the value without the match's jump (fmi2GetReal's hot path).
    let real_fields: Vec<TokenStream> = reals
        .iter()
        .map(|v| {
            let vr = ident(v);
            let group = format_ident!("{}", group_field(v.causality));
            quote! { (vr::#vr, ::core::mem::offset_of!(Variables, #group.#vr)), }
        })
        .collect();
    let real_values: Vec<TokenStream> = reals.iter().map(|v| field(v)).collect();
    let real_count = reals.len();
    // A writer's body: the match over its arms, or, for a model without such variables (the
    // vehicle body has no settable Integer), a plain "no such variable".
    let write_body = |arms: Vec<TokenStream>, fallible: bool| -> TokenStream {
        match (arms.is_empty(), fallible) {
            (true, false) => quote! { let _ = (value_reference, value); false },
            (true, true) => quote! { let _ = (value_reference, value); Ok(false) },
            (false, false) => quote! {
                match value_reference { #( #arms )* _ => return false }
                true
            },
            (false, true) => quote! {
                match value_reference { #( #arms )* _ => return Ok(false) }
                Ok(true)
            },
        }
    };
    let (set_r, set_i, set_b) = (
        write_body(writer(&reals, true), false),
        write_body(writer(&integers, true), true),
        write_body(writer(&booleans, true), false),
    );
    let (restore_r, restore_i, restore_b) = (
        write_body(writer(&reals, false), false),
        write_body(writer(&integers, false), true),
        write_body(writer(&booleans, false), false),
    );
    quote! {
        impl Variables {
            /// Every Real variable's value reference and the byte offset of its field in
            /// `Variables`; every such field is an `f64` (`real_fields_are_f64`).
            pub const REAL_FIELDS: [(u32, usize); #real_count] = [ #( #real_fields )* ];

            /// Compiles only if every field in [`Variables::REAL_FIELDS`] is an `f64`.
            #[allow(dead_code)]
            fn real_fields_are_f64(&self) -> [f64; #real_count] {
                [ #( #real_values ),* ]
            }

            /// Value of a Real variable, `None` for an unknown value reference.
            pub fn get_real(&self, value_reference: u32) -> Option<f64> {
                match value_reference { #( #get_r )* _ => None }
            }

            /// Value of an Integer variable (a switch as its item's value).
            pub fn get_integer(&self, value_reference: u32) -> Option<i32> {
                match value_reference { #( #get_i )* _ => None }
            }

            /// Value of a Boolean variable.
            pub fn get_boolean(&self, value_reference: u32) -> Option<bool> {
                match value_reference { #( #get_b )* _ => None }
            }

            /// Writes a settable (parameter or input) Real; false if there is none with this
            /// reference.
            pub fn set_real(&mut self, value_reference: u32, value: f64) -> bool {
                #set_r
            }

            /// Writes a settable Integer: `Err(())` for a value that is no item of a switch,
            /// `Ok(false)` if there is no such variable with this reference.
            #[allow(clippy::result_unit_err)]
            pub fn set_integer(&mut self, value_reference: u32, value: i32) -> Result<bool, ()> {
                #set_i
            }

            /// Writes a settable Boolean; false if there is none with this reference.
            pub fn set_boolean(&mut self, value_reference: u32, value: bool) -> bool {
                #set_b
            }

            /// Writes any Real variable (restoring a serialized FMU state).
            pub fn restore_real(&mut self, value_reference: u32, value: f64) -> bool {
                #restore_r
            }

            /// Writes any Integer variable: `Err(())` for a value that is no item of a switch.
            #[allow(clippy::result_unit_err)]
            pub fn restore_integer(&mut self, value_reference: u32, value: i32) -> Result<bool, ()> {
                #restore_i
            }

            /// Writes any Boolean variable.
            pub fn restore_boolean(&mut self, value_reference: u32, value: bool) -> bool {
                #restore_b
            }
        }
    }
}

/// The generated module as tokens; `xml_file` is the model description's file in `$OUT_DIR`.
pub fn tokens(model: &Model, guid: &str, xml_file: &str) -> TokenStream {
    let xml_path = format!("/{xml_file}");
    let model_identifier = &model.name;
    let parts = [
        log_categories(model),
        event_indicators(model),
        switches(model),
        groups(model),
        value_references(model),
        states(model),
        table(model),
        range_check(model),
        accessors(model),
    ];
    quote! {
        pub const MODEL_IDENTIFIER: &str = #model_identifier;
        /// A name-based (v5) UUID of the model description: it changes with the interface.
        pub const GUID: &str = #guid;
        /// The shipped modelDescription.xml, generated next to this file.
        pub const MODEL_DESCRIPTION_XML: &str =
            include_str!(concat!(env!("OUT_DIR"), #xml_path));
        #( #parts )*
    }
}

/// The generated module as formatted Rust source.
pub fn generate(
    model: &Model,
    guid: &str,
    source_name: &str,
    xml_file: &str,
) -> Result<String, String> {
    let file: syn::File = syn::parse2(tokens(model, guid, xml_file))
        .map_err(|e| format!("generated Rust does not parse: {e}"))?;
    Ok(format!(
        "// @generated by build.rs from {source_name}: edit that file, not this one.\n\n{}",
        space_items(&prettyplease::unparse(&file))
    ))
}

/// A blank line between items, which prettyplease does not keep.
pub fn space_items(code: &str) -> String {
    let mut out = String::with_capacity(code.len() + code.len() / 20);
    let mut previous = "";
    for line in code.lines() {
        let indent = line.len() - line.trim_start().len();
        let previous_indent = previous.len() - previous.trim_start().len();
        let starts_item = ["///", "#[", "pub ", "impl ", "fn ", "const ", "static "]
            .iter()
            .any(|p| line.trim_start().starts_with(p));
        let previous_ends = matches!(previous.trim(), "}" | "};")
            || (indent == 0 && previous.trim_end().ends_with(';'));
        if starts_item && previous_ends && previous_indent == indent {
            out.push('\n');
        }
        out.push_str(line);
        out.push('\n');
        previous = line;
    }
    out
}
