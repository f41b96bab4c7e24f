"""The C drivers in benches/c, behind the numbers in docs/performance.md, build without a
warning and run against the packaged FMU's own binary, so that they cannot rot unseen; and two
instances of one build in one process step to the same outputs, bit for bit (no state shared
between instances), which is what `same_outputs` checks between two builds."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from conftest import ROOT

DRIVERS = ["side_by_side", "get_real_loop", "init_time", "same_outputs"]


@pytest.fixture(scope="module")
def drivers(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("drivers")
    built = {}
    for name in DRIVERS:
        exe = out / name
        subprocess.run(
            [
                "gcc",
                "-O2",
                "-Wall",
                "-Wextra",
                "-Werror",
                "-o",
                str(exe),
                str(ROOT / "benches" / "c" / f"{name}.c"),
                "-ldl",
            ],
            check=True,
            capture_output=True,
            text=True,
        )
        built[name] = exe
    return built


@pytest.fixture(scope="module")
def library(unzipdir, tmp_path_factory) -> tuple[Path, Path]:
    """The FMU's binary, and a copy of it under another name (the side-by-side driver loads
    two files)."""
    so = Path(unzipdir) / "binaries" / "linux64" / "QuarterCarAirSuspension.so"
    assert so.exists(), so
    copy = tmp_path_factory.mktemp("copy") / "B.so"
    shutil.copy(so, copy)
    return so, copy


def run(exe: Path, *args, **env) -> str:
    done = subprocess.run(
        [str(exe), *map(str, args)],
        env={**os.environ, **env},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout


def test_two_instances_of_one_build_give_the_same_outputs(drivers, library):
    so, copy = library
    for env in [{}, {"QCLASS": "5"}, {"QCFG": "2 2 0"}]:
        out = run(drivers["same_outputs"], so, copy, 3000, **env)
        assert out.startswith("identical: 0 differences"), (env, out)
    # Class E moves the body: a_wb is a number, not 0 (the comparison read real outputs).
    out = run(drivers["same_outputs"], so, so, 3000, 0.005, QCLASS="5")
    a_wb = float(re.search(r"a_wb (\S+)", out).group(1))
    assert a_wb > 1.0, out


def test_the_timing_drivers_run(drivers, library):
    so, copy = library
    out = run(drivers["side_by_side"], so, copy, 3, QN="200", QGET="39", QGETI="55")
    assert re.search(r"A [\d.]+ ns\s+B [\d.]+ ns per step .* medians A [\d.]+ B [\d.]+", out), out
    out = run(drivers["get_real_loop"], so, 3)
    assert re.search(r"fmi2GetReal of 1 value\(s\): [\d.]+ ns per call", out), out
    out = run(drivers["init_time"], so, 10, 2)
    assert re.search(r"[\d.]+ ms", out), out
