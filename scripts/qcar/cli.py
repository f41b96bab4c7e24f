"""The qcar command line: `qcar [--fmu PATH] [--debug] COMMAND ...`; `qcar COMMAND --help`.

Bad input (a name, a value, a path, a worker that lacks a package) is answered with one line
that says what was wrong and what is allowed, and exit status 2; a traceback only for a bug, or
with --debug."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from .errors import QcarError

USAGE_ERROR = 2
INTERRUPTED = 130


def positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text} must be a number > 0")
    return value


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text} must be an integer >= 1")
    return value


def numbers(text: str) -> list[float]:
    return [positive(n) for n in names(text)]


def seed_pair(text: str) -> tuple[int, int]:
    parts = names(text)
    try:
        pair = tuple(int(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text} is not two integers, e.g. 1,2") from None
    if len(pair) != 2:
        raise argparse.ArgumentTypeError(f"{text} is not two integers (left,right), e.g. 1,2")
    return pair


def names(text: str) -> list[str]:
    return [n.strip() for n in text.split(",") if n.strip()]


def writable(out: Path) -> Path:
    """Creates `out` and proves it takes a file, before anything runs."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".qcar-write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise QcarError(f"cannot write into {out}: {e.strerror} (choose another --out)") from None
    return out


def build_parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--fmu",
        type=Path,
        default=argparse.SUPPRESS,
        help="the .fmu (default: target/fmu/… of the checkout, or $QCAR_FMU)",
    )
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="tracebacks for every error")
    p = argparse.ArgumentParser(
        prog="qcar",
        description="Quarter-car air-suspension FMU: runs, studies and sweeps (fmpy, Dask)",
        parents=[common],
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def command(name, text):
        return sub.add_parser(name, help=text, description=text, parents=[common])

    def out_option(s, default="out"):
        s.add_argument("--out", type=Path, default=Path(default), help=f"output directory (default: {default})")

    def stop_option(s, default=None):
        s.add_argument(
            "--stop-time",
            type=positive,
            default=default,
            help="simulated time, s (default: "
            + ("the FMU's DefaultExperiment" if default is None else f"{default:g}")
            + ")",
        )

    def cluster_options(s):
        s.add_argument("--scheduler", default=None, help="tcp://host:port of a running Dask scheduler")
        s.add_argument(
            "--workers", type=positive_int, default=2, help="LocalCluster worker processes (without --scheduler)"
        )

    s = command("info", "the FMU's variables: causality, type, unit, range, start, description")
    s.add_argument("names", nargs="*", help="only these variables")
    s.add_argument("--causality", default=None, help="only this causality (parameter, input, output, ...)")

    s = command("run", "one case with any parameters: time series CSV and a plot of chosen outputs")
    s.add_argument("parameters", nargs="*", help="name=value, e.g. roadClass=C v=25 airSpring=Linear")
    s.add_argument(
        "--outputs", type=names, default=None, help="outputs in the CSV, comma-separated (default: the main ones)"
    )
    s.add_argument("--plot", type=names, default=None, help="outputs to plot (default: a_s,a_w,F_t)")
    s.add_argument("--interval", type=positive, default=0.01, help="output interval, s (default 0.01)")
    s.add_argument("--name", default="run", help="file name stem of the CSV and PNG (default: run)")
    stop_option(s)
    out_option(s)

    for name, text in [
        ("fig3", "time histories, class B, 20 m/s (the main job)"),
        ("fig4", "a_wb and DLC for classes A-E at 20 m/s"),
        ("fig5", "a_wb and DLC for 5-30 m/s on class B"),
        ("study", "Fig. 3-5, the percentage increases, the operating-condition variants"),
    ]:
        s = command(name, text)
        out_option(s)
        stop_option(s)
        if name != "fig3":
            s.add_argument("--seeds", type=positive_int, default=3, help="road seeds per case (default 3)")

    s = command("sweep", "any parameter grid on Dask, into one CSV table (rerun completes it)")
    s.add_argument("grid", nargs="+", help="name=v1,v2,... e.g. v=10,20,30 roadClass=A,B,C roadSeed=1,2")
    s.add_argument("--table", type=Path, default=Path("out/sweep.csv"), help="the result table (default out/sweep.csv)")
    cluster_options(s)
    stop_option(s)
    s.add_argument("--no-progress", action="store_true", help="no progress bar")

    s = command("design", "V_0 x c grid (levelled spring) on Dask: minimise a_wb under DLC and travel bounds")
    out_option(s)
    s.add_argument("--dlc-max", type=positive, default=0.12)
    s.add_argument("--travel-max", type=positive, default=0.008, help="bound on z_susp_rms, m")
    s.add_argument("--points", type=positive_int, default=6, help="grid points per parameter")
    cluster_options(s)
    stop_option(s, 200.0)

    s = command("two-axle", "front and rear quarter cars on one road (External inputs)")
    out_option(s)
    s.add_argument("--road-class", default="B")
    s.add_argument("--v", type=positive, default=20.0, help="speed, m/s")
    s.add_argument("--wheelbase", type=positive, default=4.0, help="m")
    s.add_argument("--step", type=positive, default=0.005, help="communication step, s")
    stop_option(s, 60.0)

    s = command("vehicle", "full vehicle (VehicleBody + four corners, FullVehicle.ssp): seat comfort against speed")
    out_option(s)
    s.add_argument("--speeds", type=numbers, default=[5.0, 10.0, 15.0, 20.0, 25.0, 30.0], help="m/s, comma-separated")
    s.add_argument("--road-class", default="B")
    s.add_argument("--seeds", type=seed_pair, default=(1, 2), help="road seeds: left,right track (default 1,2)")
    s.add_argument("--step", type=positive, default=0.001, help="communication step, s (default 0.001)")
    s.add_argument(
        "--no-derivatives", action="store_true", help="hold inputs over a step (no fmi2SetRealInputDerivatives)"
    )
    s.add_argument("--body", type=Path, default=None, help="VehicleBody.fmu (default: next to --fmu)")
    stop_option(s, 60.0)

    s = command("convergence", "substep and communication-step convergence (docs/figures/convergence.png)")
    out_option(s, "docs/figures")
    stop_option(s, 200.0)

    s = command("bench", "fmpy against a trivial FMU, memory per instance, the study sequential and on Dask")
    s.add_argument("--trivial", type=Path, default=Path("target/trivial/fmu/QuarterCarAirSuspension.fmu"))
    s.add_argument("--repeat", type=positive_int, default=9)
    s.add_argument("--sweeps", action="store_true", help="only sweeps on a real cluster: cases/s against 1, 2 workers")
    return p


def main(argv=None) -> int:
    parser = build_parser()
    a = parser.parse_args(argv)
    debug = getattr(a, "debug", False)
    try:
        return dispatch(a)
    except QcarError as e:
        if debug:
            raise
        print(f"qcar: error: {e}", file=sys.stderr)
        return USAGE_ERROR
    except KeyboardInterrupt:
        if debug:
            raise
        print("qcar: interrupted", file=sys.stderr)
        return INTERRUPTED
    except OSError as e:  # an output file that cannot be written, a disk that is full
        if debug or e.filename is None:
            raise
        print(f"qcar: error: {e.filename}: {e.strerror}", file=sys.stderr)
        return USAGE_ERROR


def dispatch(a) -> int:
    from .fmu import default_fmu_path

    fmu = getattr(a, "fmu", None) or default_fmu_path()
    handler = globals()["cmd_" + a.command.replace("-", "_")]
    return handler(a, fmu)


def _car(fmu):
    from .fmu import QuarterCar

    return QuarterCar(fmu)


def cmd_info(a, fmu) -> int:
    from .model import ModelInfo

    info = ModelInfo(fmu)
    chosen = [info.variable(n).name for n in a.names] if a.names else list(info.variables)
    rows = []
    for name in chosen:
        v = info.variables[name]
        if a.causality and v.causality != a.causality:
            continue
        if v.items:
            rng = ", ".join(f"{n}={i}" for n, i in v.items.items())
            if len(rng) > 40:  # the description lists them all
                (first, one), *_, (final, last) = v.items.items()
                rng = f"{first}={one} ... {final}={last}"
            start = v.item_name(v.start) if v.start is not None else ""
        else:
            number = (lambda x: str(int(x))) if v.type == "Integer" else (lambda x: f"{x:g}")
            lo = "" if v.min is None else number(v.min)
            hi = "" if v.max is None else number(v.max)
            rng = f"[{lo or '-inf'}, {hi or '+inf'}]" if v.type in ("Real", "Integer") else ""
            start = (
                ""
                if v.start is None
                else str(v.start).lower()
                if v.type == "Boolean"
                else f"{v.start:g}"
                if v.type == "Real"
                else str(v.start)
            )
        rows.append((name, v.causality, v.type, v.unit, rng, start, v.description))
    header = ("name", "causality", "type", "unit", "range / values", "start", "description")
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(6)]
    for r in [header, *rows]:
        print("  ".join(str(x).ljust(w) for x, w in zip(r[:6], widths)) + "  " + r[6])
    print(f"{len(rows)} variables; set parameters with 'qcar run name=value ...' or 'qcar sweep name=v1,v2 ...'")
    return 0


def parse_assignments(items, info) -> dict:
    values = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise QcarError(f"'{item}' is not name=value; e.g. roadClass=C v=25")
        values[name.strip()] = info.coerce(name.strip(), value)
    return values


def cmd_run(a, fmu) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .fmu import COMFORT_NAME, SUMMARY_OUTPUTS
    from .study import time_series_table

    with _car(fmu) as car:
        parameters = parse_assignments(a.parameters, car.info)
        outputs = a.outputs or ["q", "z_s", "z_u", "a_s", "a_w", "F_t", "z_susp", *SUMMARY_OUTPUTS]
        plot = a.plot or [n for n in ("a_s", "a_w", "F_t") if n in outputs]
        for name in [*outputs, *plot]:
            car.info.variable(name)
        missing = [n for n in plot if n not in outputs]
        outputs += missing
        out = writable(a.out)
        r = car.run(stop_time=a.stop_time, output_interval=a.interval, outputs=outputs, **parameters)
        table = time_series_table(car, r)
        csv_path, png_path = out / f"{a.name}.csv", out / f"{a.name}.png"
        table.to_csv(csv_path, index=False)
        fig, axes = plt.subplots(len(plot), 1, figsize=(10, 2.4 * len(plot) + 0.6), sharex=True, squeeze=False)
        for ax, name in zip(axes[:, 0], plot):
            unit = car.info[name].unit
            ax.plot(table["time"], table[name], lw=0.7)
            ax.set_ylabel(f"{name} [{unit}]" if unit else name)
            ax.grid(alpha=0.3)
        axes[-1, 0].set_xlabel("time [s]")
        given = ", ".join(f"{n}={car.info.display(n, v)}" for n, v in parameters.items()) or "defaults"
        axes[0, 0].set_title(f"qcar run: {given}")
        fig.tight_layout()
        fig.savefig(png_path, dpi=100)
        plt.close(fig)
        last = table.iloc[-1]
        print(f"{table['time'].iloc[-1]:g} s simulated ({given})")
        for name in outputs:
            if name in SUMMARY_OUTPUTS:
                extra = f" ({last[COMFORT_NAME]})" if name == "comfortLevel" else ""
                print(f"  {name:16s} = {last[name]:.6g}{extra}")
        print(f"  written: {csv_path}, {png_path}")
    return 0


def _study(a, fmu, what) -> int:
    from . import study

    out = writable(a.out)
    with _car(fmu) as car:
        if what == "fig3":
            study.fig3(car, out, stop_time=a.stop_time)
            return 0
        seeds = tuple(range(1, a.seeds + 1))
        getattr(study, what)(car, out, seeds, a.stop_time)
    return 0


def cmd_fig3(a, fmu):
    return _study(a, fmu, "fig3")


def cmd_fig4(a, fmu):
    return _study(a, fmu, "fig4")


def cmd_fig5(a, fmu):
    return _study(a, fmu, "fig5")


def cmd_study(a, fmu):
    return _study(a, fmu, "study")


def cmd_sweep(a, fmu) -> int:
    from .model import ModelInfo
    from .sweep import parse_grid, sweep
    from .table import load_table

    info = ModelInfo(fmu)
    grid = parse_grid(a.grid, info)  # every name and value checked before a cluster starts
    try:
        r = sweep(
            fmu,
            grid,
            a.table,
            scheduler=a.scheduler,
            workers=a.workers,
            stop_time=a.stop_time,
            progress=not a.no_progress,
            on_note=lambda note: print(f"qcar: {note}"),
        )
    except KeyboardInterrupt:
        done = load_table(a.table)
        ok = int((done["status"] == "ok").sum()) if len(done) else 0
        print(
            f"qcar: interrupted: {ok} finished case(s) are in {a.table}; "
            "run the same command again to complete the others",
            file=sys.stderr,
        )
        return INTERRUPTED
    timing = ""
    if r["ran"]:
        timing = (
            f" in {r['wall_s']:.1f} s ({r['start_s']:.1f} s to start, then {r['cases_per_s']:.2f} cases/s"
            f"{'' if a.scheduler else f' on {a.workers} worker process' + ('es' if a.workers != 1 else '')})"
        )
    print(f"{r['total']} cases: {r['skipped']} already in {a.table}, {r['ran']} run, {len(r['failed'])} failed{timing}")
    for row in r["failed"]:
        print(f"  failed {row['case']}: {row['error']}")
    if r["failed"]:
        print("  (run the same command again to retry the failed cases)")
        return 1
    return 0


def cmd_design(a, fmu) -> int:
    import numpy as np

    from .design import explore

    out = writable(a.out)
    r = explore(
        fmu,
        out,
        V_0=np.geomspace(0.01, 0.12, a.points),
        c=np.linspace(5e3, 4e4, a.points),
        dlc_max=a.dlc_max,
        travel_max=a.travel_max,
        scheduler=a.scheduler,
        workers=a.workers,
        stop_time=a.stop_time,
    )
    b = r["best"]
    if b:
        print(
            f"best feasible: V_0 = {b['V_0'] * 1e3:.1f} L, c = {b['c']:.0f} N s/m: a_wb = {b['a_wb']:.4f}, "
            f"DLC = {b['DLC']:.4f}, z_susp_rms = {b['z_susp_rms'] * 1e3:.2f} mm"
        )
    else:
        print("no grid point meets the bounds")
    print(f"{len(r['front'])} Pareto-optimal points; plot: {out / 'design_pareto.png'}")
    return 0


def cmd_two_axle(a, fmu) -> int:
    from . import two_axle

    out = writable(a.out)
    with _car(fmu) as car:
        car.info.coerce("roadClass", a.road_class)
        return two_axle.main(car, out, a.road_class, a.v, a.wheelbase, a.stop_time, a.step)


def cmd_vehicle(a, fmu) -> int:
    from .vehicle import Vehicle
    from .vehicle_study import plot_speed_sweep, speed_sweep

    out = writable(a.out)
    with Vehicle(fmu, a.body) as vehicle:
        vehicle.corner.info.coerce("roadClass", a.road_class)
        rows = speed_sweep(
            vehicle,
            a.speeds,
            road_class=a.road_class,
            seeds=a.seeds,
            stop_time=a.stop_time,
            step=a.step,
            derivatives=not a.no_derivatives,
        )
    csv_path, png_path = out / "vehicle_comfort.csv", out / "vehicle_comfort.png"
    header = list(rows[0])
    csv_path.write_text("\n".join([",".join(header)] + [",".join(f"{r[h]:.6g}" for h in header) for r in rows]) + "\n")
    plot_speed_sweep(rows, png_path, a.road_class)
    print(f"{'v [m/s]':>8s}  {'seat a_wb':>10s}  {'theory':>8s}  {'DLC':>7s}")
    for r in rows:
        print(f"{r['v']:8g}  {r['a_wb']:10.4f}  {r['a_wb_theory_linear']:8.4f}  {r['DLC_mean']:7.4f}")
    print(f"  written: {csv_path}, {png_path}")
    return 0


def cmd_convergence(a, fmu) -> int:
    from . import convergence

    out = writable(a.out)
    with _car(fmu) as car:
        return convergence.main(car, out, a.stop_time)


def cmd_bench(a, fmu) -> int:
    from . import bench

    return bench.main(fmu, a.trivial, a.repeat, sweeps_only=a.sweeps)
