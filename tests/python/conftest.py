"""Shared fixtures: the packaged FMU (built by scripts/build_fmu.sh), extracted once, its model
description (the source of the constants the tests compare with), and instances through the
qcar package's one Instance helper (fmpy's FMU2Slave/FMU2Model with variables by name and the
FMU's log collected)."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, simulate_fmu

from qcar import Instance, Logger, ModelInfo

ROOT = Path(__file__).resolve().parents[2]
FMU_PATH = Path(os.environ.get("QCAR_FMU", ROOT / "target" / "fmu" / "QuarterCarAirSuspension.fmu"))
REFERENCE = Path(__file__).resolve().parent / "reference"


@pytest.fixture(scope="session")
def fmu_path() -> Path:
    if not FMU_PATH.exists():
        pytest.fail(f"{FMU_PATH} is missing: run scripts/build_fmu.sh first")
    return FMU_PATH


@pytest.fixture(scope="session")
def info(fmu_path) -> ModelInfo:
    """The model description as the qcar package reads it (types, ranges, switch items)."""
    return ModelInfo(fmu_path)


@pytest.fixture(scope="session")
def md(info):
    return info.model_description


@pytest.fixture(scope="session")
def start(info) -> dict:
    """Start values of the model description by name: the paper's constants (Table 2) live there."""
    return {name: v.start for name, v in info.variables.items() if v.start is not None}


@pytest.fixture(scope="session")
def unzipdir(fmu_path):
    d = tempfile.mkdtemp(prefix="qcar_test_")
    extract(str(fmu_path), unzipdir=d)
    yield d
    shutil.rmtree(d, ignore_errors=True)


@pytest.fixture(scope="session")
def vrs(md):
    return {v.name: v.valueReference for v in md.modelVariables}


class Slave(Instance):
    """A Co-Simulation instance (the shared helper) for the given model description."""

    def __init__(self, md, unzipdir, name="qcar", logging_on=False, info=None):
        super().__init__(md, unzipdir, name=name, kind="cs", logging_on=logging_on, info=info)


class Model(Instance):
    """A Model Exchange instance at the start of continuous-time mode, with its states."""

    def __init__(self, md, unzipdir, name="me", info=None, **params):
        super().__init__(md, unzipdir, name=name, kind="me", info=info)
        self.start(stop_time=10.0, **params)
        self.n = len(md.derivatives)
        self.states = [md.modelVariables.index(d.variable.derivative) for d in md.derivatives]
        self.state_vrs = [d.variable.derivative.valueReference for d in md.derivatives]
        self.derivative_vrs = [d.variable.valueReference for d in md.derivatives]

    def derivatives(self, x):
        from ctypes import c_double

        self.fmu.setContinuousStates((c_double * self.n)(*x), self.n)
        out = (c_double * self.n)()
        self.fmu.getDerivatives(out, self.n)
        return np.array(out)


def _factory(make_one):
    made = []

    def make(**kw):
        s = make_one(**kw)
        made.append(s)
        return s

    return made, make


@pytest.fixture
def slave(md, unzipdir, info):
    """Factory of instantiated Co-Simulation instances, freed after the test."""
    made, make = _factory(lambda **kw: Slave(md, unzipdir, info=info, **kw))
    yield make
    for s in made:
        s.free()  # idempotent: terminates where the state allows, frees once


@pytest.fixture
def model(md, unzipdir, info):
    """Factory of Model Exchange instances in continuous-time mode, freed after the test."""
    made, make = _factory(lambda **kw: Model(md, unzipdir, info=info, **kw))
    yield make
    for m in made:
        m.free()


@pytest.fixture(scope="session")
def simulate(md, unzipdir, info):
    """simulate_fmu on the extracted FMU with named start values (switches by name or value);
    returns the structured array."""

    def run(stop_time=None, output_interval=None, outputs=None, **start_values):
        return simulate_fmu(
            unzipdir,
            model_description=md,
            fmi_type="CoSimulation",
            stop_time=stop_time,
            output_interval=output_interval,
            start_values=info.coerce_all(start_values),
            output=outputs,
        )

    return run


def last(result, name):
    return float(result[name][-1])


def rel(a, b):
    return abs(a / b - 1.0)


__all__ = ["Logger", "Model", "Slave", "last", "rel", "np", "REFERENCE"]
