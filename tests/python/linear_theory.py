"""Frequency-domain theory of the linear quarter car on an ISO 8608 road, written
independently of the FMU code: stationary responses as integrals of |H(f)|^2 Gq(f).

Equations (up-positive, from equilibrium), Laplace variable s:
    m_s s^2 Z_s = -(k + c s)(Z_s - Z_u)
    m_u s^2 Z_u =  (k + c s)(Z_s - Z_u) + (k_t + c_t s)(Q - Z_u)
Road: one-sided temporal PSD Gq(f) = Gd(f / v) / v with Gd(n) = Gd(n0) (n / n0)^-2,
n in [n_min, n_max]. Wk: ISO 2631-1 Annex A, Table A.2.
"""

from __future__ import annotations

import numpy as np

N0 = 0.1
#: ISO 8608 Table 1: Gd(n0) of classes A-H (each class 4 x the one before), the standard's own
#: numbers, kept here so that the theory does not read them from the FMU it checks.
GD_N0 = {c: 16e-6 * 4**i for i, c in enumerate("ABCDEFGH")}


def wk(f):
    """ISO 2631-1 Wk (vertical) as the product of its four Annex A factors."""
    s = 2j * np.pi * np.asarray(f, dtype=float)
    w = lambda hz: 2 * np.pi * hz  # noqa: E731
    w1, w2, w3, w4, w5, w6 = w(0.4), w(100.0), w(12.5), w(12.5), w(2.37), w(3.35)
    q1, q4, q5, q6 = 1 / np.sqrt(2), 0.63, 0.91, 0.91
    high = 1 / (1 + w1 / (q1 * s) + (w1 / s) ** 2)
    low = 1 / (1 + s / (q1 * w2) + (s / w2) ** 2)
    transition = (1 + s / w3) / (1 + s / (q4 * w4) + (s / w4) ** 2)
    step = (1 + s / (q5 * w5) + (s / w5) ** 2) / (1 + s / (q6 * w6) + (s / w6) ** 2) * (w5 / w6) ** 2
    return high * low * transition * step


def k_air0(p: dict) -> float:
    """Paper eq. 8 at design height (alpha = A_0, beta = 0) for parameters `p` by name."""
    return p["n"] * (p["p_0"] + p["p_a"]) * p["A_0"] ** 2 / p["V_0"]


def responses(p: dict, v=None, road_class=None, k=None, points=400001):
    """r.m.s. of Wk-weighted body acceleration, DLC and suspension stroke for the parameters `p`
    by name (the model description's start values: the conftest fixture `start`); v, the road
    class (a letter) and the spring rate k may be given instead of p's."""
    v = p["v"] if v is None else v
    road_class = "ABCDEFGH"[p["roadClass"] - 1] if road_class is None else road_class
    k = k_air0(p) if k is None else k
    m_s, m_u, c, k_t, c_t, g = (p[name] for name in ("m_s", "m_u", "c", "k_t", "c_t", "g"))
    f = np.geomspace(v * p["n_min"], v * p["n_max"], points)
    s = 2j * np.pi * f
    ks, kt = k + c * s, k_t + c_t * s
    det = (m_s * s**2 + ks) * (m_u * s**2 + ks + kt) - ks**2
    h_s = ks * kt / det  # Z_s / Q
    h_u = (m_s * s**2 + ks) * kt / det  # Z_u / Q
    gq = GD_N0[road_class] * (f / v / N0) ** -2 / v
    integral = lambda h: np.sqrt(np.trapezoid(np.abs(h) ** 2 * gq, f))  # noqa: E731
    return {
        "a_wb": integral(wk(f) * s**2 * h_s),
        "DLC": integral(kt * (1 - h_u)) / ((m_s + m_u) * g),
        "z_susp_rms": integral(h_s - h_u),
    }
