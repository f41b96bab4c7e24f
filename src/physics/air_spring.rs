//! Air spring of the paper, eqs. 3-9, with the sign of eq. 9 corrected.
//!
//! The gas is polytropic, `p_e V_e^n = const` (eq. 4). The effective volume and area vary
//! with the stroke (eq. 9). The paper writes `V_e = V_0 - alpha (z_b - z_a)`, which shrinks the
//! bag when the body rises; physically the bag grows on extension, so with the extension-positive
//! stroke `z = z_s - z_u` we use
//!
//! ```text
//! V_e = V_0 + alpha z,   A_e = A_0 - beta z,
//! ```
//!
//! i.e. `alpha = dV_e/dz` (= A_0 for a straight piston) and `beta = dA_e/d(compression)`, which is
//! the `dA_e/dz` of eqs. 7-8 where the paper's z is compression (its eq. 6, dV_e/dz = -A_e).
//! The force pushing body and axle apart is `F = p_g A_e` with gauge pressure `p_g = p_e - p_a`;
//! its stiffness `k = -dF/dz` is eq. 7 with `A_e^2` generalised to `alpha A_e`:
//!
//! ```text
//! k_air = n p_e alpha A_e / V_e + p_g beta.
//! ```

#![forbid(unsafe_code)]

use std::fmt;

/// Which force law the spring uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AirSpringKind {
    /// Polytropic gas with stroke-dependent volume and area.
    Nonlinear,
    /// Constant stiffness `k_air0` of eq. 8 at design height.
    Linear,
}

/// Parameters of the air spring, with the static (design-height) gauge pressure in use.
#[derive(Clone, Debug, PartialEq)]
pub struct AirSpring {
    pub kind: AirSpringKind,
    /// Static gauge pressure at design height, Pa (p_0, or m_s g / A_0 with levelling).
    pub p_static: f64,
    /// Atmospheric pressure, Pa.
    pub p_a: f64,
    pub v_0: f64,
    pub a_0: f64,
    pub alpha: f64,
    pub beta: f64,
    pub n: f64,
}

/// The spring at one stroke.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AirSpringState {
    /// Effective volume V_e, m3.
    pub volume: f64,
    /// Effective area A_e, m2.
    pub area: f64,
    /// Absolute pressure p_e, Pa.
    pub pressure: f64,
    /// Total force p_g A_e pushing body and axle apart, N.
    pub force: f64,
    /// Force minus its static value p_static A_0: the force that enters eqs. 1-2 in
    /// equilibrium coordinates, N.
    pub dynamic_force: f64,
    /// Current stiffness -dF/dz (eq. 7), N/m.
    pub stiffness: f64,
}

/// Derivatives of the spring's state with respect to the stroke z (per metre of extension),
/// at one stroke: the forward-mode Jacobian of [`AirSpring::state_at`], next to the law it
/// differentiates so that the two cannot drift apart.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AirSpringSlopes {
    /// dV_e/dz = alpha (eq. 9), m2.
    pub volume: f64,
    /// dA_e/dz = -beta (eq. 9), m.
    pub area: f64,
    /// dp_e/dz, Pa/m: `-n p_e alpha / V_e` from eq. 4; the linear spring's pressure is the
    /// tangent of eq. 4 at design height, `-n (p_static + p_a) alpha / V_0`.
    pub pressure: f64,
    /// dF/dz = -k_air (eq. 7), N/m.
    pub force: f64,
    /// dk_air/dz, N/m2: eq. 7 differentiated, `n alpha d(p_e A_e / V_e)/dz + beta dp_e/dz`;
    /// zero for the linear spring.
    pub stiffness: f64,
}

/// A stroke the spring cannot take.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AirSpringError {
    /// The effective volume would be zero or negative: the bag has collapsed.
    VolumeCollapsed { stroke: f64, volume: f64 },
    /// The effective area would be zero or negative.
    AreaVanished { stroke: f64, area: f64 },
    /// The linear spring's pressure, the tangent of eq. 4 at design height, would be zero or
    /// negative (absolute): the linearisation has left the range where it describes a gas.
    PressureVanished { stroke: f64, pressure: f64 },
}

impl fmt::Display for AirSpringError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AirSpringError::VolumeCollapsed { stroke, volume } => write!(
                f,
                "air-spring volume collapsed: stroke z_susp = {stroke:.6} m gives V_e = {volume:.6e} m3; \
                 V_e = V_0 + alpha z_susp must stay positive (bump stops are not modelled)"
            ),
            AirSpringError::AreaVanished { stroke, area } => write!(
                f,
                "air-spring effective area vanished: stroke z_susp = {stroke:.6} m gives A_e = {area:.6e} m2; \
                 A_e = A_0 - beta z_susp must stay positive"
            ),
            AirSpringError::PressureVanished { stroke, pressure } => write!(
                f,
                "linear air spring: stroke z_susp = {stroke:.6} m gives an absolute pressure p_e = {pressure:.6e} Pa; \
                 the linearised gas law p_e = (p_static + p_a)(1 - n alpha z_susp / V_0) holds only while \
                 z_susp < V_0 / (n alpha) (use airSpring = 1 (Nonlinear) for large extensions)"
            ),
        }
    }
}

impl AirSpring {
    /// Absolute static pressure p_static + p_a.
    pub fn static_absolute_pressure(&self) -> f64 {
        self.p_static + self.p_a
    }

    /// Static force at design height, p_static A_0.
    pub fn static_force(&self) -> f64 {
        self.p_static * self.a_0
    }

    /// Stiffness at design height, eq. 8: `n (p_static + p_a) alpha A_0 / V_0 + p_static beta`.
    pub fn design_height_stiffness(&self) -> f64 {
        self.n * self.static_absolute_pressure() * self.alpha * self.a_0 / self.v_0
            + self.p_static * self.beta
    }

    /// The dynamic force at stroke `z` and the absolute pressure (what the equations of
    /// motion need, one `powf`): the same numbers as `evaluate(z)`'s `dynamic_force` and
    /// `pressure`, without the stiffness it also reports.
    #[inline]
    pub fn dynamic_force(&self, z: f64) -> Result<(f64, f64), AirSpringError> {
        let (volume, area) = self.geometry(z)?;
        let p_abs0 = self.static_absolute_pressure();
        Ok(match self.kind {
            AirSpringKind::Nonlinear => {
                let pressure = p_abs0 * (self.v_0 / volume).powf(self.n);
                ((pressure - self.p_a) * area - self.static_force(), pressure)
            }
            AirSpringKind::Linear => {
                let pressure = p_abs0 * (1.0 - self.n * self.alpha * z / self.v_0);
                if pressure <= 0.0 {
                    return Err(AirSpringError::PressureVanished {
                        stroke: z,
                        pressure,
                    });
                }
                (-self.design_height_stiffness() * z, pressure)
            }
        })
    }

    /// Whether the stiffness at stroke `z` and absolute pressure `pressure` exceeds `limit`,
    /// for a stroke inside the bag's domain (V_e > 0), without a division: the solver asks
    /// after every substep.
    #[inline]
    pub fn stiffer_than(&self, z: f64, pressure: f64, limit: f64) -> bool {
        match self.kind {
            AirSpringKind::Nonlinear => {
                let (volume, area) = (self.volume(z), self.a_0 - self.beta * z);
                self.n * pressure * self.alpha * area + (pressure - self.p_a) * self.beta * volume
                    > limit * volume
            }
            AirSpringKind::Linear => self.design_height_stiffness() > limit,
        }
    }

    /// Stiffness -dF/dz at stroke `z` for absolute pressure `pressure` there (eq. 7), without
    /// the domain checks of [`AirSpring::state_at`]: what the solver watches after each
    /// substep. The linear spring's is `k_air0` everywhere.
    #[inline]
    pub fn stiffness_at(&self, z: f64, pressure: f64) -> f64 {
        match self.kind {
            AirSpringKind::Nonlinear => {
                let (volume, area) = (self.volume(z), self.a_0 - self.beta * z);
                self.n * pressure * self.alpha * area / volume + (pressure - self.p_a) * self.beta
            }
            AirSpringKind::Linear => self.design_height_stiffness(),
        }
    }

    /// Effective volume `V_0 + alpha z` at stroke `z` (eq. 9), whether or not the bag can take
    /// it: the collapse event indicator of Model Exchange (zero at collapse).
    #[inline]
    pub fn volume(&self, z: f64) -> f64 {
        self.v_0 + self.alpha * z
    }

    /// Effective volume and area at stroke `z`, or the reason the bag cannot take it.
    #[inline]
    fn geometry(&self, z: f64) -> Result<(f64, f64), AirSpringError> {
        let volume = self.volume(z);
        // Positive and finite (NaN fails), in two comparisons without a branch each.
        if !(volume > 0.0 && volume < f64::INFINITY) {
            return Err(AirSpringError::VolumeCollapsed { stroke: z, volume });
        }
        let area = self.a_0 - self.beta * z;
        if !(area > 0.0 && area < f64::INFINITY) {
            return Err(AirSpringError::AreaVanished { stroke: z, area });
        }
        Ok((volume, area))
    }

    /// The spring at stroke `z` (extension positive).
    pub fn evaluate(&self, z: f64) -> Result<AirSpringState, AirSpringError> {
        let pressure = self.dynamic_force(z)?.1;
        self.state_at(z, pressure)
    }

    /// The spring at stroke `z` given its absolute pressure there (from `dynamic_force`).
    pub fn state_at(&self, z: f64, pressure: f64) -> Result<AirSpringState, AirSpringError> {
        let (volume, area) = self.geometry(z)?;
        Ok(match self.kind {
            AirSpringKind::Nonlinear => {
                let gauge = pressure - self.p_a;
                let force = gauge * area;
                AirSpringState {
                    volume,
                    area,
                    pressure,
                    force,
                    dynamic_force: force - self.static_force(),
                    stiffness: self.stiffness_at(z, pressure),
                }
            }
            AirSpringKind::Linear => {
                let stiffness = self.design_height_stiffness();
                let dynamic_force = -stiffness * z;
                AirSpringState {
                    volume,
                    area,
                    pressure,
                    force: self.static_force() + dynamic_force,
                    dynamic_force,
                    stiffness,
                }
            }
        })
    }
}

impl AirSpring {
    /// The derivatives of `state` (the spring at some stroke, from [`AirSpring::state_at`])
    /// with respect to the stroke.
    pub fn slopes(&self, state: &AirSpringState) -> AirSpringSlopes {
        match self.kind {
            AirSpringKind::Nonlinear => {
                let (p, a, v) = (state.pressure, state.area, state.volume);
                let pressure = -self.n * p * self.alpha / v;
                // k = n p alpha A / V + (p - p_a) beta, with dA/dz = -beta, dV/dz = alpha.
                let stiffness = self.n
                    * self.alpha
                    * (pressure * a / v - p * self.beta / v - p * a * self.alpha / (v * v))
                    + self.beta * pressure;
                AirSpringSlopes {
                    volume: self.alpha,
                    area: -self.beta,
                    pressure,
                    force: -state.stiffness,
                    stiffness,
                }
            }
            AirSpringKind::Linear => AirSpringSlopes {
                volume: self.alpha,
                area: -self.beta,
                pressure: -self.static_absolute_pressure() * self.n * self.alpha / self.v_0,
                force: -state.stiffness,
                stiffness: 0.0,
            },
        }
    }
}

/// The spring at one stroke as the Co-Simulation solver needs it in its hot loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpringPoint {
    /// Dynamic force (static value removed), N: `AirSpring::dynamic_force`'s first number.
    pub force: f64,
    /// Absolute pressure p_e, Pa.
    pub pressure: f64,
    /// Stiffness -dF/dz (eq. 7), N/m.
    pub stiffness: f64,
}

/// The first derivatives of a [`SpringPoint`] along the stroke (the force's is -stiffness).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpringSlopes {
    /// dp_e/dz = -n p alpha / V, Pa/m.
    pub pressure: f64,
    /// dk_air/dz (eq. 7 differentiated), N/m2.
    pub stiffness: f64,
}

/// How far [`FastSpring::moved`] may carry a point, as a fraction r of the bag's compression
/// travel V_0 / alpha: the second-order term it leaves out is about n (n + 1) r^2 / 2 of the
/// static force (k'' z^2 / 2 with k' = n (n + 1) A p (alpha / V)^2), below 2e-16 here. The
/// exponential integrator's corrector moves the end of a substep by ~1e-11 m (r ~ 3e-11).
const MOVE_REACH: f64 = 1e-8;

/// Largest |u| = alpha |z - z_k| / V_k of the series below: half an anchor spacing over the
/// smallest tabulated volume (V_0 / 2).
const GAS_SERIES_REACH: f64 = 0.002;
/// Degree of the binomial series of (1 + u)^-n and (1 + u)^-(n+1): the next term is below
/// 4e-16 for |u| <= 0.002 and n <= 1.4 (its coefficient is at most 3.1, and 5.3 for n + 1).
const GAS_SERIES_DEGREE: usize = 6;

/// 1.5 * 2^52: `(y + ROUNDING) - ROUNDING` is `y` rounded to the nearest integer for |y| <
/// 2^51, and the bits of `y + ROUNDING` minus those of `ROUNDING` are that integer: two
/// additions and an integer subtraction instead of a conversion round trip.
const ROUNDING: f64 = 6_755_399_441_055_744.0;

/// One anchor of the gas-law table.
#[derive(Clone, Copy, Debug)]
struct Anchor {
    /// Stroke z_k, m.
    z: f64,
    /// Absolute pressure p_k, Pa.
    pressure: f64,
    /// alpha / V_k, 1/m: u = (z - z_k) alpha / V_k.
    scale: f64,
    /// p_k alpha / V_k, Pa/m: the factor of eq. 7's first term, n p alpha A / V.
    pressure_scale: f64,
}

/// Whether the volume and the area are both positive and finite, in two comparisons: the
/// smaller above zero and the larger below infinity. Plain comparisons, not `f64::min`/`max`,
/// whose NaN cases cost six instructions each. A NaN fails either way: `volume < area` is false
/// with a NaN, so the NaN is the smaller (an `area` of NaN) or the larger (a `volume` of NaN),
/// and both comparisons with a NaN are false.
#[inline(always)]
fn positive_and_finite(volume: f64, area: f64) -> bool {
    let (smaller, larger) = if volume < area {
        (volume, area)
    } else {
        (area, volume)
    };
    smaller > 0.0 && larger < f64::INFINITY
}

/// The air spring of eqs. 4 and 9 without a `powf` or a division per evaluation: the gas law
/// `p = p_abs0 (V_0 / V)^n` is tabulated once, at initialization, on a lattice of strokes
/// `z_k` (spacing 0.002 V_0 / alpha, from V_0 / 2 to 3 V_0), and between anchors it is the
/// binomial series `p_k (1 + u)^-n`, `u = alpha (z - z_k) / V_k`, to degree 6 (|u| <= 0.002, so
/// the truncation is below 4e-16 relative: the same number as `powf` to rounding); eq. 7's
/// `p alpha / V` is `p_k alpha / V_k (1 + u)^-(n+1)` the same way. Both series are evaluated by
/// Estrin's scheme (products in parallel rather than Horner's chain: this is on the critical
/// path of every substep). Outside the table it is `powf`. The result is a pure function of
/// the stroke: no anchor is carried from step to step, so FMU states need none.
#[derive(Clone, Debug)]
pub struct FastSpring {
    spring: AirSpring,
    anchors: Vec<Anchor>,
    z_first: f64,
    inv_spacing: f64,
    /// Coefficients of (1 + u)^-n and of (1 + u)^-(n+1).
    series: [f64; GAS_SERIES_DEGREE + 1],
    series_next: [f64; GAS_SERIES_DEGREE + 1],
    design_stiffness: f64,
    static_force: f64,
    /// [`MOVE_REACH`] of the travel V_0 / alpha, m.
    move_reach: f64,
}

/// The binomial coefficients binom(-m, k), k = 0..=GAS_SERIES_DEGREE.
fn binomial_series(m: f64) -> [f64; GAS_SERIES_DEGREE + 1] {
    let mut series = [0.0; GAS_SERIES_DEGREE + 1];
    series[0] = 1.0;
    for k in 1..=GAS_SERIES_DEGREE {
        // binom(-m, k) = binom(-m, k - 1) (-m - k + 1) / k
        series[k] = series[k - 1] * (-m - (k as f64) + 1.0) / k as f64;
    }
    series
}

/// `sum c_k u^k` for degree 6 by Estrin's scheme.
#[inline(always)]
fn estrin(c: &[f64; GAS_SERIES_DEGREE + 1], u: f64) -> f64 {
    let u2 = u * u;
    let u4 = u2 * u2;
    let low = (c[0] + c[1] * u) + u2 * (c[2] + c[3] * u);
    let high = (c[4] + c[5] * u) + u2 * c[6];
    low + u4 * high
}

impl FastSpring {
    pub fn new(spring: &AirSpring) -> Self {
        let nonlinear = spring.kind == AirSpringKind::Nonlinear;
        let travel = spring.v_0 / spring.alpha;
        let (anchors, z_first, spacing) = if nonlinear && travel.is_finite() && travel > 0.0 {
            let spacing = 2.0 * GAS_SERIES_REACH * 0.5 * travel;
            let z_first = -0.5 * travel;
            let count = (2.5 * travel / spacing).ceil() as usize + 1;
            let p_abs0 = spring.static_absolute_pressure();
            let anchors = (0..count)
                .map(|k| {
                    let z = z_first + k as f64 * spacing;
                    let volume = spring.volume(z);
                    let pressure = p_abs0 * (spring.v_0 / volume).powf(spring.n);
                    Anchor {
                        z,
                        pressure,
                        scale: spring.alpha / volume,
                        pressure_scale: pressure * spring.alpha / volume,
                    }
                })
                .collect();
            (anchors, z_first, spacing)
        } else {
            (Vec::new(), 0.0, 1.0)
        };
        FastSpring {
            spring: spring.clone(),
            anchors,
            z_first,
            inv_spacing: 1.0 / spacing,
            series: binomial_series(spring.n),
            series_next: binomial_series(spring.n + 1.0),
            design_stiffness: spring.design_height_stiffness(),
            static_force: spring.static_force(),
            move_reach: MOVE_REACH * travel.min(f64::MAX),
        }
    }

    /// Memory of the table, bytes.
    pub fn memory_bytes(&self) -> usize {
        self.anchors.len() * std::mem::size_of::<Anchor>()
    }

    /// The nearest anchor to stroke `z`, if the table holds it.
    #[inline(always)]
    fn anchor(&self, z: f64) -> Option<&Anchor> {
        let y = (z - self.z_first) * self.inv_spacing;
        // A NaN, an infinity, a negative or a huge y gives an index far outside the table.
        let index = (y + ROUNDING).to_bits().wrapping_sub(ROUNDING.to_bits());
        self.anchors.get(usize::try_from(index).ok()?)
    }

    /// Outside the table: the gas law itself, the absolute pressure and p alpha / V at volume
    /// `volume`. Out of line, so that the hot path keeps its registers.
    #[cold]
    #[inline(never)]
    fn law(&self, volume: f64) -> (f64, f64, f64) {
        let s = &self.spring;
        let pressure = s.static_absolute_pressure() * (s.v_0 / volume).powf(s.n);
        let inv_volume = s.alpha / volume;
        (pressure, pressure * inv_volume, inv_volume)
    }

    /// The spring at stroke `z`: the numbers of [`AirSpring::dynamic_force`] and
    /// [`AirSpring::stiffness_at`] to rounding, with the same domain errors. Inlined: it is
    /// called twice per substep, and a call would make every live number a spill.
    #[inline(always)]
    pub fn at(&self, z: f64) -> Result<SpringPoint, AirSpringError> {
        self.at_with_slopes(z).map(|(point, _)| point)
    }

    /// [`FastSpring::at`] and the point's slopes along the stroke, for [`FastSpring::moved`].
    #[inline(always)]
    pub fn at_with_slopes(&self, z: f64) -> Result<(SpringPoint, SpringSlopes), AirSpringError> {
        let s = &self.spring;
        let (volume, area) = (s.volume(z), s.a_0 - s.beta * z);
        if !positive_and_finite(volume, area) {
            return Err(self.domain_error(z));
        }
        match s.kind {
            AirSpringKind::Nonlinear => {
                // p, Q = p alpha / V, and alpha / V (to 2e-9 relative from the series
                // 1 - u; it enters only the stiffness's slope).
                let (pressure, pressure_scale, inv_volume) = match self.anchor(z) {
                    Some(k) => {
                        let u = (z - k.z) * k.scale;
                        (
                            k.pressure * estrin(&self.series, u),
                            k.pressure_scale * estrin(&self.series_next, u),
                            k.scale - k.scale * u,
                        )
                    }
                    None => self.law(volume),
                };
                let gauge = pressure - s.p_a;
                let point = SpringPoint {
                    force: gauge * area - self.static_force,
                    pressure,
                    stiffness: s.n * area * pressure_scale + gauge * s.beta,
                };
                // Eq. 7 differentiated: dk/dz = -2 n beta Q - n (n + 1) A Q alpha / V.
                let slopes = SpringSlopes {
                    pressure: -s.n * pressure_scale,
                    stiffness: -s.n
                        * pressure_scale
                        * (2.0 * s.beta + (s.n + 1.0) * area * inv_volume),
                };
                Ok((point, slopes))
            }
            AirSpringKind::Linear => {
                let pressure = s.static_absolute_pressure() * (1.0 - s.n * s.alpha * z / s.v_0);
                if pressure <= 0.0 {
                    return Err(self.domain_error(z));
                }
                let point = SpringPoint {
                    force: -self.design_stiffness * z,
                    pressure,
                    stiffness: self.design_stiffness,
                };
                let slopes = SpringSlopes {
                    pressure: -s.static_absolute_pressure() * s.n * s.alpha / s.v_0,
                    stiffness: 0.0,
                };
                Ok((point, slopes))
            }
        }
    }

    /// The spring at stroke `to`, from `point` and `slopes` at stroke `from` to first order
    /// when `to` is within [`MOVE_REACH`] of the travel from `from` (the force exactly along
    /// its slope -stiffness), else evaluated afresh; with the domain checks of
    /// [`FastSpring::at`] at `to` either way. The exponential integrator's corrector moves the
    /// end of a substep by ~1e-11 m, so its end needs no second evaluation of the law.
    #[inline(always)]
    pub fn moved(
        &self,
        point: &SpringPoint,
        slopes: &SpringSlopes,
        from: f64,
        to: f64,
    ) -> Result<SpringPoint, AirSpringError> {
        let s = &self.spring;
        let dz = to - from;
        let (volume, area) = (s.volume(to), s.a_0 - s.beta * to);
        if !(dz.abs() <= self.move_reach
            && positive_and_finite(volume, area)
            && point.pressure + slopes.pressure * dz > 0.0)
        {
            return self.at(to);
        }
        Ok(SpringPoint {
            force: point.force - point.stiffness * dz,
            pressure: point.pressure + slopes.pressure * dz,
            stiffness: point.stiffness + slopes.stiffness * dz,
        })
    }

    #[cold]
    #[inline(never)]
    fn domain_error(&self, z: f64) -> AirSpringError {
        match self.spring.dynamic_force(z) {
            Err(e) => e,
            // Not reached: the checks above are the law's own.
            Ok(_) => AirSpringError::VolumeCollapsed {
                stroke: z,
                volume: self.spring.volume(z),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The domain test is `volume > 0 && area > 0`, both finite, for every pair, NaN included.
    #[test]
    fn the_domain_test_is_both_positive_and_finite() {
        let values = [
            f64::NAN,
            f64::NEG_INFINITY,
            -1.0,
            -0.0,
            0.0,
            f64::MIN_POSITIVE,
            1e-3,
            2.0,
            f64::MAX,
            f64::INFINITY,
        ];
        for &volume in &values {
            for &area in &values {
                let expected = volume > 0.0 && area > 0.0 && volume.is_finite() && area.is_finite();
                assert_eq!(
                    positive_and_finite(volume, area),
                    expected,
                    "{volume} {area}"
                );
            }
        }
    }

    fn paper_spring(kind: AirSpringKind, beta: f64) -> AirSpring {
        AirSpring {
            kind,
            p_static: 2.865e6,
            p_a: 1e5,
            v_0: 0.0333,
            a_0: 0.0906,
            alpha: 0.0906,
            beta,
            n: 1.4,
        }
    }

    /// A point carried by `moved` over the corrector's reach is the law there: force and
    /// pressure to rounding, the stiffness to 1e-12; and the slopes are the law's derivatives
    /// (central differences).
    #[test]
    fn a_moved_spring_is_the_law_at_its_new_stroke() {
        for kind in [AirSpringKind::Nonlinear, AirSpringKind::Linear] {
            for beta in [0.0, 0.02] {
                let s = paper_spring(kind, beta);
                let fast = FastSpring::new(&s);
                let travel = s.v_0 / s.alpha;
                for i in 0..2_001 {
                    let z = -0.45 * travel + 1.5 * travel * i as f64 / 2_000.0;
                    let dz = 1e-4 * travel;
                    // The linear law's pressure vanishes at n alpha z = V_0.
                    let (Ok((point, slopes)), Ok(_), Ok(down)) = (
                        fast.at_with_slopes(z),
                        fast.at(z + 2.0 * dz),
                        fast.at(z - dz),
                    ) else {
                        assert_eq!(kind, AirSpringKind::Linear);
                        continue;
                    };
                    let up = fast.at(z + dz).unwrap();
                    let dp = (up.pressure - down.pressure) / (2.0 * dz);
                    let dk = (up.stiffness - down.stiffness) / (2.0 * dz);
                    assert!((slopes.pressure - dp).abs() <= 1e-5 * dp.abs(), "{z}: {dp}");
                    assert!(
                        (slopes.stiffness - dk).abs() <= 1e-5 * dk.abs().max(1.0),
                        "{z}: {slopes:?} {dk}"
                    );
                    for step in [1e-11, -3e-10, 0.9e-8 * travel] {
                        let moved = fast.moved(&point, &slopes, z, z + step).unwrap();
                        let law = fast.at(z + step).unwrap();
                        let total = s.static_force().abs() + law.force.abs();
                        assert!(
                            (moved.force - law.force).abs() <= 2e-14 * total,
                            "{z} {step}: {moved:?} {law:?}"
                        );
                        assert!(
                            // The linear law's own rounding is relative to p_abs0.
                            (moved.pressure - law.pressure).abs()
                                <= 2e-14 * law.pressure.max(s.static_absolute_pressure()),
                            "{z} {step}: {moved:?} {law:?}"
                        );
                        assert!(
                            (moved.stiffness - law.stiffness).abs() <= 1e-12 * law.stiffness,
                            "{z} {step}: {moved:?} {law:?}"
                        );
                    }
                    // Beyond the reach, the law itself.
                    let far = z + 2e-8 * travel;
                    assert_eq!(fast.moved(&point, &slopes, z, far), fast.at(far));
                }
                // Into a collapsed bag: the law's error, not a number.
                let (point, slopes) = fast.at_with_slopes(-0.45 * travel).unwrap();
                assert!(
                    fast.moved(&point, &slopes, -0.45 * travel, -2.0 * travel)
                        .is_err()
                );
            }
        }
    }

    #[test]
    fn fast_spring_is_the_law_to_rounding() {
        for n in [1.0, 1.2, 1.4] {
            for kind in [AirSpringKind::Nonlinear, AirSpringKind::Linear] {
                let s = AirSpring {
                    n,
                    ..paper_spring(kind, 0.02)
                };
                let fast = FastSpring::new(&s);
                let travel = s.v_0 / s.alpha;
                for i in 0..20_001 {
                    // From near collapse (outside the table) to far extension (outside too).
                    let z = -0.99 * travel + 4.5 * travel * i as f64 / 20_000.0;
                    let exact = s.dynamic_force(z);
                    let got = fast.at(z);
                    match (exact, got) {
                        (Ok((force, pressure)), Ok(p)) => {
                            let total = s.static_force().abs() + force.abs();
                            assert!(
                                (p.force - force).abs() <= 1e-14 * total,
                                "{z}: {p:?} {force}"
                            );
                            assert!((p.pressure - pressure).abs() <= 1e-14 * pressure, "{z}");
                            let k = s.stiffness_at(z, pressure);
                            assert!((p.stiffness - k).abs() <= 1e-13 * k.abs().max(1.0), "{z}");
                        }
                        (Err(a), Err(b)) => assert_eq!(a, b),
                        (a, b) => panic!("{z}: {a:?} vs {b:?}"),
                    }
                }
            }
        }
        // No volume change: the pressure is the static one everywhere.
        let s = AirSpring {
            alpha: 0.0,
            ..paper_spring(AirSpringKind::Nonlinear, 0.0)
        };
        let p = FastSpring::new(&s).at(0.1).unwrap();
        assert_eq!(p.pressure, s.static_absolute_pressure());
    }

    /// Eq. 8 written out as the paper prints it (its eq. 7 at V_e = V_0, A_e = A_0).
    fn paper_eq8(s: &AirSpring) -> f64 {
        let v_e = s.v_0; // design height, z = 0
        let p_abs = (s.p_static + s.p_a) * (s.v_0 / v_e).powf(s.n); // (p_0 + p_a)(V_0/V_e)^n
        s.n * (s.p_a + p_abs - s.p_a) * s.a_0 * s.a_0 / v_e + (p_abs - s.p_a) * s.beta
    }

    #[test]
    fn eq8_matches_eq7_at_design_height() {
        for beta in [0.0, 0.05, -0.1] {
            let s = paper_spring(AirSpringKind::Nonlinear, beta);
            let at_zero = s.evaluate(0.0).unwrap();
            let k8 = s.design_height_stiffness();
            assert!((at_zero.stiffness - k8).abs() <= 1e-9 * k8);
            assert!((k8 - paper_eq8(&s)).abs() <= 1e-9 * k8);
            assert!(at_zero.dynamic_force.abs() < 1e-6);
        }
        // The paper's numbers: n (p_0 + p_a) A_0^2 / V_0 = 1.4 * 2.965e6 * 0.0906^2 / 0.0333.
        let k = paper_spring(AirSpringKind::Nonlinear, 0.0).design_height_stiffness();
        assert!((k - 1.4 * 2.965e6 * 0.0906 * 0.0906 / 0.0333).abs() < 1e-6);
    }

    #[test]
    fn stiffness_is_minus_the_derivative_of_the_gas_law_force() {
        // The force straight from eq. 4 (no use of the stiffness formula).
        for beta in [0.0, 0.08] {
            let s = paper_spring(AirSpringKind::Nonlinear, beta);
            let force = |z: f64| {
                let v = s.v_0 + s.alpha * z;
                let p = (s.p_static + s.p_a) * (s.v_0 / v).powf(s.n);
                (p - s.p_a) * (s.a_0 - s.beta * z)
            };
            for z in [-0.1, -0.03, 0.0, 0.02, 0.1] {
                let h = 1e-6;
                let fd = -(force(z + h) - force(z - h)) / (2.0 * h);
                let st = s.evaluate(z).unwrap();
                assert!((st.force - force(z)).abs() <= 1e-9 * force(z).abs());
                assert!(
                    (st.stiffness - fd).abs() <= 1e-5 * fd.abs(),
                    "z={z}: {} vs {fd}",
                    st.stiffness
                );
            }
        }
    }

    #[test]
    fn the_fast_force_is_the_full_evaluation() {
        for kind in [AirSpringKind::Nonlinear, AirSpringKind::Linear] {
            let s = paper_spring(kind, 0.03);
            for z in [-0.2, -0.01, 0.0, 0.004, 0.25] {
                let full = s.evaluate(z).unwrap();
                let (force, pressure) = s.dynamic_force(z).unwrap();
                assert!((force - full.dynamic_force).abs() <= 1e-9 * full.force.abs());
                assert_eq!(pressure, full.pressure);
                assert!(
                    (full.force - full.dynamic_force - s.static_force()).abs()
                        <= 1e-9 * full.force.abs()
                );
            }
            assert!(s.dynamic_force(-1.0).is_err());
        }
        // Against eq. 4 directly.
        let s = paper_spring(AirSpringKind::Nonlinear, 0.03);
        let z = -0.05;
        let p = (s.p_static + s.p_a) * (s.v_0 / (s.v_0 + s.alpha * z)).powf(s.n);
        assert_eq!(s.evaluate(z).unwrap().pressure, p);
    }

    #[test]
    fn the_bag_grows_and_softens_on_extension() {
        let s = paper_spring(AirSpringKind::Nonlinear, 0.0);
        let ext = s.evaluate(0.05).unwrap();
        let comp = s.evaluate(-0.05).unwrap();
        assert!(ext.volume > s.v_0 && comp.volume < s.v_0);
        assert!(ext.dynamic_force < 0.0 && comp.dynamic_force > 0.0);
        // Progressive: stiffer in compression.
        assert!(comp.stiffness > ext.stiffness);
    }

    #[test]
    fn linear_spring_is_eq8_everywhere() {
        let s = paper_spring(AirSpringKind::Linear, 0.0);
        let k = s.design_height_stiffness();
        let st = s.evaluate(-0.02).unwrap();
        assert!((st.dynamic_force - 0.02 * k).abs() < 1e-6);
        assert_eq!(st.stiffness, k);
    }

    #[test]
    fn collapse_is_an_error_not_nan() {
        let s = paper_spring(AirSpringKind::Nonlinear, 0.0);
        let z = -s.v_0 / s.alpha;
        assert!(matches!(
            s.evaluate(z),
            Err(AirSpringError::VolumeCollapsed { .. })
        ));
        assert!(matches!(
            s.evaluate(z - 1.0),
            Err(AirSpringError::VolumeCollapsed { .. })
        ));
        assert!(matches!(
            s.evaluate(f64::NAN),
            Err(AirSpringError::VolumeCollapsed { .. })
        ));
        let msg = s.evaluate(z).unwrap_err().to_string();
        assert!(msg.contains("V_e"), "{msg}");
    }

    #[test]
    fn slopes_are_the_central_differences_of_the_law() {
        for kind in [AirSpringKind::Nonlinear, AirSpringKind::Linear] {
            for beta in [0.0, 0.08, -0.1] {
                let s = paper_spring(kind, beta);
                for z in [-0.2, -0.03, 0.0, 0.02, 0.15] {
                    let h = 1e-6;
                    let (plus, minus) = (s.evaluate(z + h).unwrap(), s.evaluate(z - h).unwrap());
                    let fd = |f: fn(&AirSpringState) -> f64| (f(&plus) - f(&minus)) / (2.0 * h);
                    let slopes = s.slopes(&s.evaluate(z).unwrap());
                    let pairs = [
                        ("volume", slopes.volume, fd(|x| x.volume)),
                        ("area", slopes.area, fd(|x| x.area)),
                        ("pressure", slopes.pressure, fd(|x| x.pressure)),
                        ("force", slopes.force, fd(|x| x.force)),
                        ("stiffness", slopes.stiffness, fd(|x| x.stiffness)),
                    ];
                    for (name, analytic, numeric) in pairs {
                        let scale = numeric.abs().max(1e-6 * slopes.force.abs()).max(1e-9);
                        assert!(
                            (analytic - numeric).abs() <= 1e-5 * scale,
                            "{kind:?} beta={beta} z={z} {name}: {analytic} vs {numeric}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn linear_spring_refuses_a_vanishing_pressure() {
        let s = paper_spring(AirSpringKind::Linear, 0.0);
        let z_zero = s.v_0 / (s.n * s.alpha);
        assert!(s.evaluate(0.99 * z_zero).unwrap().pressure > 0.0);
        let e = s.evaluate(1.01 * z_zero).unwrap_err();
        assert!(
            matches!(e, AirSpringError::PressureVanished { .. }),
            "{e:?}"
        );
        assert!(e.to_string().contains("V_0 / (n alpha)"), "{e}");
    }

    #[test]
    fn stiffer_than_is_the_stiffness_compared() {
        for beta in [0.0, 0.08, -0.1] {
            let s = paper_spring(AirSpringKind::Nonlinear, beta);
            for z in [-0.2, -0.03, 0.0, 0.1] {
                let st = s.evaluate(z).unwrap();
                assert!(s.stiffer_than(z, st.pressure, 0.999 * st.stiffness));
                assert!(!s.stiffer_than(z, st.pressure, 1.001 * st.stiffness));
            }
        }
    }

    #[test]
    fn volume_indicator_is_the_geometry() {
        let s = paper_spring(AirSpringKind::Nonlinear, 0.0);
        assert_eq!(s.volume(0.01), s.evaluate(0.01).unwrap().volume);
        assert_eq!(s.volume(-s.v_0 / s.alpha), 0.0);
    }
}
