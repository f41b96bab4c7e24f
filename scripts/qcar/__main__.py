"""Command line of the qcar package: `scripts/qcar COMMAND --help`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .fmu import QuarterCar, default_fmu_path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="qcar", description="Quarter-car air-suspension FMU studies (fmpy, Dask)")
    p.add_argument("--fmu", type=Path, default=None, help="the .fmu (default: target/fmu/… or $QCAR_FMU)")
    sub = p.add_subparsers(dest="command", required=True)
    for name, text in [("fig3", "time histories, class B, 20 m/s (the main job)"),
                       ("fig4", "a_wb and DLC for classes A-E at 20 m/s"),
                       ("fig5", "a_wb and DLC for 5-30 m/s on class B"),
                       ("study", "Fig. 3-5, the percentage increases, the operating-condition variants")]:
        s = sub.add_parser(name, help=text)
        s.add_argument("--out", type=Path, default=Path("out"))
        s.add_argument("--stop-time", type=float, default=None, help="default: the FMU's DefaultExperiment")
        s.add_argument("--seeds", type=int, default=3, help="road seeds per case (fig4, fig5, study)")
    s = sub.add_parser("sweep", help="any parameter grid on Dask, into one CSV table")
    s.add_argument("grid", nargs="+", help="name=v1,v2,... e.g. v=10,20,30 roadClass=A,B,C roadSeed=1,2")
    s.add_argument("--table", type=Path, default=Path("out/sweep.csv"))
    s.add_argument("--scheduler", default=None, help="tcp://host:port of an existing Dask scheduler")
    s.add_argument("--workers", type=int, default=2, help="LocalCluster workers (without --scheduler)")
    s.add_argument("--stop-time", type=float, default=None)
    s = sub.add_parser("design", help="V_0 x c grid (levelled spring) on Dask: minimise a_wb under DLC and travel bounds")
    s.add_argument("--out", type=Path, default=Path("out"))
    s.add_argument("--dlc-max", type=float, default=0.12)
    s.add_argument("--travel-max", type=float, default=0.008, help="bound on z_susp_rms, m")
    s.add_argument("--points", type=int, default=6, help="grid points per parameter")
    s.add_argument("--scheduler", default=None)
    s.add_argument("--workers", type=int, default=2)
    s.add_argument("--stop-time", type=float, default=200.0)
    a = p.parse_args(argv)
    fmu = a.fmu or default_fmu_path()

    if a.command in ("fig3", "fig4", "fig5", "study"):
        from . import study

        seeds = tuple(range(1, a.seeds + 1))
        with QuarterCar(fmu) as car:
            if a.command == "fig3":
                study.fig3(car, a.out, stop_time=a.stop_time)
            elif a.command == "fig4":
                study.fig4(car, a.out, seeds, a.stop_time)
            elif a.command == "fig5":
                study.fig5(car, a.out, seeds, a.stop_time)
            else:
                study.study(car, a.out, seeds, a.stop_time)
        return 0
    if a.command == "sweep":
        from .sweep import parse_grid, sweep

        r = sweep(fmu, parse_grid(a.grid), a.table, scheduler=a.scheduler, workers=a.workers, stop_time=a.stop_time)
        print(f"{r['total']} cases: {r['skipped']} already in {a.table}, {r['ran']} run, {len(r['failed'])} failed")
        for row in r["failed"]:
            print(f"  failed {row['case']}: {row['error']}")
        return 0
    if a.command == "design":
        import numpy as np

        from .design import explore

        r = explore(fmu, a.out, V_0=np.geomspace(0.01, 0.12, a.points), c=np.linspace(5e3, 4e4, a.points),
                    dlc_max=a.dlc_max, travel_max=a.travel_max, scheduler=a.scheduler, workers=a.workers,
                    stop_time=a.stop_time)
        b = r["best"]
        if b:
            print(f"best feasible: V_0 = {b['V_0'] * 1e3:.1f} L, c = {b['c']:.0f} N s/m: a_wb = {b['a_wb']:.4f}, "
                  f"DLC = {b['DLC']:.4f}, z_susp_rms = {b['z_susp_rms'] * 1e3:.2f} mm")
        else:
            print("no grid point meets the bounds")
        print(f"{len(r['front'])} Pareto-optimal points; plot: {a.out / 'design_pareto.png'}")
        return 0
    return 1


if __name__ == "__main__":
    sys.exit(main())
