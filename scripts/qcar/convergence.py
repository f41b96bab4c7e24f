"""Convergence study behind the default maxSolverStep: a_wb, DLC and z_susp_rms at substeps
1 ms ... 1/16 ms on the reference case, relative to the 1/16 ms run, and at communication steps
of 1, 10 and 100 ms. Writes docs/figures/convergence.png (or --out) and prints the table."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .fmu import QuarterCar  # noqa: E402

NAMES = ["a_wb", "DLC", "z_susp_rms"]


def study(car: QuarterCar, stop_time=200.0, road_class="B", v=20.0):
    steps = [1e-3 / 2**k for k in range(5)]  # 1 ms ... 1/16 ms
    values = {h: car.summary(stop_time=stop_time, maxSolverStep=h, roadClass=road_class, v=v) for h in steps}
    ref = values[steps[-1]]
    errors = {h: {n: abs(values[h][n] / ref[n] - 1) for n in NAMES} for h in steps[:-1]}
    comm = {}
    for dt in (1e-3, 1e-2, 1e-1):
        r = car.run(stop_time=stop_time, output_interval=dt, outputs=NAMES, roadClass=road_class, v=v)
        comm[dt] = {n: float(r[n][-1]) for n in NAMES}
    return steps, values, errors, comm


def main(car: QuarterCar, out: Path, stop_time: float = 200.0) -> int:
    """`qcar convergence`: prints the tables and writes out/convergence.png."""
    steps, values, errors, comm = study(car, stop_time)
    print("maxSolverStep      a_wb          DLC           z_susp_rms    (relative to 1/16 ms)")
    for h, e in errors.items():
        print(f"  {h * 1e3:8.4f} ms  " + "  ".join(f"{e[n]:12.2e}" for n in NAMES))
    base = comm[1e-3]
    print("communication step (maxSolverStep 1 ms): relative to 1 ms")
    for dt, v in comm.items():
        print(f"  {dt * 1e3:6.0f} ms   " + "  ".join(f"{abs(v[n] / base[n] - 1):12.2e}" for n in NAMES))
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6, 4.5))
    hs = np.array(list(errors))
    for n in NAMES:
        ax.loglog(hs * 1e3, [max(errors[h][n], 1e-16) for h in hs], "o-", label=n)
    ax.loglog(hs * 1e3, errors[hs[0]]["a_wb"] * (hs / hs[0]) ** 4, "k:", label="slope 4 (RK4)")
    ax.axhline(1e-3, color="C3", lw=0.8, ls="--", label="0.1 % target")
    ax.set_xlabel("maxSolverStep [ms]")
    ax.set_ylabel("relative difference to 1/16 ms")
    ax.set_title("RK4 substep convergence, class B, 20 m/s, 200 s")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "convergence.png", dpi=110)
    print(f"plot: {out / 'convergence.png'}")
    return 0
