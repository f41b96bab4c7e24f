//! ISO 8608 random road by harmonic superposition (the paper's eq. 10, written over distance).
//!
//! ISO 8608 gives the displacement PSD `Gd(n) = Gd(n0) (n / n0)^-w`, `n0 = 0.1 cycles/m`,
//! `w = 2`, with `Gd(n0)` the geometric mean of the class (16e-6 m3 for A, x4 per class). The
//! paper cites "ISO 8068": a typo for ISO 8608.
//!
//! The profile is `q(x) = sum_k A_k sin(2 pi n_k x + phi_k)` with N harmonics, one in each of N
//! equal bands of `[n_min, n_max]`. Each frequency `n_k` is jittered uniformly inside its band
//! (so the profile does not repeat with period `1/dn`), each phase `phi_k` is uniform in
//! `[0, 2 pi)`, and `A_k^2 / 2` is the band's variance `int Gd dn` (the exact band integral
//! rather than the midpoint `Gd(n_mid) dn` of eq. 10, so the total variance is exactly
//! `sigma^2 = Gd(n0) n0^2 (1/n_min - 1/n_max)` for any N). Amplitudes are deterministic, not
//! Rayleigh-distributed: the one-sided PSD of the profile is Gd(n) and nothing else.
//!
//! A road of length L resolves frequencies 1/L apart; when N is at least the number of such
//! bins in the band (the default), every bin carries one harmonic with the variance of its own
//! bin: the finest superposition the road allows, whose power in any band (e.g. a one-third
//! octave) is the integral of Gd over it up to one bin. Fewer harmonics leave each one's power
//! lumped at a random frequency of its band, which is coarser at long wavelengths.
//!
//! Cost: the sum is evaluated once, at initialization, at the nodes of a uniform distance grid by
//! an inverse FFT (each harmonic's jittered frequency is a random FFT bin `j/L` inside its band,
//! L the road length, so the nodes carry the exact sum of those sines), together with its exact spectral derivative
//! `dq/dx`. Between nodes the profile is the cubic Hermite interpolant of (q, dq/dx), whose
//! derivative is used for `dq/dt = v dq/dx`: per step the road costs one interpolation, whatever N.
//! The grid spacing is `1/(8 n_max)`, which keeps the interpolation error of the shortest
//! wavelength below 0.1 %. The grid is at least as long as the drive and as `2 N / (n_max - n_min)`
//! (two FFT bins per harmonic band). Memory is 8 bytes per node (f32 q and dq/dx).
//!
//! Memory does not grow with the run: the grid has at most `MAX_NODES` nodes (3.5 MiB), and a
//! longer drive sees the road repeat with the period `MAX_NODES / (8 n_max)` (20.3 km at the
//! default n_max = 2.83 cycles/m: 600 s at 33 m/s; the model reports it as `roadPeriod` and
//! logs a warning when the experiment is longer). A periodic road keeps everything that makes
//! it an ISO 8608 road: the harmonics are the FFT bins of the period, so every one-third-octave
//! band holds the integral of Gd over it (up to half a bin at each edge) over each period, and
//! the statistics of a long run are those of one period. Up to `RESOLUTION_NODES` the grid is a
//! power of two (the roads of earlier versions, node for node); beyond, a multiple of 2^16
//! nodes (5, 6 or 7 x 2^16, which rustfft transforms as fast), so that a drive of 11.6-20.3 km
//! gets a road of its own length without repeating.
//!
//! Determinism: phases and jitter come from ChaCha8 seeded with `roadSeed` (a specified stream),
//! the FFT is rustfft's scalar planner (no run-time choice of SIMD kernels), so one seed gives the
//! same road in every run and thread.

#![forbid(unsafe_code)]

use std::f64::consts::PI;
use std::fmt;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rustfft::{FftPlannerScalar, num_complex::Complex};

/// Reference spatial frequency of ISO 8608, cycles/m.
pub const N0: f64 = 0.1;
/// Positions (in cells) below this are exact integers plus a fraction: wrapped by the index.
const POSITION_EXACT: f64 = 4_503_599_627_370_496.0;

/// Grid nodes per shortest wavelength 1/n_max.
pub const NODES_PER_SHORTEST_WAVELENGTH: f64 = 8.0;
/// Smallest FFT size (keeps very short roads well resolved).
pub const MIN_NODES: usize = 1 << 12;
/// Largest grid grown for frequency resolution alone, and the largest power-of-two grid
/// (2^18 nodes = 2 MiB, 11.6 km at the default n_max); a longer drive gets a grid of a multiple
/// of `LONG_GRID_STEP` nodes, up to `MAX_NODES`.
pub const RESOLUTION_NODES: usize = 1 << 18;
/// Grids longer than `RESOLUTION_NODES` are multiples of this (2^16 nodes, 2.9 km at the
/// default n_max).
pub const LONG_GRID_STEP: usize = 1 << 16;
/// Largest grid: 7 x 2^16 nodes = 3.5 MiB (20.3 km at the default n_max), so that an instance
/// stays under 4 MiB for any run length; a longer drive sees the road repeat.
pub const MAX_NODES: usize = 7 * LONG_GRID_STEP;

/// Nodes of the grid for `wanted` nodes: a power of two up to `RESOLUTION_NODES` (at least
/// `MIN_NODES`), then the next multiple of `LONG_GRID_STEP`, at most `MAX_NODES`.
pub fn grid_nodes(wanted: usize) -> usize {
    let wanted = wanted.max(MIN_NODES);
    if wanted <= RESOLUTION_NODES {
        wanted.next_power_of_two()
    } else {
        wanted
            .div_ceil(LONG_GRID_STEP)
            .saturating_mul(LONG_GRID_STEP)
            .min(MAX_NODES)
    }
}

/// Gd(n0) of ISO 8608 class `index` (0 = A ... 7 = H), geometric mean, m3.
pub fn class_gd_n0(index: usize) -> f64 {
    16e-6 * 4f64.powi(index as i32)
}

/// One-sided displacement PSD of ISO 8608 with waviness 2, m3.
pub fn psd(gd_n0: f64, n: f64) -> f64 {
    gd_n0 * (n / N0).powi(-2)
}

/// Variance of the profile between spatial frequencies `n_a < n_b`: int Gd dn, m2.
pub fn band_variance(gd_n0: f64, n_a: f64, n_b: f64) -> f64 {
    gd_n0 * N0 * N0 * (1.0 / n_a - 1.0 / n_b)
}

/// What to generate.
#[derive(Clone, Debug, PartialEq)]
pub struct RoadSpec {
    pub gd_n0: f64,
    pub n_min: f64,
    pub n_max: f64,
    pub harmonics: usize,
    pub seed: u64,
    /// Distance the road must cover before it may repeat, m.
    pub length: f64,
}

#[derive(Clone, Debug, PartialEq)]
pub enum RoadError {
    InvalidBand { n_min: f64, n_max: f64 },
    InvalidLength(f64),
    NoHarmonics,
}

impl fmt::Display for RoadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RoadError::InvalidBand { n_min, n_max } => write!(
                f,
                "road band n_min = {n_min} .. n_max = {n_max} cycles/m is invalid: need 0 < n_min < n_max"
            ),
            RoadError::InvalidLength(l) => {
                write!(f, "road length {l} m is invalid: need a finite length >= 0")
            }
            RoadError::NoHarmonics => write!(f, "roadHarmonics must be at least 1"),
        }
    }
}

/// A generated road: nodes of q and dq/dx on a periodic uniform grid.
#[derive(Debug, PartialEq)]
pub struct RoadProfile {
    dx: f64,
    inv_dx: f64,
    length: f64,
    /// Per node: q and dq/dx * dx (the Hermite tangent), side by side so one sample touches one
    /// cache line; one extra node repeats the first, so the cell after the last needs no wrap.
    /// f32: 1e-7 relative rounding is far below any road measurement, and halves memory.
    nodes: Vec<[f32; 2]>,
    /// True if the requested length did not fit in `MAX_NODES`: the road repeats earlier.
    pub truncated: bool,
    /// Harmonics actually superposed (N, or the number of FFT bins in the band if fewer).
    pub harmonics: usize,
}

impl RoadProfile {
    pub fn generate(spec: &RoadSpec) -> Result<Self, RoadError> {
        if !(spec.n_min > 0.0 && spec.n_max > spec.n_min && spec.n_max.is_finite()) {
            return Err(RoadError::InvalidBand {
                n_min: spec.n_min,
                n_max: spec.n_max,
            });
        }
        if !(spec.length >= 0.0 && spec.length.is_finite()) {
            return Err(RoadError::InvalidLength(spec.length));
        }
        if spec.harmonics == 0 {
            return Err(RoadError::NoHarmonics);
        }
        let dx = 1.0 / (NODES_PER_SHORTEST_WAVELENGTH * spec.n_max);
        // The grid covers the drive and, up to RESOLUTION_NODES, two FFT bins per harmonic band
        // (L >= 2 N / (n_max - n_min)), so that the jitter is real and no two harmonics share a bin.
        let resolvable = (2.0 * spec.harmonics as f64 / (spec.n_max - spec.n_min))
            .min(RESOLUTION_NODES as f64 * dx);
        // (A float-to-int cast saturates: an absurd length asks for usize::MAX nodes.)
        let wanted = (spec.length.max(resolvable) / dx).ceil() as usize;
        let nodes = grid_nodes(wanted);
        let truncated = (spec.length / dx).ceil() as usize > nodes;
        let length = nodes as f64 * dx;

        let (spectrum, harmonics) = harmonics_spectrum(spec, nodes, length);
        let grid = grid_of(spectrum, nodes, length, dx);
        crate::os_memory::release_freed_heap();
        Ok(RoadProfile {
            dx,
            inv_dx: 1.0 / dx,
            length,
            nodes: grid,
            truncated,
            harmonics,
        })
    }

    /// Elevation q (m) and slope dq/dx at distance `x` (periodic with `length()`).
    #[inline]
    pub fn sample(&self, x: f64) -> (f64, f64) {
        let position = x * self.inv_dx;
        // The grid repeats every `cells` cells. A drive past the period wraps by the cell's
        // index, an integer remainder, not by `fmod` of the distance (glibc's exact
        // remainder, about 12 ns per sample on this machine); the fraction within the cell is
        // the one of the unwrapped position.
        let cells = self.nodes.len() - 1;
        let (cell, t) = if (0.0..POSITION_EXACT).contains(&position) {
            // position >= 0, so truncation is floor (and much cheaper without SSE4.1's roundsd);
            // below 2^52 it fits an i64, whose conversions are one instruction each way (u64's
            // take a compare and a correction on x86-64).
            let whole = position as i64;
            let t = position - whole as f64;
            let whole = whole as usize;
            (if whole < cells { whole } else { whole % cells }, t)
        } else {
            self.far_cell(x)
        };
        let (a, b) = match self.nodes.get(cell..cell + 2) {
            Some([a, b]) => (*a, *b),
            _ => return (0.0, 0.0), // unreachable: cell + 1 < nodes.len()
        };
        let (q0, m0, q1, m1) = (
            f64::from(a[0]),
            f64::from(a[1]),
            f64::from(b[0]),
            f64::from(b[1]),
        );
        // The cubic Hermite interpolant on [0, 1], q0 + m0 t + c2 t^2 + c3 t^3, and its
        // derivative, in Horner's form (half the operations of the basis polynomials).
        let rise = q1 - q0;
        let c2 = 3.0 * rise - (2.0 * m0 + m1);
        let c3 = (m0 + m1) - 2.0 * rise;
        let q = q0 + t * (m0 + t * (c2 + t * c3));
        let dq_dt = m0 + t * (2.0 * c2 + t * (3.0 * c3));
        (q, dq_dt * self.inv_dx)
    }

    /// The cell and the fraction within it of a distance before the start or beyond 2^52 cells
    /// (or not finite): wrapped by the exact remainder of the distance.
    #[cold]
    #[inline(never)]
    fn far_cell(&self, x: f64) -> (usize, f64) {
        let position = x.rem_euclid(self.length) * self.inv_dx;
        let cell = (position as usize).min(self.nodes.len() - 2);
        (cell, position - cell as f64)
    }

    /// Elevation at the grid nodes (for tests).
    #[cfg(test)]
    fn elevations(&self) -> Vec<f64> {
        self.nodes[..self.nodes.len() - 1]
            .iter()
            .map(|n| f64::from(n[0]))
            .collect()
    }

    pub fn length(&self) -> f64 {
        self.length
    }

    pub fn spacing(&self) -> f64 {
        self.dx
    }

    pub fn nodes(&self) -> usize {
        self.nodes.len() - 1
    }

    /// Heap and inline memory of this profile, bytes.
    pub fn memory_bytes(&self) -> usize {
        std::mem::size_of::<Self>() + self.nodes.capacity() * std::mem::size_of::<[f32; 2]>()
    }
}

/// The harmonics' complex amplitudes `A e^{i phi}` in their FFT bins `j` (`n = j / L`) of a grid
/// of `nodes` over `length` m (the bins below `nodes / 2`, the only ones that carry any), and
/// how many there are.
fn harmonics_spectrum(spec: &RoadSpec, nodes: usize, length: f64) -> (Vec<Complex<f64>>, usize) {
    let mut spectrum = vec![Complex::new(0.0, 0.0); nodes / 2];
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let highest_bin = (nodes / 2 - 1) as f64;
    let first_bin = (spec.n_min * length).ceil().max(1.0);
    let end_bin = (spec.n_max * length).ceil().min(highest_bin + 1.0);
    let bins = (end_bin - first_bin).max(0.0) as usize;
    let harmonics;
    if spec.harmonics >= bins {
        // Dense: as many harmonics as the grid resolves, one per bin, each with the variance
        // of the PSD over its bin [j - 1/2, j + 1/2] / L (clipped to the band). The profile
        // repeats only after L >= the drive.
        harmonics = bins;
        for b in 0..bins {
            let j = first_bin + b as f64;
            let lo = ((j - 0.5) / length).max(spec.n_min);
            let hi = ((j + 0.5) / length).min(spec.n_max);
            let lo = if b == 0 { spec.n_min } else { lo };
            let hi = if b + 1 == bins { spec.n_max } else { hi };
            let phase = 2.0 * PI * rng.random::<f64>();
            let amplitude = (2.0 * band_variance(spec.gd_n0, lo, hi)).sqrt();
            spectrum[j as usize] += Complex::from_polar(amplitude, phase);
        }
    } else {
        // Sparse: N equal bands; each harmonic at a random bin inside its band (the jitter)
        // with the band's variance.
        harmonics = spec.harmonics;
        let band = (spec.n_max - spec.n_min) / spec.harmonics as f64;
        for k in 0..spec.harmonics {
            let lo = spec.n_min + k as f64 * band;
            let hi = lo + band;
            let jitter: f64 = rng.random();
            let phase = 2.0 * PI * rng.random::<f64>();
            let amplitude = (2.0 * band_variance(spec.gd_n0, lo, hi)).sqrt();
            // Kept inside the band's own bins so that two harmonics never share a bin
            // (their powers would not add).
            let (first, end) = ((lo * length).ceil(), (hi * length).ceil());
            let bin = if end > first {
                first + (jitter * (end - first)).floor().min(end - first - 1.0)
            } else {
                ((lo + jitter * band) * length).round()
            };
            let bin = bin.clamp(1.0, highest_bin) as usize;
            spectrum[bin] += Complex::from_polar(amplitude, phase);
        }
    }
    (spectrum, harmonics)
}

/// The grid's `nodes` nodes (q, dq/dx, in f32) from the harmonics' spectrum `spectrum`
/// (consumed; the bins below `nodes / 2`), plus the first node again at the end.
///
/// The profile is q_m = Im sum_j X_j e^{2 pi i j m / M}, and dq/dx the same of X_j 2 pi i n_j.
/// Both are real, so one inverse transform makes both: with their Hermitian spectra
/// Q_j = X_j / (2i) and P_j = pi n_j X_j (Q_{M-j} = conj Q_j, and P alike), z = IDFT(Q + i P)
/// has q = Re z and dq/dx = Im z. And the road is band-limited: the grid has 8 nodes per
/// shortest wavelength, so no bin at or above M/8 (M/4, M/2) carries a harmonic, and the
/// transform splits into R = 4 (2, 1) transforms of M/R points, one per residue r of the node
/// m = R m' + r (decimation in time): z_{R m' + r} = sum_k (Z_k w^{k r}) e^{2 pi i k m' / (M/R)},
/// w = e^{2 pi i / M}, where the bins k and M - k fold onto k and M/R - k without meeting.
/// A quarter of the plan's twiddles (the plan of M points was a third of an initialization)
/// and slightly less work; the grid, in f32, is node for node the one two transforms of M
/// points gave but for one f32 ulp in about a million values (`one_transform_gives_the_grid_of_two`).
fn grid_of(spectrum: Vec<Complex<f64>>, nodes: usize, length: f64, dx: f64) -> Vec<[f32; 2]> {
    let half = nodes / 2;
    // The highest bin that carries a harmonic decides how far the transform splits.
    let top = spectrum
        .iter()
        .take(half)
        .rposition(|x| *x != Complex::new(0.0, 0.0))
        .unwrap_or(0);
    let split = [4, 2]
        .into_iter()
        .find(|&r| nodes.is_multiple_of(r) && 2 * r * top < nodes)
        .unwrap_or(1);
    let part = nodes / split;
    // w^k = e^{2 pi i k / M} for the bins that carry harmonics, each from two table entries
    // (w^{a S} w^b, k = a S + b) rather than one sin_cos per bin; S = 512.
    const S: usize = 512;
    let angle = |k: usize| 2.0 * PI * k as f64 / nodes as f64;
    let fine: Vec<Complex<f64>> = (0..S).map(|b| Complex::from_polar(1.0, angle(b))).collect();
    let coarse: Vec<Complex<f64>> = (0..=top / S)
        .map(|a| Complex::from_polar(1.0, angle(a * S)))
        .collect();
    let w = |k: usize| coarse[k / S] * fine[k % S];
    let fft = FftPlannerScalar::new().plan_fft_inverse(part);
    let mut grid: Vec<[f32; 2]> = vec![[0.0; 2]; nodes + 1];
    let mut folded = vec![Complex::new(0.0, 0.0); part];
    for r in 0..split {
        // The bins the band leaves empty (0, and between k = top and part - top); the others
        // are written below. The transform before overwrote them all.
        folded[0] = Complex::new(0.0, 0.0);
        folded[top + 1..part - top].fill(Complex::new(0.0, 0.0));
        for (j, x) in spectrum.iter().enumerate().take(top + 1).skip(1) {
            let q = Complex::new(0.5 * x.im, -0.5 * x.re);
            let p = *x * (PI * j as f64 / length);
            // Z_j = Q_j + i P_j and Z_{M-j} = conj(Q_j) + i conj(P_j), each times w^{k r}.
            let (z, mirror) = (
                Complex::new(q.re - p.im, q.im + p.re),
                Complex::new(q.re + p.im, p.re - q.im),
            );
            let twiddle = match r {
                0 => Complex::new(1.0, 0.0),
                1 => w(j),
                2 => w(j) * w(j),
                _ => w(j) * w(j) * w(j),
            };
            folded[j] = z * twiddle;
            folded[part - j] = mirror * twiddle.conj();
        }
        // Unnormalised inverse DFT of M/R points.
        fft.process(&mut folded);
        for (m, z) in folded.iter().enumerate() {
            grid[split * m + r] = [z.re as f32, (z.im * dx) as f32];
        }
    }
    grid[nodes] = grid[0];
    // The spectrum, the plan and the transform's buffer are about 2.5x the grid; freed now,
    // and given back to the OS so that an instance costs its grid, not the transient of
    // building it (os_memory).
    drop((spectrum, folded, fft));
    grid
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(class: usize, seed: u64) -> RoadSpec {
        RoadSpec {
            gd_n0: class_gd_n0(class),
            n_min: 0.011,
            n_max: 2.83,
            harmonics: 2000,
            seed,
            length: 4000.0,
        }
    }

    #[test]
    fn class_values_are_iso8608_geometric_means() {
        let expected = [
            16.0, 64.0, 256.0, 1024.0, 4096.0, 16384.0, 65536.0, 262144.0,
        ];
        for (i, e) in expected.iter().enumerate() {
            assert!((class_gd_n0(i) * 1e6 - e).abs() < 1e-9);
        }
        // Class B sigma over the default band is about 7.6 mm.
        let sigma = band_variance(class_gd_n0(1), 0.011, 2.83).sqrt();
        assert!((sigma - 7.61e-3).abs() < 0.01e-3, "{sigma}");
    }

    #[test]
    fn rms_of_the_nodes_is_the_band_variance() {
        for harmonics in [10_000, 1_000_000] {
            let road = RoadProfile::generate(&RoadSpec {
                harmonics,
                ..spec(1, 7)
            })
            .unwrap();
            assert!(road.harmonics <= harmonics && road.harmonics >= 10_000);
            check_variance(&road);
        }
    }

    fn check_variance(road: &RoadProfile) {
        let n = road.nodes() as f64;
        let var: f64 = road.elevations().iter().map(|q| q * q).sum::<f64>() / n;
        let mean: f64 = road.elevations().iter().sum::<f64>() / n;
        let expected = band_variance(class_gd_n0(1), 0.011, 2.83);
        // Over the whole period the harmonics are orthogonal: the sum of A^2/2 is exact.
        assert!((var / expected - 1.0).abs() < 1e-6, "{var} vs {expected}");
        assert!(mean.abs() < 1e-9);
    }

    #[test]
    fn slope_and_interpolation_agree_with_the_direct_sum() {
        // A short road with few harmonics, compared with the sum of sines evaluated directly.
        let s = RoadSpec {
            harmonics: 20,
            length: 500.0,
            ..spec(1, 3)
        };
        let road = RoadProfile::generate(&s).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let band = (s.n_max - s.n_min) / 20.0;
        let mut harmonics = Vec::new();
        for k in 0..20 {
            let lo = s.n_min + k as f64 * band;
            let jitter: f64 = rng.random();
            let phase = 2.0 * PI * rng.random::<f64>();
            let l = road.length();
            let (first, end) = ((lo * l).ceil(), ((lo + band) * l).ceil());
            let n = (first + (jitter * (end - first)).floor()) / l;
            harmonics.push((
                (2.0 * band_variance(s.gd_n0, lo, lo + band)).sqrt(),
                n,
                phase,
            ));
        }
        let amp_max: f64 = harmonics.iter().map(|h| h.0).sum();
        for i in 0..2000 {
            let x = i as f64 * 0.2371;
            let (q, dq) = road.sample(x);
            let q_ref: f64 = harmonics
                .iter()
                .map(|(a, n, p)| a * (2.0 * PI * n * x + p).sin())
                .sum();
            let dq_ref: f64 = harmonics
                .iter()
                .map(|(a, n, p)| a * 2.0 * PI * n * (2.0 * PI * n * x + p).cos())
                .sum();
            assert!((q - q_ref).abs() < 2e-3 * amp_max, "x={x}: {q} vs {q_ref}");
            assert!(
                (dq - dq_ref).abs() < 2e-2 * amp_max * 2.0 * PI * s.n_max,
                "x={x}: {dq} vs {dq_ref}"
            );
        }
    }

    /// Past its period the road repeats: the wrap by the cell's index gives the road at the
    /// distance within the period, to the rounding of the unwrapped position; before the start
    /// and far beyond (the exact remainder) too.
    #[test]
    fn the_road_repeats_past_its_period() {
        let road = RoadProfile::generate(&spec(3, 7)).unwrap();
        let length = road.length();
        for i in 0..2_000 {
            let x = length * i as f64 / 2_000.0 + 0.0123;
            let (q, slope) = road.sample(x);
            for periods in [1.0, 2.0, 7.0, 50.0] {
                let (qw, sw) = road.sample(x + periods * length);
                // The unwrapped position is resolved to about an ulp of 50 periods (1e-10 m).
                assert!(
                    (qw - q).abs() <= 1e-9 * (1.0 + q.abs()),
                    "{x} {periods}: {qw} {q}"
                );
                assert!(
                    (sw - slope).abs() <= 1e-6 * (1.0 + slope.abs()),
                    "{x} {periods}"
                );
            }
            let (qn, _) = road.sample(x - 3.0 * length);
            assert!((qn - q).abs() <= 1e-9 * (1.0 + q.abs()), "{x}: {qn} {q}");
        }
        // Exactly one period on: the start of the road.
        assert_eq!(road.sample(length), road.sample(0.0));
        let (q, slope) = road.sample(1e30);
        assert!(q.is_finite() && slope.is_finite());
        // Not a distance: no panic (the solver refuses non-finite states before sampling).
        let _ = (road.sample(f64::INFINITY), road.sample(f64::NAN));
    }

    /// The grid as it was made before: two inverse transforms, of X (q = Im) and of
    /// X 2 pi i n (dq/dx = Im).
    fn grid_of_two_transforms(spectrum: &[Complex<f64>], length: f64, dx: f64) -> Vec<[f32; 2]> {
        let nodes = spectrum.len();
        let mut q = spectrum.to_vec();
        let mut d: Vec<Complex<f64>> = spectrum
            .iter()
            .enumerate()
            .map(|(j, x)| x * Complex::new(0.0, 2.0 * PI * j as f64 / length))
            .collect();
        let fft = FftPlannerScalar::new().plan_fft_inverse(nodes);
        fft.process(&mut q);
        fft.process(&mut d);
        let mut grid: Vec<[f32; 2]> = q
            .iter()
            .zip(&d)
            .map(|(q, d)| [q.im as f32, (d.im * dx) as f32])
            .collect();
        grid.push(grid[0]);
        grid
    }

    /// The one packed transform gives the grid the two transforms gave: node for node, bar a
    /// value that lies within the f64 transforms' rounding of an f32 rounding boundary (then
    /// one f32 ulp apart). Dense and sparse harmonics, short and long grids, every class.
    #[test]
    fn one_transform_gives_the_grid_of_two() {
        let (mut nodes_compared, mut off_by_one_ulp) = (0, 0);
        for (class, seed, harmonics, length) in [
            (1, 1, 2000, 4000.0),
            (3, 7, 100, 500.0),
            (0, 3, 1_000_000, 100.0),
            (7, 11, 20_000, 20_000.0),
        ] {
            let s = RoadSpec {
                harmonics,
                length,
                ..spec(class, seed)
            };
            let road = RoadProfile::generate(&s).unwrap();
            let (mut spectrum, _) = harmonics_spectrum(&s, road.nodes(), road.length());
            spectrum.resize(road.nodes(), Complex::new(0.0, 0.0));
            let before = grid_of_two_transforms(&spectrum, road.length(), road.dx);
            assert_eq!(before.len(), road.nodes.len());
            for (a, b) in before.iter().zip(&road.nodes) {
                for (x, y) in a.iter().zip(b) {
                    nodes_compared += 1;
                    if x != y {
                        off_by_one_ulp += 1;
                        assert_eq!(
                            (x.to_bits() as i64 - y.to_bits() as i64).abs(),
                            1,
                            "{x} {y}"
                        );
                    }
                }
            }
        }
        assert!(
            off_by_one_ulp * 100_000 <= nodes_compared,
            "{off_by_one_ulp} of {nodes_compared}"
        );
    }

    #[test]
    fn same_seed_same_road_other_seed_other_road() {
        let a = RoadProfile::generate(&spec(1, 11)).unwrap();
        let b = RoadProfile::generate(&spec(1, 11)).unwrap();
        let c = RoadProfile::generate(&spec(1, 12)).unwrap();
        assert_eq!(a, b);
        assert_ne!(a.elevations(), c.elevations());
        let handles: Vec<_> = (0..4)
            .map(|_| std::thread::spawn(|| RoadProfile::generate(&spec(1, 11)).unwrap()))
            .collect();
        for h in handles {
            assert_eq!(h.join().unwrap(), a);
        }
    }

    #[test]
    fn each_class_doubles_the_rms() {
        let rms = |class| {
            let r = RoadProfile::generate(&spec(class, 5)).unwrap();
            (r.elevations().iter().map(|q| q * q).sum::<f64>() / r.nodes() as f64).sqrt()
        };
        for class in 0..7 {
            assert!((rms(class + 1) / rms(class) - 2.0).abs() < 1e-6);
        }
    }

    #[test]
    fn memory_is_bounded_and_reported() {
        let r = RoadProfile::generate(&spec(1, 1)).unwrap();
        assert!(r.memory_bytes() <= (2 << 20) + 256, "{}", r.memory_bytes());
        let huge = RoadProfile::generate(&RoadSpec {
            length: 1e7,
            ..spec(1, 1)
        })
        .unwrap();
        assert!(huge.truncated && huge.nodes() == MAX_NODES);
    }

    #[test]
    fn grids_up_to_the_resolution_limit_are_the_powers_of_two_of_before() {
        for wanted in [1, MIN_NODES, MIN_NODES + 1, 100_000, RESOLUTION_NODES] {
            assert_eq!(
                grid_nodes(wanted),
                wanted.max(MIN_NODES).next_power_of_two()
            );
        }
        assert_eq!(grid_nodes(RESOLUTION_NODES + 1), 5 * LONG_GRID_STEP);
        assert_eq!(grid_nodes(6 * LONG_GRID_STEP), 6 * LONG_GRID_STEP);
        assert_eq!(grid_nodes(6 * LONG_GRID_STEP + 1), MAX_NODES);
        assert_eq!(grid_nodes(usize::MAX), MAX_NODES);
    }

    /// Power of the nodes in [lo, hi) cycles/m, from their DFT (one-sided, Parseval).
    fn band_power(road: &RoadProfile, spectrum: &[Complex<f64>], lo: f64, hi: f64) -> f64 {
        let n = road.nodes() as f64;
        let l = road.length();
        let first = (lo * l).ceil() as usize;
        let end = (hi * l).ceil() as usize;
        spectrum[first..end]
            .iter()
            .map(|x| 2.0 * x.norm_sqr() / (n * n))
            .sum()
    }

    /// One hour at 30 m/s (108 km) and far beyond: the grid stops growing at `MAX_NODES`
    /// (3.5 MiB), the road repeats with its reported period, each period is the same road every
    /// time, and every one-third-octave band of ISO 8608 holds the integral of Gd over it.
    #[test]
    fn long_drives_keep_memory_bounded_and_the_iso_band_powers() {
        let long = |length, seed| {
            RoadProfile::generate(&RoadSpec {
                length,
                harmonics: 1_000_000,
                ..spec(1, seed)
            })
            .unwrap()
        };
        let hour = long(30.0 * 3600.0, 4);
        assert!(hour.truncated && hour.nodes() == MAX_NODES);
        assert!(
            hour.memory_bytes() <= MAX_NODES * 8 + 256,
            "{}",
            hour.memory_bytes()
        );
        assert!(hour.memory_bytes() < 4 << 20);
        let period = hour.length();
        assert!(
            (period - MAX_NODES as f64 / (8.0 * 2.83)).abs() < 1e-6,
            "{period}"
        );
        assert!(period > 20_000.0);
        for length in [1e6, 1e9, 1e300] {
            let r = long(length, 4);
            assert_eq!(r.nodes(), MAX_NODES);
            assert_eq!(
                r, hour,
                "the road does not depend on how far beyond the period it goes"
            );
        }
        // The road repeats with its period: a point and the same point one or many periods on.
        let amplitude = band_variance(class_gd_n0(1), 0.011, 2.83).sqrt();
        for i in 0..1000 {
            let x = i as f64 * 17.377;
            let (q, dq) = hour.sample(x);
            for k in [1.0, 3.0, 5.0] {
                let (qk, dqk) = hour.sample(x + k * period);
                assert!((q - qk).abs() < 1e-9 * amplitude, "x = {x}: {q} vs {qk}");
                assert!(
                    (dq - dqk).abs() < 1e-7 * amplitude,
                    "x = {x}: {dq} vs {dqk}"
                );
            }
        }
        // A grid between the power-of-two ones (15 km): its own length, no repetition.
        let mid = long(15_000.0, 4);
        assert!(!mid.truncated && mid.nodes() == 6 * LONG_GRID_STEP && mid.length() >= 15_000.0);
        for road in [&hour, &mid] {
            let mut spectrum: Vec<Complex<f64>> = road
                .elevations()
                .iter()
                .map(|&q| Complex::new(q, 0.0))
                .collect();
            FftPlannerScalar::new()
                .plan_fft_forward(spectrum.len())
                .process(&mut spectrum);
            let gd = class_gd_n0(1);
            let bin = 1.0 / road.length();
            let mut checked = 0;
            for i in -19..5 {
                let centre = 10f64.powf(f64::from(i) / 10.0);
                let (lo, hi) = (centre / 10f64.powf(0.05), centre * 10f64.powf(0.05));
                if lo < 0.011 || hi > 2.83 {
                    continue;
                }
                let measured = band_power(road, &spectrum, lo, hi);
                let expected = band_variance(gd, lo, hi);
                // Each bin holds the integral over itself: the band's edges are exact to half
                // a bin each; f32 nodes add 1e-7.
                let edges = 0.5 * bin * (psd(gd, lo) + psd(gd, hi)) + 1e-6 * expected;
                assert!(
                    (measured - expected).abs() <= edges,
                    "{centre:.4} cycles/m: {measured:e} vs {expected:e} (allowed {edges:e})"
                );
                checked += 1;
            }
            assert!(checked >= 22, "{checked}");
            // And nothing outside the band.
            let outside = band_power(road, &spectrum, 2.9, 0.49 / road.spacing());
            assert!(outside < 1e-9 * amplitude * amplitude, "{outside:e}");
        }
    }

    #[test]
    fn bad_specs_are_errors() {
        assert!(
            RoadProfile::generate(&RoadSpec {
                n_min: 3.0,
                ..spec(1, 1)
            })
            .is_err()
        );
        assert!(
            RoadProfile::generate(&RoadSpec {
                harmonics: 0,
                ..spec(1, 1)
            })
            .is_err()
        );
        assert!(
            RoadProfile::generate(&RoadSpec {
                length: f64::NAN,
                ..spec(1, 1)
            })
            .is_err()
        );
    }
}
