"""Shared fixtures: the packaged FMU (built by scripts/build_fmu.sh), extracted once, and
helpers that drive it through fmpy's low-level FMU2Slave and its simulate_fmu master."""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from ctypes import byref
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.logging import addLoggerProxy

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))

FMU_PATH = Path(os.environ.get("QCAR_FMU", ROOT / "target" / "fmu" / "QuarterCarAirSuspension.fmu"))
REFERENCE = Path(__file__).resolve().parent / "reference"


@pytest.fixture(scope="session")
def fmu_path() -> Path:
    if not FMU_PATH.exists():
        pytest.fail(f"{FMU_PATH} is missing: run scripts/build_fmu.sh first")
    return FMU_PATH


@pytest.fixture(scope="session")
def md(fmu_path):
    return read_model_description(str(fmu_path))


@pytest.fixture(scope="session")
def unzipdir(fmu_path):
    d = tempfile.mkdtemp(prefix="qcar_test_")
    extract(str(fmu_path), unzipdir=d)
    yield d
    shutil.rmtree(d, ignore_errors=True)


@pytest.fixture(scope="session")
def vrs(md):
    return {v.name: v.valueReference for v in md.modelVariables}


class Logger:
    """Collects (status, category, message) of the FMU's log calls."""

    def __init__(self):
        self.messages: list[tuple[int, str, str]] = []
        self._c = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._c
        from fmpy import calloc, free

        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(self.callbacks))  # formats the variadic "%s" message

    def _log(self, env, name, status, category, message):
        self.messages.append((status, category.decode(), message.decode()))

    def text(self) -> str:
        return "\n".join(m for _, _, m in self.messages)

    def clear(self):
        self.messages.clear()


class Slave:
    """An FMU2Slave with name-based access and a log collector."""

    def __init__(self, md, unzipdir, name="qcar", logging_on=False):
        self.md = md
        self.vars = {v.name: v for v in md.modelVariables}
        self.log = Logger()
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(callbacks=self.log.callbacks, loggingOn=logging_on)
        self.time = 0.0

    def set(self, **values):
        from qcar.fmu import set_values

        set_values(self.fmu, self.vars, **values)

    def get(self, name):
        v = self.vars[name]
        if v.type == "Real":
            return self.fmu.getReal([v.valueReference])[0]
        if v.type == "Boolean":
            return self.fmu.getBoolean([v.valueReference])[0]
        return self.fmu.getInteger([v.valueReference])[0]

    def start(self, start_time=0.0, stop_time=None, **params):
        self.set(**params)
        self.fmu.setupExperiment(startTime=start_time, stopTime=stop_time)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.time = start_time
        return self

    def step(self, h):
        self.fmu.doStep(currentCommunicationPoint=self.time, communicationStepSize=h)
        self.time += h

    def run(self, duration, h):
        n = int(round(duration / h))
        for _ in range(n):
            self.step(h)

    def free(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.fixture
def slave(md, unzipdir):
    """Factory of instantiated slaves, freed after the test."""
    made = []

    def make(**kw):
        s = Slave(md, unzipdir, **kw)
        made.append(s)
        return s

    yield make
    for s in made:
        try:
            s.fmu.freeInstance()
        except Exception:
            pass


ENUMS = {"Linear": 2, "Nonlinear": 1, "Internal": 1, "External": 2}


@pytest.fixture(scope="session")
def simulate(md, unzipdir):
    """simulate_fmu on the extracted FMU with named start values; returns the structured array."""

    def run(stop_time=None, output_interval=None, outputs=None, **start_values):
        return simulate_fmu(unzipdir, model_description=md, fmi_type="CoSimulation",
                            stop_time=stop_time, output_interval=output_interval,
                            start_values=start_values, output=outputs)

    return run


def last(result, name):
    return float(result[name][-1])


def rel(a, b):
    return abs(a / b - 1.0)


__all__ = ["Slave", "last", "rel", "np", "REFERENCE"]
