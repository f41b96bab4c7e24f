"""Full-vehicle composition beyond the paper: a two-axle vehicle as two quarter cars, the rear
seeing the front's road delayed by wheelbase / v. One road is generated once and fed to both
FMU instances through their External inputs (with input derivatives). Prints both axles'
ride comfort and DLC and writes out/two_axle.png."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .fmu import QuarterCar  # noqa: E402
from .master import two_axle  # noqa: E402


def main(car: QuarterCar, out: Path, road_class="B", v=20.0, wheelbase=4.0, stop_time=60.0, step=0.005) -> int:
    """`qcar two-axle`: runs the composition, prints both axles and writes out/two_axle.png."""
    r = two_axle(
        car,
        road_class=road_class,
        v=v,
        wheelbase=wheelbase,
        stop_time=stop_time,
        step=step,
        evaluationStart=min(10.0, stop_time / 2),
    )
    for axle, s in r["summary"].items():
        print(
            f"{axle:5s}: a_wb = {s['a_wb']:.4f} m/s2, DLC = {s['DLC']:.4f}, z_susp_rms = {s['z_susp_rms'] * 1e3:.2f} mm"
        )
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t, s = r["time"], r["series"]
    sel = (t > 10) & (t < 14)
    fig, ax = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    ax[0].plot(t[sel], s["front.q"][sel] * 1e3, label="front road")
    ax[0].plot(t[sel], s["rear.q"][sel] * 1e3, label=f"rear road (delayed {r['delay']:.2f} s)")
    ax[0].set_ylabel("q [mm]")
    ax[0].legend()
    ax[1].plot(t[sel], s["front.a_w"][sel], label="front a_w")
    ax[1].plot(t[sel], s["rear.a_w"][sel], label="rear a_w")
    ax[1].set_ylabel("a_w [m/s²]")
    ax[1].set_xlabel("time [s]")
    ax[1].legend()
    fig.tight_layout()
    fig.savefig(out / "two_axle.png", dpi=110)
    print(f"plot written to {out / 'two_axle.png'}")
    return 0
