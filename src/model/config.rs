//! The configuration: what is fixed at initialization, built from the parameters after they
//! are validated, and the calculated parameters that come with it.

use std::sync::Arc;

use crate::comfort::WkFilter;
use crate::model_description::{AirSpringModel, CalculatedParameters, Parameters, RoadSource};
use crate::physics::{AirSpring, AirSpringKind, QuarterCar, Tyre};
use crate::road::{self, RoadProfile, RoadSpec};

use super::ModelError;

/// Largest allowed `maxSolverStep` times the highest excitation frequency `v n_max`: the RK4
/// Wk filter keeps Table 3 within 1 % for f h <= 0.1 (see `comfort` tests), so the road's
/// content must stay inside that range.
pub const MAX_EXCITATION_STEP_PRODUCT: f64 = 0.1;
/// Road length when no stop time is known and `roadLength` = 0, m.
pub const DEFAULT_ROAD_LENGTH: f64 = 10_000.0;

#[derive(Clone, Debug)]
pub(super) enum RoadInput {
    Internal {
        profile: Arc<RoadProfile>,
        speed: f64,
    },
    External,
}

/// Everything fixed at initialization.
#[derive(Clone, Debug)]
pub(super) struct Config {
    pub car: QuarterCar,
    pub wk: WkFilter,
    pub road: RoadInput,
    #[cfg_attr(feature = "trivial-model", allow(dead_code))]
    pub max_step: f64,
    pub start_time: f64,
    pub evaluation_start: f64,
    /// Wk filter and statistics on (parameter `evaluation`).
    pub evaluate: bool,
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
                }
            }
            RoadSource::External => RoadInput::External,
        };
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
        let config = Config {
            car,
            wk: WkFilter::iso2631_wk(),
            road,
            max_step: maxSolverStep,
            start_time,
            evaluation_start: start_time + evaluationStart,
            evaluate: evaluation,
        };
        Ok(Built {
            config,
            calculated,
            notes,
        })
    }
}
