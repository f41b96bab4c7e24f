//! What the FMI layer needs from a model: the Rust counterpart of the Reference FMUs' `model.h`.
//!
//! The layer (state machine, argument checks, logging, FMU states, the C ABI) is written once
//! against [`FmuModel`]; a model is one module that implements it (the quarter car in
//! [`super::quarter_car`]). The model knows its variables and equations and nothing of states,
//! pointers or statuses; the layer knows the variable table (generated from the model
//! description) and nothing of the physics.

use crate::model_description::{BaseType, Causality, VariableInfo};
use crate::state_format::{Fields, Value};

use super::error::Error;

/// A message the model wants logged, e.g. from its initialization.
#[derive(Clone, Debug, PartialEq)]
pub struct Note {
    /// A warning is logged with fmi2Warning in logStatusWarning, anything else as information
    /// in logSolver.
    pub warning: bool,
    pub message: String,
}

/// One model behind the FMI 2.0 layer. Errors are the layer's [`Error`]: `Refused` for a bad
/// value or call, `Discard` for a result that is not available (a step that left the model's
/// domain), `Failed` for a state the simulation cannot continue from.
pub trait FmuModel: Clone + Send + 'static {
    /// All variables as the model holds them; a set call writes a copy and commits it only if
    /// every value was accepted.
    type Variables: Clone;

    /// The modelIdentifier of the model's FMU (its binary is shipped under this name).
    const MODEL_IDENTIFIER: &'static str;
    /// The GUID of the model description compiled into this binary; fmi2Instantiate picks
    /// the model by it.
    const GUID: &'static str;
    /// The variable table generated from the model description.
    const VARIABLES: &'static [VariableInfo];
    /// Model Exchange: (state, derivative) value references, in the order of the state vector.
    const STATES: &'static [(u32, u32)];
    /// Model Exchange: the number of event indicators.
    const EVENT_INDICATORS: usize;

    /// Position in [`Self::VARIABLES`] of the variable with this base type and reference.
    fn variable_index(base: BaseType, value_reference: u32) -> Option<usize>;

    /// A model with every variable at its start value.
    fn new() -> Self;

    fn variables(&self) -> &Self::Variables;
    /// The variables to write inputs into in place (the layer undoes them if a later value of
    /// the same call is refused).
    fn variables_mut(&mut self) -> &mut Self::Variables;
    /// Commits variables written by [`Self::write`] (the layer then invalidates or refreshes).
    fn set_variables(&mut self, variables: Self::Variables);
    /// Writes one value into `variables` after checking it (range, enumeration items, finite);
    /// `info` is a parameter, an input or a state the layer has allowed in the current state.
    fn write(
        variables: &mut Self::Variables,
        info: &VariableInfo,
        value: Scalar,
    ) -> Result<(), Error>;
    /// Reads one variable (for a continuous state or its derivative, the current value).
    fn read(&self, info: &VariableInfo) -> Result<Scalar, Error>;
    /// fmi2GetReal's hot path, outside Initialization Mode and Model Exchange's modes (where
    /// the outputs need not be brought up to date first): the Real with value reference `vr`
    /// as [`Self::read`] gives it, or `None` to have the layer ask `read` (a reference that is
    /// no Real, a value computed on demand, a value that cannot be read). One table lookup
    /// ([`real_sources`]) instead of the variable table's search and `read`'s tests.
    fn read_real(&self, vr: u32) -> Option<f64>;

    /// fmi2SetupExperiment.
    fn setup_experiment(&mut self, start_time: f64, stop_time: Option<f64>) -> Result<(), Error>;
    /// Builds everything that depends on the parameters and computes the initial outputs.
    fn initialize(&mut self) -> Result<Vec<Note>, Error>;
    fn is_initialized(&self) -> bool;
    /// Forgets the initialization (a parameter changed).
    fn invalidate(&mut self);
    fn time(&self) -> f64;
    /// Recomputes the outputs at the current state (inputs changed, or a step left them).
    fn refresh_outputs(&mut self) -> Result<(), Error>;
    /// The last [`Self::do_step`] left the outputs to [`Self::refresh_outputs`], which the
    /// layer calls before anything reads them. A model that stores them in the step says no.
    #[inline(always)]
    fn outputs_pending(&self) -> bool {
        false
    }
    /// An input was set (and kept) since the last step: a refresh makes the outputs of the
    /// inputs now, not of the step's end.
    #[inline(always)]
    fn inputs_set(&mut self) {}

    /// Co-Simulation: one communication step of `h` from `current` (which must be the
    /// model's time within the model's tolerance; `h` is finite and > 0). Returns the number
    /// of solver substeps it took, for the solver log (a count, not a text: formatting a note
    /// on every step cost more than the step itself); a Discard message says where the step
    /// was cut. With `leave_outputs` it may leave the outputs to the first read
    /// ([`Self::outputs_pending`]).
    fn do_step(&mut self, current: f64, h: f64, leave_outputs: bool) -> Result<usize, Error>;
    /// Co-Simulation: the `order`-th time derivatives of inputs over the next step, all or none.
    fn set_input_derivatives(
        &mut self,
        value_references: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> Result<(), Error>;

    /// Co-Simulation: fmi2GetRealOutputDerivatives, the `orders[i]`-th time derivative of
    /// output `value_references[i]` at the current communication point into `out[i]` (the
    /// layer has checked that each reference is a Real output). A model that declares
    /// maxOutputDerivativeOrder > 0 overrides this; the default refuses.
    fn output_derivatives(
        &self,
        value_references: &[u32],
        orders: &[i32],
        out: &mut [f64],
    ) -> Result<(), Error> {
        let _ = (value_references, orders, out);
        Err(Error::Refused(
            "not supported by this FMU (maxOutputDerivativeOrder > 0 is not declared in its \
             modelDescription.xml)"
                .into(),
        ))
    }

    /// The fields of an FMU state (see `state_format`).
    fn save(&self) -> Vec<(String, Value)>;
    /// A model from the fields of an FMU state, checked as strictly as set calls are.
    fn restore(fields: &Fields) -> Result<Self, Error>;

    /// Model Exchange: the state vector, in the order of [`Self::STATES`].
    fn continuous_states(&self) -> &[f64];
    /// Model Exchange: `x` has `STATES.len()` finite values (the layer checks).
    fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), Error>;
    fn set_time(&mut self, time: f64) -> Result<(), Error>;
    fn derivatives(&self, out: &mut [f64]) -> Result<(), Error>;
    fn event_indicators(&self, out: &mut [f64]) -> Result<(), Error>;
    fn nominals(&self, out: &mut [f64]);
    /// fmi2CompletedIntegratorStep: samples what is sampled at accepted steps.
    fn completed_integrator_step(&mut self) -> Result<(), Error>;
    /// fmi2NewDiscreteStates: handles the event at the current time; returns the next time
    /// event, if any.
    fn update_discrete_states(&mut self) -> Result<Option<f64>, Error>;
    /// The directional derivative of `unknowns` (state derivatives, outputs) along `seed` on
    /// `knowns` (states, inputs); the layer has checked their kinds.
    fn directional_derivative(
        &mut self,
        unknowns: &[u32],
        knowns: &[u32],
        seed: &[f64],
        out: &mut [f64],
    ) -> Result<(), Error>;
}

/// One value of an FMI 2.0 base type.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Scalar {
    Real(f64),
    Integer(i32),
    Boolean(bool),
}

/// Where a model finds the Real variable of a value reference (the [`FmuModel::read_real`]
/// table of both models, built at compile time by [`real_sources`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RealSource {
    /// No Real variable has this reference.
    None,
    /// A continuous state: this element of the state vector, which is the truth for it.
    State(u8),
    /// The derivative of a continuous state that is a local (the Wk filter, the integrals):
    /// this element of the derivatives, computed on demand.
    LocalDerivative(u8),
    /// A field of the model's variables.
    Variable,
}

/// One more than the largest value reference in `variables`: the length of a table by
/// reference.
#[allow(clippy::indexing_slicing)] // const evaluation: out of bounds fails the build
pub const fn value_reference_limit(variables: &[VariableInfo]) -> usize {
    let mut limit = 0;
    let mut i = 0;
    while i < variables.len() {
        let r = variables[i].value_reference as usize;
        if r + 1 > limit {
            limit = r + 1;
        }
        i += 1;
    }
    limit
}

/// By value reference (`N` = [`value_reference_limit`]), where the Real variable of that
/// reference lives: a continuous state in the state vector, a local's derivative among the
/// derivatives (any other variable of that reference is a field), else a field of the
/// variables. `states` are the (state, derivative) references in state-vector order.
#[allow(clippy::indexing_slicing)] // const evaluation: out of bounds fails the build
pub const fn real_sources<const N: usize>(
    variables: &[VariableInfo],
    states: &[(u32, u32)],
) -> [RealSource; N] {
    assert!(states.len() <= u8::MAX as usize);
    let mut table = [RealSource::None; N];
    let mut i = 0;
    while i < variables.len() {
        let info = &variables[i];
        i += 1;
        if !matches!(info.base_type, BaseType::Real) {
            continue;
        }
        let r = info.value_reference;
        let mut source = RealSource::Variable;
        let mut k = 0;
        while k < states.len() {
            if states[k].0 == r {
                source = RealSource::State(k as u8);
                break;
            }
            if states[k].1 == r && matches!(info.causality, Causality::Local) {
                source = RealSource::LocalDerivative(k as u8);
            }
            k += 1;
        }
        table[r as usize] = source;
    }
    table
}
