"""Loading and running the FMU with fmpy: parameters checked against the model description,
the FMU's own log message in every error."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
from fmpy import extract, simulate_fmu
from fmpy.fmi1 import FMICallException

from .errors import FMUError
from .instance import Instance, set_values  # noqa: F401 (set_values is public here)
from .model import ModelInfo

#: Outputs that summarise a run (their last value is the result of the evaluation window).
SUMMARY_OUTPUTS = [
    "a_wb",
    "DLC",
    "F_t_rms",
    "comfortLevel",
    "VDV",
    "MTVV",
    "crestFactor",
    "z_susp_rms",
    "liftOffFraction",
    "evaluationTime",
]

#: The column beside comfortLevel that names its band.
COMFORT_NAME = "comfortLevelName"


def default_fmu_path() -> Path:
    """The FMU the build writes (target/fmu/ of the checkout), or $QCAR_FMU."""
    if os.environ.get("QCAR_FMU"):
        return Path(os.environ["QCAR_FMU"])
    here = Path(__file__).resolve()
    for root in here.parents:
        candidate = root / "target" / "fmu" / "QuarterCarAirSuspension.fmu"
        if candidate.exists() or (root / "Cargo.toml").exists():
            return candidate
    return Path("target/fmu/QuarterCarAirSuspension.fmu")


class QuarterCar:
    """The FMU, extracted once; `run` simulates one case with fmpy's co-simulation master."""

    def __init__(self, fmu: str | os.PathLike | None = None):
        self.fmu = Path(fmu) if fmu is not None else default_fmu_path()
        self.info = ModelInfo(self.fmu)
        self.model_description = self.info.model_description
        self._tmp = tempfile.mkdtemp(prefix="qcar_")
        self.unzipdir = extract(str(self.fmu), unzipdir=self._tmp)
        self.variables = {v.name: v for v in self.model_description.modelVariables}
        self.default_stop_time = self.info.default_stop_time

    def close(self):
        shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def start_values(self, **parameters) -> dict:
        """Checks names, types and ranges against the model description (ParameterError says
        what is allowed) and maps switch item names to their integers."""
        return self.info.coerce_all(parameters)

    def instance(self, name="qcar", kind="cs", logging_on=False) -> Instance:
        """An instantiated (not yet initialized) instance of this FMU."""
        return Instance(
            self.model_description, self.unzipdir, name=name, kind=kind, logging_on=logging_on, info=self.info
        )

    def run(
        self,
        stop_time: float | None = None,
        output_interval: float = 0.01,
        outputs: list[str] | None = None,
        **parameters,
    ) -> np.ndarray:
        """Simulates one case; returns fmpy's structured array (column `time` and the outputs).
        A failed FMI call raises FMUError with the FMU's log lines of that call."""
        start_values = self.start_values(**parameters)
        stop = self.default_stop_time if stop_time is None else float(stop_time)
        for name in outputs or []:
            self.info.variable(name, "variable")
        instance = self.instance()  # our callbacks: the FMU's messages reach instance.log
        try:
            return simulate_fmu(
                self.unzipdir,
                model_description=self.model_description,
                fmi_type="CoSimulation",
                stop_time=stop,
                output_interval=output_interval,
                start_values=start_values,
                output=outputs,
                fmu_instance=instance.fmu,
            )
        except FMICallException as e:
            raise FMUError(e, instance.log.problems()) from None
        finally:
            instance.fmu.freeInstance()

    def summary(self, stop_time: float | None = None, **parameters) -> dict:
        """The evaluation results of one case (last values of the summary outputs), with
        comfortLevel as an integer and its band name beside it."""
        stop = self.default_stop_time if stop_time is None else stop_time
        result = self.run(stop_time=stop, output_interval=stop, outputs=SUMMARY_OUTPUTS, **parameters)
        values = {}
        for name in SUMMARY_OUTPUTS:
            value = result[name][-1]
            values[name] = int(value) if self.info[name].type in ("Integer", "Enumeration") else float(value)
        values[COMFORT_NAME] = self.info["comfortLevel"].item_name(values["comfortLevel"])
        return values
