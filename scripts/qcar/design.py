"""Design exploration beyond the paper: air-spring volume V_0 and damper c that minimise a_wb
subject to a DLC bound and a suspension-travel bound, over a grid run on Dask, with the a_wb-DLC
trade-off (Pareto front) plotted.

The spring is levelled (p_static = m_s g / A_0), as a real air suspension is: its pressure is set
by the load, so the designer tunes its stiffness k_air0 = n (p + p_a) A_0^2 / V_0 through the
volume (bag plus reservoir). Varying p_0 without levelling would describe a bag that does not
carry the body."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .sweep import load_table, sweep  # noqa: E402


def pareto(df: pd.DataFrame) -> pd.DataFrame:
    """Cases no other case beats in both a_wb and DLC."""
    pts = df.sort_values(["a_wb", "DLC"])
    front, best_dlc = [], np.inf
    for _, row in pts.iterrows():
        if row["DLC"] < best_dlc:
            front.append(row)
            best_dlc = row["DLC"]
    return pd.DataFrame(front)


def explore(
    fmu: Path,
    out: Path,
    V_0=None,
    c=None,
    dlc_max=0.12,
    travel_max=0.008,
    scheduler=None,
    workers=2,
    stop_time=200.0,
    road_class="B",
    v=20.0,
    progress=True,
) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    V_0 = list(np.geomspace(0.01, 0.12, 6)) if V_0 is None else V_0
    c = list(np.linspace(5e3, 4e4, 6)) if c is None else c
    grid = {
        "V_0": [float(x) for x in V_0],
        "c": [float(x) for x in c],
        "levelling": [True],
        "roadClass": [road_class],
        "v": [v],
    }
    table = out / "design_grid.csv"
    counts = sweep(fmu, grid, table, scheduler=scheduler, workers=workers, stop_time=stop_time, progress=progress)
    df = load_table(table)
    df = df[df["status"] == "ok"]
    feasible = df[(df["DLC"] <= dlc_max) & (df["z_susp_rms"] <= travel_max)]
    best = feasible.sort_values("a_wb").iloc[0].to_dict() if len(feasible) else None
    front = pareto(df)
    fig, ax = plt.subplots(figsize=(7, 5))
    sc = ax.scatter(df["DLC"], df["a_wb"], c=df["V_0"] * 1e3, cmap="viridis", s=30 + df["c"] / 500)
    ax.plot(front["DLC"], front["a_wb"], "k--", lw=1, label="Pareto front")
    if best:
        ax.plot(
            best["DLC"],
            best["a_wb"],
            "r*",
            ms=16,
            label=f"best: V_0 = {best['V_0'] * 1e3:.1f} L, c = {best['c'] / 1e3:.1f} kN s/m",
        )
    ax.axvline(dlc_max, color="C3", lw=0.8, ls=":", label=f"DLC bound {dlc_max}")
    ax.set_xlabel("DLC")
    ax.set_ylabel("a_wb [m/s²]")
    ax.set_title(
        f"Levelled air-spring volume and damping, class {road_class}, {v:.0f} m/s\n"
        f"(marker size ~ c; travel bound z_susp_rms <= {travel_max * 1e3:.0f} mm)"
    )
    fig.colorbar(sc, label="V_0 [L]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "design_pareto.png", dpi=110)
    plt.close(fig)
    return {"counts": counts, "best": best, "front": front, "feasible": len(feasible)}
