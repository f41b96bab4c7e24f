//! The model: ties the physics, road and evaluation to the variable table and integrates them.
//!
//! This is the "model file" of the Reference-FMU split: it knows the variables (through the
//! structs generated from the model description) but nothing of the FMI C ABI, its state
//! machine or logging; the ABI layer in [`crate::fmi2`] calls `initialize`, `do_step_to` and
//! reads and writes `variables`.
//!
//! One room per concern:
//! - [`config`]: the parameters' validation and the configuration built from them at
//!   initialization (the car, the road, the calculated parameters);
//! - [`state`]: the layout of the solver's state vector;
//! - [`rhs`]: the right-hand side of the whole ODE (mechanics, Wk filter, integrals);
//! - [`solver`]: classical RK4 over that right-hand side with fixed substeps no longer than
//!   `maxSolverStep`, cut at the start of the evaluation window and at the 10 ms bins of the
//!   MTVV window so that no substep straddles either;
//! - [`outputs`]: the output variables at the current state;
//! - [`jacobian`]: analytic directional derivatives, from the laws' own derivatives in
//!   [`crate::physics`];
//! - [`exchange`]: the Model Exchange API (states, derivatives, event indicators);
//! - [`snapshot`]: FMU states as named fields.

#![forbid(unsafe_code)]

mod config;
mod exchange;
mod jacobian;
mod outputs;
mod rhs;
mod snapshot;
mod solver;
mod state;
#[cfg(test)]
mod tests;
#[cfg(feature = "trivial-model")]
mod trivial;

use std::sync::Arc;

use crate::model_description::{Variables, vr};

pub use config::{DEFAULT_ROAD_LENGTH, MAX_EXCITATION_STEP_PRODUCT};
pub use rhs::ExternalRoad;
pub use state::STATES;

use config::Config;
use solver::Simulation;

/// Why the model cannot go on.
#[derive(Clone, Debug, PartialEq)]
pub enum ModelError {
    /// A parameter (or combination) is outside what the model allows; the message says which
    /// and what is allowed.
    InvalidParameters(String),
    /// The state left the model's domain during a step (e.g. air-spring collapse): the step is
    /// cut at `last_successful_time`, where the state is still valid.
    Discard {
        message: String,
        last_successful_time: f64,
    },
    /// Called before `initialize`.
    NotInitialized,
}

impl std::fmt::Display for ModelError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ModelError::InvalidParameters(m) => write!(f, "{m}"),
            ModelError::Discard {
                message,
                last_successful_time,
            } => {
                write!(f, "{message} (at t = {last_successful_time} s)")
            }
            ModelError::NotInitialized => write!(f, "the model has not been initialized"),
        }
    }
}

/// Highest input derivative order fmi2SetRealInputDerivatives accepts.
pub const MAX_INPUT_DERIVATIVE_ORDER: i32 = 2;

/// One quarter-car instance.
#[derive(Clone, Debug)]
pub struct Model {
    pub variables: Variables,
    /// First and second time derivatives of q_in and dq_in for the next step (0 = hold).
    input_derivatives: [[f64; 2]; 2],
    start_time: f64,
    stop_time: Option<f64>,
    /// Fixed at initialization; shared (not copied) by FMU-state snapshots.
    config: Option<Arc<Config>>,
    sim: Simulation,
}

impl Default for Model {
    fn default() -> Self {
        Self::new()
    }
}

impl Model {
    pub fn new() -> Self {
        Model {
            variables: Variables::default(),
            input_derivatives: [[0.0; 2]; 2],
            start_time: 0.0,
            stop_time: None,
            config: None,
            sim: Simulation::at_rest(0.0, state::State::zeros()),
        }
    }

    /// fmi2SetupExperiment: the start time and, if defined, the stop time (sizes the road).
    pub fn setup_experiment(&mut self, start_time: f64, stop_time: Option<f64>) {
        self.start_time = start_time;
        self.stop_time = stop_time;
        self.sim.time = start_time;
        self.config = None;
    }

    pub fn time(&self) -> f64 {
        self.sim.time
    }

    pub fn is_initialized(&self) -> bool {
        self.config.is_some()
    }

    /// Forgets the initialization, e.g. after a parameter changed in initialization mode.
    pub fn invalidate(&mut self) {
        self.config = None;
    }

    /// Checks every parameter and their combinations; the message names the variable, its value
    /// and what is allowed.
    pub fn validate(&self) -> Result<(), ModelError> {
        config::validate(&self.variables.parameters)
    }

    /// Builds the configuration from the parameters, computes the calculated parameters, puts
    /// the car at rest in static equilibrium on the road's initial elevation and computes the
    /// outputs there. Returns notes worth logging.
    pub fn initialize(&mut self) -> Result<Vec<String>, ModelError> {
        self.config = None;
        let built = Config::build(&self.variables.parameters, self.start_time, self.stop_time)?;
        self.variables.calculated = built.calculated;
        let config = built.config;
        let external = self.external_road(self.start_time);
        let q0 = config.road_at(self.start_time, &external).q;
        let mut y = state::State::zeros();
        y[state::Z_S] = q0;
        y[state::Z_U] = q0;
        self.sim = Simulation::at_rest(self.start_time, y);
        outputs::update(&config, &self.sim, &external, &mut self.variables)?;
        self.config = Some(Arc::new(config));
        Ok(built.notes)
    }

    /// Advances by `h` seconds from the current time in RK4 substeps.
    pub fn do_step(&mut self, h: f64) -> Result<usize, ModelError> {
        self.do_step_to(self.sim.time + h)
    }

    /// Advances to `t_end` (the importer's communication point, so that its clock and ours do
    /// not drift apart by rounding). Returns the number of substeps taken.
    #[cfg(not(feature = "trivial-model"))]
    pub fn do_step_to(&mut self, t_end: f64) -> Result<usize, ModelError> {
        let cfg = self.config.as_deref().ok_or(ModelError::NotInitialized)?;
        let external = self.external_road(self.sim.time);
        let result = self
            .sim
            .advance(cfg, t_end, &external)
            .and_then(|substeps| {
                outputs::update(cfg, &self.sim, &external, &mut self.variables).map(|()| substeps)
            });
        if result.is_err() {
            // Outputs describe the last valid state.
            let _ = outputs::update(cfg, &self.sim, &external, &mut self.variables);
        }
        // Input derivatives describe one step; the next one holds unless they are set again.
        self.input_derivatives = [[0.0; 2]; 2];
        result
    }

    /// The external road inputs, with their derivatives, anchored at `t0`.
    fn external_road(&self, t0: f64) -> ExternalRoad {
        let [dq_in, ddq_in] = self.input_derivatives;
        let inputs = &self.variables.inputs;
        ExternalRoad {
            t0,
            q: [inputs.q_in, dq_in[0], dq_in[1]],
            dq: [inputs.dq_in, ddq_in[0], ddq_in[1]],
        }
    }

    /// The input derivatives in force for the next step: [q_in', q_in''], [dq_in', dq_in''].
    pub fn input_derivatives(&self) -> [[f64; 2]; 2] {
        self.input_derivatives
    }

    pub fn restore_input_derivatives(&mut self, derivatives: [[f64; 2]; 2]) {
        self.input_derivatives = derivatives;
    }

    /// fmi2SetRealInputDerivatives: the `order`-th time derivative of input `value_reference`
    /// over the next communication step.
    pub fn set_input_derivative(
        &mut self,
        value_reference: u32,
        order: i32,
        value: f64,
    ) -> Result<(), String> {
        let input = match value_reference {
            vr::q_in => 0,
            vr::dq_in => 1,
            other => {
                return Err(format!(
                    "value reference {other} is not a Real input; the inputs are q_in ({}) and dq_in ({})",
                    vr::q_in,
                    vr::dq_in
                ));
            }
        };
        if !(1..=MAX_INPUT_DERIVATIVE_ORDER).contains(&order) {
            return Err(format!(
                "derivative order {order} is not supported: orders 1 to {MAX_INPUT_DERIVATIVE_ORDER} are"
            ));
        }
        if !value.is_finite() {
            return Err(format!("derivative value {value} is not finite"));
        }
        if let Some(slot) = self
            .input_derivatives
            .get_mut(input)
            .and_then(|d| d.get_mut(order as usize - 1))
        {
            *slot = value;
        }
        Ok(())
    }

    /// Recomputes the outputs at the current state, e.g. after inputs changed at a
    /// communication point (F_t, a_u, q, dq depend on q_in and dq_in directly).
    pub fn refresh_outputs(&mut self) -> Result<(), ModelError> {
        let external = self.external_road(self.sim.time);
        let cfg = self.config.as_deref().ok_or(ModelError::NotInitialized)?;
        outputs::update(cfg, &self.sim, &external, &mut self.variables)
    }

    /// The configuration, or `NotInitialized`.
    fn config(&self) -> Result<&Config, ModelError> {
        self.config.as_deref().ok_or(ModelError::NotInitialized)
    }
}
