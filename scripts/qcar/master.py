"""A small co-simulation master over the shared Instance helper: External road feeding with
input derivatives, and the two-axle composition."""

from __future__ import annotations

import numpy as np

from .fmu import QuarterCar
from .instance import Instance, reported
from .road import Road


def started(car: QuarterCar, name: str, start_time=0.0, stop_time=None, **parameters) -> Instance:
    """An instance of `car`, parameters set and initialized; FMUError with the FMU's reason if
    it refuses them."""
    instance = car.instance(name)
    try:
        with reported(instance):
            return instance.start(start_time=start_time, stop_time=stop_time, **parameters)
    except Exception:
        instance.free()
        raise


def two_axle(
    car: QuarterCar,
    road_class="B",
    v=20.0,
    wheelbase=4.0,
    stop_time=60.0,
    step=0.005,
    seed=1,
    outputs=("a_s", "a_w", "F_t", "q"),
    **parameters,
) -> dict:
    """Front and rear quarter cars on one road, the rear seeing it wheelbase / v later.

    The road is generated once (NumPy) and fed to both instances through their External inputs
    with first and second derivatives, so a coarse communication step stays accurate.
    Returns the time series of `outputs` for both axles and their evaluation results.
    """
    road = Road(road_class=road_class, length=v * stop_time + wheelbase + 100, seed=seed)
    front = started(car, "front", stop_time=stop_time, roadSource="External", v=v, **parameters)
    try:
        rear = started(car, "rear", stop_time=stop_time, roadSource="External", v=v, **parameters)
    except Exception:
        front.free()
        raise
    n = int(round(stop_time / step))
    times = np.arange(1, n + 1) * step
    series = {f"{axle}.{name}": np.zeros(n) for axle in ("front", "rear") for name in outputs}
    offset = wheelbase  # the rear wheel starts `wheelbase` behind, on the same road
    summary = {}
    try:
        with reported(front, rear):
            for k in range(n):
                x = v * front.time + offset
                for inst, position in ((front, x), (rear, x - wheelbase)):
                    q, dq, ddq = road.at(position, v)
                    inst.feed_road(float(q), float(dq), float(ddq))
                    inst.step(step)
                for axle, inst in (("front", front), ("rear", rear)):
                    values = inst.get_reals(*outputs)
                    for name, value in zip(outputs, values):
                        series[f"{axle}.{name}"][k] = value
            for axle, inst in (("front", front), ("rear", rear)):
                summary[axle] = dict(zip(("a_wb", "DLC", "z_susp_rms"), inst.get_reals("a_wb", "DLC", "z_susp_rms")))
    finally:
        front.free()
        rear.free()
    return {"time": times, "series": series, "summary": summary, "road": road, "delay": wheelbase / v}
