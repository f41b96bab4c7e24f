//! The right-hand side of the whole ODE: eqs. 1-2 of the car, the Wk filter driven by the
//! body acceleration, and the integrands of the statistics (eqs. 11-12, VDV, lift-off time),
//! which grow only inside the evaluation window.
//!
//! With bodySource = External (a corner module) the body's displacement and velocity at the
//! mount are inputs, not states the FMU integrates: eq. 2 is replaced by the body motion the
//! inputs z_body, vz_body give (extrapolated with their derivatives), and the states z_s, vz_s
//! follow it (der(z_s) = vz_s, der(vz_s) = the rate of vz_body).

use crate::comfort::WK_STATES;
use crate::model_description::BodySource;
use crate::physics::{Accelerations, AirSpringError, MechanicalState, RoadPoint};

use super::config::{Config, RoadInput};
use super::state::{INT_AW2, INT_AW4, INT_FT2, INT_OFF, INT_Z2, State, VZ_S, VZ_U, WK, Z_S, Z_U};

/// The Real inputs over one communication step: their values at the step's start and their
/// first and second time derivatives (fmi2SetRealInputDerivatives), extrapolated as Taylor
/// polynomials (held when the derivatives are 0).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ExternalInputs {
    /// Start of the step the polynomials are anchored at, s since the experiment's start.
    pub t0: f64,
    /// q_in and its first and second time derivatives.
    pub q: [f64; 3],
    /// dq_in and its derivatives.
    pub dq: [f64; 3],
    /// z_body and its derivatives.
    pub z_body: [f64; 3],
    /// vz_body and its derivatives.
    pub vz_body: [f64; 3],
    /// F_act and its derivatives.
    pub f_act: [f64; 3],
}

/// A Taylor polynomial `c` at `tau` after its anchor.
#[inline]
fn poly(c: &[f64; 3], tau: f64) -> f64 {
    c[0] + tau * (c[1] + 0.5 * tau * c[2])
}

/// The polynomial's rate of change at `tau`.
#[inline]
fn rate(c: &[f64; 3], tau: f64) -> f64 {
    c[1] + tau * c[2]
}

/// The body's motion at the mount (bodySource = External), from the inputs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BodyMotion {
    /// Displacement from static equilibrium, m (z_body).
    pub z: f64,
    /// Velocity, m/s (vz_body).
    pub vz: f64,
    /// Acceleration, m/s2: the rate of vz_body's extrapolation (0 when vz_body is held).
    pub a: f64,
}

/// Everything that drives the model from outside at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Excitation {
    /// Road elevation under the tyre, m.
    pub q: f64,
    /// Its time rate, m/s.
    pub dq: f64,
    /// Actuator force between body and wheel, N (F_act, positive pushing them apart).
    pub f_act: f64,
    /// The body's motion from the inputs (bodySource = External); zero when the FMU
    /// integrates the sprung mass ([`Config::external_body`] tells which).
    pub body: BodyMotion,
}

impl Excitation {
    #[inline]
    pub fn road(&self) -> RoadPoint {
        RoadPoint {
            q: self.q,
            dq: self.dq,
        }
    }
}

/// The road over one substep as cubics in the substep's fraction `s` in [0, 1]: elevation
/// `q(s) = sum a_j s^j` and its rate `dq(s) = sum d_j s^j` (the exponential integrator's input).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct RoadCubic {
    pub q: [f64; 4],
    pub dq: [f64; 4],
}

impl RoadCubic {
    /// The cubic Hermite interpolant of the samples `start` and `end` over a substep of `h` s
    /// (`inv_h` = 1 / h) and its time rate: the internal road between two grid nodes.
    #[inline(always)]
    pub fn hermite(start: RoadPoint, end: RoadPoint, (h, inv_h): (f64, f64)) -> Self {
        let (q0, q1, r0, r1) = (start.q, end.q, h * start.dq, h * end.dq);
        let q = [
            q0,
            r0,
            3.0 * (q1 - q0) - 2.0 * r0 - r1,
            2.0 * (q0 - q1) + r0 + r1,
        ];
        RoadCubic {
            q,
            dq: [q[1] * inv_h, 2.0 * q[2] * inv_h, 3.0 * q[3] * inv_h, 0.0],
        }
    }

    /// d/dt of `c` at the substep's start and end, for a substep of `1 / inv_h` s.
    #[inline]
    pub fn rates(c: &[f64; 4], inv_h: f64) -> (f64, f64) {
        (c[1] * inv_h, (c[1] + 2.0 * c[2] + 3.0 * c[3]) * inv_h)
    }

    /// For the cubic Hermite interpolant of `start` and `end` over a substep of `h = 1 / inv_h`
    /// s: its rate at both ends (the samples' own dq) and the rate of its dq there (q'' of the
    /// cubic, `6 (q_1 - q_0) / h^2 - (4 dq_0 + 2 dq_1) / h` at the start and `6 (q_0 - q_1) /
    /// h^2 + (2 dq_0 + 4 dq_1) / h` at the end).
    #[inline(always)]
    pub fn hermite_rates(start: RoadPoint, end: RoadPoint, inv_h: f64) -> ((f64, f64), (f64, f64)) {
        let chord = 6.0 * (end.q - start.q) * inv_h;
        let (r0, r1) = (start.dq, end.dq);
        (
            (r0, r1),
            (
                (chord - (4.0 * r0 + 2.0 * r1)) * inv_h,
                ((2.0 * r0 + 4.0 * r1) - chord) * inv_h,
            ),
        )
    }
}

/// What one right-hand-side evaluation gives besides the derivatives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Instant {
    pub acc: Accelerations,
    pub excitation: Excitation,
    /// Suspension stroke z_s - z_u the laws were evaluated at, m (with bodySource = External
    /// the body's displacement is z_body's).
    pub stroke: f64,
    pub a_w: f64,
}

impl Config {
    /// Whether the body's motion comes from the inputs (bodySource = External).
    #[inline]
    pub fn external_body(&self) -> bool {
        self.body == BodySource::External
    }

    /// The road's elevation and rate at `t` s since the start: the internal road's sample
    /// (unless `internal` is false, which the fast lane's compile-time specialisation uses to
    /// leave that code out), else the inputs q_in, dq_in, held over the communication step or
    /// following the derivatives the importer set (canInterpolateInputs = true).
    #[inline(always)]
    fn road_at(&self, t: f64, inputs: &ExternalInputs, internal: bool) -> (f64, f64) {
        match &self.road {
            RoadInput::Internal {
                profile,
                speed,
                start,
            } if internal => {
                let (q, slope) = profile.sample(start + speed * t);
                (q, speed * slope)
            }
            _ => {
                let tau = t - inputs.t0;
                (poly(&inputs.q, tau), poly(&inputs.dq, tau))
            }
        }
    }

    /// The road, actuator force and (External) body motion at `t` s since the experiment's
    /// start.
    #[inline(always)]
    pub fn excitation_at(&self, t: f64, inputs: &ExternalInputs) -> Excitation {
        let (q, dq) = self.road_at(t, inputs, true);
        self.excitation_on(t, inputs, RoadPoint { q, dq })
    }

    /// [`Config::excitation_at`] for the exponential integrator's fast lane (bodySource =
    /// Internal), specialised at compile time: `EXTERNAL_ROAD` whether the road is the input
    /// q_in, dq_in (else the internal road), `ACTUATED` whether F_act or its derivatives are
    /// non-zero (else F_act is 0). The same numbers as `excitation_at` for such a
    /// configuration, without the other cases' code (whose loop invariants the compiler would
    /// otherwise hoist, and spill, on every call).
    #[inline(always)]
    pub(super) fn lane_excitation<const EXTERNAL_ROAD: bool, const ACTUATED: bool>(
        &self,
        t: f64,
        inputs: &ExternalInputs,
    ) -> Excitation {
        let (q, dq) = self.road_at(t, inputs, !EXTERNAL_ROAD);
        Excitation {
            q,
            dq,
            f_act: self.lane_f_act::<ACTUATED>(t, inputs),
            body: BodyMotion::default(),
        }
    }

    /// F_act at `t` for the fast lane (see [`Config::lane_excitation`]).
    #[inline(always)]
    pub(super) fn lane_f_act<const ACTUATED: bool>(&self, t: f64, inputs: &ExternalInputs) -> f64 {
        if ACTUATED {
            poly(&inputs.f_act, t - inputs.t0)
        } else {
            0.0
        }
    }

    /// [`Config::f_act_rate`] for the fast lane (see [`Config::lane_excitation`]).
    #[inline(always)]
    pub(super) fn lane_f_act_rate<const ACTUATED: bool>(
        &self,
        t: f64,
        inputs: &ExternalInputs,
    ) -> f64 {
        if ACTUATED {
            self.f_act_rate(t, inputs)
        } else {
            0.0
        }
    }

    /// [`Config::excitation_at`] with the road already known (the internal road's sample at
    /// `t` from the end of the last substep).
    #[inline(always)]
    pub fn excitation_on(&self, t: f64, inputs: &ExternalInputs, road: RoadPoint) -> Excitation {
        let tau = t - inputs.t0;
        let body = if self.external_body() {
            BodyMotion {
                z: poly(&inputs.z_body, tau),
                vz: poly(&inputs.vz_body, tau),
                a: rate(&inputs.vz_body, tau),
            }
        } else {
            BodyMotion::default()
        };
        Excitation {
            q: road.q,
            dq: road.dq,
            f_act: poly(&inputs.f_act, tau),
            body,
        }
    }

    /// The actuator force's rate of change at `t`, N/s (0 when F_act is held).
    #[inline]
    pub fn f_act_rate(&self, t: f64, inputs: &ExternalInputs) -> f64 {
        rate(&inputs.f_act, t - inputs.t0)
    }

    /// The mechanical state the laws see: the states, with the body's motion from the inputs
    /// when bodySource = External.
    #[inline]
    pub(super) fn mechanical_state(&self, excitation: &Excitation, y: &State) -> MechanicalState {
        let (z_s, vz_s) = if self.external_body() {
            (excitation.body.z, excitation.body.vz)
        } else {
            (y[Z_S], y[VZ_S])
        };
        MechanicalState {
            z_s,
            vz_s,
            z_u: y[Z_U],
            vz_u: y[VZ_U],
        }
    }

    /// The road over the substep from `t` to `t + h` (`inv_h` = 1 / h) with the samples
    /// `start` and `end` there: the internal road as the cubic Hermite interpolant of (q, dq)
    /// at both ends (the road itself between two grid nodes), the external road's Taylor
    /// polynomials exactly.
    #[inline(always)]
    pub(super) fn road_cubic<const EXTERNAL_ROAD: bool>(
        &self,
        t: f64,
        (h, inv_h): (f64, f64),
        start: RoadPoint,
        end: RoadPoint,
        external: &ExternalInputs,
    ) -> RoadCubic {
        match &self.road {
            RoadInput::Internal { .. } if !EXTERNAL_ROAD => {
                RoadCubic::hermite(start, end, (h, inv_h))
            }
            _ => {
                let tau = t - external.t0;
                let taylor = |value: f64, c: &[f64; 3]| {
                    [value, h * (c[1] + tau * c[2]), 0.5 * h * h * c[2], 0.0]
                };
                RoadCubic {
                    q: taylor(start.q, &external.q),
                    dq: taylor(start.dq, &external.dq),
                }
            }
        }
    }

    /// Right-hand side of the whole ODE; the integrals grow only inside the window.
    #[inline]
    pub fn rhs(
        &self,
        excitation: Excitation,
        y: &State,
        in_window: bool,
    ) -> Result<(State, Instant), AirSpringError> {
        let mech = self.mechanical_state(&excitation, y);
        let mut acc = self
            .car
            .accelerations(&mech, excitation.road(), excitation.f_act)?;
        if self.external_body() {
            // The body model carries m_s: the body's acceleration is what its inputs say, and
            // F_body goes to that model instead of into eq. 2.
            acc.a_s = excitation.body.a;
        }
        let stroke = mech.z_s - mech.z_u;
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
                    excitation,
                    stroke,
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
            dy[INT_AW2] = a_w2;
            dy[INT_FT2] = acc.tyre.dynamic * acc.tyre.dynamic;
            dy[INT_Z2] = stroke * stroke;
            dy[INT_AW4] = a_w2 * a_w2;
            dy[INT_OFF] = if acc.tyre.contact { 0.0 } else { 1.0 };
        }
        Ok((
            dy,
            Instant {
                acc,
                excitation,
                stroke,
                a_w,
            },
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Hermite data's rates are the rates of the cubic `Config::road_cubic` builds from
    /// the same samples (the fast lane's internal road takes the former).
    #[test]
    fn hermite_rates_are_the_road_cubic_s() {
        let cfg = &*super::super::default_config();
        let h = 1e-3;
        let inv_h = 1.0 / h;
        for (start, end) in [
            ((1e-3, 0.05), (1.04e-3, 0.03)),
            ((-2e-2, 1.5), (-1.85e-2, 1.4)),
            ((0.0, 0.0), (0.0, 0.0)),
            ((3e-4, -0.2), (1e-4, -0.25)),
        ] {
            let point = |(q, dq): (f64, f64)| RoadPoint { q, dq };
            let (start, end) = (point(start), point(end));
            let road =
                cfg.road_cubic::<false>(0.0, (h, inv_h), start, end, &ExternalInputs::default());
            let cubic = (
                RoadCubic::rates(&road.q, inv_h),
                RoadCubic::rates(&road.dq, inv_h),
            );
            let hermite = RoadCubic::hermite_rates(start, end, inv_h);
            let close = |a: f64, b: f64, scale: f64| (a - b).abs() <= 1e-10 * scale;
            let scale = 1.0 + (start.dq.abs() + end.dq.abs()) * inv_h;
            let pairs = [
                (cubic.0.0, hermite.0.0),
                (cubic.0.1, hermite.0.1),
                (cubic.1.0, hermite.1.0),
                (cubic.1.1, hermite.1.1),
            ];
            for (a, b) in pairs {
                assert!(close(a, b, scale), "{cubic:?} {hermite:?}");
            }
        }
    }
}
