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
        let d = self.input_derivatives();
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
        // z_body, vz_body, F_act (the corner module's inputs), [first, second] each.
        push(
            "model.corner_input_derivatives",
            Value::Reals(d[2..].iter().flatten().copied().collect()),
        );
        push("sim.time", Value::Reals(vec![self.time()]));
        push("sim.elapsed", Value::Reals(vec![sim.time]));
        push("sim.y", Value::Reals(sim.y.iter().copied().collect()));
        push("sim.window_time", Value::Reals(vec![sim.window_time]));
        push("sim.peak_a_w", Value::Reals(vec![sim.peak_a_w]));
        push("mtvv.bins", Value::Reals(bins.to_vec()));
        push("mtvv.completed", Value::Integers(vec![completed as i64]));
        push("mtvv.current", Value::Reals(vec![current]));
        push("mtvv.maximum", Value::Reals(vec![maximum]));
        if let Some(spring) = sim.end_spring() {
            // The exponential integrator's spring at the end of the last substep (force N,
            // absolute pressure Pa, stiffness N/m): the next substep starts from it.
            push(
                "sim.end_spring",
                Value::Reals(vec![spring.force, spring.pressure, spring.stiffness]),
            );
        }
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
            if info.base_type == BaseType::Real
                && let Some(value) = m.variables.get_real(r)
                && !value.is_finite()
            {
                return Err(FormatError::Invalid(format!(
                    "{name} = {value} is not finite"
                )));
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
        m.set_start_time(fields.real("model.start_time")?);
        m.stop_time = fields
            .boolean("model.stop_time_defined")?
            .then_some(fields.real("model.stop_time")?);
        let mut derivatives = m.input_derivatives();
        if let [a, b, c, d] = *fields.reals("model.input_derivatives", 4)? {
            derivatives[0] = [a, b];
            derivatives[1] = [c, d];
        }
        let corner = fields.reals("model.corner_input_derivatives", 6)?;
        for (slot, pair) in derivatives[2..].iter_mut().zip(corner.chunks_exact(2)) {
            *slot = [pair[0], pair[1]];
        }
        m.restore_input_derivatives(derivatives);
        // Every decoded number as strictly as the call that could have set it.
        let invalid = |message: String| Err(FormatError::Invalid(message));
        if !m.start_time.is_finite() {
            return invalid(format!("model.start_time = {} is not finite", m.start_time));
        }
        if let Some(stop) = m.stop_time
            && !(stop.is_finite() && stop >= m.start_time)
        {
            return invalid(format!(
                "model.stop_time = {stop} must be finite and >= the start time {}",
                m.start_time
            ));
        }
        if !m
            .input_derivatives()
            .iter()
            .flatten()
            .all(|v| v.is_finite())
        {
            return invalid("model.input_derivatives are not finite".into());
        }
        let initialized = fields.boolean("model.initialized")?;
        if initialized {
            let saved = m.variables.clone();
            m.initialize().map_err(|e| {
                FormatError::Invalid(format!("the saved parameters do not initialize: {e}"))
            })?;
            // Calculated parameters follow from the parameters; a state cannot carry others.
            if saved.calculated != m.variables.calculated {
                return invalid(
                    "the calculated parameters do not follow from the saved parameters".into(),
                );
            }
            m.variables = saved;
        }
        let mut bins = [0.0; MTVV_BINS];
        bins.copy_from_slice(fields.reals("mtvv.bins", MTVV_BINS)?);
        let completed = u64::try_from(fields.integer("mtvv.completed")?)
            .map_err(|_| FormatError::WrongShape("mtvv.completed".into()))?;
        let time = fields.real("sim.time")?;
        // States written before time ran from the start carry the absolute time only.
        let elapsed = if fields.0.contains_key("sim.elapsed") {
            fields.real("sim.elapsed")?
        } else {
            time - m.start_time
        };
        let tolerance = m
            .config
            .as_ref()
            .map_or(0.0, |c| c.communication_tolerance())
            .max(4.0 * super::config::ulp(time));
        if !(time.is_finite()
            && elapsed.is_finite()
            && elapsed >= 0.0
            && (m.start_time + elapsed - time).abs() <= tolerance)
        {
            return invalid(format!(
                "sim.time = {time} s (sim.elapsed = {elapsed} s) is not a time of an experiment \
                 that started at {} s",
                m.start_time
            ));
        }
        if let Some(cfg) = m.config.as_deref() {
            super::config::check_clock(cfg, time, "sim.time").map_err(FormatError::Invalid)?;
        }
        let y = fields.reals("sim.y", STATES)?;
        if let Some((i, v)) = y.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            let name = crate::model_description::STATES
                .get(i)
                .and_then(|&(r, _)| {
                    VARIABLES
                        .iter()
                        .find(|info| info.value_reference == r && info.base_type == BaseType::Real)
                })
                .map_or("?", |info| info.name);
            return invalid(format!(
                "sim.y: the continuous state {name} = {v} is not finite"
            ));
        }
        let non_negative = [
            ("sim.window_time", fields.real("sim.window_time")?),
            ("sim.peak_a_w", fields.real("sim.peak_a_w")?),
            ("mtvv.current", fields.real("mtvv.current")?),
            ("mtvv.maximum", fields.real("mtvv.maximum")?),
        ];
        for (name, value) in non_negative.iter().chain(
            bins.iter()
                .map(|b| ("mtvv.bins", *b))
                .collect::<Vec<_>>()
                .iter(),
        ) {
            if !(value.is_finite() && *value >= 0.0) {
                return invalid(format!("{name} = {value} must be finite and >= 0"));
            }
        }
        let [window_time, peak_a_w, current, maximum] = non_negative.map(|(_, v)| v);
        if window_time > elapsed + tolerance {
            return invalid(format!(
                "sim.window_time = {window_time} s is longer than the time since the start, {elapsed} s"
            ));
        }
        m.clock = time;
        m.sim = Simulation {
            time: elapsed,
            y: State::from_column_slice(y),
            window_time,
            peak_a_w,
            cache: None,
            running: RunningRms::from_parts(bins, completed, current, maximum),
        };
        if let Some(cfg) = m.config.as_deref() {
            // The state must be inside the model's domain, as after any step.
            let mut scratch = m.variables.clone();
            let external = m.external_inputs(m.sim.time);
            super::outputs::update(cfg, &m.sim, &external, &mut scratch).map_err(|e| {
                FormatError::Invalid(format!(
                    "the saved state is outside the model's domain: {e}"
                ))
            })?;
        }
        if let (Some(cfg), true) = (m.config.as_deref(), fields.0.contains_key("sim.end_spring")) {
            let &[force, pressure, stiffness] = fields.reals("sim.end_spring", 3)? else {
                return Err(FormatError::WrongShape("sim.end_spring".into()));
            };
            let external = m.external_inputs(m.sim.time);
            m.sim
                .restore_end_spring(
                    cfg,
                    &external,
                    crate::physics::SpringPoint {
                        force,
                        pressure,
                        stiffness,
                    },
                )
                .map_err(FormatError::Invalid)?;
        }
        Ok(m)
    }
}
