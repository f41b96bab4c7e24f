//! The output variables at the current state: one full `Outputs` literal, so that an output
//! added to the model description and not computed here fails the build.

use crate::comfort;
use crate::model_description::{Outputs, Variables};
use crate::physics::AirSpringError;

use super::ModelError;
use super::config::{Config, RoadInput};
use super::rhs::ExternalRoad;
use super::solver::Simulation;
use super::state::{INT_AW2, INT_AW4, INT_FT2, INT_OFF, INT_Z2, VZ_S, VZ_U, Z_S, Z_U};

/// Computes every output at `sim`'s time and state (from the cached end-of-substep evaluation
/// when it is still valid) into `variables.outputs`.
pub(super) fn update(
    cfg: &Config,
    sim: &Simulation,
    external: &ExternalRoad,
    variables: &mut Variables,
) -> Result<(), ModelError> {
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
    let stroke = y[Z_S] - y[Z_U];
    let spring = cfg
        .car
        .air_spring
        .state_at(stroke, now.acc.pressure)
        .map_err(discard)?;
    let speed = match &cfg.road {
        RoadInput::Internal { speed, .. } => *speed,
        RoadInput::External => variables.parameters.v,
    };
    let t_w = sim.window_time;
    let mean = |integral: f64| {
        if t_w > 0.0 {
            integral.max(0.0) / t_w
        } else {
            0.0
        }
    };
    let a_wb = mean(y[INT_AW2]).sqrt();
    let f_t_rms = mean(y[INT_FT2]).sqrt();
    variables.outputs = Outputs {
        z_s: y[Z_S],
        z_u: y[Z_U],
        vz_s: y[VZ_S],
        vz_u: y[VZ_U],
        a_s: now.acc.a_s,
        a_u: now.acc.a_u,
        z_susp: stroke,
        V_e: spring.volume,
        p_e: spring.pressure,
        k_air: spring.stiffness,
        F_air: spring.force,
        F_t: now.acc.tyre.dynamic,
        contact: now.acc.tyre.contact,
        q: now.road.q,
        dq: now.road.dq,
        x: speed * (sim.time - cfg.start_time),
        a_w: now.a_w,
        a_wb,
        DLC: f_t_rms / cfg.car.tyre.static_load,
        F_t_rms: f_t_rms,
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
