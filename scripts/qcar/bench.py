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


def interleaved_best_of(n, f, g):
    """Best of n runs of f and of g, alternating, so that a change of the machine's load
    affects both alike: ((wall f, wall g), (CPU f, CPU g)) in seconds. The CPU time of this
    process does not count the time it waited for a core, so it is the measure that holds on a
    shared machine."""
    walls, cpus = ([], []), ([], [])
    for _ in range(n):
        for i, f_or_g in enumerate((f, g)):
            t, cpu = time.perf_counter(), time.process_time()
            f_or_g()
            walls[i].append(time.perf_counter() - t)
            cpus[i].append(time.process_time() - cpu)
    return (min(walls[0]), min(walls[1])), (min(cpus[0]), min(cpus[1]))


def load() -> str:
    """The load average, printed with every measurement (the machine may be shared)."""
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f}, {five:.2f}, {fifteen:.2f} on {os.cpu_count()} cores"


def rss_bytes() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


def main(fmu: Path, trivial_fmu: Path, repeat: int = 9, sweeps_only: bool = False) -> int:
    """`qcar bench`: prints the measurements (`--sweeps`: only the cluster scaling)."""
    if sweeps_only:
        print_scaling(sweep_scaling(fmu))
        print(f"machine: {os.cpu_count()} cores")
        return 0
    with QuarterCar(fmu) as car, QuarterCar(trivial_fmu) as trivial:

        def fmpy_run(c):
            return lambda: simulate_fmu(
                c.unzipdir, model_description=c.model_description, stop_time=100.0, output_interval=1e-3, output=["z_s"]
            )

        (ours, floor), (ours_cpu, floor_cpu) = interleaved_best_of(repeat, fmpy_run(car), fmpy_run(trivial))
        print(f"fmpy simulate_fmu, 100 s at 1 ms (100,000 steps), best of {repeat}, interleaved ({load()}):")
        print(f"  {'':12s} {'wall':>8s} {'CPU':>8s}")
        print(f"  {'this FMU':12s} {ours:7.3f}s {ours_cpu:7.3f}s")
        print(f"  {'trivial FMU':12s} {floor:7.3f}s {floor_cpu:7.3f}s  (fmpy's own cost)")
        print(f"  {'ratio':12s} {ours / floor:8.3f} {ours_cpu / floor_cpu:8.3f}  (target <= 1.05)")

        for label, stop, v in [
            ("200 s at 20 m/s", 200.0, 20.0),
            ("600 s at 20 m/s", 600.0, 20.0),
            ("1 h at 30 m/s", 3600.0, 30.0),
        ]:
            car.instance("warm").start(stop_time=stop, v=v).close()
            before = rss_bytes()
            instances = [car.instance(f"m{i}").start(stop_time=stop, v=v) for i in range(20)]
            per_instance = (rss_bytes() - before) / len(instances)
            road_bytes = instances[0].get("roadMemoryBytes")
            period = instances[0].get("roadPeriod")
            print(
                f"memory per instance, {label} (20 instances, RSS): {per_instance / 2**20:.2f} MiB "
                f"(roadMemoryBytes {road_bytes / 2**20:.2f} MiB, roadPeriod {period / 1e3:.1f} km; target <= 4 MiB)"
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
    print_scaling(sweep_scaling(fmu))
    print(f"machine: {os.cpu_count()} cores")
    return 0


def start_cluster(nworkers: int, where: Path):
    """A scheduler and `dask worker --nworkers N` on 127.0.0.1 as separate processes (as on a
    cluster); returns (address, processes)."""
    import json
    import subprocess
    import sys

    file = where / f"scheduler-{nworkers}.json"
    common = dict(cwd=where, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    scheduler = subprocess.Popen(
        [sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", "0"]
        + ["--no-dashboard", "--scheduler-file", str(file)],
        **common,
    )
    deadline = time.monotonic() + 60
    while not (file.exists() and file.read_text().strip()):
        if time.monotonic() > deadline or scheduler.poll() is not None:
            raise RuntimeError("the Dask scheduler did not start")
        time.sleep(0.1)
    time.sleep(0.2)
    address = json.loads(file.read_text())["address"]
    workers = subprocess.Popen(
        [sys.executable, "-m", "dask", "worker", address, "--nworkers", str(nworkers)]
        + ["--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1", "--local-directory", str(where / "w")],
        **common,
    )
    return address, [workers, scheduler]


def stop_cluster(processes):
    import signal
    import subprocess

    for p in processes:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    for p in processes:
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)


def sweep_scaling(fmu: Path, worker_counts=(1, 2), counts=(10, 50), stop_times=(1.0, 100.0)) -> list[dict]:
    """Throughput of `qcar sweep` on a real cluster (a scheduler and worker processes on this
    machine, started as on a cluster) against the number of worker processes, for short and
    long cases, beside the same cases run sequentially in this process.

    Each configuration runs two sweeps of different sizes: the difference gives the time per
    case without the fixed start (connect, worker check, FMU scatter), which is the rest. The
    overhead per case is the time per case and worker beyond the sequential time per case."""
    from distributed import Client

    results = []
    with QuarterCar(fmu) as car:
        sequential, sequential_cpu = {}, {}
        for stop in stop_times:
            car.summary(stop_time=stop)  # warm
            t, cpu = time.perf_counter(), time.process_time()
            for seed in range(1, counts[-1] + 1):
                car.summary(stop_time=stop, roadSeed=seed)
            sequential[stop] = (time.perf_counter() - t) / counts[-1]
            sequential_cpu[stop] = (time.process_time() - cpu) / counts[-1]
    with tempfile.TemporaryDirectory() as d:
        for n in worker_counts:
            address, processes = start_cluster(n, Path(d))
            try:
                with Client(address, timeout=60) as client:
                    client.wait_for_workers(n, timeout=60)
                for stop in stop_times:
                    walls, cpus = [], []
                    for count in counts:
                        table = Path(d) / f"scaling-{n}-{stop}-{count}.csv"
                        grid = {"roadSeed": list(range(1, count + 1))}
                        cpu = cluster_cpu(processes)
                        t = time.perf_counter()
                        r = sweep(fmu, grid, table, scheduler=address, stop_time=stop, progress=False)
                        walls.append(time.perf_counter() - t)
                        cpus.append(cluster_cpu(processes) - cpu)
                        assert r["ran"] == count and not r["failed"], r
                    per_case = (walls[1] - walls[0]) / (counts[1] - counts[0])
                    cpu_per_case = (cpus[1] - cpus[0]) / (counts[1] - counts[0])
                    results.append(
                        {
                            "workers": n,
                            "stop_time": stop,
                            "cases": counts[1],
                            "wall_s": walls[1],
                            "fixed_s": walls[1] - counts[1] * per_case,
                            "cases_per_s": 1 / per_case,
                            "sequential_cases_per_s": 1 / sequential[stop],
                            "overhead_ms_per_case": (per_case * n - sequential[stop]) * 1e3,
                            # CPU time of client, scheduler and workers per case beyond the
                            # sequential CPU time per case: the cost of the cluster, whatever
                            # else runs on the machine
                            "overhead_cpu_ms_per_case": (cpu_per_case - sequential_cpu[stop]) * 1e3,
                        }
                    )
            finally:
                stop_cluster(processes)
    return results


def cluster_cpu(processes) -> float:
    """CPU seconds (user + system) used so far by this process and the cluster's process trees."""
    import psutil

    total = time.process_time()
    for p in processes:
        try:
            root = psutil.Process(p.pid)
            for proc in [root, *root.children(recursive=True)]:
                times = proc.cpu_times()
                total += times.user + times.system
        except psutil.NoSuchProcess:
            pass
    return total


def print_scaling(results: list[dict]):
    print(f"qcar sweep on a real Dask cluster (scheduler + N worker processes on this machine; {load()}):")
    head = ("workers", "case [s]", "cases", "wall [s]", "start [s]", "cases/s", "sequential", "overhead", "CPU ovh.")
    print("  " + " ".join(f"{h:>10s}" for h in head))
    for r in results:
        print(
            f"  {r['workers']:10d} {r['stop_time']:10g} {r['cases']:10d} {r['wall_s']:10.2f} {r['fixed_s']:10.2f}"
            f" {r['cases_per_s']:10.1f} {r['sequential_cases_per_s']:10.1f} {r['overhead_ms_per_case']:7.1f} ms"
            f" {r['overhead_cpu_ms_per_case']:7.1f} ms"
        )
    for stop in sorted({r["stop_time"] for r in results}):
        rate = {r["workers"]: r["cases_per_s"] for r in results if r["stop_time"] == stop}
        if 1 in rate and 2 in rate:
            print(f"  speed-up from 1 to 2 worker processes, {stop:g} s cases: {rate[2] / rate[1]:.2f}x")
