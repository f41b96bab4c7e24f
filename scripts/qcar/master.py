"""A small co-simulation master over fmpy's FMU2Slave: instances by name, External road
feeding with input derivatives, and the two-axle composition."""

from __future__ import annotations

from ctypes import byref

import numpy as np
from fmpy.fmi2 import FMU2Slave

from .fmu import QuarterCar, set_values
from .road import Road


class Instance:
    """One instantiated, initialized FMU with name-based access."""

    def __init__(self, car: QuarterCar, name: str, start_time=0.0, stop_time=None, **parameters):
        md = car.model_description
        self.vars = car.variables
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=car.unzipdir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate()
        self.set(**parameters)
        self.fmu.setupExperiment(startTime=start_time, stopTime=stop_time)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.time = start_time

    def vr(self, *names):
        return [self.vars[n].valueReference for n in names]

    def set(self, **values):
        set_values(self.fmu, self.vars, **values)

    def get(self, *names):
        return self.fmu.getReal(self.vr(*names))

    def feed_road(self, q, dq, ddq, dddq=0.0):
        """External road at the current communication point, with derivatives for the step."""
        self.fmu.setReal(self.vr("q_in", "dq_in"), [q, dq])
        self.fmu.setRealInputDerivatives(self.vr("q_in", "dq_in", "q_in"), [1, 1, 2], [dq, ddq, ddq])
        if dddq:
            self.fmu.setRealInputDerivatives(self.vr("dq_in"), [2], [dddq])

    def step(self, h):
        self.fmu.doStep(currentCommunicationPoint=self.time, communicationStepSize=h)
        self.time += h

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def two_axle(car: QuarterCar, road_class="B", v=20.0, wheelbase=4.0, stop_time=60.0, step=0.005,
             seed=1, outputs=("a_s", "a_w", "F_t", "q"), **parameters) -> dict:
    """Front and rear quarter cars on one road, the rear seeing it wheelbase / v later.

    The road is generated once (NumPy) and fed to both instances through their External inputs
    with first and second derivatives, so a coarse communication step stays accurate.
    Returns the time series of `outputs` for both axles and their evaluation results.
    """
    road = Road(road_class=road_class, length=v * stop_time + wheelbase + 100, seed=seed)
    front = Instance(car, "front", stop_time=stop_time, roadSource="External", v=v, **parameters)
    rear = Instance(car, "rear", stop_time=stop_time, roadSource="External", v=v, **parameters)
    n = int(round(stop_time / step))
    times = np.arange(1, n + 1) * step
    series = {f"{axle}.{name}": np.zeros(n) for axle in ("front", "rear") for name in outputs}
    offset = wheelbase  # the rear wheel starts `wheelbase` behind, on the same road
    for k in range(n):
        x = v * front.time + offset
        for inst, position in ((front, x), (rear, x - wheelbase)):
            q, dq, ddq = road.at(position, v)
            inst.feed_road(float(q), float(dq), float(ddq))
            inst.step(step)
        for axle, inst in (("front", front), ("rear", rear)):
            values = inst.get(*outputs)
            for name, value in zip(outputs, values):
                series[f"{axle}.{name}"][k] = value
    summary = {}
    for axle, inst in (("front", front), ("rear", rear)):
        summary[axle] = dict(zip(("a_wb", "DLC", "z_susp_rms"), inst.get("a_wb", "DLC", "z_susp_rms")))
        inst.close()
    return {"time": times, "series": series, "summary": summary, "road": road, "delay": wheelbase / v}
