//! The vehicle body behind the FMI layer: [`FmuModel`] for [`crate::body::BodyModel`].
//!
//! Only translation lives here (value references to the model's fields, the model's errors to
//! the layer's), as for the quarter car in [`super::quarter_car`]; the physics stays in
//! [`crate::body`].

use super::error::Error;
use super::model_api::{FmuModel, Note, RealSource, Scalar, real_sources, value_reference_limit};
use super::quarter_car::step_result;
use crate::body::BodyModel;
use crate::body::description::{
    self, BaseType, Causality, GUID, MODEL_IDENTIFIER, STATES, VARIABLES, VariableInfo, Variables,
};
use crate::body::model::{FORCE_INPUTS, STATES as STATE_COUNT};
use crate::state_format::{Fields, Value};

/// Position of a continuous state in the state vector.
fn state_index(value_reference: u32) -> Option<usize> {
    STATES
        .iter()
        .position(|&(state, _)| state == value_reference)
}

/// By value reference, where [`FmuModel::read`] and [`FmuModel::read_real`] find a Real.
static REAL_SOURCE: [RealSource; value_reference_limit(VARIABLES)] =
    real_sources(VARIABLES, STATES);

impl FmuModel for BodyModel {
    type Variables = Variables;

    const MODEL_IDENTIFIER: &'static str = MODEL_IDENTIFIER;
    const GUID: &'static str = GUID;
    const VARIABLES: &'static [VariableInfo] = VARIABLES;
    const STATES: &'static [(u32, u32)] = STATES;
    const EVENT_INDICATORS: usize = description::EVENT_INDICATORS;

    fn variable_index(base: BaseType, value_reference: u32) -> Option<usize> {
        description::variable_index(base, value_reference)
    }

    fn new() -> Self {
        BodyModel::new()
    }

    fn variables(&self) -> &Variables {
        &self.variables
    }

    fn variables_mut(&mut self) -> &mut Variables {
        &mut self.variables
    }

    fn set_variables(&mut self, variables: Variables) {
        self.variables = variables;
    }

    fn write(variables: &mut Variables, info: &VariableInfo, value: Scalar) -> Result<(), Error> {
        let name = info.name;
        let written = match value {
            Scalar::Real(v) => {
                info.check_range(v).map_err(Error::Refused)?;
                // Continuous states (initial = "exact") are start values of the state vector.
                if info.causality == Causality::Local && state_index(info.value_reference).is_some()
                {
                    variables.restore_real(info.value_reference, v)
                } else {
                    variables.set_real(info.value_reference, v)
                }
            }
            Scalar::Integer(v) => {
                if info.enumeration_items.is_none() {
                    info.check_range(f64::from(v)).map_err(Error::Refused)?;
                }
                variables
                    .set_integer(info.value_reference, v)
                    .map_err(|()| {
                        Error::Refused(format!(
                            "{name} = {v} is not an item of its enumeration; allowed: {}",
                            info.enumeration_items.unwrap_or("")
                        ))
                    })?
            }
            Scalar::Boolean(v) => variables.set_boolean(info.value_reference, v),
        };
        if written {
            Ok(())
        } else {
            Err(Error::Refused(format!("{name} cannot be set")))
        }
    }

    fn read(&self, info: &VariableInfo) -> Result<Scalar, Error> {
        let r = info.value_reference;
        let missing = || Error::Refused(format!("{} cannot be read", info.name));
        match info.base_type {
            // The state vector is the truth for states and the derivatives of locals.
            BaseType::Real => match REAL_SOURCE.get(r as usize) {
                Some(&RealSource::LocalDerivative(i)) => {
                    let dx = BodyModel::derivatives(self)?;
                    dx.get(usize::from(i))
                        .copied()
                        .map(Scalar::Real)
                        .ok_or_else(missing)
                }
                _ => self.read_real(r).map(Scalar::Real).ok_or_else(missing),
            },
            BaseType::Integer => self
                .variables
                .get_integer(r)
                .map(Scalar::Integer)
                .ok_or_else(missing),
            BaseType::Boolean => self
                .variables
                .get_boolean(r)
                .map(Scalar::Boolean)
                .ok_or_else(missing),
            BaseType::String => Err(missing()),
        }
    }

    #[inline]
    fn read_real(&self, vr: u32) -> Option<f64> {
        match REAL_SOURCE.get(vr as usize) {
            Some(&RealSource::State(i)) => BodyModel::continuous_states(self)
                .get(usize::from(i))
                .copied(),
            Some(RealSource::Variable) => self.variables.get_real(vr),
            _ => None,
        }
    }

    fn setup_experiment(&mut self, start_time: f64, stop_time: Option<f64>) -> Result<(), Error> {
        BodyModel::setup_experiment(self, start_time, stop_time);
        Ok(())
    }

    fn initialize(&mut self) -> Result<Vec<Note>, Error> {
        BodyModel::initialize(self)?;
        Ok(Vec::new())
    }

    fn is_initialized(&self) -> bool {
        BodyModel::is_initialized(self)
    }

    fn invalidate(&mut self) {
        BodyModel::invalidate(self);
    }

    fn time(&self) -> f64 {
        BodyModel::time(self)
    }

    fn refresh_outputs(&mut self) -> Result<(), Error> {
        Ok(BodyModel::refresh_outputs(self)?)
    }

    #[inline]
    fn do_step(&mut self, current: f64, h: f64, _leave_outputs: bool) -> Result<usize, Error> {
        // The body computes its outputs in the step (they are a few sums).
        step_result(BodyModel::do_step_at(self, current, h))
    }

    fn set_input_derivatives(
        &mut self,
        value_references: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> Result<(), Error> {
        let saved = self.input_derivatives();
        for ((&r, &order), &value) in value_references.iter().zip(orders).zip(values) {
            if let Err(message) = self.set_input_derivative(r, order, value) {
                self.restore_input_derivatives(saved);
                return Err(Error::Refused(message));
            }
        }
        Ok(())
    }

    fn output_derivatives(
        &self,
        value_references: &[u32],
        orders: &[i32],
        out: &mut [f64],
    ) -> Result<(), Error> {
        let mut values = Vec::with_capacity(out.len());
        for (&r, &order) in value_references.iter().zip(orders) {
            if order != 1 {
                return Err(Error::Refused(format!(
                    "derivative order {order} is not provided: maxOutputDerivativeOrder is 1"
                )));
            }
            values.push(BodyModel::output_rate(self, r).map_err(Error::Refused)?);
        }
        // All or nothing: the importer's array is written only when every value is there.
        for (slot, value) in out.iter_mut().zip(values) {
            *slot = value;
        }
        Ok(())
    }

    fn save(&self) -> Vec<(String, Value)> {
        self.state_fields()
    }

    fn restore(fields: &Fields) -> Result<Self, Error> {
        BodyModel::from_state_fields(fields).map_err(|e| Error::Refused(e.to_string()))
    }

    fn continuous_states(&self) -> &[f64] {
        BodyModel::continuous_states(self)
    }

    fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), Error> {
        Ok(BodyModel::set_continuous_states(self, x)?)
    }

    fn set_time(&mut self, time: f64) -> Result<(), Error> {
        Ok(BodyModel::set_time(self, time)?)
    }

    fn derivatives(&self, out: &mut [f64]) -> Result<(), Error> {
        let dx = BodyModel::derivatives(self)?;
        for (slot, value) in out.iter_mut().zip(dx.iter()) {
            *slot = *value;
        }
        Ok(())
    }

    fn event_indicators(&self, _out: &mut [f64]) -> Result<(), Error> {
        // The body has no state events (numberOfEventIndicators = 0).
        Ok(())
    }

    fn nominals(&self, out: &mut [f64]) {
        for (slot, value) in out.iter_mut().zip(BodyModel::nominals(self)) {
            *slot = value;
        }
    }

    fn completed_integrator_step(&mut self) -> Result<(), Error> {
        Ok(self.record_peak()?)
    }

    fn update_discrete_states(&mut self) -> Result<Option<f64>, Error> {
        BodyModel::refresh_outputs(self)?;
        self.record_peak()?;
        Ok(self.next_time_event())
    }

    fn directional_derivative(
        &mut self,
        unknowns: &[u32],
        knowns: &[u32],
        seed: &[f64],
        out: &mut [f64],
    ) -> Result<(), Error> {
        let mut d_states = [0.0; STATE_COUNT];
        let mut d_forces = [0.0; 4];
        for (&known, &value) in knowns.iter().zip(seed) {
            let slot = match (
                state_index(known),
                FORCE_INPUTS.iter().position(|&r| r == known),
            ) {
                (Some(i), _) => d_states.get_mut(i),
                (None, Some(i)) => d_forces.get_mut(i),
                (None, None) => None,
            };
            match slot {
                Some(slot) => *slot += value,
                None => {
                    return Err(Error::Refused(format!(
                        "value reference {known} is neither a continuous state nor one of the \
                         inputs F_fl, F_fr, F_rl, F_rr"
                    )));
                }
            }
        }
        BodyModel::refresh_outputs(self)?;
        let derivative = BodyModel::directional_derivative(self, &d_states, d_forces)?;
        for (&unknown, slot) in unknowns.iter().zip(out.iter_mut()) {
            *slot = derivative(unknown).ok_or_else(|| {
                Error::Refused(format!(
                    "value reference {unknown} has no directional derivative (it is discrete or a \
                     statistic that is not a function of the states and inputs: MTVV, crestFactor, \
                     evaluationTime, comfortLevel)"
                ))
            })?;
        }
        Ok(())
    }
}
