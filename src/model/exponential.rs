//! The exponential integrator of the Co-Simulation solver: what one regular substep of length
//! `h` costs is fixed at initialization.
//!
//! The mechanics (eqs. 1-2) are split into their linearisation at design height, exact over a
//! substep, and two inputs: the tyre's road force `w = k_t q + c_t dq` and the nonlinear spring
//! remainder `rho = F_air,dyn(z) + k_air0 z` (zero for the linear spring). With `y' = A y + b_t w
//! + b_r rho` and both inputs cubics over the substep,
//!
//! ```text
//! y(h) = e^{Ah} y(0) + sum_j G_j c_j,   G_j = int_0^h e^{A(h-s)} b (s/h)^j ds,
//! ```
//!
//! where `c_j` are the cubic's coefficients in `s/h` (Hochbruck & Ostermann, Exponential
//! integrators, Acta Numerica 2010, sec. 2). `e^{Ah}` and the `G_j` are computed once from one
//! matrix exponential of the augmented matrix `[[A h, b h, 0], [0, 0, J]]` (J the 4x4 shift;
//! Al-Mohy & Higham, SIAM J. Sci. Comput. 33 (2011), thm. 2.1), so a substep is a few small
//! matrix-vector products. The road is the cubic Hermite interpolant of its samples (q, dq) at
//! both ends, which is the road itself between two nodes of the internal grid, and the external
//! road's Taylor polynomial exactly. For the internal road the tyre force of that interpolant is
//! linear in the four samples, so its responses are columns of their own
//! (`Mechanics::free_road_hermite`) and a substep takes the samples as they are. The remainder
//! is a cubic Hermite interpolant of its values and time derivatives at both ends; the end is
//! predicted with the remainder extrapolated linearly and corrected once (the correction's own
//! error is `(k_air - k_air0) h^2 / m_s` times the first, below 1e-8 of it).
//!
//! The Wk filter is linear too and driven by the body acceleration, a cubic Hermite in its values
//! and jerks at both ends: exact discrete filter. The statistics integrals use the corrected
//! trapezoid rule `h/2 (f_0 + f_1) + h^2/12 (f'_0 - f'_1)` (Euler-Maclaurin; fourth order like
//! Simpson's, from end values only).

use nalgebra::{DMatrix, Matrix4, SMatrix, SVector, Vector4};

use crate::comfort::{WK_STATES, WkFilter};
use crate::physics::{FastSpring, QuarterCar, RoadPoint};

use super::rhs::RoadCubic;

pub(super) type FilterVector = SVector<f64, WK_STATES>;
type FilterMatrix = SMatrix<f64, WK_STATES, WK_STATES>;

/// `e^{Ah}` and `G_j = int_0^h e^{A(h-s)} b (s/h)^j ds` for j = 0..3.
fn discretise<const N: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SVector<f64, N>,
    h: f64,
) -> (SMatrix<f64, N, N>, [SVector<f64, N>; 4]) {
    let size = N + 4;
    let mut m = DMatrix::<f64>::zeros(size, size);
    for i in 0..N {
        for j in 0..N {
            m[(i, j)] = a[(i, j)] * h;
        }
        m[(i, N)] = b[i] * h;
    }
    for k in 0..3 {
        m[(N + k, N + k + 1)] = 1.0;
    }
    // Column N + k of the exponential is h phi_{k+1}(A h) b, and G_k = k! h phi_{k+1}(A h) b.
    let e = m.exp();
    let phi = SMatrix::<f64, N, N>::from_fn(|i, j| e[(i, j)]);
    let factorial = [1.0, 1.0, 2.0, 6.0];
    let g =
        std::array::from_fn(|k| SVector::<f64, N>::from_fn(|i, _| factorial[k] * e[(i, N + k)]));
    (phi, g)
}

/// The responses to a cubic given by Hermite data `(u_0, h u'_0, u_1, h u'_1)` from the
/// responses to its monomials: `u(s) = u_0 + h u'_0 s + (3 (u_1 - u_0) - 2 h u'_0 - h u'_1) s^2
/// + (2 (u_0 - u_1) + h u'_0 + h u'_1) s^3` with `s` the substep's fraction.
fn hermite<const N: usize>(g: &[SVector<f64, N>; 4]) -> [SVector<f64, N>; 4] {
    [
        g[0] - g[2] * 3.0 + g[3] * 2.0,
        g[1] - g[2] * 2.0 + g[3],
        g[2] * 3.0 - g[3] * 2.0,
        g[3] - g[2],
    ]
}

/// A column of the substep's matrices, 16-byte aligned. The products below are vectorised to
/// pairs (SSE2's `mulpd`, baseline x86-64), and SSE2 reads a pair straight from memory only at an
/// aligned address: with the columns aligned, the multiply takes its operand from memory, and
/// the separate unaligned load of every pair (about 50 per substep) goes. Same operations, same
/// order, same results.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(16))]
pub(super) struct Column<const R: usize>(pub [f64; R]);

impl<const R: usize> std::ops::Deref for Column<R> {
    type Target = [f64; R];
    #[inline(always)]
    fn deref(&self) -> &[f64; R] {
        &self.0
    }
}

impl<const R: usize> From<[f64; R]> for Column<R> {
    fn from(values: [f64; R]) -> Self {
        Column(values)
    }
}

impl From<Vector4<f64>> for Column<4> {
    fn from(v: Vector4<f64>) -> Self {
        Column(v.into())
    }
}

/// Every element of `columns` is finite.
fn all_finite<const R: usize>(columns: &[Column<R>]) -> bool {
    columns.iter().flat_map(|c| c.iter()).all(|v| v.is_finite())
}

/// `sum_c columns[c] u[c]`: a matrix-vector product over columns, which the compiler unrolls
/// and vectorises for these fixed sizes.
#[inline(always)]
pub(super) fn combine<const R: usize, const C: usize>(
    columns: &[Column<R>; C],
    u: &[f64; C],
) -> [f64; R] {
    let mut acc = [0.0; R];
    for (column, &weight) in columns.iter().zip(u) {
        for (a, m) in acc.iter_mut().zip(column.iter()) {
            *a += m * weight;
        }
    }
    acc
}

/// [`combine`] for the Wk filter's columns, whose state part `e^{A_f h}` is block lower
/// triangular: the filter is four second-order sections in series (ISO 2631-1 Annex A), each
/// driven by the one before, so `A_f` is block lower triangular and so is its exponential. Column
/// `c < WK_STATES` (a state of section `c / 2`) reaches only the rows of that section and the
/// ones after it; the rows above are exact zeros (set so in [`Filter::new`]) and are skipped:
/// 72 products instead of 96.
#[inline(always)]
pub(super) fn combine_filter(
    columns: &[Column<WK_STATES>; WK_STATES + 4],
    u: &[f64; WK_STATES + 4],
) -> [f64; WK_STATES] {
    /// `acc[FIRST..] += column[FIRST..] * weight`, its bounds constant so that it unrolls.
    #[inline(always)]
    fn from_row<const FIRST: usize>(
        acc: &mut [f64; WK_STATES],
        column: &[f64; WK_STATES],
        weight: f64,
    ) {
        for r in FIRST..WK_STATES {
            acc[r] += column[r] * weight;
        }
    }
    const _: () = assert!(WK_STATES == 8);
    let mut acc = [0.0; WK_STATES];
    from_row::<0>(&mut acc, &columns[0], u[0]);
    from_row::<0>(&mut acc, &columns[1], u[1]);
    from_row::<2>(&mut acc, &columns[2], u[2]);
    from_row::<2>(&mut acc, &columns[3], u[3]);
    from_row::<4>(&mut acc, &columns[4], u[4]);
    from_row::<4>(&mut acc, &columns[5], u[5]);
    from_row::<6>(&mut acc, &columns[6], u[6]);
    from_row::<6>(&mut acc, &columns[7], u[7]);
    for c in WK_STATES..WK_STATES + 4 {
        from_row::<0>(&mut acc, &columns[c], u[c]);
    }
    acc
}

/// Column `j` of `m` as an array.
fn column<const N: usize, const M: usize>(m: &SMatrix<f64, N, M>, j: usize) -> [f64; N] {
    std::array::from_fn(|i| m[(i, j)])
}

/// The mechanics over one substep, with the tyre in contact or the wheel in the air, as the
/// columns of one product: `e^{Ah}` (4), the responses to the tyre force's monomials (s/h)^j
/// (4) and to the remainder's Hermite data (4).
#[derive(Clone, Debug)]
pub(super) struct Mechanics {
    /// The responses to the tyre force's monomials (4 columns) and `e^{Ah}` (4): the road's
    /// first, since it is known early, and the state's last, since it is the end of the last
    /// substep (the chain of dependent additions after it is then four long, not eight).
    pub free: [Column<4>; 8],
    /// The responses to the remainder's start data `(rho_0, h rho'_0)` when its end is
    /// extrapolated linearly from them (`rho_1 = rho_0 + h rho'_0`, `h rho'_1 = h rho'_0`).
    pub predict: [Column<4>; 2],
    /// The responses to the remainder's end data `(rho_1, h rho'_1)`.
    pub correct: [Column<4>; 2],
    /// With the tyre in contact on the internal road: `free` with the tyre force's columns
    /// replaced by the responses to the road's Hermite data `(q_0, dq_0, q_1, dq_1)` at both
    /// ends. The tyre force `k_t q + c_t dq` of the road's cubic Hermite interpolant is linear
    /// in those four numbers, so its monomial coefficients and their responses fold into these
    /// columns at initialization: a substep takes the road samples as they are.
    pub free_road_hermite: [Column<4>; 8],
}

impl Mechanics {
    fn new(car: &QuarterCar, k_air0: f64, contact: bool, h: f64) -> Self {
        let a = car.linearisation(k_air0, contact);
        let b_tyre = Vector4::new(0.0, 0.0, 0.0, 1.0 / car.m_u);
        let b_remainder = Vector4::new(0.0, 1.0 / car.m_s, 0.0, -1.0 / car.m_u);
        let (phi, tyre) = discretise(&a, &b_tyre, h);
        let (_, remainder) = discretise(&a, &b_remainder, h);
        let remainder = hermite(&remainder);
        let phi: Matrix4<f64> = phi;
        let [r0, r1, r2, r3] = remainder;
        // Column k of the road data's responses: the tyre force's coefficients for the unit
        // datum k (of q_0, dq_0, q_1, dq_1), through the monomials' responses.
        let road_hermite = |k: usize| -> [f64; 4] {
            let unit: [f64; 4] = std::array::from_fn(|i| if i == k { 1.0 } else { 0.0 });
            let point = |q: f64, dq: f64| RoadPoint { q, dq };
            let cubic = RoadCubic::hermite(
                point(unit[0], unit[1]),
                point(unit[2], unit[3]),
                (h, 1.0 / h),
            );
            let w: [f64; 4] =
                std::array::from_fn(|j| car.tyre.k_t * cubic.q[j] + car.tyre.c_t * cubic.dq[j]);
            (0..4).map(|j| tyre[j] * w[j]).sum::<Vector4<f64>>().into()
        };
        Mechanics {
            free: std::array::from_fn(|c| match c {
                0..4 => tyre[c].into(),
                _ => column(&phi, c - 4).into(),
            }),
            free_road_hermite: std::array::from_fn(|c| match c {
                0..4 => road_hermite(c).into(),
                _ => column(&phi, c - 4).into(),
            }),
            predict: [(r0 + r2).into(), (r1 + r2 + r3).into()],
            correct: [r2.into(), r3.into()],
        }
    }
}

/// The exact discrete Wk filter over one substep, and its output rows: the columns of
/// `e^{A_f h}` (8) and the responses to the body acceleration's Hermite data (4).
#[derive(Clone, Debug)]
pub(super) struct Filter {
    pub columns: [Column<WK_STATES>; WK_STATES + 4],
    /// a_w = c . x + d a_s.
    pub c: FilterVector,
    pub d: f64,
    /// da_w/dt = ca . x + cb a_s + d j_s.
    pub ca: FilterVector,
    pub cb: f64,
    /// `c` on [`A_W_TAPS`] and `ca` on [`A_W_RATE_TAPS`]: all of them that is not zero (see
    /// [`Filter::taps_hold`]), which is what the substep multiplies.
    pub a_w_taps: [f64; A_W_TAPS.len()],
    pub a_w_rate_taps: [f64; A_W_RATE_TAPS.len()],
}

/// The filter states a_w reads. Of the four sections in series (ISO 2631-1 Annex A: high-pass,
/// band-limiting low-pass, a-v transition, upward step), the low-pass's numerator is the
/// constant w2^2 and the transition's has no s^2 term (b2 = 0 in both): neither passes its input
/// straight through, so a_w reads nothing of the first two sections' states but through the
/// low-pass's state 2, and that only by way of the transition's state derivative. Hence `c` is
/// zero on states 0-3 and d = 0; `ca = A^T c` is zero on states 0, 1 and 3 and `cb = c . b = 0`
/// (the input drives only state 1). Exact zeros, made from the sections' zero coefficients.
pub(super) const A_W_TAPS: [usize; 4] = [4, 5, 6, 7];
/// The filter states da_w/dt reads (see [`A_W_TAPS`]).
pub(super) const A_W_RATE_TAPS: [usize; 5] = [2, 4, 5, 6, 7];

impl Filter {
    fn new(wk: &WkFilter, h: f64) -> Self {
        let ss = wk.state_space();
        let (phi, g) = discretise(&ss.a, &ss.b, h);
        let input = hermite(&g);
        let phi: FilterMatrix = phi;
        let ca = ss.a.transpose() * ss.c;
        Filter {
            columns: std::array::from_fn(|c| {
                if c < WK_STATES {
                    // Above the block diagonal the exponential is zero; the Pade approximant
                    // leaves rounding there (below 1e-13 of the column), which
                    // `combine_filter` skips, so it is made exactly zero.
                    let mut col = column(&phi, c);
                    col[..c & !1].fill(0.0);
                    Column(col)
                } else {
                    Column(input[c - WK_STATES].into())
                }
            }),
            c: ss.c,
            d: ss.d,
            ca,
            cb: ss.c.dot(&ss.b),
            a_w_taps: A_W_TAPS.map(|i| ss.c[i]),
            a_w_rate_taps: A_W_RATE_TAPS.map(|i| ca[i]),
        }
    }

    /// Whether `c`, `d`, `ca` and `cb` are exact zeros off the taps, so that the taps alone give
    /// a_w and its rate, bit for bit as the full products would (a sum with an exact zero is the
    /// other term). A filter without this structure is not the exponential integrator's: the
    /// solver keeps RK4 for it.
    pub fn taps_hold(&self) -> bool {
        let off = |v: &FilterVector, taps: &[usize]| {
            (0..WK_STATES)
                .filter(|i| !taps.contains(i))
                .all(|i| v[i] == 0.0)
        };
        off(&self.c, &A_W_TAPS) && off(&self.ca, &A_W_RATE_TAPS) && self.d == 0.0 && self.cb == 0.0
    }
}

/// Everything a regular substep needs, fixed at initialization.
#[derive(Clone, Debug)]
pub(super) struct Propagator {
    /// The substep these matrices are for, s, and its inverse.
    pub substep: f64,
    pub inv_substep: f64,
    pub contact: Mechanics,
    /// With tyre lift-off: the wheel in the air.
    pub air: Option<Mechanics>,
    /// With the evaluation on.
    pub filter: Option<Filter>,
    pub spring: FastSpring,
    /// Whether the spring has a remainder over its linearisation (the nonlinear law).
    pub nonlinear: bool,
    /// k_air0, N/m: the linearisation's stiffness.
    pub k_air0: f64,
    pub inv_m_s: f64,
    pub inv_m_u: f64,
}

impl Propagator {
    pub fn new(car: &QuarterCar, wk: &WkFilter, evaluate: bool, h: f64) -> Self {
        let k_air0 = car.air_spring.design_height_stiffness();
        Propagator {
            substep: h,
            inv_substep: 1.0 / h,
            contact: Mechanics::new(car, k_air0, true, h),
            air: car
                .tyre
                .lift_off
                .then(|| Mechanics::new(car, k_air0, false, h)),
            filter: evaluate.then(|| Filter::new(wk, h)),
            spring: FastSpring::new(&car.air_spring),
            nonlinear: car.air_spring.kind == crate::physics::AirSpringKind::Nonlinear,
            k_air0,
            inv_m_s: 1.0 / car.m_s,
            inv_m_u: 1.0 / car.m_u,
        }
    }

    /// Whether the matrices are all finite (extreme parameters can overflow them) and the
    /// filter's output reads only its taps ([`Filter::taps_hold`]); otherwise the solver keeps
    /// RK4.
    pub fn is_usable(&self) -> bool {
        let mech = |m: &Mechanics| {
            [
                &m.free[..],
                &m.free_road_hermite[..],
                &m.predict[..],
                &m.correct[..],
            ]
            .iter()
            .all(|columns| all_finite(columns))
        };
        mech(&self.contact)
            && self.air.as_ref().is_none_or(mech)
            && self
                .filter
                .as_ref()
                .is_none_or(|f| all_finite(&f.columns) && f.taps_hold())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Wk filter's exponential is block lower triangular (a cascade of sections): above
    /// the blocks the matrix exponential leaves rounding only, which `Filter::new` zeroes and
    /// `combine_filter` skips; the product is the full one to rounding.
    #[test]
    fn the_filter_s_exponential_is_block_lower_triangular() {
        let wk = WkFilter::iso2631_wk();
        let ss = wk.state_space();
        for h in [1e-4, 1e-3, 5e-3] {
            let (phi, _) = discretise(&ss.a, &ss.b, h);
            for c in 0..WK_STATES {
                let size = (0..WK_STATES)
                    .map(|r| phi[(r, c)].abs())
                    .fold(0.0, f64::max);
                for r in 0..(c & !1) {
                    assert!(
                        phi[(r, c)].abs() <= 1e-13 * size,
                        "h {h}: ({r}, {c}) {}",
                        phi[(r, c)]
                    );
                }
            }
            let filter = Filter::new(&wk, h);
            let u: [f64; WK_STATES + 4] = std::array::from_fn(|i| (i as f64 * 0.7).sin());
            let full = combine(&filter.columns, &u);
            let skipped = combine_filter(&filter.columns, &u);
            assert_eq!(full, skipped);
        }
    }

    /// The road data's columns give what the tyre force's cubic gives through the monomials'
    /// columns, for data of every magnitude a road has.
    #[test]
    fn road_hermite_columns_are_the_tyre_force_s_responses() {
        let cfg = &*super::super::default_config();
        let car = cfg.car.clone();
        let k_air0 = car.air_spring.design_height_stiffness();
        let h = 1e-3;
        let mech = Mechanics::new(&car, k_air0, true, h);
        for data in [
            [0.0, 0.0, 0.0, 0.0],
            [1e-3, 0.05, 1.2e-3, -0.03],
            [-2e-2, 1.5, -1.9e-2, 1.4],
            [3e-4, -0.2, 2.5e-4, 0.1],
        ] {
            // The tyre force's cubic as the solver's general path builds it for this road.
            let point = |q: f64, dq: f64| crate::physics::RoadPoint { q, dq };
            let cubic = cfg.road_cubic::<false>(
                0.0,
                (h, 1.0 / h),
                point(data[0], data[1]),
                point(data[2], data[3]),
                &crate::model::ExternalInputs::default(),
            );
            let w: [f64; 4] =
                std::array::from_fn(|j| car.tyre.k_t * cubic.q[j] + car.tyre.c_t * cubic.dq[j]);
            let state = [1e-3, -0.02, 4e-4, 0.3];
            let by_monomials = combine(
                &mech.free,
                &[
                    w[0], w[1], w[2], w[3], state[0], state[1], state[2], state[3],
                ],
            );
            let by_data = combine(
                &mech.free_road_hermite,
                &[
                    data[0], data[1], data[2], data[3], state[0], state[1], state[2], state[3],
                ],
            );
            for (a, b) in by_monomials.iter().zip(&by_data) {
                assert!(
                    (a - b).abs() <= 1e-12 * a.abs().max(1e-9),
                    "{by_monomials:?} vs {by_data:?}"
                );
            }
        }
    }

    /// The discretisation against RK4 at a tiny step, for a lightly damped oscillator driven by
    /// the monomials.
    #[test]
    fn discretisation_is_the_exact_solution() {
        let a = SMatrix::<f64, 2, 2>::new(0.0, 1.0, -400.0, -3.0);
        let b = SVector::<f64, 2>::new(0.0, 2.0);
        let h = 0.01;
        let (phi, g) = discretise(&a, &b, h);
        let n = 20_000;
        let dt = h / n as f64;
        #[allow(clippy::needless_range_loop)]
        for j in 0..5 {
            // j = 0..3: the monomial responses from rest; j = 4: the free response.
            let mut x = if j == 4 {
                SVector::<f64, 2>::new(1.0, -2.0)
            } else {
                SVector::zeros()
            };
            let u = |s: f64| if j == 4 { 0.0 } else { (s / h).powi(j as i32) };
            let f = |x: &SVector<f64, 2>, s: f64| a * x + b * u(s);
            for i in 0..n {
                let s = i as f64 * dt;
                let k1 = f(&x, s);
                let k2 = f(&(x + k1 * (dt / 2.0)), s + dt / 2.0);
                let k3 = f(&(x + k2 * (dt / 2.0)), s + dt / 2.0);
                let k4 = f(&(x + k3 * dt), s + dt);
                x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
            }
            let exact = if j == 4 {
                phi * SVector::<f64, 2>::new(1.0, -2.0)
            } else {
                g[j]
            };
            assert!(
                (x - exact).norm() <= 1e-12 * x.norm().max(1e-6),
                "{j}: {x} vs {exact}"
            );
        }
    }
}
