"""Python front end of the QuarterCarAirSuspension FMU (fmpy under the hood).

Load the FMU once, run cases with named parameters, get NumPy structured arrays back:

    from qcar import QuarterCar
    car = QuarterCar("target/fmu/QuarterCarAirSuspension.fmu")
    result = car.run(roadClass="C", v=25.0, stop_time=300)
    print(result["a_wb"][-1], result["DLC"][-1])
"""

from .fmu import QuarterCar, ENUMERATIONS, SUMMARY_OUTPUTS, default_fmu_path  # noqa: F401
