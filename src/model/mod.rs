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
//! - [`snapshot`]: FMU states as named fields;
//! - [`corner`]: the corner module (bodySource = External: the body's motion from inputs,
//!   the force on the body out) and the output derivatives.

#![forbid(unsafe_code)]

mod config;
mod corner;
mod exchange;
mod exponential;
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

use crate::model_description::{Inputs, Variables, vr};

pub use config::{
    COMMUNICATION_TOLERANCE_FRACTION, DEFAULT_ROAD_LENGTH, MAX_EXCITATION_STEP_PRODUCT,
    MAX_SUBSTEPS_PER_CALL, MIN_SUBSTEP, MODE_STEP_PRODUCT,
};
pub use corner::OUTPUTS_WITH_DERIVATIVES;
pub use rhs::ExternalInputs;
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
    /// A call's time arguments are not allowed (a communication point that is not the FMU's
    /// time, a step too long for one call, a time a double cannot resolve); the message says
    /// why and what is allowed. The model is unchanged.
    InvalidCall(String),
    /// Called before `initialize`.
    NotInitialized,
}

/// [`ModelError::NotInitialized`], made only when it is returned: `ok_or(NotInitialized)` builds
/// the error on every call and drops it on success, an out-of-line call per fmi2DoStep (the
/// enum has `String` variants, so its drop is not inlined away).
#[cold]
pub(crate) fn not_initialized() -> ModelError {
    ModelError::NotInitialized
}

impl std::fmt::Display for ModelError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ModelError::InvalidParameters(m) | ModelError::InvalidCall(m) => write!(f, "{m}"),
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

/// `x.round()` (half away from zero) without the libm call that x86-64 without SSE4.1 makes
/// for it: the same number for every double.
#[inline]
fn round(x: f64) -> f64 {
    // Beyond 2^52 every double is an integer.
    if x.abs() < 4_503_599_627_370_496.0 {
        let truncated = x as i64 as f64;
        let fraction = x - truncated;
        let rounded = if fraction >= 0.5 {
            truncated + 1.0
        } else if fraction <= -0.5 {
            truncated - 1.0
        } else {
            truncated
        };
        // -0.3 rounds to -0.
        rounded.copysign(x)
    } else {
        x
    }
}

/// A step of `span` s must take at most [`MAX_SUBSTEPS_PER_CALL`] substeps (and bin closings).
#[cold]
#[inline(never)]
fn check_work(cfg: &Config, span: f64) -> Result<(), ModelError> {
    let work = span / cfg.substep + span / crate::comfort::MTVV_BIN;
    if work.is_nan() || work > MAX_SUBSTEPS_PER_CALL {
        return Err(ModelError::InvalidCall(format!(
            "a communication step of {span:e} s would take {work:.3e} RK4 substeps of {:.3e} s; \
             one fmi2DoStep takes at most {MAX_SUBSTEPS_PER_CALL:e} ({:.4e} s of simulated time): \
             split the step",
            cfg.substep,
            MAX_SUBSTEPS_PER_CALL * cfg.substep / (1.0 + cfg.substep / crate::comfort::MTVV_BIN)
        )));
    }
    Ok(())
}

/// Highest input derivative order fmi2SetRealInputDerivatives accepts.
pub const MAX_INPUT_DERIVATIVE_ORDER: i32 = 2;

/// The Real inputs, in the order of [`Model::input_derivatives`]: the road (q_in, dq_in), the
/// body's motion at the mount (z_body, vz_body) and the actuator force (F_act).
pub const REAL_INPUTS: [u32; 5] = [vr::q_in, vr::dq_in, vr::z_body, vr::vz_body, vr::F_act];

/// Positions in [`REAL_INPUTS`] of the body's motion.
pub(crate) const Z_BODY_INPUT: usize = 2;
pub(crate) const VZ_BODY_INPUT: usize = 3;
const _: () = assert!(REAL_INPUTS[Z_BODY_INPUT] == vr::z_body);
const _: () = assert!(REAL_INPUTS[VZ_BODY_INPUT] == vr::vz_body);
// The order `Model::track_mut` maps.
const _: () = assert!(
    REAL_INPUTS[0] == vr::q_in && REAL_INPUTS[1] == vr::dq_in && REAL_INPUTS[4] == vr::F_act
);

/// Position of a Real input in [`REAL_INPUTS`].
pub fn real_input_index(value_reference: u32) -> Option<usize> {
    REAL_INPUTS.iter().position(|&r| r == value_reference)
}

/// One quarter-car instance.
#[derive(Clone, Debug)]
pub struct Model {
    pub variables: Variables,
    /// The Real inputs over the next step: the first and second time derivatives
    /// ([`REAL_INPUTS`]; 0 = hold) set for it, kept here between steps; the values enter where
    /// the inputs are set and are checked when a step starts ([`sync_input_values`]), and the
    /// anchor time is filled in then (the tracks are not copied per step).
    external: ExternalInputs,
    start_time: f64,
    /// `ulp(start_time)`, the start's clock resolution (set with it: [`Self::set_start_time`]).
    start_resolution: f64,
    stop_time: Option<f64>,
    /// The time as the importer sees it: its last communication point (or fmi2SetTime), which
    /// the FMU reports back unchanged; the solver runs in `sim.time`, time since the start.
    clock: f64,
    /// Fixed at initialization; shared (not copied) by FMU-state snapshots.
    config: Option<Arc<Config>>,
    sim: Simulation,
    /// The last step left the outputs to the first read ([`Self::do_step_leaving_outputs`]):
    /// `variables.outputs` are those before it until [`Self::refresh_outputs`] makes them from
    /// the step's end (the cached evaluation, made with the step's inputs).
    outputs_after_step: bool,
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
            external: ExternalInputs::default(),
            start_time: 0.0,
            start_resolution: config::ulp(0.0),
            stop_time: None,
            clock: 0.0,
            config: None,
            sim: Simulation::at_rest(0.0, state::State::zeros()),
            outputs_after_step: false,
        }
    }

    /// fmi2SetupExperiment: the start time and, if defined, the stop time (sizes the road).
    /// Whether a double resolves the substep at these times is checked at initialization,
    /// when the substep is known.
    pub fn setup_experiment(&mut self, start_time: f64, stop_time: Option<f64>) {
        self.set_start_time(start_time);
        self.stop_time = stop_time;
        self.sim.time = 0.0;
        self.clock = start_time;
        self.config = None;
    }

    /// The start time, and with it its resolution (every step reads it).
    fn set_start_time(&mut self, start_time: f64) {
        self.start_time = start_time;
        self.start_resolution = config::ulp(start_time);
    }

    /// The current (absolute) time, s: the importer's last communication point. Internally the
    /// model runs in time since the start.
    pub fn time(&self) -> f64 {
        self.clock
    }

    fn absolute(&self, elapsed: f64) -> f64 {
        self.start_time + elapsed
    }

    /// A Discard's time, from time since the start to absolute.
    fn absolute_error(&self, e: ModelError) -> ModelError {
        match e {
            ModelError::Discard {
                message,
                last_successful_time,
            } => ModelError::Discard {
                message,
                last_successful_time: self.absolute(last_successful_time),
            },
            other => other,
        }
    }

    /// The RK4 substep chosen at initialization, s.
    pub fn substep(&self) -> Option<f64> {
        self.config.as_ref().map(|c| c.substep)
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
        // The outputs are the initial state's, made below.
        self.outputs_after_step = false;
        let built = Config::build(&self.variables.parameters, self.start_time, self.stop_time)?;
        self.variables.calculated = built.calculated;
        let config = built.config;
        let external = self.external_inputs(0.0);
        let excitation = config.excitation_at(0.0, &external);
        let q0 = excitation.q;
        let mut y = state::State::zeros();
        // The wheel stands on the road; the body above it at design height, or where the body
        // model says (bodySource = External).
        y[state::Z_U] = q0;
        if config.external_body() {
            y[state::Z_S] = excitation.body.z;
            y[state::VZ_S] = excitation.body.vz;
        } else {
            y[state::Z_S] = q0;
        }
        self.sim = Simulation::at_rest(0.0, y);
        self.clock = self.start_time;
        outputs::update(&config, &self.sim, &external, &mut self.variables).map_err(|e| {
            ModelError::InvalidParameters(format!("the initial state is not valid: {e}"))
        })?;
        self.config = Some(Arc::new(config));
        Ok(built.notes)
    }

    /// Advances by `h` seconds from the current time in RK4 substeps.
    pub fn do_step(&mut self, h: f64) -> Result<usize, ModelError> {
        self.do_step_at(self.time(), h)
    }

    /// fmi2DoStep(currentCommunicationPoint, communicationStepSize): `current` must be the
    /// FMU's time to within the communication-point tolerance (absolute, a fraction
    /// [`COMMUNICATION_TOLERANCE_FRACTION`] of the substep). Returns the number of substeps.
    pub fn do_step_at(&mut self, current: f64, h: f64) -> Result<usize, ModelError> {
        self.step_at(current, h, false)
    }

    /// [`Self::do_step_at`] that leaves the outputs to the first read after it (the FMI
    /// layers' doStep: most steps of a sweep or a co-simulation read no output, or one): the
    /// caller must call [`Self::refresh_outputs`] before anything reads `variables.outputs`
    /// while [`Self::outputs_pending`]. A step that ends on an exponential substep leaves them
    /// (its substeps checked every value the outputs are made of, so they are finite); any
    /// other step, and a Discard, computes them as before.
    #[inline]
    pub fn do_step_leaving_outputs(&mut self, current: f64, h: f64) -> Result<usize, ModelError> {
        self.step_at(current, h, true)
    }

    /// The outputs wait for [`Self::refresh_outputs`] (see [`Self::do_step_leaving_outputs`]).
    #[inline(always)]
    pub fn outputs_pending(&self) -> bool {
        self.outputs_after_step
    }

    /// An input was set since the last step: the outputs follow the inputs now, not the
    /// step's (which may have extrapolated them by their derivatives).
    #[inline(always)]
    pub fn inputs_set(&mut self) {
        self.outputs_after_step = false;
        sync_input_values(&self.variables.inputs, &mut self.external);
    }

    #[inline(always)]
    fn step_at(&mut self, current: f64, h: f64, leave_outputs: bool) -> Result<usize, ModelError> {
        let cfg = self.config()?;
        let tolerance = cfg.communication_tolerance();
        let t = self.time();
        if !(current.is_finite() && (current - t).abs() <= tolerance) {
            return Err(ModelError::InvalidCall(format!(
                "currentCommunicationPoint = {current} s does not match the FMU's time {t} s \
                 (tolerance {tolerance:.3e} s, {COMMUNICATION_TOLERANCE_FRACTION} of the substep \
                 {:.3e} s); steps must follow each other",
                cfg.substep
            )));
        }
        if !(h.is_finite() && h > 0.0) {
            return Err(ModelError::InvalidCall(format!(
                "communicationStepSize = {h} s is invalid: it must be finite and > 0"
            )));
        }
        self.step_to(current + h, leave_outputs)
    }

    /// Advances to `t_end` (the importer's communication point, so that its clock and ours do
    /// not drift apart by rounding). Returns the number of substeps taken.
    pub fn do_step_to(&mut self, t_end: f64) -> Result<usize, ModelError> {
        self.step_to(t_end, false)
    }

    #[inline(always)]
    fn step_to(&mut self, t_end: f64, leave_outputs: bool) -> Result<usize, ModelError> {
        let cfg = self.config()?;
        let resolution = config::ulp(t_end);
        let elapsed_end = self.elapsed_at(t_end, resolution);
        let span = elapsed_end - self.sim.time;
        // Most steps are a few substeps: the check, with its divisions, only for the others
        // (and NaN).
        if span > 1e3 * cfg.substep || span.is_nan() {
            check_work(cfg, span)?;
        }
        if !config::clock_resolves(cfg, t_end, resolution) {
            return Err(ModelError::InvalidCall(config::unresolved_clock(
                cfg,
                t_end,
                "the communication point",
            )));
        }
        // Where the step ended: the importer's point, or where a Discard cut it.
        match self.advance_to(elapsed_end, leave_outputs) {
            Ok(substeps) => {
                self.clock = t_end;
                Ok(substeps)
            }
            Err(e) => Err(self.cut_short(e)),
        }
    }

    /// A step that failed ends where its last substep did; its error in absolute time.
    #[cold]
    #[inline(never)]
    fn cut_short(&mut self, e: ModelError) -> ModelError {
        self.clock = self.absolute(self.sim.time);
        self.absolute_error(e)
    }

    /// Time since the start of the absolute time `t`. Where a double cannot tell the
    /// importer's point from a point of the 1 us lattice (e.g. 5 ms steps at a Unix-epoch start
    /// time, resolved only to 0.24 us), the point is the lattice point: then a start time of
    /// 1.7e9 s gives the same substeps, bit for bit, as 0.
    /// `resolution` is `ulp(t)`.
    #[inline(always)]
    fn elapsed_at(&self, t: f64, resolution: f64) -> f64 {
        const LATTICE: f64 = 1e-6;
        let elapsed = t - self.start_time;
        // Neither is NaN (`ulp` of a non-finite time is infinite): a plain comparison.
        let start_resolution = self.start_resolution;
        let clock = 2.0
            * if resolution >= start_resolution {
                resolution
            } else {
                start_resolution
            };
        if clock < LATTICE / 2.0 {
            let point = round(elapsed / LATTICE) * LATTICE;
            if (elapsed - point).abs() <= clock + 4.0 * config::ulp(elapsed) {
                return point;
            }
        }
        elapsed
    }

    /// Integrates to `elapsed_end` s since the start and updates the outputs (or leaves them
    /// to the first read, `leave_outputs`, where the step's end allows).
    #[cfg(not(feature = "trivial-model"))]
    #[inline(always)]
    fn advance_to(&mut self, elapsed_end: f64, leave_outputs: bool) -> Result<usize, ModelError> {
        let cfg = self.config.as_deref().ok_or_else(not_initialized)?;
        self.external.t0 = self.sim.time;
        sync_input_values(&self.variables.inputs, &mut self.external);
        let external = &self.external;
        // A corner module's body states start the step where the body model says.
        self.sim.follow_body(cfg, external);
        let result = self.sim.advance(cfg, elapsed_end, external);
        self.sim.follow_body(cfg, external);
        // The common end, in line: the step ran, and its outputs wait for the first read.
        if let Ok(substeps) = result
            && leave_outputs
            && outputs::step_end(&self.sim).is_some()
        {
            self.outputs_after_step = true;
            self.end_input_derivatives();
            return Ok(substeps);
        }
        // Otherwise the outputs are made now: for a read at once, or after a failure (then
        // they describe the last valid state).
        self.outputs_after_step = false;
        let result = result.and_then(|substeps| {
            outputs::update_after_step(cfg, &self.sim, external, &mut self.variables)
                .map(|()| substeps)
        });
        if result.is_err() {
            let _ = outputs::update(cfg, &self.sim, external, &mut self.variables);
        }
        self.end_input_derivatives();
        result
    }

    /// Input derivatives describe one step; the next one holds unless they are set again.
    #[inline(always)]
    fn end_input_derivatives(&mut self) {
        self.restore_input_derivatives([[0.0; 2]; REAL_INPUTS.len()]);
    }

    /// The Real inputs, with their derivatives, anchored at `t0` s since the start.
    fn external_inputs(&self, t0: f64) -> ExternalInputs {
        let inputs = &self.variables.inputs;
        let e = &self.external;
        let track = |value: f64, t: &[f64; 3]| [value, t[1], t[2]];
        ExternalInputs {
            t0,
            q: track(inputs.q_in, &e.q),
            dq: track(inputs.dq_in, &e.dq),
            z_body: track(inputs.z_body, &e.z_body),
            vz_body: track(inputs.vz_body, &e.vz_body),
            f_act: track(inputs.F_act, &e.f_act),
        }
    }

    /// The track of input `input` (its index in [`REAL_INPUTS`]): value, first and second
    /// derivative.
    fn track_mut(&mut self, input: usize) -> Option<&mut [f64; 3]> {
        let e = &mut self.external;
        match input {
            0 => Some(&mut e.q),
            1 => Some(&mut e.dq),
            Z_BODY_INPUT => Some(&mut e.z_body),
            VZ_BODY_INPUT => Some(&mut e.vz_body),
            4 => Some(&mut e.f_act),
            _ => None,
        }
    }

    /// The input derivatives in force for the next step, [first, second] per input of
    /// [`REAL_INPUTS`].
    pub fn input_derivatives(&self) -> [[f64; 2]; REAL_INPUTS.len()] {
        let e = &self.external;
        [e.q, e.dq, e.z_body, e.vz_body, e.f_act].map(|t| [t[1], t[2]])
    }

    pub fn restore_input_derivatives(&mut self, derivatives: [[f64; 2]; REAL_INPUTS.len()]) {
        for (input, [first, second]) in derivatives.into_iter().enumerate() {
            if let Some(track) = self.track_mut(input) {
                track[1] = first;
                track[2] = second;
            }
        }
    }

    /// fmi2SetRealInputDerivatives: the `order`-th time derivative of input `value_reference`
    /// over the next communication step.
    pub fn set_input_derivative(
        &mut self,
        value_reference: u32,
        order: i32,
        value: f64,
    ) -> Result<(), String> {
        let Some(input) = real_input_index(value_reference) else {
            return Err(format!(
                "value reference {value_reference} is not a Real input; the inputs are q_in ({}), \
                 dq_in ({}), z_body ({}), vz_body ({}) and F_act ({})",
                vr::q_in,
                vr::dq_in,
                vr::z_body,
                vr::vz_body,
                vr::F_act
            ));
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
            .track_mut(input)
            .and_then(|track| track.get_mut(order as usize))
        {
            *slot = value;
        }
        Ok(())
    }

    /// Recomputes the outputs at the current state, e.g. after inputs changed at a
    /// communication point (F_t, a_u, q, dq depend on q_in and dq_in directly, F_body and a_u
    /// on z_body, vz_body and F_act).
    /// After [`Self::do_step_leaving_outputs`] (and no input set since), the outputs of the
    /// step's end, as that step would have stored them.
    pub fn refresh_outputs(&mut self) -> Result<(), ModelError> {
        let cfg = self.config.as_deref().ok_or_else(not_initialized)?;
        let after_step = std::mem::take(&mut self.outputs_after_step);
        let result = match outputs::step_end(&self.sim).filter(|_| after_step) {
            // The read after a step (an importer's every step): from the end data alone.
            Some(end) => outputs::write_from(cfg, &self.sim, end, &mut self.variables),
            None => {
                let external = self.external_inputs(self.sim.time);
                outputs::update(cfg, &self.sim, &external, &mut self.variables)
            }
        };
        result.map_err(|e| self.absolute_error(e))
    }

    /// Takes every substep by classical RK4 over the whole ODE, the integrator before the
    /// exponential one: for the benchmarks' side-by-side comparison and the accuracy tests, not
    /// for use (results stay converged, at about twice the cost).
    #[doc(hidden)]
    pub fn use_rk4_only(&mut self) {
        if let Some(cfg) = &self.config {
            let mut cfg = (**cfg).clone();
            cfg.propagator = None;
            self.config = Some(Arc::new(cfg));
        }
    }

    /// The configuration, or `NotInitialized`.
    fn config(&self) -> Result<&Config, ModelError> {
        self.config.as_deref().ok_or_else(not_initialized)
    }
}

/// The inputs' values as the first slots of their tracks (the values at the step's start),
/// each stored only where it changed. Why: the fast lane reads two slots in one 16-byte load,
/// and a load that spans an 8-byte store still in the store buffer cannot be forwarded from
/// it: it waits for the store to retire (the external road's doStep was 11 % slower for its
/// two such stores in the same call). The calls that set inputs sync the slots
/// ([`Model::inputs_set`]), and the next call's registry compare-and-swap drains the store
/// buffer before the step reads them; a step still stores whatever differs, so the slots
/// are the inputs whichever way they were set.
#[inline(always)]
fn sync_input_values(inputs: &Inputs, external: &mut ExternalInputs) {
    for (slot, value) in [
        (&mut external.q[0], inputs.q_in),
        (&mut external.dq[0], inputs.dq_in),
        (&mut external.z_body[0], inputs.z_body),
        (&mut external.vz_body[0], inputs.vz_body),
        (&mut external.f_act[0], inputs.F_act),
    ] {
        // By the bits: -0 and +0 are different inputs to the polynomials' signs.
        if slot.to_bits() != value.to_bits() {
            *slot = value;
        }
    }
}

/// The configuration of a model initialized at the defaults (for tests of the parts that take
/// a `Config`).
#[cfg(test)]
fn default_config() -> Arc<Config> {
    let mut model = Model::new();
    model.setup_experiment(0.0, None);
    model.initialize().unwrap();
    model.config.unwrap()
}

#[cfg(test)]
mod round_tests {
    #[test]
    fn round_is_the_standard_rounding() {
        let mut x: f64 = 1e-300;
        let specials = [
            0.5,
            -0.5,
            1.5,
            2.5,
            -2.5,
            0.49999999999999994,
            -0.49999999999999994,
            4503599627370495.5,
            4503599627370497.0,
            -0.0,
            0.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e300,
        ];
        for v in specials {
            assert_eq!(super::round(v).to_bits(), v.round().to_bits(), "{v}");
        }
        assert!(super::round(f64::NAN).is_nan());
        while x < 1e20 {
            for v in [x, -x, x * 1.37, x + 0.5] {
                assert_eq!(super::round(v), v.round(), "{v}");
            }
            x *= 1.1;
        }
    }
}
