"""Sweeps on a real Dask cluster (issue 17): a scheduler and `dask worker --nworkers 2` started
as separate processes on 127.0.0.1 by an interpreter without this repository (tests/python/
dask_cluster.py), the client being the `qcar` command. The sweep against a sequential run bit for
bit, a worker killed mid-sweep, Ctrl-C, reruns over truncated and empty tables, and a worker
that lacks a package."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from dask_cluster import Cluster, clean_env, client_env, qcar, qcar_command
from qcar import QuarterCar
from qcar.fmu import SUMMARY_OUTPUTS

STOP = 20.0  # s per case: short, the tests are about the cluster


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = Cluster(tmp_path_factory.mktemp("cluster"), nworkers=2)
    try:
        yield c
    finally:
        c.stop()


@pytest.fixture(scope="module")
def car(fmu_path):
    with QuarterCar(fmu_path) as c:
        yield c


@pytest.fixture
def outside(tmp_path):
    """A working directory outside the checkout."""
    return tmp_path


def rows(table: Path) -> list[dict]:
    with open(table, newline="") as f:
        return list(csv.DictReader(f))


def assert_whole(table: Path):
    """A valid CSV: header first, every line a whole row ending in a newline."""
    text = table.read_text()
    assert text.endswith("\n")
    lines = list(csv.reader(text.splitlines()))
    assert lines[0][:1] == ["case"] and all(len(line) == len(lines[0]) for line in lines)


def sequential(car, row, stop_time=STOP) -> dict:
    case = json.loads(row["case"])
    return car.summary(stop_time=stop_time, **case)


def assert_bit_identical(car, table_rows, stop_time=STOP):
    for row in table_rows:
        assert row["status"] == "ok", row
        expected = sequential(car, row, stop_time)
        for name in SUMMARY_OUTPUTS:
            got = int(row[name]) if name == "comfortLevel" else float(row[name])
            assert got == expected[name], (row["case"], name, got, expected[name])
        assert row["comfortLevelName"] == expected["comfortLevelName"]


def test_workers_have_no_qcar(cluster):
    client = cluster.client()
    try:
        found = client.run(lambda: __import__("importlib.util").util.find_spec("qcar") is not None)
        assert found and not any(found.values()), found  # the task code must come from the client
        assert len(found) == 2
    finally:
        client.close()


def test_the_issue_sweep_matches_a_sequential_run(cluster, car, fmu_path, outside):
    table = outside / "out.csv"
    r = qcar(
        "--fmu", fmu_path, "sweep", "v=10,20,30", "roadClass=A,B,C", "roadSeed=1,2",
        "--scheduler", cluster.address, "--table", table, "--stop-time", STOP, "--no-progress",
        cwd=outside,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr + r.stdout
    assert "18 cases: 0 already in" in r.stdout and "18 run, 0 failed" in r.stdout
    assert_whole(table)
    done = rows(table)
    assert len(done) == 18 and {row["roadClass"] for row in done} == {"A", "B", "C"}
    assert_bit_identical(car, done)
    again = qcar(
        "--fmu", fmu_path, "sweep", "v=10,20,30", "roadClass=A,B,C", "roadSeed=1,2",
        "--scheduler", cluster.address, "--table", table, "--stop-time", STOP, "--no-progress",
        cwd=outside,
    )  # fmt: skip
    assert again.returncode == 0 and "18 already in" in again.stdout and "0 run" in again.stdout


def wait_for_rows(table: Path, n: int, proc: subprocess.Popen, timeout=120.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if table.exists() and len(table.read_text().splitlines()) > n:
            return
        if proc.poll() is not None:
            raise AssertionError(f"the sweep ended before {n} rows: {proc.communicate()}")
        time.sleep(0.05)
    raise AssertionError(f"no {n} rows within {timeout} s")


def test_a_worker_killed_mid_sweep_loses_no_case(cluster, car, fmu_path, outside):
    table = outside / "killed.csv"
    stop = 200.0  # long enough that cases are running when the worker dies
    client = cluster.client()
    try:
        pids = client.run(os.getpid)
        proc = subprocess.Popen(
            qcar_command(
                "--fmu", fmu_path, "sweep", "roadSeed=1,2,3,4,5,6,7,8,9,10,11,12", "v=15,25",
                "--scheduler", cluster.address, "--table", table, "--stop-time", stop, "--no-progress",
            ),
            cwd=outside, env=client_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        try:
            wait_for_rows(table, 2, proc)
            assert len(rows(table)) < 20  # mid-sweep
            victim = sorted(pids.values())[0]
            os.kill(victim, signal.SIGKILL)  # a worker process dies with its running case
            out, err = proc.communicate(timeout=180)
        finally:
            if proc.poll() is None:
                proc.kill()
        assert proc.returncode == 0, err + out
        assert "24 cases" in out and "24 run, 0 failed" in out
        assert_whole(table)
        done = rows(table)
        assert len(done) == 24 and len({row["case"] for row in done}) == 24
        assert_bit_identical(car, done[:4] + done[-4:], stop_time=stop)
        client.wait_for_workers(2, timeout=60)  # the nanny restarted the killed worker
        assert victim not in client.run(os.getpid).values()
    finally:
        client.close()


def test_ctrl_c_keeps_the_finished_cases_and_a_rerun_completes_them(cluster, fmu_path, outside):
    table = outside / "interrupted.csv"
    args = ["--fmu", fmu_path, "sweep", "roadSeed=1,2,3,4,5,6,7,8,9,10", "v=10,20,30", "--scheduler", cluster.address]
    args += ["--table", table, "--stop-time", 200.0, "--no-progress"]
    proc = subprocess.Popen(
        qcar_command(*args), cwd=outside, env=client_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        wait_for_rows(table, 3, proc)
        seen = len(rows(table))
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err + out
    assert "interrupted" in err and "Traceback" not in err and str(table) in err
    assert_whole(table)
    kept = rows(table)
    assert seen <= len(kept) < 30 and all(row["status"] == "ok" for row in kept)
    again = qcar(*args, cwd=outside)
    assert again.returncode == 0, again.stderr
    assert f"30 cases: {len(kept)} already in" in again.stdout and f"{30 - len(kept)} run, 0 failed" in again.stdout
    assert len({row["case"] for row in rows(table)}) == 30 == len(rows(table))


def test_a_rerun_repairs_a_truncated_table_and_restarts_an_empty_one(cluster, car, fmu_path, outside):
    table = outside / "truncated.csv"
    args = ["--fmu", fmu_path, "sweep", "v=10,20", "roadSeed=1,2", "--scheduler", cluster.address]
    args += ["--table", table, "--stop-time", STOP, "--no-progress"]
    assert qcar(*args, cwd=outside).returncode == 0
    text = table.read_text()
    table.write_text(text[: len(text) - 25])  # a crash in the middle of the last row
    r = qcar(*args, cwd=outside)
    assert r.returncode == 0, r.stderr
    assert "repaired" in r.stdout and "dropped 1 truncated row(s), kept 3" in r.stdout
    assert "4 cases: 3 already in" in r.stdout and "1 run, 0 failed" in r.stdout
    assert_whole(table)
    assert_bit_identical(car, rows(table))
    table.write_text("")  # a crash before the header
    r = qcar(*args, cwd=outside)
    assert r.returncode == 0 and "was empty" in r.stdout and "started it anew" in r.stdout
    assert "4 cases: 0 already in" in r.stdout and len(rows(table)) == 4


def test_a_worker_without_fmpy_gets_one_clear_line(tmp_path_factory, fmu_path, outside):
    # A worker host whose fmpy cannot be imported (shadowed by a broken package on its path).
    shadow = tmp_path_factory.mktemp("no-fmpy")
    (shadow / "fmpy").mkdir()
    (shadow / "fmpy" / "__init__.py").write_text("raise ModuleNotFoundError(\"No module named 'fmpy'\", name='fmpy')\n")
    broken = Cluster(tmp_path_factory.mktemp("broken"), nworkers=1, nanny=False, env=clean_env(PYTHONPATH=str(shadow)))
    try:
        table = outside / "never.csv"
        r = qcar(
            "--fmu", fmu_path, "sweep", "v=10,20", "--scheduler", broken.address, "--table", table, "--no-progress",
            cwd=outside,
        )  # fmt: skip
    finally:
        broken.stop()
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert lines[0].startswith("qcar: error: worker tcp://127.0.0.1:") and "lacks fmpy" in lines[0]
    assert "No module named 'fmpy'" in lines[0] and "fmpy, numpy, distributed" in lines[0]
    assert not table.exists() or rows(table) == []
