//! The output variables at the current state: one full `Outputs` literal, so that an output
//! added to the model description and not computed here fails the build.

use crate::comfort;
use crate::model_description::{Outputs, Variables};
use crate::physics::{AirSpringError, TyreForce};

use super::ModelError;
use super::config::{Config, RoadInput};
use super::rhs::{ExternalInputs, Instant};
use super::solver::{End, Evaluation, Simulation};
use super::state::{INT_AW2, INT_AW4, INT_FT2, INT_OFF, INT_Z2, VZ_S, VZ_U, Z_S, Z_U};

/// The air spring's outputs.
struct SpringOutputs {
    volume: f64,
    pressure: f64,
    stiffness: f64,
    /// Total force, N.
    force: f64,
}

/// The instantaneous values the outputs are made of, from whichever evaluation has them.
struct Instantaneous {
    a_s: f64,
    a_u: f64,
    stroke: f64,
    spring: SpringOutputs,
    tyre: TyreForce,
    q: f64,
    dq: f64,
    a_w: f64,
    body_force: f64,
}

/// Computes every output at `sim`'s time (since the start) and state (from the cached
/// end-of-substep evaluation when it is still valid: the inputs may have changed since) into
/// `variables.outputs`.
pub(super) fn update(
    cfg: &Config,
    sim: &Simulation,
    external: &ExternalInputs,
    variables: &mut Variables,
) -> Result<(), ModelError> {
    // The internal road is a function of time alone: the cached evaluation's road is the road
    // now; the inputs may have changed since.
    let excitation = match (&cfg.road, &sim.cache) {
        (RoadInput::Internal { .. }, Some(c)) if c.time == sim.time => {
            cfg.excitation_on(sim.time, external, c.excitation.road())
        }
        _ => cfg.excitation_at(sim.time, external),
    };
    let cached = sim
        .cache
        .as_ref()
        .filter(|c| c.time == sim.time && c.excitation == excitation);
    let now = match cached {
        Some(c) => instantaneous(cfg, sim, c)?,
        None => {
            let in_window = sim.time >= cfg.evaluation_start;
            let now = cfg
                .rhs(excitation, &sim.y, in_window)
                .map_err(|e| discard(e, sim.time))?
                .1;
            from_instant(cfg, sim, &now)?
        }
    };
    write(cfg, sim, &now, variables)
}

/// [`update`] right after a step: the cached evaluation at the step's end was made with the
/// step's inputs, so it is the model now without comparing the inputs again.
#[inline]
#[cfg_attr(feature = "trivial-model", allow(dead_code))]
pub(super) fn update_after_step(
    cfg: &Config,
    sim: &Simulation,
    external: &ExternalInputs,
    variables: &mut Variables,
) -> Result<(), ModelError> {
    match sim.cache.as_ref().filter(|c| c.time == sim.time) {
        Some(c) => write_from(cfg, sim, c, variables),
        None => update(cfg, sim, external, variables),
    }
}

/// The exponential integrator's end data at `sim`'s time, if the last substep left it there.
/// The outputs there may wait for the first read: that substep refused (Discard) any end at
/// which a value the outputs are made of was not finite, and [`write_from`] makes them from its
/// end data alone. An RK4 end is computed at once (its spring state is evaluated again, which
/// may fail).
#[inline(always)]
pub(super) fn step_end(sim: &Simulation) -> Option<&Evaluation> {
    sim.cache
        .as_ref()
        .filter(|c| c.time == sim.time && matches!(c.end, End::Exponential { .. }))
}

/// The outputs from a cached end-of-substep evaluation (`end` is at `sim`'s time).
#[inline]
pub(super) fn write_from(
    cfg: &Config,
    sim: &Simulation,
    end: &Evaluation,
    variables: &mut Variables,
) -> Result<(), ModelError> {
    write(cfg, sim, &instantaneous(cfg, sim, end)?, variables)
}

fn discard(e: AirSpringError, time: f64) -> ModelError {
    ModelError::Discard {
        message: e.to_string(),
        last_successful_time: time,
    }
}

/// The values of a cached evaluation: the exponential integrator's end data has the spring's
/// state, so the law is not evaluated again.
#[inline]
fn instantaneous(
    cfg: &Config,
    sim: &Simulation,
    c: &Evaluation,
) -> Result<Instantaneous, ModelError> {
    match &c.end {
        End::Exponential { point: p, stroke } => {
            let spring_law = &cfg.car.air_spring;
            Ok(Instantaneous {
                a_s: p.a_s,
                a_u: p.a_u,
                stroke: *stroke,
                spring: SpringOutputs {
                    volume: spring_law.volume(*stroke),
                    pressure: p.spring.pressure,
                    stiffness: p.spring.stiffness,
                    force: p.spring.force + spring_law.static_force(),
                },
                tyre: p.tyre,
                q: c.excitation.q,
                dq: c.excitation.dq,
                a_w: p.a_w,
                body_force: p.body_force,
            })
        }
        End::Rk4 { now, .. } => from_instant(cfg, sim, now),
    }
}

/// The values of a right-hand-side evaluation, with the spring's state from the law.
fn from_instant(
    cfg: &Config,
    sim: &Simulation,
    now: &Instant,
) -> Result<Instantaneous, ModelError> {
    let state = cfg
        .car
        .air_spring
        .state_at(now.stroke, now.acc.pressure)
        .map_err(|e| discard(e, sim.time))?;
    Ok(Instantaneous {
        a_s: now.acc.a_s,
        a_u: now.acc.a_u,
        stroke: now.stroke,
        spring: SpringOutputs {
            volume: state.volume,
            pressure: state.pressure,
            stiffness: state.stiffness,
            force: state.force,
        },
        tyre: now.acc.tyre,
        q: now.excitation.q,
        dq: now.excitation.dq,
        a_w: now.a_w,
        body_force: now.acc.body_force,
    })
}

/// Every output from `now` and the statistics, stored only if all are finite. Inlined into
/// each caller: out of line it reloads what the step holds in registers (80 instructions more
/// per doStep).
#[inline(always)]
fn write(
    cfg: &Config,
    sim: &Simulation,
    now: &Instantaneous,
    variables: &mut Variables,
) -> Result<(), ModelError> {
    let o = literal(cfg, sim, now, variables.parameters.v);
    // The literal's address is never taken on this path (the refusal builds its own), so the
    // compiler keeps its fields in registers and stores each into the variables once. A
    // literal in memory was copied with wide loads over its narrow stores, which cannot be
    // forwarded and waited for the whole step to retire (12 % of a doStep).
    // A balanced tree, not a running sum: one chain of 25 dependent additions less.
    let sum = ((((o.z_s + o.z_u) + (o.vz_s + o.vz_u)) + ((o.a_s + o.a_u) + o.z_susp))
        + (((o.V_e + o.p_e) + o.k_air) + ((o.F_air + o.F_t) + o.q)))
        + ((((o.dq + o.x) + o.a_w) + ((o.a_wb + o.DLC) + o.F_t_rms))
            + (((o.VDV + o.MTVV) + o.crestFactor)
                + ((o.z_susp_rms + o.liftOffFraction) + o.F_body)));
    if !sum.is_finite() {
        return Err(overflowed(
            &literal(cfg, sim, now, variables.parameters.v),
            sim.time,
        ));
    }
    variables.outputs = o;
    Ok(())
}

/// Every output from `now` and the statistics, in one `Outputs` literal (so that an output
/// the model description declares and this does not compute fails the build).
#[inline(always)]
fn literal(cfg: &Config, sim: &Simulation, now: &Instantaneous, parameter_v: f64) -> Outputs {
    let y = &sim.y;
    let stroke = now.stroke;
    let spring = &now.spring;
    let speed = match &cfg.road {
        RoadInput::Internal { speed, .. } => *speed,
        RoadInput::External => parameter_v,
    };
    let t_w = sim.window_time;
    // One division for the four means.
    let inv_t_w = if t_w > 0.0 { 1.0 / t_w } else { 0.0 };
    // Integrals below zero by rounding (and NaN, as f64::max would) read as zero: plain
    // comparisons, without f64::max's NaN cases.
    let non_negative = |integral: f64| if integral > 0.0 { integral } else { 0.0 };
    let mean = |integral: f64| non_negative(integral) * inv_t_w;
    let a_wb = mean(y[INT_AW2]).sqrt();
    let f_t_rms = mean(y[INT_FT2]).sqrt();
    Outputs {
        z_s: y[Z_S],
        z_u: y[Z_U],
        vz_s: y[VZ_S],
        vz_u: y[VZ_U],
        a_s: now.a_s,
        a_u: now.a_u,
        z_susp: stroke,
        V_e: spring.volume,
        p_e: spring.pressure,
        k_air: spring.stiffness,
        F_air: spring.force,
        F_t: now.tyre.dynamic,
        contact: now.tyre.contact,
        q: now.q,
        dq: now.dq,
        x: speed * sim.time,
        a_w: now.a_w,
        a_wb,
        DLC: f_t_rms / cfg.car.tyre.static_load,
        F_t_rms: f_t_rms,
        comfortLevel: comfort::comfort_level(a_wb),
        // The fourth root as two square roots: no `powf` per step.
        VDV: non_negative(y[INT_AW4]).sqrt().sqrt(),
        MTVV: sim.running.maximum,
        crestFactor: if a_wb > 0.0 { sim.peak_a_w / a_wb } else { 0.0 },
        z_susp_rms: mean(y[INT_Z2]).sqrt(),
        liftOffFraction: mean(y[INT_OFF]),
        evaluationTime: t_w,
        F_body: now.body_force,
    }
}

/// The Discard naming the first output that is not finite.
#[cold]
#[inline(never)]
fn overflowed(o: &Outputs, time: f64) -> ModelError {
    let reals = [
        ("z_s", o.z_s),
        ("z_u", o.z_u),
        ("vz_s", o.vz_s),
        ("vz_u", o.vz_u),
        ("a_s", o.a_s),
        ("a_u", o.a_u),
        ("z_susp", o.z_susp),
        ("V_e", o.V_e),
        ("p_e", o.p_e),
        ("k_air", o.k_air),
        ("F_air", o.F_air),
        ("F_t", o.F_t),
        ("q", o.q),
        ("dq", o.dq),
        ("x", o.x),
        ("a_w", o.a_w),
        ("a_wb", o.a_wb),
        ("DLC", o.DLC),
        ("F_t_rms", o.F_t_rms),
        ("VDV", o.VDV),
        ("MTVV", o.MTVV),
        ("crestFactor", o.crestFactor),
        ("z_susp_rms", o.z_susp_rms),
        ("liftOffFraction", o.liftOffFraction),
        ("F_body", o.F_body),
    ];
    let (name, value) = reals
        .iter()
        .find(|(_, v)| !v.is_finite())
        .copied()
        .unwrap_or(("a sum of outputs", f64::INFINITY));
    ModelError::Discard {
        message: format!(
            "output {name} = {value} is not finite: the motion left the range of double precision"
        ),
        last_successful_time: time,
    }
}
