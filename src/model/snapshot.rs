//! FMU states as named fields of the portable state format ([`crate::state_format`]): the
//! variables, the experiment, and the evolving simulation. The configuration, including the
//! road, is rebuilt from the parameters on restore.

use crate::comfort::{MTVV_BINS, RunningRms};
use crate::model_description::{BaseType, Causality, VARIABLES};
use crate::state_format::{Fields, FormatError, Value};

use super::Model;
use super::solver::Simulation;
use super::state::{STATES, State};

impl Model {
    /// Everything that determines the model's future, as named fields of the FMU-state
    /// format (the configuration, including the road, is rebuilt from the parameters).
    pub fn state_fields(&self) -> Vec<(String, Value)> {
        let mut fields = Vec::with_capacity(VARIABLES.len() + 16);
        for info in VARIABLES {
            let r = info.value_reference;
            let value = match info.base_type {
                BaseType::Real => {
                    Value::Reals(vec![self.variables.get_real(r).unwrap_or(f64::NAN)])
                }
                BaseType::Integer => {
                    Value::Integers(vec![i64::from(self.variables.get_integer(r).unwrap_or(0))])
                }
                BaseType::Boolean => {
                    Value::Booleans(vec![self.variables.get_boolean(r).unwrap_or(false)])
                }
                BaseType::String => continue,
            };
            fields.push((format!("var.{}", info.name), value));
        }
        let sim = &self.sim;
        let (bins, completed, current, maximum) = sim.running.parts();
        let d = self.input_derivatives;
        let mut push = |name: &str, value: Value| fields.push((name.to_string(), value));
        push("model.start_time", Value::Reals(vec![self.start_time]));
        push(
            "model.stop_time_defined",
            Value::Booleans(vec![self.stop_time.is_some()]),
        );
        push(
            "model.stop_time",
            Value::Reals(vec![self.stop_time.unwrap_or(0.0)]),
        );
        push(
            "model.initialized",
            Value::Booleans(vec![self.config.is_some()]),
        );
        push(
            "model.input_derivatives",
            Value::Reals(vec![d[0][0], d[0][1], d[1][0], d[1][1]]),
        );
        push("sim.time", Value::Reals(vec![sim.time]));
        push("sim.y", Value::Reals(sim.y.iter().copied().collect()));
        push("sim.window_time", Value::Reals(vec![sim.window_time]));
        push("sim.peak_a_w", Value::Reals(vec![sim.peak_a_w]));
        push("mtvv.bins", Value::Reals(bins.to_vec()));
        push("mtvv.completed", Value::Integers(vec![completed as i64]));
        push("mtvv.current", Value::Reals(vec![current]));
        push("mtvv.maximum", Value::Reals(vec![maximum]));
        fields
    }

    /// The model a set of fields describes; rebuilds the road from the parameters, so the
    /// restored model continues bit for bit where the saved one would have.
    pub fn from_state_fields(fields: &Fields) -> Result<Model, FormatError> {
        let mut m = Model::new();
        for info in VARIABLES {
            let name = format!("var.{}", info.name);
            let r = info.value_reference;
            let ok = match info.base_type {
                BaseType::Real => m.variables.restore_real(r, fields.real(&name)?),
                BaseType::Integer => {
                    let v = i32::try_from(fields.integer(&name)?)
                        .map_err(|_| FormatError::WrongShape(name.clone()))?;
                    m.variables.restore_integer(r, v).map_err(|()| {
                        FormatError::Invalid(format!("{name} = {v} is no item of its enumeration"))
                    })?
                }
                BaseType::Boolean => m.variables.restore_boolean(r, fields.boolean(&name)?),
                BaseType::String => true,
            };
            if !ok {
                return Err(FormatError::Invalid(format!("{name} cannot be restored")));
            }
            // What the importer could not have set, a state cannot carry either.
            if matches!(info.causality, Causality::Parameter | Causality::Input) {
                let value = match info.base_type {
                    BaseType::Real => m.variables.get_real(r),
                    BaseType::Integer if info.enumeration_items.is_none() => {
                        m.variables.get_integer(r).map(f64::from)
                    }
                    _ => None,
                };
                if let Some(value) = value {
                    if !value.is_finite() {
                        return Err(FormatError::Invalid(format!(
                            "{name} = {value} is not finite"
                        )));
                    }
                    info.check_range(value).map_err(FormatError::Invalid)?;
                }
            }
        }
        m.start_time = fields.real("model.start_time")?;
        m.stop_time = fields
            .boolean("model.stop_time_defined")?
            .then_some(fields.real("model.stop_time")?);
        if let [a, b, c, d] = *fields.reals("model.input_derivatives", 4)? {
            m.input_derivatives = [[a, b], [c, d]];
        }
        if fields.boolean("model.initialized")? {
            let saved = m.variables.clone();
            m.initialize().map_err(|e| {
                FormatError::Invalid(format!("the saved parameters do not initialize: {e}"))
            })?;
            m.variables = saved;
        }
        let mut bins = [0.0; MTVV_BINS];
        bins.copy_from_slice(fields.reals("mtvv.bins", MTVV_BINS)?);
        let completed = u64::try_from(fields.integer("mtvv.completed")?)
            .map_err(|_| FormatError::WrongShape("mtvv.completed".into()))?;
        m.sim = Simulation {
            time: fields.real("sim.time")?,
            y: State::from_column_slice(fields.reals("sim.y", STATES)?),
            window_time: fields.real("sim.window_time")?,
            peak_a_w: fields.real("sim.peak_a_w")?,
            cache: None,
            running: RunningRms::from_parts(
                bins,
                completed,
                fields.real("mtvv.current")?,
                fields.real("mtvv.maximum")?,
            ),
        };
        Ok(m)
    }
}
