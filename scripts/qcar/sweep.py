"""Parameter sweeps on Dask: any grid of FMU parameters (speed x class x load x seed x
suspension ...), run on a LocalCluster or an existing scheduler, streamed into one CSV table.

Each task gets the FMU as bytes (scattered once to every worker) and caches it, extracted,
per worker process. A failing case becomes a row with status "failed" and the error; the other
cases go on. Rerunning with the same table skips every case already there with status "ok"
(failed ones are tried again)."""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import tempfile
from pathlib import Path

import pandas as pd

from .fmu import SUMMARY_OUTPUTS

_WORKER_CACHE: dict[str, object] = {}


def grid_cases(grid: dict[str, list]) -> list[dict]:
    names = list(grid)
    return [dict(zip(names, values)) for values in itertools.product(*(grid[n] for n in names))]


def case_key(case: dict) -> str:
    return json.dumps(case, sort_keys=True, default=str)


def _car(fmu_bytes: bytes):
    """The FMU on this worker, extracted once per process and content."""
    from .fmu import QuarterCar

    digest = hashlib.sha256(fmu_bytes).hexdigest()[:16]
    car = _WORKER_CACHE.get(digest)
    if car is None:
        path = Path(tempfile.gettempdir()) / f"qcar_{digest}_{os.getpid()}.fmu"
        path.write_bytes(fmu_bytes)
        car = QuarterCar(path)
        _WORKER_CACHE[digest] = car
    return car


def run_case(fmu_bytes: bytes, case: dict, stop_time: float | None) -> dict:
    """One case on a worker: the summary outputs, or the error, never an exception."""
    row = {"case": case_key(case), **case}
    try:
        row.update(_car(fmu_bytes).summary(stop_time=stop_time, **case))
        row["status"], row["error"] = "ok", ""
    except Exception as e:  # the case failed; the sweep goes on
        row["status"], row["error"] = "failed", f"{type(e).__name__}: {e}"
    return row


def load_table(path: Path) -> pd.DataFrame:
    if not path.exists():
        return pd.DataFrame()
    table = pd.read_csv(path)
    return table.drop_duplicates("case", keep="last") if "case" in table else table


def sweep(fmu: Path, grid: dict[str, list], table: Path, scheduler: str | None = None, workers: int = 2,
          stop_time: float | None = None, progress: bool = True) -> dict:
    """Runs the cases of `grid` not yet in `table`; returns counts and the failures."""
    from dask.distributed import Client, LocalCluster, as_completed
    from tqdm import tqdm

    table = Path(table)
    table.parent.mkdir(parents=True, exist_ok=True)
    done = load_table(table)
    ok = set(done.loc[done["status"] == "ok", "case"]) if len(done) else set()
    todo = [c for c in grid_cases(grid) if case_key(c) not in ok]
    summary = {"total": len(grid_cases(grid)), "skipped": len(grid_cases(grid)) - len(todo), "ran": 0, "failed": []}
    if not todo:
        return summary
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    try:
        fmu_data = client.scatter(Path(fmu).read_bytes(), broadcast=True)
        futures = [client.submit(run_case, fmu_data, case, stop_time, pure=False) for case in todo]
        columns = ["case", *grid, *SUMMARY_OUTPUTS, "status", "error"]
        header = not table.exists() or table.stat().st_size == 0
        with open(table, "a", newline="") as f:
            for future in tqdm(as_completed(futures), total=len(futures), disable=not progress, desc="cases"):
                row = future.result()
                pd.DataFrame([row]).reindex(columns=columns).to_csv(f, header=header, index=False)
                f.flush()  # results stream into the table as they arrive
                header = False
                summary["ran"] += 1
                if row["status"] != "ok":
                    summary["failed"].append(row)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return summary


def parse_grid(items: list[str]) -> dict[str, list]:
    """name=v1,v2,... ; numbers become floats (integers for integer-looking Integer parameters)."""
    grid = {}
    for item in items:
        name, _, values = item.partition("=")
        parsed = []
        for v in values.split(","):
            try:
                parsed.append(int(v) if v.lstrip("-").isdigit() and name in ("roadSeed", "roadHarmonics") else float(v))
            except ValueError:
                parsed.append({"true": True, "false": False}.get(v.lower(), v))
        grid[name] = parsed
    return grid
