"""Loading and running the FMU with fmpy, without per-script boilerplate."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description, simulate_fmu

ROOT = Path(__file__).resolve().parents[2]

#: Enumeration parameters can be given by item name; the FMU takes the integer value.
ENUMERATIONS = {
    "airSpring": {"Nonlinear": 1, "Linear": 2},
    "roadSource": {"Internal": 1, "External": 2},
    "roadClass": {c: i + 1 for i, c in enumerate("ABCDEFGH")},
}

#: Outputs that summarise a run (their last value is the result of the evaluation window).
SUMMARY_OUTPUTS = [
    "a_wb", "DLC", "F_t_rms", "comfortLevel", "VDV", "MTVV", "crestFactor",
    "z_susp_rms", "liftOffFraction", "evaluationTime",
]

COMFORT_LEVELS = {
    1: "Not uncomfortable", 2: "A little uncomfortable", 3: "Fairly uncomfortable",
    4: "Uncomfortable", 5: "Very uncomfortable", 6: "Extremely uncomfortable",
}


def set_values(fmu, variables: dict, **values) -> None:
    """Sets variables of an instantiated fmpy FMU2Slave/FMU2Model by name; enumeration
    parameters may be given by item name."""
    for name, value in values.items():
        v = variables[name]
        if name in ENUMERATIONS and isinstance(value, str):
            value = ENUMERATIONS[name][value]
        if v.type == "Real":
            fmu.setReal([v.valueReference], [float(value)])
        elif v.type == "Boolean":
            fmu.setBoolean([v.valueReference], [bool(value)])
        else:
            fmu.setInteger([v.valueReference], [int(value)])


def default_fmu_path() -> Path:
    """The FMU the build writes, or $QCAR_FMU."""
    return Path(os.environ.get("QCAR_FMU", ROOT / "target" / "fmu" / "QuarterCarAirSuspension.fmu"))


class QuarterCar:
    """The FMU, extracted once; `run` simulates one case with fmpy's co-simulation master."""

    def __init__(self, fmu: str | os.PathLike | None = None):
        self.fmu = Path(fmu) if fmu is not None else default_fmu_path()
        if not self.fmu.exists():
            raise FileNotFoundError(f"{self.fmu} not found: build it with scripts/build_fmu.sh")
        self.model_description = read_model_description(str(self.fmu))
        self._tmp = tempfile.mkdtemp(prefix="qcar_")
        self.unzipdir = extract(str(self.fmu), unzipdir=self._tmp)
        self.variables = {v.name: v for v in self.model_description.modelVariables}
        experiment = self.model_description.defaultExperiment
        self.default_stop_time = float(experiment.stopTime)

    def close(self):
        shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def start_values(self, **parameters) -> dict:
        """Checks names against the model description and maps enumeration item names."""
        values = {}
        for name, value in parameters.items():
            if name not in self.variables:
                raise KeyError(f"{name} is not a variable of the FMU")
            if name in ENUMERATIONS and isinstance(value, str):
                value = ENUMERATIONS[name][value]
            values[name] = value
        return values

    def run(self, stop_time: float | None = None, output_interval: float = 0.01,
            outputs: list[str] | None = None, **parameters) -> np.ndarray:
        """Simulates one case; returns fmpy's structured array (column `time` and the outputs)."""
        return simulate_fmu(
            self.unzipdir,
            model_description=self.model_description,
            fmi_type="CoSimulation",
            stop_time=self.default_stop_time if stop_time is None else stop_time,
            output_interval=output_interval,
            start_values=self.start_values(**parameters),
            output=outputs,
        )

    def summary(self, stop_time: float | None = None, **parameters) -> dict:
        """The evaluation results of one case (last values of the summary outputs)."""
        stop = self.default_stop_time if stop_time is None else stop_time
        result = self.run(stop_time=stop, output_interval=stop, outputs=SUMMARY_OUTPUTS, **parameters)
        return {name: float(result[name][-1]) for name in SUMMARY_OUTPUTS}
