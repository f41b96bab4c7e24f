//! The Co-Simulation solver: fixed substeps no longer than the configuration's substep
//! (maxSolverStep, or less where the car's fastest mode needs it, see `config::choose_substep`).
//! Time runs from the experiment's start, so results do not depend on the start time, and times
//! are compared with a tolerance tied to the substep. Substeps are cut at the start of the
//! evaluation window and at the 10 ms bins of the MTVV window, so that no substep straddles
//! either, and at the communication point.
//!
//! A substep of the configuration's length is one step of the exponential integrator
//! ([`super::exponential`]): exact linear mechanics and Wk filter, the spring's remainder and
//! the road as cubics, the statistics by the corrected trapezoid rule. Any other substep (one cut
//! short by a boundary, one in which the tyre leaves or meets the road) is classical RK4 over
//! [`Config::rhs`], the whole ODE. Both keep the end of a substep as the next one's start ("first
//! same as last"); what they keep is derived from the state alone, so a restored FMU state
//! continues bit for bit.

use crate::comfort::{MTVV_BIN, RunningRms, WK_STATES};
use crate::physics::{Accelerations, AirSpringError, SpringPoint, TyreForce};

use super::ModelError;
use super::config::{BOUNDARY_SNAP_FRACTION, Config, RoadInput, ulp};
use super::exponential::{
    A_W_RATE_TAPS, A_W_TAPS, FilterVector, Propagator, combine, combine_filter,
};
use super::rhs::{Excitation, ExternalInputs, Instant, RoadCubic};
use super::state::{INT_AW2, INT_AW4, INT_FT2, INT_OFF, INT_Z2, State, VZ_S, VZ_U, WK, Z_S, Z_U};

/// The evolving part: what an FMU state must capture.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Simulation {
    /// Time since the experiment's start, s.
    pub time: f64,
    pub y: State,
    pub window_time: f64,
    pub peak_a_w: f64,
    pub running: RunningRms,
    /// The right-hand side at (time, y), kept from the end of the last substep: it is the next
    /// substep's first RK4 stage and the source of the outputs ("first same as last"). Derived
    /// data, not part of a serialized state.
    pub cache: Option<Evaluation>,
}

/// The model at the end of the last substep and what it was evaluated for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Evaluation {
    pub time: f64,
    pub in_window: bool,
    pub excitation: Excitation,
    pub end: End,
}

/// What the last substep left at its end.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum End {
    /// After an RK4 substep: the whole right-hand side (the next substep's first stage) and
    /// what its evaluation gave.
    Rk4 { dy: State, now: Instant },
    /// After an exponential substep: its end data (the next one's start) and the stroke.
    Exponential { point: Point, stroke: f64 },
}

impl Evaluation {
    /// The model's instantaneous values at the end of the substep.
    #[inline]
    pub fn now(&self) -> Instant {
        match &self.end {
            End::Rk4 { now, .. } => *now,
            End::Exponential { point, stroke } => point.instant(self.excitation, *stroke),
        }
    }
}

/// What the exponential integrator needs at either end of a substep, from the state and the
/// road there alone.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Point {
    pub spring: SpringPoint,
    /// The actuator force's rate of change, N/s (its value is the excitation's).
    pub f_act_rate: f64,
    /// The spring's remainder over its linearisation and the actuator, F_air,dyn + k_air0 z +
    /// F_act, N, and its rate.
    pub remainder: f64,
    pub remainder_rate: f64,
    pub a_s: f64,
    pub a_u: f64,
    /// Body jerk da_s/dt, m/s3.
    pub jerk: f64,
    pub tyre: TyreForce,
    pub damper_force: f64,
    /// The suspension's force on the body, N (F_body).
    pub body_force: f64,
    pub a_w: f64,
    /// da_w/dt.
    pub a_w_rate: f64,
}

impl Point {
    fn instant(&self, excitation: Excitation, stroke: f64) -> Instant {
        Instant {
            acc: Accelerations {
                a_s: self.a_s,
                a_u: self.a_u,
                spring_force: self.spring.force,
                pressure: self.spring.pressure,
                tyre: self.tyre,
                damper_force: self.damper_force,
                body_force: self.body_force,
            },
            excitation,
            stroke,
            a_w: self.a_w,
        }
    }
}

/// The mechanical part of a [`Point`] (a_w and its rate zero).
#[inline]
fn mechanics_point(
    cfg: &Config,
    prop: &Propagator,
    excitation: &Excitation,
    f_act_rate: f64,
    m: [f64; 4],
) -> Result<Point, AirSpringError> {
    let spring = prop.spring.at(m[0] - m[2])?;
    Ok(mechanics_point_with(
        cfg, prop, excitation, f_act_rate, m, spring,
    ))
}

/// [`mechanics_point`] with the spring at the stroke given.
#[inline(always)]
fn mechanics_point_with(
    cfg: &Config,
    prop: &Propagator,
    excitation: &Excitation,
    f_act_rate: f64,
    [z_s, vz_s, z_u, vz_u]: [f64; 4],
    spring: SpringPoint,
) -> Point {
    let road = excitation.road();
    let car = &cfg.car;
    let z = z_s - z_u;
    let z_rate = vz_s - vz_u;
    let damper_force = car.c * z_rate;
    let tyre = car.tyre.force(road.q - z_u, road.dq - vz_u);
    // As `QuarterCar::accelerations`: a zero actuator leaves the damper term bit for bit.
    let suspension = spring.force - (damper_force - excitation.f_act);
    let a_s = suspension * prop.inv_m_s;
    let a_u = (tyre.dynamic - suspension) * prop.inv_m_u;
    Point {
        spring,
        f_act_rate,
        remainder: spring.force + prop.k_air0 * z + excitation.f_act,
        remainder_rate: (prop.k_air0 - spring.stiffness) * z_rate + f_act_rate,
        a_s,
        a_u,
        jerk: (-spring.stiffness * z_rate - car.c * (a_s - a_u) + f_act_rate) * prop.inv_m_s,
        tyre,
        damper_force,
        body_force: suspension,
        a_w: 0.0,
        a_w_rate: 0.0,
    }
}

/// The filter's output and its rate at the point.
#[inline]
fn with_filter(prop: &Propagator, mut p: Point, x: &FilterVector) -> Point {
    if let Some(f) = &prop.filter {
        // The taps only (`Filter::taps_hold`): the full products' sums, in the same order, of
        // the same nonzero terms.
        let (c, [i4, i5, i6, i7]) = (&f.a_w_taps, A_W_TAPS);
        p.a_w = (c[0] * x[i4] + c[1] * x[i5]) + (c[2] * x[i6] + c[3] * x[i7]);
        let (r, [i2, i4, i5, i6, i7]) = (&f.a_w_rate_taps, A_W_RATE_TAPS);
        p.a_w_rate = r[0] * x[i2] + ((r[1] * x[i4] + r[2] * x[i5]) + (r[3] * x[i6] + r[4] * x[i7]));
    }
    p
}

/// The four mechanical states z_s, vz_s, z_u, vz_u.
#[inline(always)]
fn mechanical(y: &State) -> [f64; 4] {
    [y[Z_S], y[VZ_S], y[Z_U], y[VZ_U]]
}

fn filter_state(y: &State) -> FilterVector {
    y.fixed_rows::<{ crate::comfort::WK_STATES }>(WK)
        .into_owned()
}

/// The whole [`Point`] at state `y` and excitation `excitation`.
fn point_at(
    cfg: &Config,
    prop: &Propagator,
    excitation: &Excitation,
    f_act_rate: f64,
    y: &State,
) -> Result<Point, AirSpringError> {
    Ok(with_filter(
        prop,
        mechanics_point(cfg, prop, excitation, f_act_rate, mechanical(y))?,
        &filter_state(y),
    ))
}

/// h/2 (f_0 + f_1) + h^2/12 (f'_0 - f'_1): the integral of f over the substep to fourth order
/// from its values and rates at both ends.
#[inline]
fn corrected_trapezoid(h: f64, f0: f64, df0: f64, f1: f64, df1: f64) -> f64 {
    h * (0.5 * (f0 + f1) + h * (df0 - df1) / 12.0)
}

/// One regular substep of the exponential integrator from `t` to `t + h`, in place: `y` and `p`
/// (the state and its [`Point`] at `t`, road `road0`) become the state and point at `t + h`
/// (road `road1`). Returns the substep's share of the integral of a_w^2 (for the MTVV bins);
/// `None`, with `y` and `p` untouched, if the tyre's contact changed within it (the caller
/// takes the substep by RK4 with the crossing located instead). On a Discard `y` and `p` are
/// untouched too. Everything is computed into locals and written once at the end.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn exponential_substep<const EXTERNAL_ROAD: bool, const ACTUATED: bool>(
    cfg: &Config,
    prop: &Propagator,
    t: f64,
    y: &mut State,
    p: &mut Point,
    road0: &Excitation,
    road1: &Excitation,
    external: &ExternalInputs,
    in_window: bool,
) -> Result<Option<f64>, ModelError> {
    let discard = |e: AirSpringError| ModelError::Discard {
        message: e.to_string(),
        last_successful_time: t,
    };
    let h = prop.substep;
    let tyre = &cfg.car.tyre;
    let f_act_rate1 = cfg.lane_f_act_rate::<ACTUATED>(t + h, external);
    let contact = p.tyre.contact;
    let m0 = mechanical(y);
    let (start, end) = (road0.road(), road1.road());
    // The road over the substep: the internal road's samples go into their own columns (the
    // tyre force of their Hermite interpolant, `Mechanics::free_road_hermite`); the external
    // road's Taylor polynomials make the tyre force's cubic.
    let external_cubic = EXTERNAL_ROAD
        .then(|| cfg.road_cubic::<EXTERNAL_ROAD>(t, (h, prop.inv_substep), start, end, external));
    let (mech, columns, w) = if contact {
        match &external_cubic {
            Some(cubic) => (
                &prop.contact,
                &prop.contact.free,
                std::array::from_fn::<f64, 4, _>(|j| {
                    tyre.k_t * cubic.q[j] + tyre.c_t * cubic.dq[j]
                }),
            ),
            None => (
                &prop.contact,
                &prop.contact.free_road_hermite,
                [start.q, start.dq, end.q, end.dq],
            ),
        }
    } else {
        match &prop.air {
            Some(air) => (air, &air.free, [-tyre.static_load, 0.0, 0.0, 0.0]),
            None => return Ok(None),
        }
    };
    let mut m1 = combine(
        columns,
        &[w[0], w[1], w[2], w[3], m0[0], m0[1], m0[2], m0[3]],
    );
    // The spring at the predicted end and its slopes, when there is a remainder to correct.
    let mut predicted_spring = None;
    if prop.nonlinear
        || p.remainder != 0.0
        || p.remainder_rate != 0.0
        || road1.f_act != 0.0
        || f_act_rate1 != 0.0
    {
        // The end's remainder predicted by extrapolating it linearly (the `predict` columns),
        // then corrected once (the difference along the end's Hermite columns).
        let (rho0, hrho0) = (p.remainder, h * p.remainder_rate);
        let predicted = add(m1, combine(&mech.predict, &[rho0, hrho0]));
        let z = predicted[0] - predicted[2];
        let (spring, slopes) = prop.spring.at_with_slopes(z).map_err(discard)?;
        let rho1 = spring.force + prop.k_air0 * z + road1.f_act;
        let hrho1 =
            h * ((prop.k_air0 - spring.stiffness) * (predicted[1] - predicted[3]) + f_act_rate1);
        m1 = add(
            predicted,
            combine(&mech.correct, &[rho1 - (rho0 + hrho0), hrho1 - hrho0]),
        );
        predicted_spring = Some((spring, slopes, z));
    }
    // The end's spring: the corrector moved the stroke by ~1e-11 m, so the predicted end's
    // spring carried there to first order is the law to rounding (`FastSpring::moved`).
    let z1 = m1[0] - m1[2];
    let spring1 = match &predicted_spring {
        Some((spring, slopes, z)) => prop.spring.moved(spring, slopes, *z, z1),
        None => prop.spring.at(z1),
    }
    .map_err(discard)?;
    let mut p1 = mechanics_point_with(cfg, prop, road1, f_act_rate1, m1, spring1);
    if p1.tyre.contact != contact {
        return Ok(None);
    }
    // The filter and the statistics' increments (zero outside the window and without the
    // evaluation).
    let mut x1 = [0.0; WK_STATES];
    let mut gain = [0.0; 5];
    if let Some(f) = &prop.filter {
        let mut u = [0.0; WK_STATES + 4];
        u[..WK_STATES].copy_from_slice(&y.as_slice()[WK..WK + WK_STATES]);
        u[WK_STATES..].copy_from_slice(&[p.a_s, h * p.jerk, p1.a_s, h * p1.jerk]);
        x1 = combine_filter(&f.columns, &u);
        p1 = with_filter(prop, p1, &FilterVector::from(x1));
        if in_window {
            let (a0, a1) = (p.a_w, p1.a_w);
            let (da0, da1) = (p.a_w_rate, p1.a_w_rate);
            let (a0_2, a1_2) = (a0 * a0, a1 * a1);
            gain[0] = corrected_trapezoid(h, a0_2, 2.0 * a0 * da0, a1_2, 2.0 * a1 * da1);
            gain[1] = corrected_trapezoid(
                h,
                a0_2 * a0_2,
                4.0 * a0_2 * a0 * da0,
                a1_2 * a1_2,
                4.0 * a1_2 * a1 * da1,
            );
            let (f0, f1) = (p.tyre.dynamic, p1.tyre.dynamic);
            let (df0, df1) = if contact {
                let ((q0, q1), (d0, d1)) = match &external_cubic {
                    Some(cubic) => (
                        RoadCubic::rates(&cubic.q, prop.inv_substep),
                        RoadCubic::rates(&cubic.dq, prop.inv_substep),
                    ),
                    None => RoadCubic::hermite_rates(start, end, prop.inv_substep),
                };
                (
                    tyre.k_t * (q0 - m0[3]) + tyre.c_t * (d0 - p.a_u),
                    tyre.k_t * (q1 - m1[3]) + tyre.c_t * (d1 - p1.a_u),
                )
            } else {
                (0.0, 0.0)
            };
            gain[2] = corrected_trapezoid(h, f0 * f0, 2.0 * f0 * df0, f1 * f1, 2.0 * f1 * df1);
            let (z0, z1) = (m0[0] - m0[2], m1[0] - m1[2]);
            let (dz0, dz1) = (m0[1] - m0[3], m1[1] - m1[3]);
            gain[3] = corrected_trapezoid(h, z0 * z0, 2.0 * z0 * dz0, z1 * z1, 2.0 * z1 * dz1);
            if !contact {
                gain[4] = h;
            }
        }
    }
    // One sum: an infinity or NaN anywhere makes it non-finite. It holds the end's state and
    // every instantaneous value the outputs are made of (the spring's are the law's, which
    // checks them), so that outputs made from this end are finite and may wait for the
    // first read (`outputs::step_end`).
    // A balanced tree, not a running sum (a chain of 30 dependent additions).
    let stroke1 = m1[0] - m1[2];
    let sum = ((((m1[0] + m1[1]) + (m1[2] + m1[3])) + ((x1[0] + x1[1]) + (x1[2] + x1[3])))
        + (((x1[4] + x1[5]) + (x1[6] + x1[7])) + ((gain[0] + gain[1]) + (gain[2] + gain[3]))))
        + ((((gain[4] + y[INT_AW2]) + (y[INT_AW4] + (y[INT_FT2] + y[INT_Z2])))
            + ((p1.a_s + p1.a_u) + (p1.tyre.dynamic + p1.body_force)))
            + ((p1.a_w + stroke1) + (road1.q + road1.dq)));
    if !sum.is_finite() {
        return Err(non_finite(t));
    }
    if p1.spring.stiffness > cfg.k_air_limit {
        return Err(stiffened(cfg, stroke1, p1.spring.stiffness, t));
    }
    y[Z_S] = m1[0];
    y[VZ_S] = m1[1];
    y[Z_U] = m1[2];
    y[VZ_U] = m1[3];
    if prop.filter.is_some() {
        y.as_mut_slice()[WK..WK + WK_STATES].copy_from_slice(&x1);
        if in_window {
            y[INT_AW2] += gain[0];
            y[INT_AW4] += gain[1];
            y[INT_FT2] += gain[2];
            y[INT_Z2] += gain[3];
            y[INT_OFF] += gain[4];
        }
    }
    *p = p1;
    Ok(Some(gain[0]))
}

/// What the fast lane is given: the configuration, its propagator, the end of the step, the
/// inputs, the time tolerance and the boundary snap (see [`Simulation::advance`]).
type LaneArgs<'a> = (
    &'a Config,
    &'a Propagator,
    f64,
    &'a ExternalInputs,
    f64,
    f64,
);

/// The fast lane's kind for this configuration and these inputs: (the road is an input, F_act
/// or its derivatives are non-zero).
#[inline(always)]
fn lane_kind(cfg: &Config, external: &ExternalInputs) -> (bool, bool) {
    (
        matches!(cfg.road, RoadInput::External),
        external.f_act != [0.0; 3],
    )
}

/// `a + b`, element by element.
#[inline(always)]
fn add<const N: usize>(a: [f64; N], b: [f64; N]) -> [f64; N] {
    std::array::from_fn(|i| a[i] + b[i])
}

impl Simulation {
    /// The spring at the end of the last substep when the exponential integrator took it:
    /// carried from the corrector's prediction (`FastSpring::moved`), so equal to the law only
    /// to rounding, and an FMU state keeps it to continue bit for bit.
    pub fn end_spring(&self) -> Option<SpringPoint> {
        match &self.cache {
            Some(Evaluation {
                time,
                end: End::Exponential { point, .. },
                ..
            }) if *time == self.time => Some(point.spring),
            _ => None,
        }
    }

    /// Restores [`Simulation::end_spring`] from an FMU state: the cached end of the last
    /// substep with that spring, so the next substep starts from the numbers the saved model
    /// had. Refused unless it is the law at the state's stroke to 1e-9 (relative): a state
    /// cannot carry another spring.
    pub fn restore_end_spring(
        &mut self,
        cfg: &Config,
        external: &ExternalInputs,
        spring: SpringPoint,
    ) -> Result<(), String> {
        let Some(prop) = &cfg.propagator else {
            return Ok(());
        };
        let t = self.time;
        let stroke = self.y[Z_S] - self.y[Z_U];
        let law = prop.spring.at(stroke).map_err(|e| e.to_string())?;
        let close = |a: f64, b: f64, scale: f64| (a - b).abs() <= 1e-9 * scale;
        let force_scale = cfg.car.air_spring.static_force().abs() + law.force.abs();
        if !(close(spring.force, law.force, force_scale)
            && close(spring.pressure, law.pressure, law.pressure)
            && close(spring.stiffness, law.stiffness, law.stiffness.abs()))
        {
            return Err(format!(
                "sim.end_spring = {spring:?} is not the air spring at the saved stroke \
                 z_susp = {stroke} m ({law:?})"
            ));
        }
        let excitation = cfg.excitation_at(t, external);
        let f_act_rate = cfg.f_act_rate(t, external);
        let mechanics = mechanics_point_with(
            cfg,
            prop,
            &excitation,
            f_act_rate,
            mechanical(&self.y),
            spring,
        );
        let point = with_filter(prop, mechanics, &filter_state(&self.y));
        self.cache = Some(Evaluation {
            time: t,
            in_window: t >= cfg.evaluation_start - BOUNDARY_SNAP_FRACTION * cfg.substep,
            excitation,
            end: End::Exponential { point, stroke },
        });
        Ok(())
    }

    /// At `time` in state `y`, before any evaluation window.
    pub fn at_rest(time: f64, y: State) -> Self {
        Simulation {
            time,
            y,
            window_time: 0.0,
            peak_a_w: 0.0,
            running: RunningRms::default(),
            cache: None,
        }
    }

    /// Integrates to `t_end` (s since the start); returns the number of substeps taken. A
    /// Discard's `last_successful_time` is in time since the start, too. Inlined into the
    /// FMI layers' doStep (a call and its spills cost more than the layer's checks).
    #[cfg_attr(feature = "trivial-model", allow(dead_code))]
    #[inline(always)]
    pub fn advance(
        &mut self,
        cfg: &Config,
        t_end: f64,
        external: &ExternalInputs,
    ) -> Result<usize, ModelError> {
        // Absolute, tied to the substep; never below what a double resolves at t_end. (Neither
        // is NaN, `ulp` of a non-finite time being infinite: a plain comparison, not `f64::max`
        // with its NaN cases.)
        let larger = |a: f64, b: f64| if a >= b { a } else { b };
        let eps = larger(1e-9 * cfg.substep, 8.0 * ulp(t_end));
        // How far a boundary of the window or of an MTVV bin may move to the end of a substep
        // instead of cutting a sliver off it (see `BOUNDARY_SNAP_FRACTION`).
        let snap = larger(eps, BOUNDARY_SNAP_FRACTION * cfg.substep);
        let mut substeps = 0;
        // Regular substeps first: most calls are nothing else.
        let lane = cfg
            .propagator
            .as_ref()
            .filter(|_| cfg.road_node_interval.is_none());
        if let Some(prop) = lane {
            substeps += self.regular_run(cfg, prop, t_end, external, eps, snap)?;
        }
        if t_end - self.time > eps {
            return self.advance_further(cfg, t_end, external, (eps, snap), substeps);
        }
        Ok(substeps)
    }

    /// The rest of [`Self::advance`] after the regular substeps it began with (`substeps` of
    /// them): the substeps cut short by a boundary or by the communication point, the ones in
    /// which the tyre's contact changes, and the regular ones after them. Out of line, so that
    /// a call that is regular substeps only runs no more than its test.
    #[inline(never)]
    fn advance_further(
        &mut self,
        cfg: &Config,
        t_end: f64,
        external: &ExternalInputs,
        (eps, snap): (f64, f64),
        mut substeps: usize,
    ) -> Result<usize, ModelError> {
        let lane = cfg
            .propagator
            .as_ref()
            .filter(|_| cfg.road_node_interval.is_none());
        while t_end - self.time > eps {
            if substeps > 0
                && let Some(prop) = lane
            {
                let run = self.regular_run(cfg, prop, t_end, external, eps, snap)?;
                substeps += run;
                if run > 0 {
                    continue;
                }
            }
            let t = self.time;
            let in_window = t >= cfg.evaluation_start - snap;
            // Next boundary no substep may straddle: window start, then the MTVV bins.
            let boundary = if in_window {
                cfg.evaluation_start + (self.running.completed_bins() + 1) as f64 * MTVV_BIN
            } else {
                cfg.evaluation_start
            };
            let mut step = cfg.substep.min(t_end - t);
            let mut t_next = if step >= t_end - t - eps {
                t_end
            } else {
                t + step
            };
            let mut hits_boundary = boundary <= t_next + snap;
            if hits_boundary && boundary < t_next - snap {
                step = boundary - t;
                t_next = boundary;
            }
            // Otherwise a boundary within `snap` of the substep's end is that end (the
            // communication point, so the FMU's clock stays the importer's).
            // For a car faster than the road's node rate, substeps also end where the tyre
            // crosses a node of the road grid: the interpolated road's curvature jumps there,
            // and RK4 keeps its order only over a smooth right-hand side.
            if let Some(node) = cfg.next_road_node(t, eps)
                && node < t_next - eps
            {
                t_next = node;
                step = t_next - t;
                hits_boundary = false;
            }
            let y0 = self.y;
            let discard = |e: AirSpringError| ModelError::Discard {
                message: e.to_string(),
                last_successful_time: t,
            };
            // The road once per distinct time. The internal road is a function of time alone,
            // so the end of the last substep gives its start; the inputs may have changed at
            // the communication point.
            let road_start = match (&cfg.road, &self.cache) {
                (RoadInput::Internal { .. }, Some(c)) if c.time == t => {
                    cfg.excitation_on(t, external, c.excitation.road())
                }
                _ => cfg.excitation_at(t, external),
            };
            let road_end = cfg.excitation_at(t_next, external);
            if let Some(prop) = &cfg.propagator
                && (step - prop.substep).abs() <= eps
            {
                let f_act_rate = cfg.f_act_rate(t, external);
                let p0 = match &self.cache {
                    Some(Evaluation {
                        time,
                        excitation,
                        end: End::Exponential { point: p, .. },
                        ..
                    }) if *time == t && *excitation == road_start && p.f_act_rate == f_act_rate => {
                        *p
                    }
                    _ => point_at(cfg, prop, &road_start, f_act_rate, &y0).map_err(discard)?,
                };
                let (mut y1, mut p1) = (y0, p0);
                let substep = match lane_kind(cfg, external) {
                    (false, false) => exponential_substep::<false, false>,
                    (false, true) => exponential_substep::<false, true>,
                    (true, false) => exponential_substep::<true, false>,
                    (true, true) => exponential_substep::<true, true>,
                };
                if let Some(energy) = substep(
                    cfg,
                    prop,
                    t,
                    &mut y1,
                    &mut p1,
                    &road_start,
                    &road_end,
                    external,
                    in_window,
                )? {
                    let stroke = y1[Z_S] - y1[Z_U];
                    self.cache = Some(Evaluation {
                        time: t_next,
                        in_window: t_next >= cfg.evaluation_start - snap,
                        excitation: road_end,
                        end: End::Exponential { point: p1, stroke },
                    });
                    self.y = y1;
                    self.commit(t_next, step, in_window, hits_boundary, energy, p1.a_w);
                    substeps += 1;
                    continue;
                }
            }
            // The midpoint of RK4's stages 2 and 3.
            let road_mid = cfg.excitation_at(t + step / 2.0, external);
            let (k1, contact0) = match &self.cache {
                Some(Evaluation {
                    time,
                    in_window: w,
                    excitation,
                    end: End::Rk4 { dy, now },
                }) if *time == t && *w == in_window && *excitation == road_start => {
                    (*dy, now.acc.tyre.contact)
                }
                _ => {
                    let (dy, now) = cfg.rhs(road_start, &y0, in_window).map_err(discard)?;
                    (dy, now.acc.tyre.contact)
                }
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
                return Err(non_finite(t));
            }
            // The new state must be inside the spring's domain too; its right-hand side is the
            // next substep's first stage.
            let mut in_window_next = t_next >= cfg.evaluation_start - snap;
            let (mut dy_end, mut now) = cfg.rhs(road_end, &y1, in_window_next).map_err(discard)?;
            let mut y1 = y1;
            if now.acc.tyre.contact != contact0
                && let Some(crossing) = locate_contact_change(
                    cfg,
                    external,
                    Substep {
                        t,
                        step,
                        y0,
                        k1,
                        in_window,
                        road_start,
                        road_end,
                    },
                    &y1,
                )
                .map_err(discard)?
            {
                step = crossing.step;
                t_next = t + step;
                hits_boundary = false;
                y1 = crossing.y;
                in_window_next = t_next >= cfg.evaluation_start - snap;
                (dy_end, now) = cfg
                    .rhs(cfg.excitation_at(t_next, external), &y1, in_window_next)
                    .map_err(discard)?;
            }
            // The lift-off time is counted per substep, exactly: substeps end where the contact
            // changes, so the whole substep is on the side it started on. RK4 over the 0/1
            // integrand would count a stage evaluated just across the crossing, up to step/6
            // per event (first order: 0.1 % of the lift-off fraction at c_t = 1e5 N.s/m).
            if in_window {
                y1[INT_OFF] = y0[INT_OFF] + if contact0 { 0.0 } else { step };
            }
            // The substep was chosen for the spring's stiffness near design height; a spring
            // that stiffened beyond what it resolves would give unconverged numbers (the
            // linear spring's limit is infinite).
            if cfg.k_air_limit.is_finite() {
                let stroke = now.stroke;
                let spring = &cfg.car.air_spring;
                if spring.stiffer_than(stroke, now.acc.pressure, cfg.k_air_limit) {
                    let k_air = spring.stiffness_at(stroke, now.acc.pressure);
                    return Err(stiffened(cfg, stroke, k_air, t));
                }
            }
            self.cache = Some(Evaluation {
                time: t_next,
                in_window: in_window_next,
                excitation: now.excitation,
                end: End::Rk4 { dy: dy_end, now },
            });
            self.y = y1;
            self.commit(
                t_next,
                step,
                in_window,
                hits_boundary,
                y1[INT_AW2] - y0[INT_AW2],
                now.a_w,
            );
            substeps += 1;
        }
        Ok(substeps)
    }

    /// The fast lane: regular substeps of the exponential integrator one after another, the
    /// start of each the end of the last, for as long as nothing needs the general loop of
    /// [`Simulation::advance`]. Stops before a substep that is cut short (by the communication
    /// point or a boundary of the window or of an MTVV bin) and at one in which the tyre's
    /// contact changes; the general loop takes that one. The numbers are those of the general
    /// loop's exponential substeps: the same function, the same order.
    #[inline]
    fn regular_run(
        &mut self,
        cfg: &Config,
        prop: &Propagator,
        t_end: f64,
        external: &ExternalInputs,
        eps: f64,
        snap: f64,
    ) -> Result<usize, ModelError> {
        let args = (cfg, prop, t_end, external, eps, snap);
        match lane_kind(cfg, external) {
            (false, false) => self.regular_run_as::<false, false>(args),
            (false, true) => self.regular_run_as::<false, true>(args),
            (true, false) => self.regular_run_as::<true, false>(args),
            (true, true) => self.regular_run_as::<true, true>(args),
        }
    }

    /// [`Simulation::regular_run`] for one kind of road and actuator (see
    /// [`Config::lane_excitation`]).
    #[inline(never)]
    fn regular_run_as<const EXTERNAL_ROAD: bool, const ACTUATED: bool>(
        &mut self,
        (cfg, prop, t_end, external, eps, snap): LaneArgs,
    ) -> Result<usize, ModelError> {
        let h = prop.substep;
        let t = self.time;
        if t_end - t < h - eps {
            return Ok(0);
        }
        // The start: the internal road is a function of time alone, so the end of the last
        // substep gives it; the inputs may have changed at the communication point.
        let f_act_rate = cfg.lane_f_act_rate::<ACTUATED>(t, external);
        let (road0, cached) = match (&self.cache, EXTERNAL_ROAD) {
            (Some(c), false) if c.time == t => {
                let f_act = cfg.lane_f_act::<ACTUATED>(t, external);
                // The other fields are the cache's own, so only F_act and its rate can differ
                // (none is NaN, which would differ from itself: the inputs are finite, and so
                // is the road).
                let exponential = matches!(&c.end, End::Exponential { point, .. }
                    if point.f_act_rate == f_act_rate);
                (
                    Excitation {
                        f_act,
                        ..c.excitation
                    },
                    exponential && f_act == c.excitation.f_act,
                )
            }
            _ => {
                let road0 = cfg.lane_excitation::<EXTERNAL_ROAD, ACTUATED>(t, external);
                let cached = matches!(&self.cache, Some(Evaluation {
                        time,
                        excitation,
                        end: End::Exponential { point, .. },
                        ..
                    }) if *time == t && *excitation == road0 && point.f_act_rate == f_act_rate);
                (road0, cached)
            }
        };
        if !cached {
            let stroke = self.y[Z_S] - self.y[Z_U];
            let point = match &self.cache {
                // Only the inputs changed at the communication point (an importer's road, F_act):
                // the state is the last substep's end, so its spring is the one that substep
                // carried there (`FastSpring::moved`, the one the next substep starts from when
                // nothing changes), not the law evaluated again.
                Some(Evaluation {
                    time,
                    end: End::Exponential { point, stroke: s },
                    ..
                }) if *time == t && *s == stroke => with_filter(
                    prop,
                    mechanics_point_with(
                        cfg,
                        prop,
                        &road0,
                        f_act_rate,
                        mechanical(&self.y),
                        point.spring,
                    ),
                    &filter_state(&self.y),
                ),
                _ => point_at(cfg, prop, &road0, f_act_rate, &self.y).map_err(|e| {
                    ModelError::Discard {
                        message: e.to_string(),
                        last_successful_time: t,
                    }
                })?,
            };
            self.cache = Some(Evaluation {
                time: t,
                in_window: t >= cfg.evaluation_start - snap,
                excitation: road0,
                end: End::Exponential { point, stroke },
            });
        }
        let mut taken = 0;
        loop {
            let t = self.time;
            let remaining = t_end - t;
            if remaining < h - eps {
                break;
            }
            let (t_next, step) = if remaining <= h + eps {
                // Neither is NaN: a plain comparison (f64::min's NaN cases cost more).
                (t_end, if remaining < h { remaining } else { h })
            } else {
                (t + h, h)
            };
            let in_window = t >= cfg.evaluation_start - snap;
            let boundary = if in_window {
                cfg.evaluation_start + (self.running.completed_bins() + 1) as f64 * MTVV_BIN
            } else {
                cfg.evaluation_start
            };
            let hits_boundary = boundary <= t_next + snap;
            if hits_boundary && boundary < t_next - snap {
                break;
            }
            let road1 = cfg.lane_excitation::<EXTERNAL_ROAD, ACTUATED>(t_next, external);
            // The cache holds the exponential integrator's end data (made so above).
            let Some(Evaluation {
                excitation: cache_road,
                end: End::Exponential { point, .. },
                ..
            }) = &mut self.cache
            else {
                break;
            };
            let Some(energy) = exponential_substep::<EXTERNAL_ROAD, ACTUATED>(
                cfg,
                prop,
                t,
                &mut self.y,
                point,
                cache_road,
                &road1,
                external,
                in_window,
            )?
            else {
                break;
            };
            *cache_road = road1;
            let a_w = point.a_w;
            self.commit(t_next, step, in_window, hits_boundary, energy, a_w);
            taken += 1;
        }
        if taken > 0
            && let Some(Evaluation {
                time,
                in_window,
                end: End::Exponential { stroke, .. },
                ..
            }) = &mut self.cache
        {
            *time = self.time;
            *in_window = self.time >= cfg.evaluation_start - snap;
            *stroke = self.y[Z_S] - self.y[Z_U];
        }
        Ok(taken)
    }

    /// Takes the substep of `step` s to `t_next` (the state already stored), with the
    /// statistics beside the state: `energy` is the substep's share of the integral of a_w^2.
    #[inline(always)]
    fn commit(
        &mut self,
        t_next: f64,
        step: f64,
        in_window: bool,
        hits_boundary: bool,
        energy: f64,
        a_w: f64,
    ) {
        self.time = t_next;
        if in_window {
            self.window_time += step;
            self.running.accumulate(energy);
            if hits_boundary {
                self.running.close_bin();
            }
            // a_w is finite (the substep checked it): a plain comparison.
            let magnitude = a_w.abs();
            if magnitude > self.peak_a_w {
                self.peak_a_w = magnitude;
            }
        }
    }
}

/// The Discard of a state that overflowed.
#[cold]
#[inline(never)]
fn non_finite(t: f64) -> ModelError {
    ModelError::Discard {
        message: "the state became non-finite (the suspension left its physical range)".into(),
        last_successful_time: t,
    }
}

/// One RK4 substep's fixed data: its start, length, first stage and roads.
struct Substep {
    t: f64,
    step: f64,
    y0: State,
    k1: State,
    in_window: bool,
    road_start: Excitation,
    road_end: Excitation,
}

/// Where the substep ends instead.
struct Crossing {
    step: f64,
    y: State,
}

/// The wheel left or met the road inside the substep: the right-hand side has a kink there, so
/// the substep ends at the crossing of the contact indicator F_s + F_t (Illinois regula falsi on
/// the substep's length) and RK4 keeps its order on both sides. `None` if the crossing is the
/// substep's end. Cold: lift-off is rare, and the hot loop stays small.
#[cold]
#[inline(never)]
fn locate_contact_change(
    cfg: &Config,
    external: &ExternalInputs,
    sub: Substep,
    y1: &State,
) -> Result<Option<Crossing>, AirSpringError> {
    let Substep {
        t,
        step,
        y0,
        k1,
        in_window,
        road_start,
        road_end,
    } = sub;
    let rk4 = |s: f64| -> Result<State, AirSpringError> {
        let (mid, end) = (
            cfg.excitation_at(t + s / 2.0, external),
            cfg.excitation_at(t + s, external),
        );
        let (k2, _) = cfg.rhs(mid, &(y0 + k1 * (s / 2.0)), in_window)?;
        let (k3, _) = cfg.rhs(mid, &(y0 + k2 * (s / 2.0)), in_window)?;
        let (k4, _) = cfg.rhs(end, &(y0 + k3 * s), in_window)?;
        Ok(y0 + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (s / 6.0))
    };
    let tyre = &cfg.car.tyre;
    let indicator = |y: &State, r: Excitation| tyre.contact_indicator(r.q - y[Z_U], r.dq - y[VZ_U]);
    let (mut lo, mut hi) = (0.0, step);
    let (mut g_lo, mut g_hi) = (indicator(&y0, road_start), indicator(y1, road_end));
    let mut side = 0;
    for _ in 0..60 {
        if hi - lo <= 1e-9 * step || g_hi == g_lo {
            break;
        }
        let mut s = (lo * g_hi - hi * g_lo) / (g_hi - g_lo);
        if !(s > lo && s < hi) {
            s = 0.5 * (lo + hi);
        }
        let g = indicator(&rk4(s)?, cfg.excitation_at(t + s, external));
        if (g > 0.0) == (g_lo > 0.0) {
            (lo, g_lo) = (s, g);
            if side == -1 {
                g_hi *= 0.5;
            }
            side = -1;
        } else {
            (hi, g_hi) = (s, g);
            if side == 1 {
                g_lo *= 0.5;
            }
            side = 1;
        }
    }
    // The first length on the new side, never a vanishing substep.
    let s = hi.max((1e-6 * cfg.substep).min(step));
    if s < step {
        Ok(Some(Crossing {
            step: s,
            y: rk4(s)?,
        }))
    } else {
        Ok(None)
    }
}

/// The Discard of a spring that stiffened beyond what the substep resolves.
#[cold]
#[inline(never)]
fn stiffened(cfg: &Config, stroke: f64, k_air: f64, t: f64) -> ModelError {
    let spring = &cfg.car.air_spring;
    let volume = spring.volume(stroke);
    let what = if volume < 0.5 * spring.v_0 {
        format!(
            "air-spring volume collapsed to V_e = {volume:.4e} m3 ({:.0} % of V_0; bump stops are \
             not modelled)",
            100.0 * volume / spring.v_0
        )
    } else {
        format!("the air spring stiffened (V_e = {volume:.4e} m3)")
    };
    ModelError::Discard {
        message: format!(
            "{what}: at z_susp = {stroke:.6} m its stiffness k_air = {k_air:.4e} N/m is beyond \
             what substeps of {:.3e} s resolve (k_air <= {:.4e} N/m); lower maxSolverStep to go on",
            cfg.substep, cfg.k_air_limit
        ),
        last_successful_time: t,
    }
}

#[cfg(test)]
mod tests {
    use crate::model::Model;
    use crate::model_description::RoadClass;

    /// The statistics of issue 15's accuracy target.
    fn statistics(m: &Model) -> [(&'static str, f64); 6] {
        let o = &m.variables.outputs;
        [
            ("a_wb", o.a_wb),
            ("DLC", o.DLC),
            ("VDV", o.VDV),
            ("MTVV", o.MTVV),
            ("z_susp_rms", o.z_susp_rms),
            ("liftOffFraction", o.liftOffFraction),
        ]
    }

    /// Runs `duration` s in communication steps of `comm` s with maxSolverStep `h`; `rk4`
    /// takes every substep by RK4 (the integrator before the exponential one).
    fn run(class: RoadClass, h: f64, duration: f64, comm: f64, rk4: bool) -> Model {
        let mut m = Model::new();
        let p = &mut m.variables.parameters;
        p.roadClass = class;
        p.maxSolverStep = h;
        p.evaluationStart = 2.0;
        m.setup_experiment(0.0, Some(duration));
        m.initialize().unwrap();
        if rk4 {
            m.use_rk4_only();
        }
        let steps = (duration / comm).round() as usize;
        for _ in 0..steps {
            m.do_step(comm).unwrap();
        }
        m
    }

    /// a_w and its rate from the filter's taps alone are the full products `c . x + d a_s` and
    /// `ca . x + cb a_s + d j_s`, summed as a balanced tree, bit for bit: the ISO Wk filter's
    /// structure holds (`Filter::taps_hold`) at every substep, and the dropped terms are exact
    /// zeros. Filter states of every magnitude and sign, a_s and jerk nonzero.
    #[test]
    fn a_w_from_the_taps_is_the_full_product() {
        let cfg = &*crate::model::default_config();
        let prop = cfg.propagator.as_ref().expect("the exponential integrator");
        let f = prop.filter.as_ref().expect("the evaluation on");
        assert!(f.taps_hold());
        for h in [1e-4, 1e-3, 5e-3] {
            let filter = super::super::exponential::Propagator::new(&cfg.car, &cfg.wk, true, h);
            assert!(filter.is_usable(), "{h}");
        }
        // A filter that reads a state off the taps is not the exponential integrator's.
        let mut broken = f.clone();
        broken.c[0] = 1e-300;
        assert!(!broken.taps_hold());
        let pairwise = |a: &super::FilterVector, b: &super::FilterVector| {
            let p: [f64; 8] = std::array::from_fn(|i| a[i] * b[i]);
            ((p[0] + p[1]) + (p[2] + p[3])) + ((p[4] + p[5]) + (p[6] + p[7]))
        };
        let point = super::mechanics_point(
            cfg,
            prop,
            &cfg.excitation_at(0.0, &Default::default()),
            0.0,
            [0.01, -0.3, 0.002, 0.5],
        )
        .unwrap();
        assert!(point.a_s != 0.0 && point.jerk != 0.0);
        for k in 0..200 {
            let x = super::FilterVector::from_fn(|i, _| {
                let v = ((k * 8 + i) as f64 * 0.737).sin();
                v * 10f64.powi((k % 13) as i32 - 6)
            });
            let p = super::with_filter(prop, point, &x);
            assert_eq!(p.a_w, pairwise(&f.c, &x) + f.d * point.a_s);
            assert_eq!(
                p.a_w_rate,
                pairwise(&f.ca, &x) + f.cb * point.a_s + f.d * point.jerk
            );
        }
    }

    /// Issue 15's accuracy target: each statistic within 1e-7 (relative) of the converged
    /// reference at 1/16 of the substep, class B at 20 m/s and class E with lift-off (the
    /// default tyreLiftOff = true; the wheel is off the road 23 % of the time there). Also
    /// checks that the fast path ran, and prints the errors beside RK4's for the docs
    /// (`cargo test --release accuracy -- --nocapture`).
    #[test]
    fn statistics_are_within_1e_7_of_the_converged_reference() {
        let duration = 12.0;
        for class in [RoadClass::B, RoadClass::E] {
            let reference = run(class, 1e-3 / 16.0, duration, 0.01, false);
            let fast = run(class, 1e-3, duration, 0.01, false);
            let rk4 = run(class, 1e-3, duration, 0.01, true);
            assert!(fast.config.as_ref().unwrap().propagator.is_some());
            let lift_off = fast.variables.outputs.liftOffFraction;
            assert_eq!(lift_off > 0.1, class == RoadClass::E, "{lift_off}");
            for (((name, r), (_, f)), (_, k)) in statistics(&reference)
                .iter()
                .zip(statistics(&fast))
                .zip(statistics(&rk4))
            {
                if *name == "liftOffFraction" {
                    continue;
                }
                let (e_fast, e_rk4) = ((f - r) / r, (k - r) / r);
                println!("class {class:?} {name}: exponential {e_fast:.2e}, RK4 {e_rk4:.2e}");
                assert!(e_fast.abs() <= 1e-7, "class {class:?} {name}: {f} vs {r}");
                // Not the RK4 result by another name.
                assert_ne!(f, k, "{name}");
            }
        }
    }
}
