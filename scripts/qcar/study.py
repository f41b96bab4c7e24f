"""The paper's study with the FMU: Fig. 3 (time histories), Fig. 4 (road classes), Fig. 5
(speeds), the percentage increases it quotes, and the spread over road seeds."""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from .fmu import COMFORT_NAME, QuarterCar  # noqa: E402

#: What the paper reports (class B, 20 m/s, fully loaded; Sect. 4).
PAPER = {
    "a_wb": 0.3651,
    "DLC": 0.1644,
    "class_increase": {"a_wb": (11.90, 80.12), "DLC": (11.86, 80.11)},  # A->B, B->C, %
    "speed_increase": {"a_wb": (14.31, 10.44), "DLC": (14.72, 10.95)},  # 15->20, 20->25 m/s, %
}
CLASSES = "ABCDE"
SPEEDS = (5.0, 10.0, 15.0, 20.0, 25.0, 30.0)


def band_label(item: str) -> str:
    """A comfort band's item name as a sentence: ALittleUncomfortable -> A little uncomfortable."""
    words = re.findall(r"[A-Z][a-z]*", item) or [item]
    return " ".join([words[0]] + [w.lower() for w in words[1:]])


def time_series_table(car: QuarterCar, result) -> pd.DataFrame:
    """fmpy's result as a DataFrame; switch outputs (comfortLevel) as integers with their item
    name in the column beside."""
    columns = {}
    for name in result.dtype.names:
        var = car.info.variables.get(name)
        if var is not None and var.items:
            values = result[name].astype(int)
            columns[name] = values
            columns[COMFORT_NAME if name == "comfortLevel" else f"{name}Name"] = [var.item_name(x) for x in values]
        else:
            columns[name] = result[name]
    return pd.DataFrame(columns)


def fig3(car: QuarterCar, out: Path, stop_time: float | None = None, **parameters) -> dict:
    """Time histories of body acceleration (raw and Wk-weighted) and dynamic tyre force,
    class B at 20 m/s (the embedded defaults); CSV, PNG and the printed evaluation."""
    out.mkdir(parents=True, exist_ok=True)
    names = [
        "q",
        "a_s",
        "a_w",
        "F_t",
        "z_susp",
        "a_wb",
        "DLC",
        "comfortLevel",
        "VDV",
        "MTVV",
        "crestFactor",
        "z_susp_rms",
        "liftOffFraction",
        "F_t_rms",
        "evaluationTime",
    ]
    r = car.run(stop_time=stop_time, output_interval=0.005, outputs=names, **parameters)
    table = time_series_table(car, r)
    table.to_csv(out / "fig3_time_history.csv", index=False)
    last = {n: float(r[n][-1]) for n in r.dtype.names}
    level = band_label(table[COMFORT_NAME].iloc[-1])
    print(f"Fig. 3 case: {r['time'][-1]:.0f} s simulated, {last['evaluationTime']:.0f} s evaluated")
    print(f"  a_wb            = {last['a_wb']:.4f} m/s2   (paper: {PAPER['a_wb']})")
    print(f"  DLC             = {last['DLC']:.4f}          (paper: {PAPER['DLC']})")
    print(f"  comfort level   = {level} (ISO 2631-1 Annex C)")
    print(f"  F_t_rms         = {last['F_t_rms']:.0f} N")
    print(
        f"  VDV             = {last['VDV']:.3f} m/s1.75, MTVV = {last['MTVV']:.3f} m/s2, "
        f"crest factor = {last['crestFactor']:.2f}"
    )
    print(f"  z_susp_rms      = {last['z_susp_rms'] * 1000:.2f} mm, lift-off fraction = {last['liftOffFraction']:.4f}")

    t = r["time"]
    window = (t >= 20) & (t <= 30)
    fig, ax = plt.subplots(3, 1, figsize=(10, 9), sharex=True)
    ax[0].plot(t[window], r["q"][window] * 1000, lw=0.8)
    ax[0].set_ylabel("road q [mm]")
    ax[0].set_title("Fig. 3: ISO 8608 class B, v = 20 m/s, Table 2 vehicle")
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
    fig.savefig(out / "fig3_time_history.png", dpi=110)
    plt.close(fig)
    print(f"  written: {out / 'fig3_time_history.csv'}, {out / 'fig3_time_history.png'}")
    return last


def cases(car: QuarterCar, grid: list[dict], seeds, stop_time=None) -> pd.DataFrame:
    rows = []
    for case in grid:
        for seed in seeds:
            rows.append({**case, "roadSeed": seed, **car.summary(stop_time=stop_time, roadSeed=seed, **case)})
    return pd.DataFrame(rows)


def spread(df: pd.DataFrame, by: str) -> pd.DataFrame:
    g = df.groupby(by, sort=False)
    return pd.DataFrame(
        {
            "a_wb_mean": g["a_wb"].mean(),
            "a_wb_std": g["a_wb"].std(ddof=1) if g.size().min() > 1 else 0.0,
            "DLC_mean": g["DLC"].mean(),
            "DLC_std": g["DLC"].std(ddof=1) if g.size().min() > 1 else 0.0,
            "seeds": g.size(),
        }
    )


def bars(table: pd.DataFrame, labels, xlabel: str, title: str, path: Path):
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for a, name, unit in ((ax[0], "a_wb", " [m/s²]"), (ax[1], "DLC", "")):
        a.bar(
            labels, table[f"{name}_mean"], yerr=table[f"{name}_std"], capsize=4, color="C0" if name == "a_wb" else "C3"
        )
        a.set_xlabel(xlabel)
        a.set_ylabel(name + unit)
        a.grid(alpha=0.3, axis="y")
    fig.suptitle(title + f" (mean ± s.d. over {int(table['seeds'].iloc[0])} road seeds)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig4(car: QuarterCar, out: Path, seeds=(1, 2, 3), stop_time=None) -> pd.DataFrame:
    out.mkdir(parents=True, exist_ok=True)
    df = cases(car, [{"roadClass": c, "v": 20.0} for c in CLASSES], seeds, stop_time)
    df.to_csv(out / "fig4_road_classes.csv", index=False)
    table = spread(df, "roadClass")
    bars(table, list(CLASSES), "ISO 8608 road class", "Fig. 4: v = 20 m/s", out / "fig4_road_classes.png")
    print(table.to_string(float_format=lambda x: f"{x:.4f}"))
    return table


def fig5(car: QuarterCar, out: Path, seeds=(1, 2, 3), stop_time=None) -> pd.DataFrame:
    out.mkdir(parents=True, exist_ok=True)
    df = cases(car, [{"roadClass": "B", "v": v} for v in SPEEDS], seeds, stop_time)
    df.to_csv(out / "fig5_speeds.csv", index=False)
    table = spread(df, "v")
    bars(table, [f"{v:.0f}" for v in SPEEDS], "speed [m/s]", "Fig. 5: class B", out / "fig5_speeds.png")
    print(table.to_string(float_format=lambda x: f"{x:.4f}"))
    return table


def increases(classes: pd.DataFrame, speeds: pd.DataFrame) -> pd.DataFrame:
    """The percentage increases the paper quotes, from our means, beside the paper's."""

    def pct(a, b):
        return 100.0 * (b / a - 1.0)

    rows = []
    for name in ("a_wb", "DLC"):
        m = classes[f"{name}_mean"]
        s = speeds[f"{name}_mean"]
        rows.append(
            {
                "quantity": name,
                "step": "class A -> B",
                "ours_%": pct(m["A"], m["B"]),
                "paper_%": PAPER["class_increase"][name][0],
            }
        )
        rows.append(
            {
                "quantity": name,
                "step": "class B -> C",
                "ours_%": pct(m["B"], m["C"]),
                "paper_%": PAPER["class_increase"][name][1],
            }
        )
        rows.append(
            {
                "quantity": name,
                "step": "15 -> 20 m/s",
                "ours_%": pct(s[15.0], s[20.0]),
                "paper_%": PAPER["speed_increase"][name][0],
            }
        )
        rows.append(
            {
                "quantity": name,
                "step": "20 -> 25 m/s",
                "ours_%": pct(s[20.0], s[25.0]),
                "paper_%": PAPER["speed_increase"][name][1],
            }
        )
    return pd.DataFrame(rows)


def operating_conditions(car: QuarterCar, out: Path, seeds=(1, 2, 3), stop_time=None) -> pd.DataFrame:
    """Beyond the paper: levelling, tyre lift-off, load (empty vs fully loaded), spring law."""
    variants = {
        "paper (Table 2, p_0 = 2.865 MPa)": {},
        "linear spring (eq. 8)": {"airSpring": "Linear"},
        "levelling (p = m_s g / A_0)": {"levelling": True},
        "no tyre lift-off": {"tyreLiftOff": False},
        "empty (m_s = 1500 kg), levelling": {"m_s": 1500.0, "levelling": True},
        "empty (m_s = 1500 kg), p_0 of Table 2": {"m_s": 1500.0},
        "class E, lift-off": {"roadClass": "E"},
        "class E, no lift-off": {"roadClass": "E", "tyreLiftOff": False},
    }
    rows = []
    for label, params in variants.items():
        for seed in seeds:
            rows.append(
                {"variant": label, "roadSeed": seed, **car.summary(stop_time=stop_time, roadSeed=seed, **params)}
            )
    df = pd.DataFrame(rows)
    df.to_csv(out / "operating_conditions.csv", index=False)
    g = df.groupby("variant", sort=False)[["a_wb", "DLC", "z_susp_rms", "liftOffFraction"]].mean()
    print(g.to_string(float_format=lambda x: f"{x:.4f}"))
    return g


def study(car: QuarterCar, out: Path, seeds=(1, 2, 3), stop_time=None) -> dict:
    """Everything the paper shows, plus the operating-condition variants."""
    out.mkdir(parents=True, exist_ok=True)
    last = fig3(car, out, stop_time=stop_time)
    classes = fig4(car, out, seeds, stop_time)
    speeds = fig5(car, out, seeds, stop_time)
    inc = increases(classes, speeds)
    inc.to_csv(out / "increases.csv", index=False)
    print(inc.to_string(index=False, float_format=lambda x: f"{x:.2f}"))
    ops = operating_conditions(car, out, seeds, stop_time)
    return {"fig3": last, "classes": classes, "speeds": speeds, "increases": inc, "operating": ops}
