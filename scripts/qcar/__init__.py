"""Python front end of the QuarterCarAirSuspension FMU (fmpy under the hood).

Load the FMU once, run cases with named parameters, get NumPy structured arrays back:

    from qcar import QuarterCar
    car = QuarterCar("target/fmu/QuarterCarAirSuspension.fmu")
    result = car.run(roadClass="C", v=25.0, stop_time=300)
    print(result["a_wb"][-1], result["DLC"][-1])

The command line is `qcar` (installed into the venv by scripts/setup.sh): `qcar --help`.
"""

from .errors import FMUError, ParameterError, QcarError, WorkerError
from .fmu import COMFORT_NAME, SUMMARY_OUTPUTS, QuarterCar, default_fmu_path
from .instance import Instance, Logger, set_values
from .model import ModelInfo, Variable

__all__ = [
    "COMFORT_NAME",
    "FMUError",
    "Instance",
    "Logger",
    "ModelInfo",
    "ParameterError",
    "QcarError",
    "QuarterCar",
    "SUMMARY_OUTPUTS",
    "Variable",
    "WorkerError",
    "default_fmu_path",
    "set_values",
]
