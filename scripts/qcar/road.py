"""An ISO 8608 road profile in NumPy, for masters that feed the FMU's External road inputs
(e.g. the two-axle example: one road, front and rear wheel on it).

Same method as the FMU's internal generator, written independently: one harmonic per frequency
bin 1/L of a periodic road of length L, amplitude from the PSD integrated over the bin, uniform
random phases; evaluated on a grid by an inverse real FFT, with its first and second spatial
derivatives, and interpolated between nodes by cubic Hermite polynomials (q from q and q',
q' from q' and q'', q'' linearly).
"""

from __future__ import annotations

import numpy as np

N0 = 0.1
GD_N0 = {c: 16e-6 * 4**i for i, c in enumerate("ABCDEFGH")}


class Road:
    def __init__(self, road_class="B", length=4000.0, seed=1, n_min=0.011, n_max=2.83, dx=0.02):
        gd0 = GD_N0[road_class]
        nodes = int(2 ** np.ceil(np.log2(length / dx)))
        self.dx = dx
        self.length = nodes * dx
        j = np.arange(nodes // 2 + 1)
        n = j / self.length
        lo = np.clip((j - 0.5) / self.length, n_min, n_max)
        hi = np.clip((j + 0.5) / self.length, n_min, n_max)
        variance = np.where(hi > lo, gd0 * N0**2 * (1 / np.maximum(lo, 1e-300) - 1 / np.maximum(hi, 1e-300)), 0.0)
        amplitude = np.sqrt(2 * variance)
        phase = np.random.default_rng(seed).uniform(0, 2 * np.pi, len(j))
        spectrum = amplitude * np.exp(1j * phase)
        k = 2j * np.pi * n
        # q(x) = sum A sin(2 pi n x + phi) = Im(sum A e^{i phi} e^{2 pi i n x})
        to_space = lambda s: np.fft.irfft(-1j * s, nodes) * nodes / 2  # noqa: E731 (Im part via -i, real FFT)
        self.q = to_space(spectrum)
        self.dq = to_space(spectrum * k)
        self.ddq = to_space(spectrum * k * k)
        self.grid = np.arange(nodes) * dx

    def _cell(self, x):
        pos = np.mod(np.asarray(x, dtype=float), self.length) / self.dx
        i = np.floor(pos).astype(int) % len(self.grid)
        return i, (i + 1) % len(self.grid), pos - np.floor(pos)

    def _hermite(self, f, df, x):
        i, j, t = self._cell(x)
        h = self.dx
        t2, t3 = t * t, t * t * t
        return (
            (2 * t3 - 3 * t2 + 1) * f[i]
            + (t3 - 2 * t2 + t) * h * df[i]
            + (-2 * t3 + 3 * t2) * f[j]
            + (t3 - t2) * h * df[j]
        )

    def at(self, x, v):
        """Elevation, its time rate and its second time rate under a wheel at distance x, speed v."""
        i, j, t = self._cell(x)
        ddq = (1 - t) * self.ddq[i] + t * self.ddq[j]
        return self._hermite(self.q, self.dq, x), v * self._hermite(self.dq, self.ddq, x), v * v * ddq

    def rms(self):
        return float(np.std(self.q))
