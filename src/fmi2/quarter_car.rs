//! The quarter car behind the FMI layer: [`FmuModel`] for [`crate::model::Model`].
//!
//! Only translation lives here (value references to the model's fields, the model's errors to
//! the layer's); the physics and the solver stay in the model.

use nalgebra::SVector;

use super::error::Error;
use super::model_api::{FmuModel, Note, RealSource, Scalar, real_sources, value_reference_limit};
use crate::model::{self, Model, ModelError};
use crate::model_description::{
    self, BaseType, Causality, GUID, STATES, VARIABLES, VariableInfo, Variables,
};
use crate::state_format::{Fields, Value};

impl From<ModelError> for Error {
    fn from(e: ModelError) -> Self {
        match e {
            ModelError::Discard { .. } => Error::Discard(e.to_string()),
            ModelError::InvalidParameters(_)
            | ModelError::InvalidCall(_)
            | ModelError::NotInitialized => Error::Refused(e.to_string()),
        }
    }
}

/// A model's doStep result for the layer: a Discard names the time the step was cut at (both
/// models' `do_step_at` report it the same way). Inlined into fmi2DoStep: a step that succeeds
/// passes its count through, only an error is converted.
#[inline]
pub(super) fn step_result(result: Result<usize, ModelError>) -> Result<usize, Error> {
    match result {
        Ok(substeps) => Ok(substeps),
        Err(e) => Err(step_error(e)),
    }
}

#[cold]
#[inline(never)]
fn step_error(e: ModelError) -> Error {
    match e {
        ModelError::Discard {
            message,
            last_successful_time,
        } => Error::Discard(format!(
            "{message}; the step was cut at t = {last_successful_time} s"
        )),
        other => Error::from(other),
    }
}

/// One more than the largest value reference of any variable.
const VR_LIMIT: usize = value_reference_limit(VARIABLES);

/// By value reference, where [`FmuModel::read`] and [`FmuModel::read_real`] find a Real.
static REAL_SOURCE: [RealSource; VR_LIMIT] = real_sources(VARIABLES, STATES);

/// By value reference: the byte offset of a Real's field in [`Variables`], or `NO_FIELD`.
static REAL_OFFSET: [u16; VR_LIMIT] = real_offsets();

/// No entry in [`REAL_OFFSET`].
const NO_FIELD: u16 = u16::MAX;
const _: () = assert!(std::mem::size_of::<Variables>() < NO_FIELD as usize);

#[allow(clippy::indexing_slicing)] // const evaluation: out of bounds fails the build
const fn real_offsets() -> [u16; VR_LIMIT] {
    let mut table = [NO_FIELD; VR_LIMIT];
    let mut i = 0;
    while i < Variables::REAL_FIELDS.len() {
        let (vr, offset) = Variables::REAL_FIELDS[i];
        table[vr as usize] = offset as u16;
        i += 1;
    }
    table
}

/// The Real field of `variables` at byte `offset`, an entry of [`REAL_OFFSET`] other than
/// `NO_FIELD`: one load, where [`Variables::get_real`]'s match is an indirect jump.
#[inline(always)]
fn real_field(variables: &Variables, offset: u16) -> Option<f64> {
    if offset == NO_FIELD {
        return None;
    }
    // SAFETY: `offset` is `offset_of!` a field of `Variables` (`Variables::REAL_FIELDS`,
    // generated from the variable table with the struct), and every such field is an f64
    // (`Variables::real_fields_are_f64` compiles only then); `variables` is a live reference,
    // so the field is in bounds, aligned and initialized.
    Some(unsafe {
        std::ptr::from_ref(variables)
            .cast::<u8>()
            .add(usize::from(offset))
            .cast::<f64>()
            .read()
    })
}

/// No entry in [`STATE_OF`].
const NONE: u8 = u8::MAX;
const _: () = assert!(STATES.len() < NONE as usize);

/// By value reference: the position in the state vector of a continuous state, or `NONE`.
/// Built at compile time, so that a state is found in one load instead of a scan of `STATES`.
#[allow(clippy::indexing_slicing)]
const fn state_positions() -> [u8; VR_LIMIT] {
    let mut table = [NONE; VR_LIMIT];
    let mut i = 0;
    while i < STATES.len() {
        table[STATES[i].0 as usize] = i as u8;
        i += 1;
    }
    table
}
static STATE_OF: [u8; VR_LIMIT] = state_positions();

/// Position of a continuous state in the state vector.
fn state_index(value_reference: u32) -> Option<usize> {
    match STATE_OF.get(value_reference as usize) {
        Some(&i) if i != NONE => Some(usize::from(i)),
        _ => None,
    }
}

impl FmuModel for Model {
    type Variables = Variables;

    const MODEL_IDENTIFIER: &'static str = model_description::MODEL_IDENTIFIER;
    const GUID: &'static str = GUID;
    const VARIABLES: &'static [VariableInfo] = VARIABLES;
    const STATES: &'static [(u32, u32)] = STATES;
    const EVENT_INDICATORS: usize = model_description::EVENT_INDICATORS;

    fn variable_index(base: BaseType, value_reference: u32) -> Option<usize> {
        model_description::variable_index(base, value_reference)
    }

    fn new() -> Self {
        Model::new()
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
                if !v.is_finite() {
                    return Err(Error::Refused(format!(
                        "{name} = {v} is not allowed: values must be finite"
                    )));
                }
                info.check_range(v).map_err(Error::Refused)?;
                // Continuous states (initial = "exact") are start values of the state vector,
                // applied at initialization.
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

    #[inline]
    fn read(&self, info: &VariableInfo) -> Result<Scalar, Error> {
        let r = info.value_reference;
        let missing = || Error::Refused(format!("{} cannot be read", info.name));
        match info.base_type {
            // The state vector is the truth for states and their derivatives (the Wk filter
            // and the integrals have no field the model fills).
            BaseType::Real => match REAL_SOURCE.get(r as usize) {
                Some(&RealSource::LocalDerivative(i)) => {
                    let dx = Model::derivatives(self)?;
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
            Some(&RealSource::State(i)) => self.continuous_states().get(usize::from(i)).copied(),
            Some(RealSource::Variable) => {
                real_field(&self.variables, REAL_OFFSET.get(vr as usize).copied()?)
            }
            _ => None,
        }
    }

    fn setup_experiment(&mut self, start_time: f64, stop_time: Option<f64>) -> Result<(), Error> {
        Model::setup_experiment(self, start_time, stop_time);
        Ok(())
    }

    fn initialize(&mut self) -> Result<Vec<Note>, Error> {
        let notes = Model::initialize(self)?;
        // Start values the importer gave the Wk filter and the integrals.
        let mut x = self.continuous_states().to_vec();
        let mut changed = false;
        for (slot, &(state, _)) in x.iter_mut().zip(STATES) {
            let is_local = model_description::variable_index(BaseType::Real, state)
                .and_then(|i| VARIABLES.get(i))
                .is_some_and(|info| info.causality == Causality::Local);
            if let (true, Some(start)) = (is_local, self.variables.get_real(state))
                && start != *slot
            {
                *slot = start;
                changed = true;
            }
        }
        if changed {
            Model::set_continuous_states(self, &x)?;
            Model::refresh_outputs(self)?;
        }
        Ok(notes
            .into_iter()
            .map(|message| Note {
                // The road's note that it repeats within the experiment is the one warning.
                warning: message.contains("repeats"),
                message,
            })
            .collect())
    }

    fn is_initialized(&self) -> bool {
        Model::is_initialized(self)
    }

    fn invalidate(&mut self) {
        Model::invalidate(self);
    }

    fn time(&self) -> f64 {
        Model::time(self)
    }

    fn refresh_outputs(&mut self) -> Result<(), Error> {
        Ok(Model::refresh_outputs(self)?)
    }

    #[inline(always)]
    fn outputs_pending(&self) -> bool {
        Model::outputs_pending(self)
    }

    #[inline(always)]
    fn inputs_set(&mut self) {
        Model::inputs_set(self);
    }

    #[inline]
    fn do_step(&mut self, current: f64, h: f64, leave_outputs: bool) -> Result<usize, Error> {
        // The model checks the communication point (an absolute tolerance tied to the
        // substep), the work of one call and the clock's resolution.
        step_result(if leave_outputs {
            Model::do_step_leaving_outputs(self, current, h)
        } else {
            Model::do_step_at(self, current, h)
        })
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
        for ((&r, &order), slot) in value_references.iter().zip(orders).zip(out.iter_mut()) {
            *slot = self.output_derivative(r, order)?;
        }
        Ok(())
    }

    fn save(&self) -> Vec<(String, Value)> {
        self.state_fields()
    }

    fn restore(fields: &Fields) -> Result<Self, Error> {
        Ok(Model::from_state_fields(fields)?)
    }

    fn continuous_states(&self) -> &[f64] {
        Model::continuous_states(self)
    }

    fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), Error> {
        Ok(Model::set_continuous_states(self, x)?)
    }

    fn set_time(&mut self, time: f64) -> Result<(), Error> {
        Ok(Model::set_time(self, time)?)
    }

    fn derivatives(&self, out: &mut [f64]) -> Result<(), Error> {
        let dx = Model::derivatives(self).map_err(|e| Error::from(e).context("reduce the step"))?;
        for (slot, value) in out.iter_mut().zip(dx.iter()) {
            *slot = *value;
        }
        Ok(())
    }

    fn event_indicators(&self, out: &mut [f64]) -> Result<(), Error> {
        let z = Model::event_indicators(self)?;
        for (slot, value) in out.iter_mut().zip(z) {
            *slot = value;
        }
        Ok(())
    }

    fn nominals(&self, out: &mut [f64]) {
        for (slot, value) in out.iter_mut().zip(Model::nominals(self)) {
            *slot = value;
        }
    }

    fn completed_integrator_step(&mut self) -> Result<(), Error> {
        Ok(self.record_peak()?)
    }

    fn update_discrete_states(&mut self) -> Result<Option<f64>, Error> {
        // The second event indicator is the air-bag volume: zero is the collapse.
        let [_, volume] = Model::event_indicators(self)?;
        if volume <= 0.0 {
            return Err(Error::Failed(format!(
                "the air-bag volume reached {volume:.3e} m3 at t = {} s: the bag collapsed \
                 (bump stops are not modelled); the simulation cannot continue",
                self.time()
            )));
        }
        Model::refresh_outputs(self)?;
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
        let mut d_states = SVector::<f64, { model::STATES }>::zeros();
        let mut d_inputs = [0.0; model::REAL_INPUTS.len()];
        for (&known, &value) in knowns.iter().zip(seed) {
            let slot = match state_index(known) {
                Some(i) => d_states.get_mut(i),
                None => model::real_input_index(known).and_then(|i| d_inputs.get_mut(i)),
            };
            match slot {
                Some(slot) => *slot += value,
                None => {
                    return Err(Error::Refused(format!(
                        "value reference {known} is neither a continuous state nor a Real input \
                         (q_in, dq_in, z_body, vz_body, F_act)"
                    )));
                }
            }
        }
        Model::refresh_outputs(self)?;
        let derivative = Model::directional_derivative(self, &d_states, d_inputs)?;
        for (&unknown, slot) in unknowns.iter().zip(out.iter_mut()) {
            *slot = derivative(unknown).ok_or_else(|| {
                Error::Refused(format!(
                    "value reference {unknown} has no directional derivative (it is discrete, \
                     not a function of the states and inputs, or not a Real)"
                ))
            })?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_position_tables_agree_with_the_state_list() {
        for r in 0..=VR_LIMIT as u32 + 1 {
            let state = STATES.iter().position(|&(s, _)| s == r);
            assert_eq!(state_index(r), state, "value reference {r}");
        }
        let expected = |info: &VariableInfo| {
            let r = info.value_reference;
            if let Some(i) = STATES.iter().position(|&(s, _)| s == r) {
                return RealSource::State(i as u8);
            }
            match STATES.iter().position(|&(_, d)| d == r) {
                Some(i) if info.causality == Causality::Local => {
                    RealSource::LocalDerivative(i as u8)
                }
                _ => RealSource::Variable,
            }
        };
        for r in 0..VR_LIMIT as u32 {
            let real = VARIABLES
                .iter()
                .find(|i| i.base_type == BaseType::Real && i.value_reference == r);
            assert_eq!(
                REAL_SOURCE.get(r as usize).copied(),
                Some(real.map_or(RealSource::None, expected)),
                "value reference {r}"
            );
        }
    }

    /// The offset table reads every Real's own field: each Real set to a distinct value (by
    /// the generated writer) reads back as that value and as the generated match's.
    #[test]
    fn the_offset_table_reads_each_real_s_own_field() {
        let mut variables = Variables::default();
        let reals: Vec<u32> = VARIABLES
            .iter()
            .filter(|v| matches!(v.base_type, BaseType::Real))
            .map(|v| v.value_reference)
            .collect();
        assert_eq!(reals.len(), Variables::REAL_FIELDS.len());
        for &r in &reals {
            assert!(variables.restore_real(r, 1000.0 + f64::from(r)), "{r}");
        }
        for &r in &reals {
            let offset = REAL_OFFSET.get(r as usize).copied().unwrap_or(NO_FIELD);
            assert_eq!(
                real_field(&variables, offset),
                Some(1000.0 + f64::from(r)),
                "{r}"
            );
            assert_eq!(real_field(&variables, offset), variables.get_real(r), "{r}");
        }
        for r in 0..VR_LIMIT as u32 {
            if !reals.contains(&r) {
                assert_eq!(REAL_OFFSET.get(r as usize), Some(&NO_FIELD), "{r}");
            }
        }
    }
}
