//! The configuration: what is fixed at initialization, built from the parameters after they
//! are validated, and the calculated parameters that come with it.

use std::sync::Arc;

use crate::comfort::{MTVV_BIN, WkFilter};
use crate::model_description::{
    AirSpringModel, BodySource, CalculatedParameters, Parameters, RoadSource,
};
use crate::physics::{AirSpring, AirSpringKind, QuarterCar, Tyre};
use crate::road::{self, RoadProfile, RoadSpec};

use super::ModelError;
use super::rhs::ExternalInputs;
use super::solver::Simulation;
use super::state::{INT_OFF, State, VZ_S, VZ_U, Z_S, Z_U};

/// Least compression travel V_0 / alpha of the air bag, m (see `validate`).
const MIN_BAG_TRAVEL: f64 = 0.01;
/// Largest allowed `maxSolverStep` times the highest excitation frequency `v n_max`: the RK4
/// Wk filter keeps Table 3 within 1 % for f h <= 0.1 (see `comfort` tests), so the road's
/// content must stay inside that range.
pub const MAX_EXCITATION_STEP_PRODUCT: f64 = 0.1;
/// Road length when no stop time is known and `roadLength` = 0, m.
pub const DEFAULT_ROAD_LENGTH: f64 = 10_000.0;
/// Largest substep times the modulus of the car's fastest mode (eigenvalue of eqs. 1-2
/// linearised at design height, in contact and in the air) for which RK4 stays converged: at
/// this product RK4's error per step on the mode, |z|^5/120, is 6e-7 of its amplitude, and the
/// sampled grid over the declared parameter box (`model::tests::converged`) stays within 0.1 %
/// of the solution at a quarter of the substep.
pub const MODE_STEP_PRODUCT: f64 = 0.15;
/// Largest substep times the modulus of the Wk filter's fastest pole (the 100 Hz band limit,
/// 628 1/s): well inside RK4's stability region (|z| < 2.8 on both axes). The filter's accuracy
/// at the road's frequencies is the sample-rate limit's business; with maxSolverStep <= 1 ms
/// this bound (1.6 ms) never binds, it is kept so that the choice names every mode.
pub const WK_STEP_PRODUCT: f64 = 1.0;
/// How much the nonlinear air spring may stiffen over k_air0 (at a compression to about 56 %
/// of V_0 with n = 1.4) before its modes outgrow the substep: the substep is chosen for the car
/// with this stiffness, and a step whose spring stiffens further is discarded with the reason.
pub const STIFFENING_HEADROOM: f64 = 4.0;
/// During a run the spring may stiffen until h |lambda| reaches this multiple of the
/// product the substep was chosen for (0.3 for well damped modes: RK4's error per step on
/// the mode stays below 2e-5 over the brief excursions near collapse); beyond it the step is
/// discarded.
pub const RUNTIME_STEP_PRODUCT_FACTOR: f64 = 2.0;
/// Smallest damping ratio of the car's modes in contact for which lift-off is allowed at all: a
/// lighter damped wheel bounces on the road almost elastically, and such bouncing is chaotic
/// (a_wb 30 % apart between the substep and a quarter of it for k_t = 1e10 N/m), so no fixed
/// step gives a converged number. This is the floor for any road; on the internal road the
/// bouncing-wheel check ([`check_bouncing`]) runs the experiment and refuses chaotic motion at
/// higher damping too (class D, k_t = 1e8 N/m: zeta = 0.035).
pub const MIN_LIFT_OFF_DAMPING: f64 = 0.01;
/// Longest stretch of the experiment the bouncing-wheel check runs (see [`check_bouncing`]), s:
/// the whole experiment when it is shorter.
pub const PILOT_DURATION: f64 = 10.0;
/// Most substeps the bouncing-wheel check spends on its coarsest run: the check is shortened
/// below [`PILOT_DURATION`] for small substeps (each halving doubles the work; at most
/// [`PILOT_HALVINGS`] of them, so the whole check stays below 8e6 substeps, about a second).
pub const PILOT_SUBSTEPS: f64 = 2.5e5;
/// Least share of the static wheel load the tyre must keep on the road at the end of every
/// substep of the bouncing-wheel check's stretch, run by the FMU's own solver, for the check to
/// stop there ([`keeps_the_road`]): then RK4's run (which samples the substeps' midpoints too)
/// cannot see the wheel leave the road either. Within one substep the load moves by
/// (k_t |dq - vz_u| + c_t |d2q - a_u|) h, about 1 % of it per millisecond even at 1 m/s of tyre
/// deflection rate on class E: a tenth of this margin.
pub const PILOT_CLEARANCE: f64 = 0.1;
/// Most halvings of the substep the bouncing-wheel check tries before it refuses.
pub const PILOT_HALVINGS: u32 = 4;
/// Largest difference between the motion at a substep and at half of it, relative to each
/// signal's r.m.s. over the check (z_s, vz_s, z_u, vz_u, a_s and the tyre force, sampled every
/// 10 ms), for which the substep is taken as converged. RK4 converges with h^4, so the
/// coarser run is then within 16/15 of this of the converged motion; a quarter of the 0.1 %
/// the FMU promises leaves room for the statistics, which weight the peaks.
pub const PILOT_TOLERANCE: f64 = 2.5e-4;
/// Least factor by which the difference must fall per halving of the substep for the motion to
/// count as converging (RK4 gives 16; a bouncing wheel whose motion is chaotic gives about 1 to
/// 2, because every impact amplifies the difference); two slower halvings in a row are chaos.
pub const PILOT_CONVERGENCE_FACTOR: f64 = 4.0;
/// Smallest substep the FMU takes, s: at most 1e6 RK4 substeps per simulated second (about
/// half a second of CPU). A configuration that needs less is refused at initialization.
pub const MIN_SUBSTEP: f64 = 1e-6;
/// Most substeps one fmi2DoStep may take (about 5 s of CPU): a longer communication step is
/// refused before any work, so no call runs for ever.
pub const MAX_SUBSTEPS_PER_CALL: f64 = 1e7;
/// The communication-point tolerance as a fraction of the substep: fmi2DoStep's
/// currentCommunicationPoint must match the FMU's time to within this much of a substep, and
/// the clock (a double at the experiment's times) must resolve a quarter of that.
pub const COMMUNICATION_TOLERANCE_FRACTION: f64 = 1e-2;
/// How far, as a fraction of the substep, a boundary of the evaluation window or of an MTVV bin
/// may move to the end of a substep instead of cutting a sliver off it: the communication-point
/// tolerance (10 us at 1 ms), the slack the FMU already gives the importer's clock. An importer
/// that steps with `t += h` drifts from the exact multiples of its step by rounding: 5e-9 s
/// after 500,000 steps of 1 ms, 1.5e-7 s after 3 million, about 1e-6 s after 10 million. With a
/// snap of 1e-6 of the substep every bin boundary then cut two short RK4 substeps out of each
/// 10 ms (issue 15: doStep 40 % slower after 500 s). A bin moved by 10 us is 1e-3 of its length
/// and the 1 s MTVV window 2e-5 at most (MTVV's own resolution is the 10 ms bin); the window's
/// start moved by 10 us changes a_wb by 10 us over the window's length. With exact
/// communication points nothing moves.
pub const BOUNDARY_SNAP_FRACTION: f64 = COMMUNICATION_TOLERANCE_FRACTION;

/// Spacing of doubles at `x`: the resolution of a clock that reads `x`.
pub fn ulp(x: f64) -> f64 {
    let a = x.abs();
    if a.is_finite() {
        f64::from_bits(a.to_bits() + 1) - a
    } else {
        f64::INFINITY
    }
}

#[derive(Clone, Debug)]
pub(super) enum RoadInput {
    Internal {
        profile: Arc<RoadProfile>,
        speed: f64,
        /// Where the tyre stands on the road at the start, m (x_0): the road is sampled at
        /// x_0 + v t, on a grid that does not depend on x_0.
        start: f64,
    },
    External,
}

/// Everything fixed at initialization.
#[derive(Clone, Debug)]
pub(super) struct Config {
    pub car: QuarterCar,
    pub wk: WkFilter,
    pub road: RoadInput,
    /// Whether the FMU integrates the sprung mass (Internal) or takes the body's motion from
    /// the inputs z_body, vz_body (External: a corner module).
    pub body: BodySource,
    #[cfg_attr(feature = "trivial-model", allow(dead_code))]
    /// The RK4 substep, s: maxSolverStep, or less where the car's fastest mode needs it.
    pub substep: f64,
    /// Time between the internal road's grid nodes under the tyre, s, when the car's fastest
    /// mode is faster than one radian per node (then substeps end at the nodes, see the solver);
    /// `None` otherwise and for the external road.
    pub road_node_interval: Option<f64>,
    /// Time from the start to the first road node the tyre reaches, s, in [0, interval): 0
    /// for x_0 = 0 (the nodes pass at multiples of the interval), else the offset of
    /// x_0 + v t (see [`Config::next_road_node`]). Fixed here, so the hot loop has no modulo.
    pub road_node_phase: f64,
    /// Air-spring stiffness up to which `substep` resolves the car's modes (the product with
    /// the fastest mode stays <= MODE_STEP_PRODUCT), N/m; the solver discards a step whose
    /// spring stiffens beyond it. Infinite for the linear spring.
    pub k_air_limit: f64,
    /// Start of the evaluation window, s since the experiment's start (everything in the
    /// configuration runs in time since the start; the model keeps the absolute start).
    pub evaluation_start: f64,
    /// Wk filter and statistics on (parameter `evaluation`).
    pub evaluate: bool,
    /// The exponential integrator's matrices for regular substeps (see `exponential`); `None`
    /// for the corner module (bodySource = External) and where they do not exist in double
    /// precision (the solver then takes RK4 substeps).
    pub propagator: Option<super::exponential::Propagator>,
}

/// What initialization builds from the parameters.
pub(super) struct Built {
    pub config: Config,
    pub calculated: CalculatedParameters,
    /// Notes worth logging (road grid, truncation).
    pub notes: Vec<String>,
}

fn require(ok: bool, message: impl FnOnce() -> String) -> Result<(), ModelError> {
    if ok {
        Ok(())
    } else {
        Err(ModelError::InvalidParameters(message()))
    }
}

/// Checks every parameter against its range in the model source (the generated
/// `Parameters::check_ranges`), then the rules that span several parameters; the message names
/// the variable, its value and what is allowed.
pub(super) fn validate(p: &Parameters) -> Result<(), ModelError> {
    p.check_ranges().map_err(ModelError::InvalidParameters)?;
    require(p.p_0 > -p.p_a, || {
        format!(
            "p_0 = {} Pa (gauge) is invalid: it must be > -p_a = {} Pa",
            p.p_0, -p.p_a
        )
    })?;
    require(p.n_max > p.n_min, || {
        format!(
            "n_max = {} 1/m is invalid: it must be > n_min = {} 1/m",
            p.n_max, p.n_min
        )
    })?;
    // V_e = V_0 + alpha z (eq. 9 with the physical sign) empties the bag after V_0 / alpha of
    // compression. A bag with less than 1 cm of travel is no air spring, and there the substep
    // rule no longer resolves the spring's stiffening (the box tests in model::tests stop there).
    if p.alpha > 0.0 {
        let travel = p.V_0 / p.alpha;
        require(travel >= MIN_BAG_TRAVEL, || {
            format!(
                "V_0 / alpha = {travel:.3e} m is the compression that empties the air bag \
                 (V_0 = {} m3, alpha = {} m2); it must be at least {MIN_BAG_TRAVEL} m: \
                 raise V_0 or lower alpha",
                p.V_0, p.alpha
            )
        })?;
    }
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

/// Length of the internal road: `roadLength`, or what the experiment drives at `v`, or the
/// default.
fn road_length(road_length: f64, v: f64, start_time: f64, stop_time: Option<f64>) -> f64 {
    if road_length > 0.0 {
        road_length
    } else {
        match stop_time {
            Some(stop) if stop > start_time => v * (stop - start_time),
            _ => DEFAULT_ROAD_LENGTH,
        }
    }
}

impl Config {
    /// Validates the parameters and builds the configuration for an experiment starting at
    /// `start_time`.
    #[allow(non_snake_case)]
    #[deny(unused_variables)]
    pub fn build(
        p: &Parameters,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<Built, ModelError> {
        validate(p)?;
        // Every parameter bound by name, no `..`: a parameter added to the model description
        // that the model does not read is an unused variable, which fails the build.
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
            bodySource,
            x_0,
        } = p.clone();
        let mut notes = Vec::new();
        // The car of eqs. 1-12 with the static pressure in use (levelling or p_0).
        let car = QuarterCar {
            m_s,
            m_u,
            c,
            air_spring: AirSpring {
                kind: match airSpring {
                    AirSpringModel::Nonlinear => AirSpringKind::Nonlinear,
                    AirSpringModel::Linear => AirSpringKind::Linear,
                },
                p_static: if levelling { m_s * g / A_0 } else { p_0 },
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
                static_load: (m_s + m_u) * g,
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
                    length: road_length(roadLength, v, start_time, stop_time),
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
                    start: x_0,
                }
            }
            RoadSource::External => RoadInput::External,
        };
        let wk = WkFilter::iso2631_wk();
        let choice = choose_substep(&car, &wk, maxSolverStep, evaluation)?;
        notes.push(choice.note.clone());
        let road_node_interval = match &road {
            RoadInput::Internal { profile, speed, .. } if *speed > 0.0 => {
                let interval = profile.spacing() / speed;
                (choice.rate_car * interval > 1.0).then_some(interval)
            }
            _ => None,
        };
        // The tyre is at x_0 + v t, so the nodes pass at t = (k dx - x_0) / v.
        let road_node_phase = match (&road, road_node_interval) {
            (RoadInput::Internal { speed, start, .. }, Some(interval)) if *start != 0.0 => {
                let phase = interval - (start / (interval * speed)).rem_euclid(1.0) * interval;
                if phase >= interval { 0.0 } else { phase }
            }
            _ => 0.0,
        };
        if let Some(interval) = road_node_interval {
            notes.push(format!(
                "solver: the car's fastest mode ({:.4e} 1/s) is faster than the road's nodes pass \
                 (every {interval:.4e} s): substeps also end at the nodes",
                choice.rate_car
            ));
        }
        let (f_body, f_wheel) = car.natural_frequencies();
        let calculated = CalculatedParameters {
            p_static: car.air_spring.p_static,
            k_air0: car.air_spring.design_height_stiffness(),
            f_body,
            f_wheel,
            F_s: car.tyre.static_load,
            roadRmsTheory: road::band_variance(gd_n0, n_min, n_max).sqrt(),
            roadPeriod: match &road {
                RoadInput::Internal { profile, .. } => profile.length(),
                RoadInput::External => 0.0,
            },
            roadMemoryBytes: match &road {
                RoadInput::Internal { profile, .. } => {
                    i32::try_from(profile.memory_bytes()).unwrap_or(i32::MAX)
                }
                RoadInput::External => 0,
            },
        };
        let propagator = (bodySource == BodySource::Internal)
            .then(|| super::exponential::Propagator::new(&car, &wk, evaluation, choice.substep))
            .filter(|p| p.is_usable());
        let mut config = Config {
            propagator,
            car,
            wk,
            road,
            body: bodySource,
            substep: choice.substep,
            k_air_limit: choice.k_air_limit,
            road_node_interval,
            road_node_phase,
            evaluation_start: evaluationStart,
            evaluate: evaluation,
        };
        if let Some(note) = check_bouncing(&mut config, stop_time.map(|stop| stop - start_time))? {
            notes.push(note);
        }
        check_clock(&config, start_time, "startTime")
            .and_then(|()| stop_time.map_or(Ok(()), |t| check_clock(&config, t, "stopTime")))
            .map_err(ModelError::InvalidParameters)?;
        let values = [
            ("p_static", calculated.p_static),
            ("k_air0", calculated.k_air0),
            ("f_body", calculated.f_body),
            ("f_wheel", calculated.f_wheel),
            ("F_s", calculated.F_s),
            ("roadRmsTheory", calculated.roadRmsTheory),
            ("roadPeriod", calculated.roadPeriod),
        ];
        for (name, value) in values {
            require(value.is_finite(), || {
                format!(
                    "the parameters give {name} = {value}, which is not finite: they are too large \
                     for double precision together"
                )
            })?;
        }
        Ok(Built {
            config,
            calculated,
            notes,
        })
    }
}

/// The substep and why.
struct SubstepChoice {
    substep: f64,
    rate_car: f64,
    k_air_limit: f64,
    note: String,
}

/// Chooses the RK4 substep from the fastest mode of the model (issue 13): the eigenvalues of
/// eqs. 1-2 linearised at design height with the tyre in contact and with the wheel in the air,
/// and the poles of the Wk filter. Refuses an unstable static equilibrium, and a configuration
/// whose modes need substeps below [`MIN_SUBSTEP`].
fn choose_substep(
    car: &QuarterCar,
    wk: &WkFilter,
    max_step: f64,
    evaluate: bool,
) -> Result<SubstepChoice, ModelError> {
    let k_air0 = car.air_spring.design_height_stiffness();
    require(k_air0.is_finite() && k_air0 > 0.0, || {
        format!(
            "unstable static equilibrium: the air spring's stiffness at design height k_air0 = \
             n (p_static + p_a) alpha A_0 / V_0 + p_static beta = {k_air0:.6e} N/m must be > 0 \
             (p_static = {} Pa, alpha = {} m2, beta = {} m); a negative beta makes the force \
             fall on compression",
            car.air_spring.p_static, car.air_spring.alpha, car.air_spring.beta
        )
    })?;
    require(
        car.modes(k_air0, true)
            .iter()
            .chain(car.modes(k_air0, false).iter())
            .all(|l| l.re.is_finite() && l.im.is_finite()),
        || {
            format!(
                "the linearised car's modes cannot be computed ({}): the parameters are too extreme together",
                format_args!(
                    "m_s = {} kg, m_u = {} kg, c = {} N.s/m, k_air0 = {k_air0:e} N/m, k_t = {} N/m, c_t = {} N.s/m",
                    car.m_s, car.m_u, car.c, car.tyre.k_t, car.tyre.c_t
                )
            )
        },
    )?;
    let growing = car
        .modes(k_air0, true)
        .into_iter()
        .find(|l| l.re > 1e-9 * l.norm() || l.re.is_nan());
    if let Some(l) = growing {
        return Err(ModelError::InvalidParameters(format!(
            "unstable static equilibrium: the linearised car has a mode {l:.4e} 1/s that grows"
        )));
    }
    let k_design = match car.air_spring.kind {
        AirSpringKind::Linear => k_air0,
        AirSpringKind::Nonlinear => STIFFENING_HEADROOM * k_air0,
    };
    if car.tyre.lift_off {
        let zeta = car
            .modes(k_air0, true)
            .iter()
            .map(|l| -l.re / l.norm())
            .fold(f64::INFINITY, f64::min);
        require(zeta >= MIN_LIFT_OFF_DAMPING, || {
            format!(
                "tyreLiftOff with a lightly damped wheel: the car's least damped mode in contact has a \
                 damping ratio {zeta:.2e} < {MIN_LIFT_OFF_DAMPING} (k_t = {} N/m, c_t = {} N.s/m, \
                 c = {} N.s/m, m_u = {} kg); its bouncing on the road would be chaotic and no step \
                 converges: raise c_t or c, lower k_t, or set tyreLiftOff = false",
                car.tyre.k_t, car.tyre.c_t, car.c, car.m_u
            )
        })?;
    }
    let rate_car = car.fastest_rate(k_design);
    let rate_wk = if evaluate { wk.fastest_rate() } else { 0.0 };
    let h_car = car
        .all_modes(k_design)
        .map(|l| mode_step_product(l) / l.norm())
        .fold(f64::INFINITY, f64::min);
    let h_wk = WK_STEP_PRODUCT / rate_wk;
    let substep = max_step.min(h_car).min(h_wk);
    let needed_by = if substep == max_step {
        "maxSolverStep"
    } else if substep == h_car {
        "the car's fastest mode"
    } else {
        "the Wk filter's fastest pole"
    };
    let car_description = || {
        format!(
            "m_s = {} kg, m_u = {} kg, c = {} N.s/m, k_air0 = {k_air0:.4e} N/m, k_t = {} N/m, c_t = {} N.s/m",
            car.m_s, car.m_u, car.c, car.tyre.k_t, car.tyre.c_t
        )
    };
    require(substep.is_finite() && substep >= MIN_SUBSTEP, || {
        format!(
            "stiff parameters: the fastest mode of the linearised car is |lambda| = {rate_car:.4e} 1/s \
             ({}, modes taken with the spring up to k_air = {k_design:.4e} N/m, in contact and in the air), so RK4 would need substeps h <= {h_car:.3e} s to stay converged (h |lambda| <= \
             {MODE_STEP_PRODUCT}, less for lightly damped modes); the FMU takes no substep below {MIN_SUBSTEP:e} s (at most {:.0e} \
             substeps per simulated second)",
            car_description(),
            1.0 / MIN_SUBSTEP
        )
    })?;
    let k_air_limit = match car.air_spring.kind {
        AirSpringKind::Linear => f64::INFINITY,
        AirSpringKind::Nonlinear => stiffness_limit(car, k_design, substep),
    };
    let note = format!(
        "solver: RK4 substep h = {substep:.6e} s, set by {needed_by} (maxSolverStep = {max_step:e} s; \
         fastest mode of the car |lambda| = {rate_car:.4e} 1/s at k_air = {k_design:.4e} N/m, \
         h |lambda| = {:.3}; \
         Wk filter {rate_wk:.4e} 1/s); the air spring may stiffen to k_air = {k_air_limit:.4e} N/m \
         before the substep no longer resolves it",
        substep * rate_car
    );
    Ok(SubstepChoice {
        substep,
        rate_car,
        k_air_limit,
        note,
    })
}

/// The largest spring stiffness, from `k_design` (which `substep` resolves by construction)
/// up, at which `substep` still resolves the car's fastest mode (h |lambda| <= MODE_STEP_PRODUCT),
/// by doubling and bisection.
fn stiffness_limit(car: &QuarterCar, k_design: f64, substep: f64) -> f64 {
    let resolved = |k: f64| {
        car.all_modes(k)
            .all(|l| substep * l.norm() <= RUNTIME_STEP_PRODUCT_FACTOR * mode_step_product(l))
    };
    let (mut lo, mut hi) = (k_design, 2.0 * k_design);
    while resolved(hi) {
        lo = hi;
        hi *= 2.0;
        if !hi.is_finite() || hi > 1e6 * k_design {
            return hi;
        }
    }
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if resolved(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// Largest h |lambda| for a mode `lambda`: [`MODE_STEP_PRODUCT`], or less for a lightly
/// damped mode, where RK4's own dissipation per step, (h |lambda|)^6 / 144 of the energy, must
/// stay below 1 % of the mode's physical damping per step, 2 zeta h |lambda| (zeta =
/// -Re lambda / |lambda|, at least 1e-6): h |lambda| <= (1.44 zeta)^(1/5).
fn mode_step_product(lambda: nalgebra::Complex<f64>) -> f64 {
    let norm = lambda.norm();
    if norm == 0.0 {
        return MODE_STEP_PRODUCT;
    }
    let zeta = (-lambda.re / norm).max(1e-6);
    MODE_STEP_PRODUCT.min((1.44 * zeta).powf(0.2))
}

/// The motion of one run of the bouncing-wheel check: z_s, vz_s, z_u, vz_u, a_s and the
/// dynamic tyre force every [`MTVV_BIN`], and whether the wheel left the road.
struct PilotRun {
    samples: Vec<[f64; 6]>,
    lifted_off: bool,
}

/// The start of a bouncing-wheel check's run: the car at rest, body and wheel at the road's
/// height at t = 0.
fn at_rest_on_the_road(cfg: &Config, external: &ExternalInputs) -> Simulation {
    let mut y = State::zeros();
    let q0 = cfg.excitation_at(0.0, external).q;
    (y[Z_S], y[Z_U]) = (q0, q0);
    Simulation::at_rest(0.0, y)
}

/// Whether the experiment's first `duration` s, run by the FMU's own solver at the chosen
/// substep (the exponential integrator for regular substeps), keep at least
/// [`PILOT_CLEARANCE`] of the static wheel load on the road at the end of every substep. False
/// also when the run is discarded or the solver has no exponential integrator.
fn keeps_the_road(cfg: &Config, duration: f64) -> bool {
    if cfg.propagator.is_none() {
        return false;
    }
    let external = ExternalInputs::default();
    let mut sim = at_rest_on_the_road(cfg, &external);
    let static_load = cfg.car.tyre.static_load;
    let substeps = (duration / cfg.substep).ceil() as usize;
    for i in 1..=substeps {
        if sim.advance(cfg, i as f64 * cfg.substep, &external).is_err() {
            return false;
        }
        let Some(tyre) = sim.cache.as_ref().map(|c| c.now().acc.tyre) else {
            return false;
        };
        // (Written so that NaN fails.)
        if !(tyre.contact && static_load + tyre.dynamic >= PILOT_CLEARANCE * static_load) {
            return false;
        }
    }
    true
}

/// Runs the first `duration` s of the experiment with the internal road at `substep` (the
/// solver of the FMU itself, statistics on from the start so that the lift-off time counts). A
/// Discard ends the run early: the comparison then covers the time both runs reached.
fn pilot_run(cfg: &Config, substep: f64, duration: f64) -> PilotRun {
    let mut run_cfg = cfg.with_substep(substep);
    // RK4 throughout, which the check's factors are calibrated for (the run itself takes
    // regular substeps by the exponential integrator, within 1e-7 of it where both converge).
    run_cfg.propagator = None;
    run_cfg.evaluation_start = 0.0;
    run_cfg.evaluate = true;
    let external = ExternalInputs::default();
    let mut sim = at_rest_on_the_road(&run_cfg, &external);
    let samples_wanted = (duration / MTVV_BIN).round().max(1.0) as usize;
    let mut samples = Vec::with_capacity(samples_wanted);
    for i in 1..=samples_wanted {
        if sim
            .advance(&run_cfg, i as f64 * MTVV_BIN, &external)
            .is_err()
        {
            break;
        }
        let Some(now) = sim.cache.as_ref().map(|c| c.now()) else {
            break;
        };
        let y = &sim.y;
        samples.push([
            y[Z_S],
            y[VZ_S],
            y[Z_U],
            y[VZ_U],
            now.acc.a_s,
            now.acc.tyre.dynamic,
        ]);
    }
    PilotRun {
        samples,
        lifted_off: sim.y[INT_OFF] > 0.0,
    }
}

/// Largest difference between two runs' motions over the time both reached, relative to each
/// signal's r.m.s. in the finer run `fine`.
fn motion_difference(coarse: &PilotRun, fine: &PilotRun) -> f64 {
    let n = coarse.samples.len().min(fine.samples.len());
    if n == 0 {
        return f64::INFINITY;
    }
    (0..6)
        .map(|j| {
            let rms = (fine.samples[..n].iter().map(|s| s[j] * s[j]).sum::<f64>() / n as f64)
                .sqrt()
                .max(f64::MIN_POSITIVE);
            coarse.samples[..n]
                .iter()
                .zip(&fine.samples[..n])
                .map(|(a, b)| (a[j] - b[j]).abs() / rms)
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max)
}

/// The bouncing-wheel check (issue 13): where the wheel may leave the internal road, the
/// impacts of touch-down make the motion far more sensitive to the substep than the car's
/// modes tell (a stiff tyre slams the wheel back; a lightly damped one lets it bounce on), and
/// a wheel bouncing on a rough road can be chaotic, where no fixed step converges. So the
/// first [`PILOT_DURATION`] s of the experiment (all of it when shorter) are run at the chosen
/// substep and at half of it. If the wheel stays on the road, or the motions agree to
/// [`PILOT_TOLERANCE`], the substep stands (bit for bit what it was). Otherwise the substep
/// is halved while the difference falls by at least [`PILOT_CONVERGENCE_FACTOR`] per halving
/// (step error, which the smaller substep removes) until the motions agree; if it falls slower
/// in two halvings running the motion is chaotic and the configuration is refused, as it is when more than
/// [`PILOT_HALVINGS`] halvings or substeps below [`MIN_SUBSTEP`] would be needed (the message
/// names the step). Returns a note when the substep changed.
fn check_bouncing(
    config: &mut Config,
    experiment: Option<f64>,
) -> Result<Option<String>, ModelError> {
    // The check needs the whole excitation at initialization: the internal road, and the body
    // integrated by the FMU (with bodySource = External its motion comes from the inputs).
    if !config.car.tyre.lift_off
        || !matches!(config.road, RoadInput::Internal { .. })
        || config.body != BodySource::Internal
    {
        return Ok(None);
    }
    let chosen = config.substep;
    let duration = experiment
        .filter(|d| *d > 0.0)
        .unwrap_or(PILOT_DURATION)
        .min(PILOT_DURATION)
        .min(PILOT_SUBSTEPS * chosen)
        .max(MTVV_BIN);
    // Most experiments keep the wheel well on the road: the FMU's own solver (a quarter of
    // RK4's cost here) says so first, and the substep stands as it would after RK4's run.
    if keeps_the_road(config, duration) {
        return Ok(None);
    }
    let mut coarse = pilot_run(config, chosen, duration);
    // A wheel that stays on the road needs nothing more; a run that is discarded before its
    // first sample will be discarded in the experiment too, with the reason.
    if !coarse.lifted_off || coarse.samples.is_empty() {
        return Ok(None);
    }
    let mut substep = chosen;
    let mut history: Vec<(f64, f64)> = Vec::new();
    let trend = |history: &[(f64, f64)]| {
        history
            .iter()
            .map(|(h, d)| format!("h = {h:.3e} s: {d:.2e}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let describe = |config: &Config| {
        let car = &config.car;
        format!(
            "k_t = {} N/m, c_t = {} N.s/m, c = {} N.s/m, m_u = {} kg",
            car.tyre.k_t, car.tyre.c_t, car.c, car.m_u
        )
    };
    let mut slow = 0;
    loop {
        let fine = pilot_run(config, substep / 2.0, duration);
        let difference = motion_difference(&coarse, &fine);
        let previous = history.last().map(|&(_, d)| d);
        history.push((substep, difference));
        if difference <= PILOT_TOLERANCE {
            break;
        }
        // One slow halving is allowed: where the spring stiffens towards a Discard the runs'
        // common stretch ends in motion the coarser substeps barely resolve, and the fall can
        // pause before RK4's order shows (n = 1, V_0 = 0.01 m3, class G: 7x, 3x, then 20x).
        slow = match previous {
            Some(p) if difference > p / PILOT_CONVERGENCE_FACTOR => slow + 1,
            _ => 0,
        };
        if slow >= 2 {
            return Err(ModelError::InvalidParameters(format!(
                "tyreLiftOff: the wheel bounces on this road and its motion is chaotic: over the first \
                 {duration} s, the difference between the motion at a substep and at half of it does \
                 not fall as the substep is halved ({}; relative to each signal's r.m.s.; converged \
                 is <= {PILOT_TOLERANCE:e}), so no fixed step gives results within 0.1 % ({}): \
                 raise c or c_t, lower k_t, v or the road class, or set tyreLiftOff = false",
                trend(&history),
                describe(config)
            )));
        }
        let halvings = history.len() as u32;
        // The step the trend asks for: the difference falls with h^4.
        let needed = substep * (PILOT_TOLERANCE / difference).powf(0.25);
        if halvings >= PILOT_HALVINGS || substep / 2.0 < MIN_SUBSTEP {
            return Err(ModelError::InvalidParameters(format!(
                "stiff parameters: the wheel bounces on this road and the impacts need a smaller \
                 substep than the car's modes: over the first {duration} s the motion at a substep and \
                 at half of it differ by {} (relative to each signal's r.m.s.; converged is <= \
                 {PILOT_TOLERANCE:e}), so RK4 would need substeps h <= {needed:.3e} s; the FMU \
                 takes at most {PILOT_HALVINGS} halvings of the substep from the modes ({chosen:.3e} s) \
                 and none below {MIN_SUBSTEP:e} s ({}): lower maxSolverStep, raise c or c_t, lower \
                 k_t, v or the road class, or set tyreLiftOff = false",
                trend(&history),
                describe(config)
            )));
        }
        substep /= 2.0;
        coarse = fine;
    }
    if substep == chosen {
        return Ok(Some(format!(
            "solver: the wheel leaves the road; over the first {duration} s the motion at h and h/2 \
             agrees to {:.2e} (<= {PILOT_TOLERANCE:e}): h stands",
            history[0].1
        )));
    }
    *config = config.with_substep(substep);
    Ok(Some(format!(
        "solver: the wheel bounces on this road and the impacts need a smaller substep than the car's \
         modes: RK4 substep h = {substep:.6e} s (from {chosen:.6e} s), where over the first {duration} s \
         the motion at h and h/2 agrees to <= {PILOT_TOLERANCE:e} ({}); the air spring may stiffen to \
         k_air = {:.4e} N/m",
        trend(&history),
        config.k_air_limit
    )))
}

/// Whether a clock reading `time` resolves the communication-point tolerance of `config`'s
/// substep; the message says what to do if not.
pub(super) fn check_clock(config: &Config, time: f64, name: &str) -> Result<(), String> {
    if clock_resolves(config, time, ulp(time)) {
        Ok(())
    } else {
        Err(unresolved_clock(config, time, name))
    }
}

/// [`check_clock`]'s test, with `resolution` = `ulp(time)` (a step computes it once for this and
/// for where its end lies on the lattice).
#[inline(always)]
pub(super) fn clock_resolves(config: &Config, time: f64, resolution: f64) -> bool {
    time.is_finite() && resolution <= config.communication_tolerance() / 4.0
}

/// [`check_clock`]'s reason.
#[cold]
#[inline(never)]
pub(super) fn unresolved_clock(config: &Config, time: f64, name: &str) -> String {
    let tolerance = config.communication_tolerance();
    let resolution = ulp(time);
    format!(
        "{name} = {time:e} s cannot be represented finely enough: a double at that time resolves \
         only {resolution:.3e} s, but substeps of {:.3e} s need times to {:.3e} s (a quarter of \
         the communication-point tolerance, {COMMUNICATION_TOLERANCE_FRACTION} of a substep); \
         start the experiment nearer 0 (results do not depend on the start time)",
        config.substep,
        tolerance / 4.0
    )
}

impl Config {
    /// The same configuration with the substep `substep` (the bouncing-wheel check's runs and
    /// its result). Everything the solver derives from the substep is rebuilt here; the
    /// spring-stiffness limit stays that of the modes' substep, which the check verified.
    pub fn with_substep(&self, substep: f64) -> Config {
        Config {
            substep,
            // The same integrator at the new substep.
            propagator: self.propagator.as_ref().and_then(|_| {
                Some(super::exponential::Propagator::new(
                    &self.car,
                    &self.wk,
                    self.evaluate,
                    substep,
                ))
                .filter(|p| p.is_usable())
            }),
            ..self.clone()
        }
    }

    /// The first time after `t` (s since the start, beyond `eps`) at which the tyre is on a
    /// node of the internal road's grid, when substeps end at the nodes (`road_node_interval`):
    /// the tyre is at x_0 + v t, so the nodes pass at t = (k dx - x_0) / v.
    #[inline]
    pub fn next_road_node(&self, t: f64, eps: f64) -> Option<f64> {
        let interval = self.road_node_interval?;
        // With phase 0 (x_0 = 0) this is the expression, and the substeps, of the car
        // without x_0.
        let phase = self.road_node_phase;
        Some((((t + eps - phase) / interval).floor() + 1.0) * interval + phase)
    }

    /// How far fmi2DoStep's currentCommunicationPoint may be from the FMU's time, s.
    pub fn communication_tolerance(&self) -> f64 {
        COMMUNICATION_TOLERANCE_FRACTION * self.substep
    }
}

#[cfg(test)]
mod pilot_tests {
    use super::*;
    use crate::model::Model;
    use crate::model_description::RoadClass;

    /// The configuration of the default experiment on road `class` at `v` m/s, 10 s long; None
    /// if initialization refuses it.
    fn config(class: RoadClass, v: f64) -> Option<Config> {
        let mut m = Model::new();
        let p = &mut m.variables.parameters;
        (p.roadClass, p.v) = (class, v);
        m.setup_experiment(0.0, Some(PILOT_DURATION));
        m.initialize().ok()?;
        m.config.map(|c| (*c).clone())
    }

    /// Where the FMU's own solver keeps the wheel on the road with [`PILOT_CLEARANCE`] to
    /// spare, RK4's run of the bouncing-wheel check does not see it leave the road either, so
    /// stopping there gives the substep the whole check gives; elsewhere the check runs as
    /// before. Classes A to E at 10, 20 and 30 m/s: both outcomes occur.
    #[test]
    fn the_clearance_check_stops_only_where_rk4_sees_no_lift_off() {
        let (mut stopped, mut checked) = (Vec::new(), Vec::new());
        for class in [
            RoadClass::A,
            RoadClass::B,
            RoadClass::C,
            RoadClass::D,
            RoadClass::E,
        ] {
            for v in [10.0, 20.0, 30.0] {
                let Some(cfg) = config(class, v) else {
                    continue;
                };
                let name = format!("class {}, {v} m/s", class.name());
                if keeps_the_road(&cfg, PILOT_DURATION) {
                    let rk4 = pilot_run(&cfg, cfg.substep, PILOT_DURATION);
                    assert!(!rk4.lifted_off, "{name}: RK4 lifts the wheel off");
                    let least = rk4
                        .samples
                        .iter()
                        .map(|s| s[5])
                        .fold(f64::INFINITY, f64::min);
                    assert!(
                        cfg.car.tyre.static_load + least
                            >= 0.5 * PILOT_CLEARANCE * cfg.car.tyre.static_load,
                        "{name}: RK4's least load {least} N"
                    );
                    stopped.push(name);
                } else {
                    checked.push(name);
                }
            }
        }
        assert!(
            stopped.len() >= 6 && !checked.is_empty(),
            "stopped early: {stopped:?}; checked: {checked:?}"
        );
        assert!(
            stopped.iter().any(|n| n == "class B, 20 m/s"),
            "{stopped:?}"
        );
    }
}
