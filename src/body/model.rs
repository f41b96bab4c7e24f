//! The vehicle body model: the rigid body ([`super::rigid_body`]) driven by the four corner
//! forces, the ISO 2631-1 evaluation at the seat ([`crate::comfort`], shared with the quarter
//! car), integrated over a communication step by classical RK4, tied to the variable table of
//! `modelDescription/vehicle_body.xml`. No FMI here (the layer is `crate::fmi2`), no `unsafe`.
//!
//! The state vector (the Model Exchange states, in the order of `description::STATES`) is the
//! motion (heave, pitch, roll and their rates), the Wk filter (8) and the integrals of a_w^2
//! and a_w^4 behind a_wb and VDV. The corner forces are held over a communication step, or
//! extrapolated as polynomials from the derivatives set by fmi2SetRealInputDerivatives; RK4
//! substeps are cut, as the quarter car's, at the start of the evaluation window and at the
//! 10 ms bins of the MTVV window.

#![forbid(unsafe_code)]

use std::sync::Arc;

use nalgebra::SVector;

use crate::comfort::{self, MTVV_BIN, MTVV_BINS, RunningRms, WK_STATES, WkFilter};
use crate::model::{
    COMMUNICATION_TOLERANCE_FRACTION, MAX_SUBSTEPS_PER_CALL, ModelError, not_initialized,
};
use crate::state_format::{Fields, FormatError, Value};

use super::description::{
    self as description, BaseType, Causality, ComfortLevel, Parameters, VARIABLES, Variables,
    state, vr,
};
use super::rigid_body::{Generalised, RigidBody};

/// Length of the state vector.
pub const STATES: usize = description::STATE_COUNT;
type State = SVector<f64, STATES>;

use state::{INT_AW2, INT_AW4, PITCH, PITCH_RATE, ROLL, ROLL_RATE, VZ_CG, Z_CG};
/// First of the Wk filter's states.
const WK: usize = state::WK_X1;
// The Wk filter's states are one block, as `WkFilter` expects.
const _: () = assert!(state::WK_X8 + 1 - state::WK_X1 == WK_STATES);

/// The inputs, in the order of the corners (`rigid_body::Corner::ALL`).
pub const FORCE_INPUTS: [u32; 4] = [vr::F_fl, vr::F_fr, vr::F_rl, vr::F_rr];
/// Highest input derivative order fmi2SetRealInputDerivatives accepts.
pub const MAX_INPUT_DERIVATIVE_ORDER: i32 = 2;
/// A double must resolve the experiment's times to this fraction of the substep.
const CLOCK_RESOLUTION_FRACTION: f64 = 1e-3;

/// Fixed at initialization.
#[derive(Clone, Debug)]
struct Config {
    body: RigidBody,
    /// (x, y) of the seat in body axes.
    seat: (f64, f64),
    /// Start of the evaluation window, s since the start.
    evaluation_start: f64,
    evaluate: bool,
    substep: f64,
    wk: WkFilter,
}

impl Config {
    fn communication_tolerance(&self) -> f64 {
        COMMUNICATION_TOLERANCE_FRACTION * self.substep
    }

    /// The state derivatives and what the outputs need, for corner forces `forces`.
    fn rhs(&self, y: &State, forces: [f64; 4], in_window: bool) -> (State, Instant) {
        let acc = self.body.accelerations(forces);
        let mut dy = State::zeros();
        dy[Z_CG] = y[VZ_CG];
        dy[PITCH] = y[PITCH_RATE];
        dy[ROLL] = y[ROLL_RATE];
        dy[VZ_CG] = acc.heave;
        dy[PITCH_RATE] = acc.pitch;
        dy[ROLL_RATE] = acc.roll;
        let a_seat = RigidBody::point(acc, self.seat);
        let mut a_w = 0.0;
        if self.evaluate {
            let mut x = [0.0; WK_STATES];
            x.copy_from_slice(&y.as_slice()[WK..WK + WK_STATES]);
            let mut dx = [0.0; WK_STATES];
            a_w = self.wk.derivative(&x, a_seat, &mut dx);
            dy.as_mut_slice()[WK..WK + WK_STATES].copy_from_slice(&dx);
            if in_window {
                let a_w2 = a_w * a_w;
                dy[INT_AW2] = a_w2;
                dy[INT_AW4] = a_w2 * a_w2;
            }
        }
        (dy, Instant { acc, a_seat, a_w })
    }
}

/// What one right-hand-side evaluation gives besides the derivatives.
#[derive(Clone, Copy, Debug)]
struct Instant {
    acc: Generalised,
    a_seat: f64,
    a_w: f64,
}

/// The corner forces over a communication step: value, first and second derivative at `t0`
/// (s since the start) of each.
#[derive(Clone, Copy, Debug)]
struct Forces {
    t0: f64,
    polynomials: [[f64; 3]; 4],
}

impl Forces {
    fn at(&self, t: f64) -> [f64; 4] {
        let tau = t - self.t0;
        self.polynomials
            .map(|[f, df, ddf]| f + tau * (df + 0.5 * tau * ddf))
    }
}

/// The evolving part: what an FMU state must capture.
#[derive(Clone, Debug, PartialEq)]
struct Simulation {
    /// Time since the experiment's start, s.
    time: f64,
    y: State,
    window_time: f64,
    peak_a_w: f64,
    running: RunningRms,
}

impl Simulation {
    fn at_rest() -> Self {
        Simulation {
            time: 0.0,
            y: State::zeros(),
            window_time: 0.0,
            peak_a_w: 0.0,
            running: RunningRms::default(),
        }
    }

    /// Integrates to `t_end` (s since the start); returns the number of substeps.
    fn advance(&mut self, cfg: &Config, t_end: f64, forces: &Forces) -> Result<usize, ModelError> {
        let eps = (1e-9 * cfg.substep).max(8.0 * ulp(t_end));
        let mut substeps = 0;
        while t_end - self.time > eps {
            let t = self.time;
            let in_window = t >= cfg.evaluation_start - eps;
            // Next boundary no substep may straddle: the window's start, then the MTVV bins.
            let boundary = if in_window {
                cfg.evaluation_start + (self.running.completed_bins() + 1) as f64 * MTVV_BIN
            } else {
                cfg.evaluation_start
            };
            let mut t_next = if cfg.substep >= t_end - t - eps {
                t_end
            } else {
                t + cfg.substep
            };
            let hits_boundary = boundary <= t_next + eps;
            if hits_boundary {
                t_next = if (t_end - boundary).abs() <= eps {
                    t_end
                } else {
                    boundary
                };
            }
            let step = t_next - t;
            if step <= 0.0 || step.is_nan() {
                return Err(ModelError::InvalidCall(format!(
                    "at t = {t} s since the start a double cannot resolve a substep of {:.3e} s",
                    cfg.substep
                )));
            }
            let y0 = self.y;
            let (f0, f_mid, f1) = (forces.at(t), forces.at(t + step / 2.0), forces.at(t_next));
            let (k1, _) = cfg.rhs(&y0, f0, in_window);
            let (k2, _) = cfg.rhs(&(y0 + k1 * (step / 2.0)), f_mid, in_window);
            let (k3, _) = cfg.rhs(&(y0 + k2 * (step / 2.0)), f_mid, in_window);
            let (k4, _) = cfg.rhs(&(y0 + k3 * step), f1, in_window);
            let y1 = y0 + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (step / 6.0);
            if !y1.iter().all(|v| v.is_finite()) {
                return Err(ModelError::Discard {
                    message: "the body's state became non-finite (corner forces beyond what a \
                              double can integrate)"
                        .into(),
                    last_successful_time: t,
                });
            }
            self.y = y1;
            self.time = t_next;
            if in_window {
                self.window_time += step;
                self.running.accumulate(y1[INT_AW2] - y0[INT_AW2]);
                if hits_boundary {
                    self.running.close_bin();
                }
                let (_, now) = cfg.rhs(&y1, f1, true);
                self.peak_a_w = self.peak_a_w.max(now.a_w.abs());
            }
            substeps += 1;
        }
        Ok(substeps)
    }
}

/// The distance from `x` to the next double.
fn ulp(x: f64) -> f64 {
    let x = x.abs();
    if x.is_finite() {
        f64::from_bits(x.to_bits() + 1) - x
    } else {
        f64::INFINITY
    }
}

/// One vehicle-body instance.
#[derive(Clone, Debug)]
pub struct BodyModel {
    pub variables: Variables,
    /// First and second time derivatives of the corner forces for the next step (0 = hold).
    input_derivatives: [[f64; 2]; 4],
    start_time: f64,
    stop_time: Option<f64>,
    /// The importer's time (its last communication point, or fmi2SetTime).
    clock: f64,
    config: Option<Arc<Config>>,
    sim: Simulation,
}

impl Default for BodyModel {
    fn default() -> Self {
        Self::new()
    }
}

impl BodyModel {
    pub fn new() -> Self {
        BodyModel {
            variables: Variables::default(),
            input_derivatives: [[0.0; 2]; 4],
            start_time: 0.0,
            stop_time: None,
            clock: 0.0,
            config: None,
            sim: Simulation::at_rest(),
        }
    }

    /// fmi2SetupExperiment.
    pub fn setup_experiment(&mut self, start_time: f64, stop_time: Option<f64>) {
        self.start_time = start_time;
        self.stop_time = stop_time;
        self.clock = start_time;
        self.sim.time = 0.0;
        self.config = None;
    }

    pub fn time(&self) -> f64 {
        self.clock
    }

    pub fn is_initialized(&self) -> bool {
        self.config.is_some()
    }

    pub fn invalidate(&mut self) {
        self.config = None;
    }

    fn config(&self) -> Result<&Config, ModelError> {
        self.config.as_deref().ok_or_else(not_initialized)
    }

    /// The rigid body of the parameters.
    pub fn rigid_body(p: &Parameters) -> RigidBody {
        RigidBody {
            mass: p.m_body,
            i_pitch: p.I_pitch,
            i_roll: p.I_roll,
            l_front: p.l_front,
            l_rear: p.l_rear,
            track: p.track,
        }
    }

    /// Checks the parameters, computes the calculated parameters, puts the body at rest in
    /// static equilibrium (every state 0 unless the importer gave the filter or the integrals
    /// start values) and computes the outputs there.
    pub fn initialize(&mut self) -> Result<(), ModelError> {
        self.config = None;
        let p = self.variables.parameters.clone();
        p.check_ranges().map_err(ModelError::InvalidParameters)?;
        let substep = p.maxSolverStep;
        // The experiment's last time must be resolved far below the substep, or the steps'
        // ends would round (no stop time: ten million seconds).
        let last = self.stop_time.unwrap_or(self.start_time + 1e7);
        let resolution = ulp(last).max(ulp(self.start_time));
        if resolution > CLOCK_RESOLUTION_FRACTION * substep {
            return Err(ModelError::InvalidParameters(format!(
                "a double resolves the experiment's times (start {} s, until {last} s) only to \
                 {resolution:.3e} s, more than {CLOCK_RESOLUTION_FRACTION} of the substep \
                 maxSolverStep = {substep} s; start the experiment nearer to 0",
                self.start_time
            )));
        }
        let body = Self::rigid_body(&p);
        let loads = body.static_loads(p.g);
        let calculated = &mut self.variables.calculated;
        calculated.wheelbase = body.wheelbase();
        calculated.F_static_front = loads[0];
        calculated.F_static_rear = loads[2];
        calculated.m_s_front = loads[0] / p.g;
        calculated.m_s_rear = loads[2] / p.g;
        calculated.dynamicIndexPitch = body.dynamic_index_pitch();
        calculated.dynamicIndexRoll = body.dynamic_index_roll();
        let config = Config {
            body,
            seat: (p.x_seat, p.y_seat),
            evaluation_start: p.evaluationStart,
            evaluate: p.evaluation,
            substep,
            wk: WkFilter::iso2631_wk(),
        };
        let mut sim = Simulation::at_rest();
        // Start values of the locals (the Wk filter and the integrals).
        for (i, &(state, _)) in description::STATES.iter().enumerate() {
            let is_local = description::variable_index(BaseType::Real, state)
                .and_then(|row| VARIABLES.get(row))
                .is_some_and(|info| info.causality == Causality::Local);
            if let (true, Some(start)) = (is_local, self.variables.get_real(state)) {
                sim.y[i] = start;
            }
        }
        self.sim = sim;
        self.clock = self.start_time;
        self.config = Some(Arc::new(config));
        self.refresh_outputs()
    }

    /// The corner forces now and their derivatives for the next step, anchored at `t0`.
    fn forces(&self, t0: f64) -> Forces {
        let inputs = &self.variables.inputs;
        let values = [inputs.F_fl, inputs.F_fr, inputs.F_rl, inputs.F_rr];
        let mut polynomials = [[0.0; 3]; 4];
        for ((p, value), [d1, d2]) in polynomials
            .iter_mut()
            .zip(values)
            .zip(self.input_derivatives)
        {
            *p = [value, d1, d2];
        }
        Forces { t0, polynomials }
    }

    /// The corner forces as set (no extrapolation).
    fn forces_now(&self) -> [f64; 4] {
        let i = &self.variables.inputs;
        [i.F_fl, i.F_fr, i.F_rl, i.F_rr]
    }

    /// Whether the evaluation window has started at the current time.
    fn window_open(&self) -> bool {
        self.config.as_ref().is_some_and(|cfg| {
            self.sim.time
                >= cfg.evaluation_start - 2.0 * ulp(self.start_time + cfg.evaluation_start)
        })
    }

    /// fmi2DoStep(current, h): `current` must be the FMU's time within the tolerance.
    pub fn do_step_at(&mut self, current: f64, h: f64) -> Result<usize, ModelError> {
        let cfg = Arc::clone(self.config.as_ref().ok_or_else(not_initialized)?);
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
        let t_end = current + h;
        let elapsed_end = t_end - self.start_time;
        let span = elapsed_end - self.sim.time;
        let work = span / cfg.substep + span / MTVV_BIN;
        if work.is_nan() || work > MAX_SUBSTEPS_PER_CALL {
            return Err(ModelError::InvalidCall(format!(
                "a communication step of {span:e} s would take {work:.3e} RK4 substeps of {:.3e} s; \
                 one fmi2DoStep takes at most {MAX_SUBSTEPS_PER_CALL:e}: split the step",
                cfg.substep
            )));
        }
        if let Some(stop) = self.stop_time
            && t_end > stop + tolerance
        {
            return Err(ModelError::InvalidCall(format!(
                "the step would end at {t_end} s, after the stop time {stop} s of fmi2SetupExperiment"
            )));
        }
        let forces = self.forces(self.sim.time);
        let result = self.sim.advance(&cfg, elapsed_end, &forces);
        self.clock = if result.is_ok() {
            t_end
        } else {
            self.start_time + self.sim.time
        };
        // Outputs at the end, with the forces as extrapolated to it.
        let end_forces = forces.at(self.sim.time);
        self.update_outputs(&cfg, end_forces);
        // Input derivatives describe one step; the next holds unless they are set again.
        self.input_derivatives = [[0.0; 2]; 4];
        result.map_err(|e| match e {
            ModelError::Discard {
                message,
                last_successful_time,
            } => ModelError::Discard {
                message,
                last_successful_time: self.start_time + last_successful_time,
            },
            other => other,
        })
    }

    /// fmi2SetRealInputDerivatives for one input.
    pub fn set_input_derivative(
        &mut self,
        value_reference: u32,
        order: i32,
        value: f64,
    ) -> Result<(), String> {
        let Some(corner) = FORCE_INPUTS.iter().position(|&r| r == value_reference) else {
            return Err(format!(
                "value reference {value_reference} is not a Real input; the inputs are F_fl ({}), \
                 F_fr ({}), F_rl ({}) and F_rr ({})",
                vr::F_fl,
                vr::F_fr,
                vr::F_rl,
                vr::F_rr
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
            .input_derivatives
            .get_mut(corner)
            .and_then(|d| d.get_mut(order as usize - 1))
        {
            *slot = value;
        }
        Ok(())
    }

    pub fn input_derivatives(&self) -> [[f64; 2]; 4] {
        self.input_derivatives
    }

    pub fn restore_input_derivatives(&mut self, d: [[f64; 2]; 4]) {
        self.input_derivatives = d;
    }

    /// Recomputes the outputs at the current state and inputs.
    pub fn refresh_outputs(&mut self) -> Result<(), ModelError> {
        let cfg = Arc::clone(self.config.as_ref().ok_or_else(not_initialized)?);
        self.update_outputs(&cfg, self.forces_now());
        Ok(())
    }

    fn update_outputs(&mut self, cfg: &Config, forces: [f64; 4]) {
        let y = &self.sim.y;
        let (_, now) = cfg.rhs(y, forces, self.window_open());
        let body = &cfg.body;
        let q = Generalised {
            heave: y[Z_CG],
            pitch: y[PITCH],
            roll: y[ROLL],
        };
        let v = Generalised {
            heave: y[VZ_CG],
            pitch: y[PITCH_RATE],
            roll: y[ROLL_RATE],
        };
        let (z, vz, a) = (body.mounts(q), body.mounts(v), body.mounts(now.acc));
        let o = &mut self.variables.outputs;
        [o.z_fl, o.z_fr, o.z_rl, o.z_rr] = z;
        [o.vz_fl, o.vz_fr, o.vz_rl, o.vz_rr] = vz;
        [o.a_fl, o.a_fr, o.a_rl, o.a_rr] = a;
        o.z_cg = q.heave;
        o.pitch = q.pitch;
        o.roll = q.roll;
        o.vz_cg = v.heave;
        o.pitchRate = v.pitch;
        o.rollRate = v.roll;
        o.a_cg = now.acc.heave;
        o.pitchAcc = now.acc.pitch;
        o.rollAcc = now.acc.roll;
        o.a_seat = now.a_seat;
        o.a_w = now.a_w;
        let t_w = self.sim.window_time;
        let (int_aw2, int_aw4) = (y[INT_AW2].max(0.0), y[INT_AW4].max(0.0));
        o.a_wb = if t_w > 0.0 {
            (int_aw2 / t_w).sqrt()
        } else {
            0.0
        };
        o.VDV = int_aw4.sqrt().sqrt();
        o.MTVV = self.sim.running.maximum;
        o.crestFactor = if o.a_wb > 0.0 {
            self.sim.peak_a_w / o.a_wb
        } else {
            0.0
        };
        o.evaluationTime = t_w;
        // The bands are the quarter car's (one function, two models' enums of the same items).
        o.comfortLevel = ComfortLevel::from_i32(comfort::comfort_level(o.a_wb) as i32)
            .unwrap_or(ComfortLevel::ExtremelyUncomfortable);
    }

    // --- Model Exchange ----------------------------------------------------------------------

    pub fn continuous_states(&self) -> &[f64] {
        self.sim.y.as_slice()
    }

    pub fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), ModelError> {
        if x.len() != STATES || !x.iter().all(|v| v.is_finite()) {
            return Err(ModelError::InvalidParameters(format!(
                "fmi2SetContinuousStates needs {STATES} finite states, got {} values",
                x.len()
            )));
        }
        self.sim.y.as_mut_slice().copy_from_slice(x);
        Ok(())
    }

    /// fmi2SetTime. In Model Exchange the evaluation window is the time since its start.
    pub fn set_time(&mut self, t: f64) -> Result<(), ModelError> {
        let cfg = self.config()?;
        let elapsed = t - self.start_time;
        if !(t.is_finite() && elapsed >= -cfg.communication_tolerance()) {
            return Err(ModelError::InvalidCall(format!(
                "time {t} s is invalid: it must be finite and not before the start time {} s",
                self.start_time
            )));
        }
        self.sim.window_time = (elapsed - cfg.evaluation_start).max(0.0);
        self.sim.time = elapsed;
        self.clock = t;
        Ok(())
    }

    /// fmi2GetDerivatives at the current time, states and inputs.
    pub fn derivatives(&self) -> Result<State, ModelError> {
        let cfg = self.config()?;
        Ok(cfg
            .rhs(&self.sim.y, self.forces_now(), self.window_open())
            .0)
    }

    /// The start of the evaluation window, a time event in Model Exchange.
    pub fn next_time_event(&self) -> Option<f64> {
        let cfg = self.config.as_ref()?;
        (cfg.evaluate && !self.window_open()).then_some(self.start_time + cfg.evaluation_start)
    }

    /// Physical scales of the states: mm, mrad and their rates for the motion, the filter
    /// states' response to 1 m/s2, the integrals over 100 s of typical values.
    pub fn nominals(&self) -> [f64; STATES] {
        let mut n = [1.0; STATES];
        for i in [Z_CG, PITCH, ROLL] {
            n[i] = 1e-3;
        }
        for i in [VZ_CG, PITCH_RATE, ROLL_RATE] {
            n[i] = 1e-2;
        }
        for (i, section) in WkFilter::iso2631_wk().sections.iter().enumerate() {
            n[WK + 2 * i] = 1.0 / section.a0;
            n[WK + 2 * i + 1] = 1.0 / section.a0.sqrt();
        }
        n[INT_AW2] = 100.0;
        n[INT_AW4] = 100.0;
        n
    }

    /// Samples the peak |a_w| (fmi2CompletedIntegratorStep and events in Model Exchange).
    pub fn record_peak(&mut self) -> Result<(), ModelError> {
        let cfg = self.config()?;
        if self.window_open() {
            let (_, now) = cfg.rhs(&self.sim.y, self.forces_now(), true);
            self.sim.peak_a_w = self.sim.peak_a_w.max(now.a_w.abs());
        }
        Ok(())
    }

    // --- Derivatives for the importer --------------------------------------------------------

    /// The first time derivative of a continuous output at the current communication point
    /// (fmi2GetRealOutputDerivatives): the motion outputs, whose derivatives are states or
    /// the accelerations at the current inputs. `Err` names the outputs that have one.
    pub fn output_rate(&self, value_reference: u32) -> Result<f64, String> {
        let o = &self.variables.outputs;
        Ok(match value_reference {
            vr::z_fl => o.vz_fl,
            vr::z_fr => o.vz_fr,
            vr::z_rl => o.vz_rl,
            vr::z_rr => o.vz_rr,
            vr::vz_fl => o.a_fl,
            vr::vz_fr => o.a_fr,
            vr::vz_rl => o.a_rl,
            vr::vz_rr => o.a_rr,
            vr::z_cg => o.vz_cg,
            vr::vz_cg => o.a_cg,
            vr::pitch => o.pitchRate,
            vr::roll => o.rollRate,
            vr::pitchRate => o.pitchAcc,
            vr::rollRate => o.rollAcc,
            _ => {
                return Err(
                    "only the motion outputs have output derivatives: z_fl, vz_fl, z_fr, vz_fr, \
                     z_rl, vz_rl, z_rr, vz_rr, z_cg, vz_cg, pitch, roll, pitchRate, rollRate"
                        .into(),
                );
            }
        })
    }

    /// Directional derivative at the current time and states along `d_states` in the states
    /// and `d_forces` in the corner forces: the model is linear in both except for the
    /// integrals' a_w^2, a_w^4 and the statistics; `None` for what is not differentiable
    /// (MTVV, crest factor, comfort level, evaluation time).
    pub fn directional_derivative(
        &self,
        d_states: &[f64; STATES],
        d_forces: [f64; 4],
    ) -> Result<impl Fn(u32) -> Option<f64> + use<>, ModelError> {
        let cfg = self.config()?;
        let d = State::from_column_slice(d_states);
        let (_, now) = cfg.rhs(&self.sim.y, self.forces_now(), self.window_open());
        let body = &cfg.body;
        let d_acc = body.accelerations(d_forces);
        let mut d_dy = State::zeros();
        d_dy[Z_CG] = d[VZ_CG];
        d_dy[PITCH] = d[PITCH_RATE];
        d_dy[ROLL] = d[ROLL_RATE];
        d_dy[VZ_CG] = d_acc.heave;
        d_dy[PITCH_RATE] = d_acc.pitch;
        d_dy[ROLL_RATE] = d_acc.roll;
        let d_a_seat = RigidBody::point(d_acc, cfg.seat);
        let mut d_a_w = 0.0;
        if cfg.evaluate {
            // The filter is linear: its directional derivative is the filter of the direction.
            let mut dx = [0.0; WK_STATES];
            dx.copy_from_slice(&d.as_slice()[WK..WK + WK_STATES]);
            let mut ddx = [0.0; WK_STATES];
            d_a_w = cfg.wk.derivative(&dx, d_a_seat, &mut ddx);
            d_dy.as_mut_slice()[WK..WK + WK_STATES].copy_from_slice(&ddx);
            if self.window_open() {
                d_dy[INT_AW2] = 2.0 * now.a_w * d_a_w;
                d_dy[INT_AW4] = 4.0 * now.a_w.powi(3) * d_a_w;
            }
        }
        let q = Generalised {
            heave: d[Z_CG],
            pitch: d[PITCH],
            roll: d[ROLL],
        };
        let v = Generalised {
            heave: d[VZ_CG],
            pitch: d[PITCH_RATE],
            roll: d[ROLL_RATE],
        };
        let (dz, dvz, da) = (body.mounts(q), body.mounts(v), body.mounts(d_acc));
        let o = &self.variables.outputs;
        let t_w = self.sim.window_time;
        let d_a_wb = if o.a_wb > 0.0 && t_w > 0.0 {
            d[INT_AW2] / (2.0 * t_w * o.a_wb)
        } else {
            0.0
        };
        let d_vdv = if o.VDV > 0.0 {
            d[INT_AW4] / (4.0 * o.VDV.powi(3))
        } else {
            0.0
        };
        Ok(move |r: u32| -> Option<f64> {
            // A state derivative (vz_cg, pitchRate, rollRate are states too).
            if let Some(i) = description::STATES.iter().position(|&(_, der)| der == r) {
                return d_dy.get(i).copied();
            }
            if let Some(i) = description::STATES.iter().position(|&(s, _)| s == r) {
                return d.get(i).copied();
            }
            Some(match r {
                vr::z_fl => dz[0],
                vr::z_fr => dz[1],
                vr::z_rl => dz[2],
                vr::z_rr => dz[3],
                vr::vz_fl => dvz[0],
                vr::vz_fr => dvz[1],
                vr::vz_rl => dvz[2],
                vr::vz_rr => dvz[3],
                vr::a_fl => da[0],
                vr::a_fr => da[1],
                vr::a_rl => da[2],
                vr::a_rr => da[3],
                vr::a_seat => d_a_seat,
                vr::a_w => d_a_w,
                vr::a_wb => d_a_wb,
                vr::VDV => d_vdv,
                _ => return None,
            })
        })
    }

    // --- FMU states --------------------------------------------------------------------------

    /// Everything that determines the model's future, as named fields of the FMU-state format
    /// (the configuration is rebuilt from the parameters).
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
            Value::Reals(self.input_derivatives.iter().flatten().copied().collect()),
        );
        push("sim.time", Value::Reals(vec![self.clock]));
        push("sim.elapsed", Value::Reals(vec![sim.time]));
        push("sim.y", Value::Reals(sim.y.iter().copied().collect()));
        push("sim.window_time", Value::Reals(vec![sim.window_time]));
        push("sim.peak_a_w", Value::Reals(vec![sim.peak_a_w]));
        push("mtvv.bins", Value::Reals(bins.to_vec()));
        push("mtvv.completed", Value::Integers(vec![completed as i64]));
        push("mtvv.current", Value::Reals(vec![current]));
        push("mtvv.maximum", Value::Reals(vec![maximum]));
        fields
    }

    /// The model a set of fields describes, checked as strictly as the calls that could have
    /// set it; the restored model continues bit for bit where the saved one would have.
    pub fn from_state_fields(fields: &Fields) -> Result<BodyModel, FormatError> {
        let invalid = |message: String| Err(FormatError::Invalid(message));
        let mut m = BodyModel::new();
        for info in VARIABLES {
            let name = format!("var.{}", info.name);
            let r = info.value_reference;
            let ok = match info.base_type {
                BaseType::Real => {
                    let value = fields.real(&name)?;
                    if !value.is_finite() {
                        return invalid(format!("{name} = {value} is not finite"));
                    }
                    m.variables.restore_real(r, value)
                }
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
                return invalid(format!("{name} cannot be restored"));
            }
            // What the importer could not have set, a state cannot carry either.
            if matches!(info.causality, Causality::Parameter | Causality::Input)
                && info.base_type == BaseType::Real
                && let Some(value) = m.variables.get_real(r)
            {
                info.check_range(value).map_err(FormatError::Invalid)?;
            }
        }
        m.start_time = fields.real("model.start_time")?;
        m.stop_time = fields
            .boolean("model.stop_time_defined")?
            .then_some(fields.real("model.stop_time")?);
        let d = fields.reals("model.input_derivatives", 8)?;
        if !d.iter().all(|v| v.is_finite()) {
            return invalid("model.input_derivatives are not finite".into());
        }
        for (corner, pair) in m.input_derivatives.iter_mut().enumerate() {
            *pair = [d[2 * corner], d[2 * corner + 1]];
        }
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
        if fields.boolean("model.initialized")? {
            let saved = m.variables.clone();
            m.initialize().map_err(|e| {
                FormatError::Invalid(format!("the saved parameters do not initialize: {e}"))
            })?;
            if saved.calculated != m.variables.calculated {
                return invalid(
                    "the calculated parameters do not follow from the saved parameters".into(),
                );
            }
            m.variables = saved;
        }
        let time = fields.real("sim.time")?;
        let elapsed = fields.real("sim.elapsed")?;
        let tolerance = m
            .config
            .as_ref()
            .map_or(0.0, |c| c.communication_tolerance())
            .max(4.0 * ulp(time));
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
        let y = fields.reals("sim.y", STATES)?;
        if let Some((i, v)) = y.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return invalid(format!("sim.y[{i}] = {v} is not finite"));
        }
        let mut bins = [0.0; MTVV_BINS];
        bins.copy_from_slice(fields.reals("mtvv.bins", MTVV_BINS)?);
        let completed = u64::try_from(fields.integer("mtvv.completed")?)
            .map_err(|_| FormatError::WrongShape("mtvv.completed".into()))?;
        let non_negative = [
            ("sim.window_time", fields.real("sim.window_time")?),
            ("sim.peak_a_w", fields.real("sim.peak_a_w")?),
            ("mtvv.current", fields.real("mtvv.current")?),
            ("mtvv.maximum", fields.real("mtvv.maximum")?),
        ];
        for (name, value) in non_negative
            .iter()
            .copied()
            .chain(bins.iter().map(|&b| ("mtvv.bins", b)))
        {
            if !(value.is_finite() && value >= 0.0) {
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
            running: RunningRms::from_parts(bins, completed, current, maximum),
        };
        Ok(m)
    }
}
