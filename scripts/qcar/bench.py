"""Benchmarks through Python: fmpy's simulate_fmu of 100 s at 1 ms on this FMU against the same
call on a trivial one-state FMU built from the same crate (cargo feature trivial-model), memory
per instance, and the wall time of the paper's study (11 runs x 600 s), sequential and on a Dask
LocalCluster."""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

from fmpy import simulate_fmu

from .fmu import QuarterCar
from .sweep import sweep


def best_of(n, f):
    times = []
    for _ in range(n):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return min(times)


def rss_bytes() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


def main(fmu: Path, trivial_fmu: Path, repeat: int = 3) -> int:
    """`qcar bench`: prints the measurements."""
    with QuarterCar(fmu) as car, QuarterCar(trivial_fmu) as trivial:

        def fmpy_run(c):
            return lambda: simulate_fmu(
                c.unzipdir, model_description=c.model_description, stop_time=100.0, output_interval=1e-3, output=["z_s"]
            )

        ours = best_of(repeat, fmpy_run(car))
        floor = best_of(repeat, fmpy_run(trivial))
        print(f"fmpy simulate_fmu, 100 s at 1 ms (100,000 steps), best of {repeat}:")
        print(f"  this FMU    {ours:7.3f} s")
        print(f"  trivial FMU {floor:7.3f} s  (fmpy's own cost)")
        print(f"  ratio       {ours / floor:7.3f}  (target <= 1.10)")

        before = rss_bytes()
        instances = [car.instance(f"m{i}").start(stop_time=200.0) for i in range(20)]
        per_instance = (rss_bytes() - before) / len(instances)
        road_bytes = instances[0].get("roadMemoryBytes")
        print(
            f"memory per instance (default road, 20 instances, RSS): {per_instance / 2**20:.2f} MiB "
            f"(roadMemoryBytes {road_bytes / 2**20:.2f} MiB; target <= 4 MiB)"
        )
        for inst in instances:
            inst.close()

        cases = [{"roadClass": c, "v": 20.0} for c in "ABCDE"] + [
            {"roadClass": "B", "v": v} for v in (5, 10, 15, 20, 25, 30)
        ]
        sequential = best_of(1, lambda: [car.summary(stop_time=600.0, **c) for c in cases])
        print(f"paper study, 11 runs x 600 s: sequential {sequential:.2f} s (target <= 5 s)")
    with tempfile.TemporaryDirectory() as d:
        # The study's 11 cases as two grids (classes at 20 m/s, speeds on class B).
        grid = {"roadClass": list("ABCDE"), "v": [20.0]}
        t = time.perf_counter()
        sweep(fmu, grid, Path(d) / "classes.csv", workers=2, stop_time=600.0, progress=False)
        sweep(
            fmu,
            {"roadClass": ["B"], "v": [5.0, 10.0, 15.0, 20.0, 25.0, 30.0]},
            Path(d) / "speeds.csv",
            workers=2,
            stop_time=600.0,
            progress=False,
        )
        dask = time.perf_counter() - t
        print(f"paper study on a Dask LocalCluster (2 workers, incl. cluster start-up): {dask:.2f} s")
    print(f"machine: {os.cpu_count()} cores")
    return 0
