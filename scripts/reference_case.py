"""The paper's reference case on the FMU's embedded defaults: ISO 8608 class B, 20 m/s, fully
loaded (Table 2). Prints a_wb, DLC and the comfort level and writes a plot like the paper's Fig. 3."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from qcar import QuarterCar  # noqa: E402
from qcar.fmu import COMFORT_LEVELS  # noqa: E402

PAPER = {"a_wb": 0.3651, "DLC": 0.1644}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--fmu", default=None, help="path of QuarterCarAirSuspension.fmu")
    parser.add_argument("--out", default="out", help="output folder for the PNG and CSV")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    with QuarterCar(args.fmu) as car:
        r = car.run(output_interval=0.005, outputs=[
            "a_s", "a_w", "F_t", "q", "z_susp", "a_wb", "DLC", "comfortLevel", "VDV", "MTVV",
            "crestFactor", "z_susp_rms", "liftOffFraction", "F_t_rms", "evaluationTime"])
    last = {name: float(r[name][-1]) for name in r.dtype.names}
    level = COMFORT_LEVELS[int(last["comfortLevel"])]
    print("Reference case: ISO 8608 class B, v = 20 m/s, Table 2 parameters, "
          f"{r['time'][-1]:.0f} s ({last['evaluationTime']:.0f} s evaluated)")
    print(f"  a_wb            = {last['a_wb']:.4f} m/s2   (paper: {PAPER['a_wb']})")
    print(f"  DLC             = {last['DLC']:.4f}          (paper: {PAPER['DLC']})")
    print(f"  comfort level   = {level} (ISO 2631-1 Annex C)")
    print(f"  F_t_rms         = {last['F_t_rms']:.0f} N")
    print(f"  VDV             = {last['VDV']:.3f} m/s1.75, MTVV = {last['MTVV']:.3f} m/s2, "
          f"crest factor = {last['crestFactor']:.2f}")
    print(f"  z_susp_rms      = {last['z_susp_rms'] * 1000:.2f} mm, lift-off fraction = {last['liftOffFraction']:.4f}")

    t = r["time"]
    window = (t >= 20) & (t <= 30)
    fig, ax = plt.subplots(3, 1, figsize=(10, 9), sharex=True)
    ax[0].plot(t[window], r["q"][window] * 1000, lw=0.8)
    ax[0].set_ylabel("road q [mm]")
    ax[0].set_title("Quarter car with air suspension, ISO 8608 class B, v = 20 m/s")
    ax[1].plot(t[window], r["a_s"][window], lw=0.6, label="body acceleration a_s")
    ax[1].plot(t[window], r["a_w"][window], lw=0.8, label="Wk-weighted a_w")
    ax[1].set_ylabel("acceleration [m/s²]")
    ax[1].legend(loc="upper right")
    ax[1].text(0.01, 0.04, f"a_wb = {last['a_wb']:.3f} m/s² ({level})", transform=ax[1].transAxes)
    ax[2].plot(t[window], r["F_t"][window] / 1000, lw=0.6, color="C3")
    ax[2].set_ylabel("dynamic tyre force [kN]")
    ax[2].set_xlabel("time [s]")
    ax[2].text(0.01, 0.04, f"DLC = {last['DLC']:.4f}", transform=ax[2].transAxes)
    for a in ax:
        a.grid(alpha=0.3)
    fig.tight_layout()
    png = out / "reference_case.png"
    fig.savefig(png, dpi=120)
    print(f"plot written to {png}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
