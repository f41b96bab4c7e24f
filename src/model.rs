//! The model: ties the physics, road and evaluation to the variable table and integrates them.
//!
//! This is the "model file" of the Reference-FMU split: it knows the variables (through the
//! structs generated from the model description) but nothing of the FMI C ABI, its state
//! machine or logging; the ABI layer in [`crate::fmi2`] calls `initialize`, `do_step` and
//! reads and writes `variables`.
//!
//! Integration: classical fourth-order Runge-Kutta with fixed substeps no longer than
//! `maxSolverStep`, over one state vector holding the mechanics (4), the Wk filter (8) and the
//! integrals behind the running statistics (5). Substeps are cut at the start of the evaluation
//! window and at the 10 ms bins of the MTVV window, so that no substep straddles either.

#![forbid(unsafe_code)]

use std::sync::Arc;

use nalgebra::SVector;

use crate::comfort::{self, MTVV_BIN, MTVV_BINS, RunningRms, WK_STATES, WkFilter};
use crate::model_description::{
    AirSpringModel, BaseType, Causality, Outputs, Parameters, RoadSource, VARIABLES, Variables, vr,
};
use crate::physics::{
    Accelerations, AirSpring, AirSpringError, AirSpringKind, MechanicalState, QuarterCar,
    RoadPoint, Tyre,
};
use crate::road::{self, RoadProfile, RoadSpec};
use crate::state_format::{Fields, FormatError, Value};

const Z_S: usize = 0;
const VZ_S: usize = 1;
const Z_U: usize = 2;
const VZ_U: usize = 3;
const WK: usize = 4;
const INT_AW2: usize = WK + WK_STATES;
const INT_FT2: usize = INT_AW2 + 1;
const INT_Z2: usize = INT_AW2 + 2;
const INT_AW4: usize = INT_AW2 + 3;
const INT_OFF: usize = INT_AW2 + 4;
/// Length of the solver's state vector.
pub const STATES: usize = INT_OFF + 1;

type State = SVector<f64, STATES>;

/// Largest allowed `maxSolverStep` times the highest excitation frequency `v n_max`: the RK4
/// Wk filter keeps Table 3 within 1 % for f h <= 0.1 (see `comfort` tests), so the road's
/// content must stay inside that range.
pub const MAX_EXCITATION_STEP_PRODUCT: f64 = 0.1;
/// Road length when no stop time is known and `roadLength` = 0, m.
pub const DEFAULT_ROAD_LENGTH: f64 = 10_000.0;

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

#[derive(Clone, Debug)]
enum RoadInput {
    Internal {
        profile: Arc<RoadProfile>,
        speed: f64,
    },
    External,
}

/// Everything fixed at initialization.
#[derive(Clone, Debug)]
struct Config {
    car: QuarterCar,
    wk: WkFilter,
    road: RoadInput,
    max_step: f64,
    start_time: f64,
    evaluation_start: f64,
    /// Wk filter and statistics on (parameter `evaluation`).
    evaluate: bool,
}

/// The external road over one communication step: the inputs at the step's start and their
/// time derivatives (fmi2SetRealInputDerivatives), extrapolated as a Taylor polynomial.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ExternalRoad {
    /// Start of the step the polynomial is anchored at, s.
    pub t0: f64,
    /// q_in and its first and second time derivatives.
    pub q: [f64; 3],
    /// dq_in and its first and second time derivatives.
    pub dq: [f64; 3],
}

impl ExternalRoad {
    #[inline]
    fn at(&self, t: f64) -> RoadPoint {
        let tau = t - self.t0;
        let poly = |c: &[f64; 3]| c[0] + tau * (c[1] + 0.5 * tau * c[2]);
        RoadPoint {
            q: poly(&self.q),
            dq: poly(&self.dq),
        }
    }
}

/// Highest input derivative order fmi2SetRealInputDerivatives accepts.
pub const MAX_INPUT_DERIVATIVE_ORDER: i32 = 2;

/// What one right-hand-side evaluation gives besides the derivatives.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Instant {
    acc: Accelerations,
    road: RoadPoint,
    a_w: f64,
}

impl Config {
    #[inline]
    fn road_at(&self, t: f64, external: &ExternalRoad) -> RoadPoint {
        match &self.road {
            RoadInput::Internal { profile, speed } => {
                let (q, slope) = profile.sample(speed * (t - self.start_time));
                RoadPoint {
                    q,
                    dq: speed * slope,
                }
            }
            // Inputs are held over the communication step, or follow the derivatives the
            // importer set (canInterpolateInputs = true).
            RoadInput::External => external.at(t),
        }
    }

    /// Right-hand side of the whole ODE; the integrals grow only inside the window.
    #[inline]
    fn rhs(
        &self,
        road: RoadPoint,
        y: &State,
        in_window: bool,
    ) -> Result<(State, Instant), AirSpringError> {
        let mech = MechanicalState {
            z_s: y[Z_S],
            vz_s: y[VZ_S],
            z_u: y[Z_U],
            vz_u: y[VZ_U],
        };
        let acc = self.car.accelerations(&mech, road)?;
        let mut dy = State::zeros();
        dy[Z_S] = y[VZ_S];
        dy[VZ_S] = acc.a_s;
        dy[Z_U] = y[VZ_U];
        dy[VZ_U] = acc.a_u;
        if !self.evaluate {
            return Ok((
                dy,
                Instant {
                    acc,
                    road,
                    a_w: 0.0,
                },
            ));
        }
        let mut filter = [0.0; WK_STATES];
        filter.copy_from_slice(&y.as_slice()[WK..WK + WK_STATES]);
        let mut dfilter = [0.0; WK_STATES];
        let a_w = self.wk.derivative(&filter, acc.a_s, &mut dfilter);
        dy.as_mut_slice()[WK..WK + WK_STATES].copy_from_slice(&dfilter);
        if in_window {
            let a_w2 = a_w * a_w;
            let stroke = y[Z_S] - y[Z_U];
            dy[INT_AW2] = a_w2;
            dy[INT_FT2] = acc.tyre.dynamic * acc.tyre.dynamic;
            dy[INT_Z2] = stroke * stroke;
            dy[INT_AW4] = a_w2 * a_w2;
            dy[INT_OFF] = if acc.tyre.contact { 0.0 } else { 1.0 };
        }
        Ok((dy, Instant { acc, road, a_w }))
    }
}

/// The evolving part: what an FMU state must capture.
#[derive(Clone, Debug, PartialEq)]
struct Simulation {
    time: f64,
    y: State,
    window_time: f64,
    peak_a_w: f64,
    running: RunningRms,
    /// The right-hand side at (time, y), kept from the end of the last substep: it is the next
    /// substep's first RK4 stage and the source of the outputs ("first same as last"). Derived
    /// data, not part of a serialized state.
    cache: Option<Evaluation>,
}

/// One right-hand-side evaluation and what it was evaluated for.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Evaluation {
    time: f64,
    in_window: bool,
    road: RoadPoint,
    dy: State,
    now: Instant,
}

/// One quarter-car instance.
#[derive(Clone, Debug)]
pub struct Model {
    pub variables: Variables,
    /// First and second time derivatives of q_in and dq_in for the next step (0 = hold).
    input_derivatives: [[f64; 2]; 2],
    start_time: f64,
    stop_time: Option<f64>,
    /// Shared (not copied) by FMU-state snapshots; moved out and back around each step.
    config: Option<Arc<Config>>,
    sim: Simulation,
}

impl Default for Model {
    fn default() -> Self {
        Self::new()
    }
}

fn require(ok: bool, message: impl FnOnce() -> String) -> Result<(), ModelError> {
    if ok {
        Ok(())
    } else {
        Err(ModelError::InvalidParameters(message()))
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
            sim: Simulation {
                time: 0.0,
                y: State::zeros(),
                window_time: 0.0,
                peak_a_w: 0.0,
                running: RunningRms::default(),
                cache: None,
            },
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
        let p = &self.variables.parameters;
        require(p.maxSolverStep >= 1e-7, || {
            format!(
                "maxSolverStep = {} s is invalid: it must be at least 1e-7 s",
                p.maxSolverStep
            )
        })?;
        let positive = [
            ("m_s", p.m_s, "kg"),
            ("m_u", p.m_u, "kg"),
            ("k_t", p.k_t, "N/m"),
            ("p_a", p.p_a, "Pa"),
            ("V_0", p.V_0, "m3"),
            ("A_0", p.A_0, "m2"),
            ("g", p.g, "m/s2"),
            ("maxSolverStep", p.maxSolverStep, "s"),
            ("n_min", p.n_min, "1/m"),
        ];
        for (name, value, unit) in positive {
            require(value.is_finite() && value > 0.0, || {
                format!("{name} = {value} {unit} is invalid: it must be finite and > 0")
            })?;
        }
        let non_negative = [
            ("c", p.c, "N.s/m"),
            ("c_t", p.c_t, "N.s/m"),
            ("alpha", p.alpha, "m2"),
            ("v", p.v, "m/s"),
            ("roadLength", p.roadLength, "m"),
            ("evaluationStart", p.evaluationStart, "s"),
        ];
        for (name, value, unit) in non_negative {
            require(value.is_finite() && value >= 0.0, || {
                format!("{name} = {value} {unit} is invalid: it must be finite and >= 0")
            })?;
        }
        require(p.beta.is_finite(), || {
            format!("beta = {} m is invalid: it must be finite", p.beta)
        })?;
        require((1.0..=1.4).contains(&p.n), || {
            format!(
                "n = {} is invalid: the polytropic exponent must lie in [1, 1.4]",
                p.n
            )
        })?;
        require(p.p_0.is_finite() && p.p_0 > -p.p_a, || {
            format!(
                "p_0 = {} Pa (gauge) is invalid: it must be finite and > -p_a = {} Pa",
                p.p_0, -p.p_a
            )
        })?;
        require(p.maxSolverStep <= 1e-3, || {
            format!(
                "maxSolverStep = {} s is invalid: the Wk weighting needs substeps of at most 1 ms",
                p.maxSolverStep
            )
        })?;
        require(p.n_max.is_finite() && p.n_max > p.n_min, || {
            format!(
                "n_max = {} 1/m is invalid: it must be finite and > n_min = {} 1/m",
                p.n_max, p.n_min
            )
        })?;
        require(p.roadHarmonics >= 1, || {
            format!(
                "roadHarmonics = {} is invalid: it must be >= 1",
                p.roadHarmonics
            )
        })?;
        if p.roadSource == RoadSource::Internal {
            let product = p.v * p.n_max * p.maxSolverStep;
            require(product <= MAX_EXCITATION_STEP_PRODUCT, || {
                format!(
                    "sample-rate limit: the road excites up to v n_max = {:.1} Hz, but maxSolverStep = {} s \
                     resolves the Wk weighting only up to {:.1} Hz (f h <= {MAX_EXCITATION_STEP_PRODUCT}); \
                     lower maxSolverStep, v or n_max",
                    p.v * p.n_max,
                    p.maxSolverStep,
                    MAX_EXCITATION_STEP_PRODUCT / p.maxSolverStep
                )
            })?;
        }
        if p.levelling {
            require(p.m_s * p.g / p.A_0 > -p.p_a, || {
                "levelling pressure must exceed -p_a".into()
            })?;
        }
        Ok(())
    }

    /// The road to generate: `roadLength`, or what `v` covers until the stop time.
    fn road_length(&self, road_length: f64, v: f64) -> f64 {
        if road_length > 0.0 {
            road_length
        } else {
            match self.stop_time {
                Some(stop) if stop > self.start_time => v * (stop - self.start_time),
                _ => DEFAULT_ROAD_LENGTH,
            }
        }
    }

    /// Builds the configuration from the parameters, computes the calculated parameters, puts
    /// the car at rest in static equilibrium on the road's initial elevation and computes the
    /// outputs there. Returns notes worth logging.
    #[allow(non_snake_case)]
    #[deny(unused_variables)]
    pub fn initialize(&mut self) -> Result<Vec<String>, ModelError> {
        self.config = None;
        self.validate()?;
        let mut notes = Vec::new();
        // Every parameter bound by name: a parameter added to the model description that the
        // model does not read is an unused variable, which fails the build.
        let Parameters {
            m_s,
            m_u,
            c,
            k_t,
            c_t,
            p_a,
            p_0,
            V_0,
            A_0,
            n,
            alpha,
            beta,
            g,
            airSpring,
            levelling,
            tyreLiftOff,
            roadSource,
            v,
            maxSolverStep,
            roadClass,
            roadSeed,
            n_min,
            n_max,
            roadHarmonics,
            roadLength,
            evaluationStart,
            evaluation,
        } = self.variables.parameters.clone();
        let p_static = if levelling { m_s * g / A_0 } else { p_0 };
        let static_load = (m_s + m_u) * g;
        let car = QuarterCar {
            m_s,
            m_u,
            c,
            air_spring: AirSpring {
                kind: match airSpring {
                    AirSpringModel::Nonlinear => AirSpringKind::Nonlinear,
                    AirSpringModel::Linear => AirSpringKind::Linear,
                },
                p_static,
                p_a,
                v_0: V_0,
                a_0: A_0,
                alpha,
                beta,
                n,
            },
            tyre: Tyre {
                k_t,
                c_t,
                static_load,
                lift_off: tyreLiftOff,
            },
        };
        let gd_n0 = road::class_gd_n0(roadClass as usize - 1);
        let road = match roadSource {
            RoadSource::Internal => {
                let spec = RoadSpec {
                    gd_n0,
                    n_min,
                    n_max,
                    harmonics: roadHarmonics as usize,
                    seed: u64::from(roadSeed as u32),
                    length: self.road_length(roadLength, v),
                };
                let profile = RoadProfile::generate(&spec)
                    .map_err(|e| ModelError::InvalidParameters(e.to_string()))?;
                notes.push(format!(
                    "road: class {}, {} harmonics, {} nodes at {:.4} m, length {:.0} m, {} bytes",
                    roadClass.name(),
                    profile.harmonics,
                    profile.nodes(),
                    profile.spacing(),
                    profile.length(),
                    profile.memory_bytes()
                ));
                if profile.truncated {
                    notes.push(format!(
                        "road: {:.0} m requested but the grid holds {:.0} m; the road repeats after that",
                        spec.length,
                        profile.length()
                    ));
                }
                RoadInput::Internal {
                    profile: Arc::new(profile),
                    speed: v,
                }
            }
            RoadSource::External => RoadInput::External,
        };
        let (f_body, f_wheel) = car.natural_frequencies();
        let calc = &mut self.variables.calculated;
        calc.p_static = p_static;
        calc.k_air0 = car.air_spring.design_height_stiffness();
        calc.f_body = f_body;
        calc.f_wheel = f_wheel;
        calc.F_s = static_load;
        calc.roadRmsTheory = road::band_variance(gd_n0, n_min, n_max).sqrt();
        calc.roadPeriod = match &road {
            RoadInput::Internal { profile, .. } => profile.length(),
            RoadInput::External => 0.0,
        };
        calc.roadMemoryBytes = match &road {
            RoadInput::Internal { profile, .. } => {
                i32::try_from(profile.memory_bytes()).unwrap_or(i32::MAX)
            }
            RoadInput::External => 0,
        };
        let config = Config {
            car,
            wk: WkFilter::iso2631_wk(),
            road,
            max_step: maxSolverStep,
            start_time: self.start_time,
            evaluation_start: self.start_time + evaluationStart,
            evaluate: evaluation,
        };
        let q0 = config
            .road_at(self.start_time, &self.external_road(self.start_time))
            .q;
        let mut y = State::zeros();
        y[Z_S] = q0;
        y[Z_U] = q0;
        self.sim = Simulation {
            time: self.start_time,
            y,
            window_time: 0.0,
            peak_a_w: 0.0,
            running: RunningRms::default(),
            cache: None,
        };
        self.update_outputs(&config, &self.external_road(self.start_time))?;
        self.config = Some(Arc::new(config));
        Ok(notes)
    }

    /// Advances by `h` seconds from the current time in RK4 substeps.
    pub fn do_step(&mut self, h: f64) -> Result<usize, ModelError> {
        self.do_step_to(self.sim.time + h)
    }

    /// Advances to `t_end` (the importer's communication point, so that its clock and ours do
    /// not drift apart by rounding). Returns the number of substeps taken.
    pub fn do_step_to(&mut self, t_end: f64) -> Result<usize, ModelError> {
        #[cfg(feature = "trivial-model")]
        {
            // Benchmark reference only (cargo feature `trivial-model`): one state, x' = -x,
            // solved exactly, through the same FMI layer, to measure the importer's own cost.
            self.sim.y[Z_S] *= (self.sim.time - t_end).exp();
            self.sim.time = t_end;
            self.variables.outputs.z_s = self.sim.y[Z_S];
            return Ok(1);
        }
        #[allow(unreachable_code)]
        let config = self.config.take().ok_or(ModelError::NotInitialized)?;
        let external = self.external_road(self.sim.time);
        let result = self
            .integrate(&config, t_end, &external)
            .and_then(|substeps| self.update_outputs(&config, &external).map(|()| substeps));
        if result.is_err() {
            // Outputs describe the last valid state.
            let _ = self.update_outputs(&config, &external);
        }
        // Input derivatives describe one step; the next one holds unless they are set again.
        self.input_derivatives = [[0.0; 2]; 2];
        self.config = Some(config);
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

    fn integrate(
        &mut self,
        cfg: &Config,
        t_end: f64,
        external: &ExternalRoad,
    ) -> Result<usize, ModelError> {
        let eps = 1e-12 * t_end.abs().max(1.0);
        let mut substeps = 0;
        while t_end - self.sim.time > eps {
            let t = self.sim.time;
            let in_window = t >= cfg.evaluation_start - eps;
            // Next boundary no substep may straddle: window start, then the MTVV bins.
            let boundary = if in_window {
                cfg.evaluation_start + (self.sim.running.completed_bins() + 1) as f64 * MTVV_BIN
            } else {
                cfg.evaluation_start
            };
            let mut step = cfg.max_step.min(t_end - t);
            let mut t_next = if step >= t_end - t - eps {
                t_end
            } else {
                t + step
            };
            let hits_boundary = boundary <= t_next + eps;
            if hits_boundary {
                // A boundary within rounding of the communication point is the point itself,
                // so the FMU's clock stays the importer's.
                t_next = if (t_end - boundary).abs() <= eps {
                    t_end
                } else {
                    boundary
                };
                step = t_next - t;
            }
            let y0 = self.sim.y;
            let discard = |e: AirSpringError| ModelError::Discard {
                message: e.to_string(),
                last_successful_time: t,
            };
            // The road once per distinct time: t, the midpoint (stages 2 and 3), t_next (stage 4
            // and the end).
            let road_start = cfg.road_at(t, external);
            let road_mid = cfg.road_at(t + step / 2.0, external);
            let road_end = cfg.road_at(t_next, external);
            let k1 = match &self.sim.cache {
                Some(c) if c.time == t && c.in_window == in_window && c.road == road_start => c.dy,
                _ => cfg.rhs(road_start, &y0, in_window).map_err(discard)?.0,
            };
            let (k2, _) = cfg
                .rhs(road_mid, &(y0 + k1 * (step / 2.0)), in_window)
                .map_err(discard)?;
            let (k3, _) = cfg
                .rhs(road_mid, &(y0 + k2 * (step / 2.0)), in_window)
                .map_err(discard)?;
            let (k4, _) = cfg
                .rhs(road_end, &(y0 + k3 * step), in_window)
                .map_err(discard)?;
            let y1 = y0 + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (step / 6.0);
            if !y1.iter().all(|v| v.is_finite()) {
                return Err(ModelError::Discard {
                    message: "the state became non-finite (the suspension left its physical range)"
                        .into(),
                    last_successful_time: t,
                });
            }
            // The new state must be inside the spring's domain too; its right-hand side is the
            // next substep's first stage.
            let in_window_next = t_next >= cfg.evaluation_start - eps;
            let (dy_end, now) = cfg.rhs(road_end, &y1, in_window_next).map_err(discard)?;
            self.sim.cache = Some(Evaluation {
                time: t_next,
                in_window: in_window_next,
                road: now.road,
                dy: dy_end,
                now,
            });
            self.sim.y = y1;
            self.sim.time = t_next;
            if in_window {
                self.sim.window_time += step;
                self.sim.running.accumulate(y1[INT_AW2] - y0[INT_AW2]);
                if hits_boundary {
                    self.sim.running.close_bin();
                }
                self.sim.peak_a_w = self.sim.peak_a_w.max(now.a_w.abs());
            }
            substeps += 1;
        }
        Ok(substeps)
    }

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

    // ---------------------------------------------------------------------------------------
    // Model Exchange: the importer integrates the same right-hand side (`Config::rhs`).
    // ---------------------------------------------------------------------------------------

    /// The continuous states, in the order of `model_description::STATES`.
    pub fn continuous_states(&self) -> &[f64] {
        self.sim.y.as_slice()
    }

    /// fmi2SetContinuousStates; `x.len()` must be `STATES`.
    pub fn set_continuous_states(&mut self, x: &[f64]) -> Result<(), ModelError> {
        if x.len() != STATES || !x.iter().all(|v| v.is_finite()) {
            return Err(ModelError::InvalidParameters(format!(
                "fmi2SetContinuousStates needs {STATES} finite states, got {} values",
                x.len()
            )));
        }
        self.sim.y.as_mut_slice().copy_from_slice(x);
        self.sim.cache = None;
        Ok(())
    }

    /// fmi2SetTime. In Model Exchange the evaluation window is the time since its start.
    pub fn set_time(&mut self, t: f64) -> Result<(), ModelError> {
        let cfg = self.config.as_ref().ok_or(ModelError::NotInitialized)?;
        if !t.is_finite() {
            return Err(ModelError::InvalidParameters(format!(
                "time {t} is not finite"
            )));
        }
        self.sim.time = t;
        self.sim.window_time = (t - cfg.evaluation_start).max(0.0);
        self.sim.cache = None;
        Ok(())
    }

    /// The start of the evaluation window, a time event in Model Exchange (the integrals'
    /// right-hand sides switch on there).
    pub fn next_time_event(&self) -> Option<f64> {
        let cfg = self.config.as_ref()?;
        (cfg.evaluate && self.sim.time < cfg.evaluation_start).then_some(cfg.evaluation_start)
    }

    fn evaluation_now(&self) -> Result<(State, Instant), ModelError> {
        let cfg = self.config.as_ref().ok_or(ModelError::NotInitialized)?;
        let t = self.sim.time;
        let road = cfg.road_at(t, &self.external_road(t));
        cfg.rhs(road, &self.sim.y, t >= cfg.evaluation_start)
            .map_err(|e| ModelError::Discard {
                message: e.to_string(),
                last_successful_time: t,
            })
    }

    /// fmi2GetDerivatives at the current time and states.
    pub fn derivatives(&self) -> Result<State, ModelError> {
        self.evaluation_now().map(|(dy, _)| dy)
    }

    /// Event indicators: the total tyre force F_s + F_t without the lift-off clamp (zero at
    /// lift-off and touch-down; constant when lift-off is off), and the air-bag volume V_e
    /// (zero at collapse, which is an error).
    pub fn event_indicators(&self) -> Result<[f64; 2], ModelError> {
        let cfg = self.config.as_ref().ok_or(ModelError::NotInitialized)?;
        let y = &self.sim.y;
        let t = self.sim.time;
        let road = cfg.road_at(t, &self.external_road(t));
        let tyre = &cfg.car.tyre;
        let total = if tyre.lift_off {
            tyre.static_load + tyre.k_t * (road.q - y[Z_U]) + tyre.c_t * (road.dq - y[VZ_U])
        } else {
            tyre.static_load
        };
        let spring = &cfg.car.air_spring;
        Ok([total, spring.v_0 + spring.alpha * (y[Z_S] - y[Z_U])])
    }

    /// Physical scales of the states: mm and cm/s for the mechanics, the filter states' response
    /// to 1 m/s2, the integrals over 100 s of typical values.
    pub fn nominals(&self) -> [f64; STATES] {
        let mut n = [1.0; STATES];
        n[Z_S] = 1e-3;
        n[Z_U] = 1e-3;
        n[VZ_S] = 1e-2;
        n[VZ_U] = 1e-2;
        for (i, section) in WkFilter::iso2631_wk().sections.iter().enumerate() {
            n[WK + 2 * i] = 1.0 / section.a0;
            n[WK + 2 * i + 1] = 1.0 / section.a0.sqrt();
        }
        n[INT_AW2] = 100.0;
        n[INT_FT2] = 2.5e9;
        n[INT_Z2] = 2.5e-3;
        n[INT_AW4] = 100.0;
        n[INT_OFF] = 1.0;
        n
    }

    /// Samples the peak |a_w| (fmi2CompletedIntegratorStep and events in Model Exchange).
    pub fn record_peak(&mut self) -> Result<(), ModelError> {
        let cfg = self.config.as_ref().ok_or(ModelError::NotInitialized)?;
        let in_window = self.sim.time >= cfg.evaluation_start;
        let (_, now) = self.evaluation_now()?;
        if in_window {
            self.sim.peak_a_w = self.sim.peak_a_w.max(now.a_w.abs());
        }
        Ok(())
    }

    /// Directional derivative (forward mode, analytic) at the current time and states:
    /// for a direction `d_states` in the states and `d_inputs` in (q_in, dq_in), the
    /// derivative of every state derivative and differentiable output, by value reference.
    /// `None` for a variable that is not differentiable (discrete, or not a function of the
    /// states and inputs: MTVV, crest factor, x, comfortLevel, contact).
    pub fn directional_derivative(
        &self,
        d_states: &State,
        d_inputs: [f64; 2],
    ) -> Result<impl Fn(u32) -> Option<f64> + use<>, ModelError> {
        let cfg = self.config.as_ref().ok_or(ModelError::NotInitialized)?;
        let (_, now) = self.evaluation_now()?;
        let y = self.sim.y;
        let d = *d_states;
        let car = &cfg.car;
        let (dq_road, ddq_road) = match cfg.road {
            RoadInput::External => (d_inputs[0], d_inputs[1]),
            RoadInput::Internal { .. } => (0.0, 0.0),
        };
        let z = y[Z_S] - y[Z_U];
        let dz = d[Z_S] - d[Z_U];
        let spring =
            car.air_spring
                .state_at(z, now.acc.pressure)
                .map_err(|e| ModelError::Discard {
                    message: e.to_string(),
                    last_successful_time: self.sim.time,
                })?;
        let d_spring = -spring.stiffness * dz;
        let d_suspension = d_spring - car.c * (d[VZ_S] - d[VZ_U]);
        let contact = if now.acc.tyre.contact { 1.0 } else { 0.0 };
        let d_tyre =
            contact * (car.tyre.k_t * (dq_road - d[Z_U]) + car.tyre.c_t * (ddq_road - d[VZ_U]));
        let d_a_s = d_suspension / car.m_s;
        let d_a_u = (d_tyre - d_suspension) / car.m_u;
        let mut d_dy = State::zeros();
        d_dy[Z_S] = d[VZ_S];
        d_dy[VZ_S] = d_a_s;
        d_dy[Z_U] = d[VZ_U];
        d_dy[VZ_U] = d_a_u;
        let mut d_a_w = 0.0;
        let in_window = self.sim.time >= cfg.evaluation_start;
        if cfg.evaluate {
            // The filter is linear in its states and input: its directional derivative is the
            // filter applied to the direction.
            let mut d_filter = [0.0; WK_STATES];
            d_filter.copy_from_slice(&d.as_slice()[WK..WK + WK_STATES]);
            let mut dd_filter = [0.0; WK_STATES];
            d_a_w = cfg.wk.derivative(&d_filter, d_a_s, &mut dd_filter);
            d_dy.as_mut_slice()[WK..WK + WK_STATES].copy_from_slice(&dd_filter);
            if in_window {
                let (a_w, f_t) = (now.a_w, now.acc.tyre.dynamic);
                d_dy[INT_AW2] = 2.0 * a_w * d_a_w;
                d_dy[INT_FT2] = 2.0 * f_t * d_tyre;
                d_dy[INT_Z2] = 2.0 * z * dz;
                d_dy[INT_AW4] = 4.0 * a_w * a_w * a_w * d_a_w;
            }
        }
        // Outputs.
        let a = &car.air_spring;
        let (d_pressure, d_stiffness) = match a.kind {
            AirSpringKind::Nonlinear => {
                let dp = -a.n * spring.pressure * a.alpha / spring.volume * dz;
                let dk = a.n
                    * a.alpha
                    * (dp * spring.area / spring.volume
                        - spring.pressure * a.beta * dz / spring.volume
                        - spring.pressure * spring.area * a.alpha * dz
                            / (spring.volume * spring.volume))
                    + a.beta * dp;
                (dp, dk)
            }
            AirSpringKind::Linear => (
                -a.static_absolute_pressure() * a.n * a.alpha / a.v_0 * dz,
                0.0,
            ),
        };
        let t_w = self.sim.window_time;
        let rms = |value: f64, integral_dir: f64| {
            if value > 0.0 && t_w > 0.0 {
                integral_dir / (2.0 * t_w * value)
            } else {
                0.0
            }
        };
        let o = &self.variables.outputs;
        let (a_wb, f_t_rms, z_rms, vdv) = (o.a_wb, o.F_t_rms, o.z_susp_rms, o.VDV);
        let static_load = car.tyre.static_load;
        let d_f_t_rms = rms(f_t_rms, d[INT_FT2]);
        let d_vdv = if vdv > 0.0 {
            d[INT_AW4] / (4.0 * vdv * vdv * vdv)
        } else {
            0.0
        };
        let d_off = if t_w > 0.0 { d[INT_OFF] / t_w } else { 0.0 };
        let (d_a_wb, d_z_rms) = (rms(a_wb, d[INT_AW2]), rms(z_rms, d[INT_Z2]));
        let d_volume = a.alpha * dz;
        let state_vr: Vec<(u32, u32)> = crate::model_description::STATES.to_vec();
        Ok(move |r: u32| -> Option<f64> {
            // A state derivative (including vz_s, vz_u, a_s, a_u, which are also outputs).
            if let Some(i) = state_vr.iter().position(|&(_, der)| der == r) {
                return d_dy.get(i).copied();
            }
            // A state that is not a derivative: its direction.
            if let Some(i) = state_vr.iter().position(|&(state, _)| state == r) {
                return d.get(i).copied();
            }
            Some(match r {
                vr::z_susp => dz,
                vr::V_e => d_volume,
                vr::p_e => d_pressure,
                vr::k_air => d_stiffness,
                vr::F_air => d_spring,
                vr::F_t => d_tyre,
                vr::q => dq_road,
                vr::dq => ddq_road,
                vr::a_w => d_a_w,
                vr::a_wb => d_a_wb,
                vr::F_t_rms => d_f_t_rms,
                vr::DLC => d_f_t_rms / static_load,
                vr::z_susp_rms => d_z_rms,
                vr::VDV => d_vdv,
                vr::liftOffFraction => d_off,
                _ => return None,
            })
        })
    }

    /// Recomputes the outputs at the current state, e.g. after inputs changed at a
    /// communication point (F_t, a_u, q, dq depend on q_in and dq_in directly).
    pub fn refresh_outputs(&mut self) -> Result<(), ModelError> {
        let config = self.config.take().ok_or(ModelError::NotInitialized)?;
        let result = self.update_outputs(&config, &self.external_road(self.sim.time));
        self.config = Some(config);
        result
    }

    #[allow(non_snake_case)]
    fn update_outputs(&mut self, cfg: &Config, external: &ExternalRoad) -> Result<(), ModelError> {
        let sim = &self.sim;
        let in_window = sim.time >= cfg.evaluation_start;
        let discard = |e: AirSpringError| ModelError::Discard {
            message: e.to_string(),
            last_successful_time: sim.time,
        };
        let road = cfg.road_at(sim.time, external);
        let now = match &sim.cache {
            Some(c) if c.time == sim.time && c.road == road => c.now,
            _ => cfg.rhs(road, &sim.y, in_window).map_err(discard)?.1,
        };
        let y = &sim.y;
        let spring = cfg
            .car
            .air_spring
            .state_at(y[Z_S] - y[Z_U], now.acc.pressure)
            .map_err(discard)?;
        let t_w = sim.window_time;
        let mean = |integral: f64| {
            if t_w > 0.0 {
                integral.max(0.0) / t_w
            } else {
                0.0
            }
        };
        let a_wb = mean(y[INT_AW2]).sqrt();
        let F_t_rms = mean(y[INT_FT2]).sqrt();
        // One struct literal: an output added to the model description that is not computed
        // here fails the build.
        self.variables.outputs = Outputs {
            z_s: y[Z_S],
            z_u: y[Z_U],
            vz_s: y[VZ_S],
            vz_u: y[VZ_U],
            a_s: now.acc.a_s,
            a_u: now.acc.a_u,
            z_susp: y[Z_S] - y[Z_U],
            V_e: spring.volume,
            p_e: spring.pressure,
            k_air: spring.stiffness,
            F_air: spring.force,
            F_t: now.acc.tyre.dynamic,
            contact: now.acc.tyre.contact,
            q: now.road.q,
            dq: now.road.dq,
            x: match &cfg.road {
                RoadInput::Internal { speed, .. } => speed * (sim.time - cfg.start_time),
                RoadInput::External => self.variables.parameters.v * (sim.time - cfg.start_time),
            },
            a_w: now.a_w,
            a_wb,
            DLC: F_t_rms / cfg.car.tyre.static_load,
            F_t_rms,
            comfortLevel: comfort::comfort_level(a_wb),
            VDV: y[INT_AW4].max(0.0).powf(0.25),
            MTVV: sim.running.maximum,
            crestFactor: if a_wb > 0.0 { sim.peak_a_w / a_wb } else { 0.0 },
            z_susp_rms: mean(y[INT_Z2]).sqrt(),
            liftOffFraction: mean(y[INT_OFF]),
            evaluationTime: t_w,
        };
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(model: &mut Model, duration: f64, comm: f64) {
        let steps = (duration / comm).round() as usize;
        for _ in 0..steps {
            model.do_step(comm).unwrap();
        }
    }

    #[test]
    fn model_exchange_state_order_is_the_solver_order() {
        let expected = [
            vr::z_s,
            vr::vz_s,
            vr::z_u,
            vr::vz_u,
            vr::wk_x1,
            vr::wk_x2,
            vr::wk_x3,
            vr::wk_x4,
            vr::wk_x5,
            vr::wk_x6,
            vr::wk_x7,
            vr::wk_x8,
            vr::int_aw2,
            vr::int_Ft2,
            vr::int_z2,
            vr::int_aw4,
            vr::int_off,
        ];
        let states: Vec<u32> = crate::model_description::STATES
            .iter()
            .map(|s| s.0)
            .collect();
        assert_eq!(states, expected);
        assert_eq!(states.len(), STATES);
    }

    #[test]
    fn static_equilibrium_stays_put() {
        let mut m = Model::new();
        m.variables.parameters.roadSource = RoadSource::External;
        m.setup_experiment(0.0, Some(5.0));
        m.initialize().unwrap();
        run(&mut m, 5.0, 0.01);
        let o = &m.variables.outputs;
        assert_eq!((o.z_s, o.z_u, o.a_s, o.F_t), (0.0, 0.0, 0.0, 0.0));
    }

    #[test]
    fn window_and_bins_are_exact() {
        let mut m = Model::new();
        m.variables.parameters.evaluationStart = 0.0123;
        m.setup_experiment(0.0, Some(3.0));
        m.initialize().unwrap();
        // An odd communication step that is no multiple of the substep or bin.
        run(&mut m, 3.0 - 0.0007, 0.0037);
        let o = &m.variables.outputs;
        assert!((o.evaluationTime - (m.time() - 0.0123)).abs() < 1e-9);
        assert!(o.MTVV > 0.0 && o.a_wb > 0.0);
    }

    #[test]
    fn collapse_is_a_discard_with_the_time_reached() {
        let mut m = Model::new();
        let p = &mut m.variables.parameters;
        p.roadSource = RoadSource::External;
        p.tyreLiftOff = false;
        // The linear spring has no gas-law stiffening, so a large bump can collapse the bag.
        p.airSpring = AirSpringModel::Linear;
        m.setup_experiment(0.0, None);
        m.initialize().unwrap();
        // A road step of 1 m upward pushes the axle far into the bag (V_0 / alpha = 0.37 m).
        m.variables.inputs.q_in = 1.0;
        let mut outcome = Ok(0);
        for _ in 0..200 {
            outcome = m.do_step(0.01);
            if outcome.is_err() {
                break;
            }
        }
        match outcome {
            Err(ModelError::Discard {
                message,
                last_successful_time,
            }) => {
                assert!(message.contains("V_e"), "{message}");
                assert!(last_successful_time > 0.0 && last_successful_time == m.time());
                assert!(m.variables.outputs.V_e > 0.0);
            }
            other => panic!("expected a discard, got {other:?}"),
        }
    }

    #[test]
    fn invalid_parameters_are_named() {
        let mut m = Model::new();
        m.variables.parameters.m_s = -1.0;
        let e = m.initialize().unwrap_err().to_string();
        assert!(e.contains("m_s") && e.contains("> 0"), "{e}");
        let mut m = Model::new();
        m.variables.parameters.v = 40.0;
        let e = m.initialize().unwrap_err().to_string();
        assert!(e.contains("sample-rate limit"), "{e}");
    }

    mod properties {
        use super::*;
        use crate::model_description::RoadClass;
        use proptest::prelude::*;

        fn road_class(i: u8) -> RoadClass {
            RoadClass::from_i32(i32::from(i)).unwrap_or(RoadClass::B)
        }

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(48))]

            /// Any valid parameter set gives finite outputs, or a Discard that leaves finite
            /// outputs behind; never a NaN.
            #[test]
            fn outputs_are_finite_for_any_valid_parameters(
                m_s in 50.0..50_000.0f64, m_u in 10.0..5_000.0f64, c in 0.0..2e5f64,
                k_t in 1e4..1e7f64, c_t in 0.0..2e4f64, p_0 in -5e4..8e6f64, v_0 in 0.002..0.2f64,
                a_0 in 0.005..0.5f64, n in 1.0..1.4f64, beta in -0.1..0.1f64, v in 0.0..30.0f64,
                class in 1u8..=8, lift_off in any::<bool>(), levelling in any::<bool>(), linear in any::<bool>(),
                seed in any::<i32>(),
            ) {
                let mut m = Model::new();
                let p = &mut m.variables.parameters;
                (p.m_s, p.m_u, p.c, p.k_t, p.c_t, p.p_0, p.V_0, p.A_0, p.alpha, p.n, p.beta, p.v) =
                    (m_s, m_u, c, k_t, c_t, p_0, v_0, a_0, a_0, n, beta, v);
                p.roadClass = road_class(class);
                p.tyreLiftOff = lift_off;
                p.levelling = levelling;
                p.airSpring = if linear { AirSpringModel::Linear } else { AirSpringModel::Nonlinear };
                p.roadSeed = seed;
                p.roadHarmonics = 200;
                p.evaluationStart = 0.2;
                m.setup_experiment(0.0, Some(1.0));
                m.initialize().unwrap();
                let mut result = Ok(0);
                for _ in 0..20 {
                    result = m.do_step(0.05);
                    if result.is_err() {
                        break;
                    }
                }
                prop_assert!(matches!(result, Ok(_) | Err(ModelError::Discard { .. })), "{result:?}");
                for info in VARIABLES.iter().filter(|i| i.base_type == BaseType::Real) {
                    let value = m.variables.get_real(info.value_reference).unwrap();
                    prop_assert!(value.is_finite(), "{} = {value}", info.name);
                }
            }
        }
    }
}
