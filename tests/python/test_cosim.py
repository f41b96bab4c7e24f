"""Co-simulation grade (issue 4): FMU states and their serialization, variable communication
steps, input derivatives, Discard status, many instances on threads, two-axle composition."""

from __future__ import annotations

import struct
import threading
import zlib

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2LastSuccessfulTime, fmi2Terminated

from conftest import last, rel

WATCH = [
    "z_s",
    "z_u",
    "vz_s",
    "a_s",
    "a_w",
    "F_t",
    "q",
    "a_wb",
    "DLC",
    "VDV",
    "MTVV",
    "crestFactor",
    "z_susp_rms",
    "F_t_rms",
    "evaluationTime",
]


def outputs(s):
    return [s.get(n) for n in WATCH]


def test_capabilities_are_declared(md):
    cs = md.coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert cs.canHandleVariableCommunicationStepSize and cs.canInterpolateInputs


def test_serialized_state_restores_bit_for_bit_in_this_and_another_instance(slave):
    a = slave(name="a").start(stop_time=20.0, evaluationStart=1.0, roadClass=3)
    a.run(3.0, 0.01)
    t_saved = a.time  # the importer's clock at the snapshot
    blob = a.fmu.serializeFMUstate(a.fmu.getFMUstate())
    assert blob[:8] == b"QCASTATE" and struct.unpack("<H", blob[8:10])[0] == 1
    a.run(2.0, 0.01)
    expected = outputs(a)
    state = a.fmu.deSerializeFMUstate(blob)
    a.fmu.setFMUstate(state)
    a.time = t_saved
    a.run(2.0, 0.01)
    assert outputs(a) == expected
    # A fresh instance with other parameters takes the whole state, road included.
    b = slave(name="b").start(stop_time=20.0, v=5.0)
    b.fmu.setFMUstate(b.fmu.deSerializeFMUstate(blob))
    b.time = t_saved
    b.run(2.0, 0.01)
    assert outputs(b) == expected
    assert b.get("v") == 20.0


def corrupt_variants(blob: bytes):
    yield "truncated", blob[: len(blob) // 2]
    yield "empty tail", blob[:-1]
    flipped = bytearray(blob)
    flipped[len(blob) // 3] ^= 0xFF
    yield "flipped", bytes(flipped)
    yield "garbage", bytes(range(256)) * 4
    # Another model: same layout, another GUID, a valid checksum.
    guid_len = struct.unpack("<I", blob[12:16])[0]
    other = (
        blob[:16]
        + b"{11111111-2222-3333-4444-555555555555}"[:guid_len].ljust(guid_len, b"x")
        + blob[16 + guid_len : -4]
    )
    yield "other model", other + struct.pack("<I", zlib.crc32(other))
    newer = bytearray(blob[:-4])
    newer[8:10] = struct.pack("<H", 99)
    yield "newer version", bytes(newer) + struct.pack("<I", zlib.crc32(bytes(newer)))


def test_bad_serialized_states_are_refused_and_the_instance_goes_on(slave):
    s = slave().start(stop_time=10.0)
    s.run(1.0, 0.01)
    blob = s.fmu.serializeFMUstate(s.fmu.getFMUstate())
    messages = {
        "truncated": "checksum",
        "flipped": "checksum",
        "garbage": "QCASTATE",
        "other model": "another model",
        "newer version": "version 99",
    }
    for label, bad in corrupt_variants(blob):
        s.log.clear()
        with pytest.raises(FMICallException):
            s.fmu.deSerializeFMUstate(bad)
        if label in messages:
            assert messages[label] in s.log.text(), (label, s.log.text())
    s.run(1.0, 0.01)
    assert np.isfinite(s.get("a_s"))


@pytest.fixture(scope="module")
def by_interval(simulate):
    return {
        dt: simulate(stop_time=60.0, output_interval=dt, outputs=["a_wb", "DLC", "z_susp_rms"])
        for dt in (0.001, 0.01, 0.1)
    }


def test_results_do_not_depend_on_the_communication_step(by_interval):
    reference = by_interval[0.001]
    for dt, r in by_interval.items():
        for t in (20.0, 40.0, 60.0):
            i, j = np.argmin(abs(r["time"] - t)), np.argmin(abs(reference["time"] - t))
            for name in ["a_wb", "DLC", "z_susp_rms"]:
                assert rel(r[name][i], reference[name][j]) < 2e-3, (dt, t, name)


def test_uneven_steps_from_10_microseconds_to_10_seconds(slave):
    rng = np.random.default_rng(4)
    s = slave().start(stop_time=40.0)
    t = 0.0
    while t < 29.0:
        h = float(10 ** rng.uniform(-5, 0))
        s.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        t += h
    s.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=10.0)  # a 10 s step
    t += 10.0
    s.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=40.0 - t)  # final partial step
    uniform = slave().start(stop_time=40.0)
    uniform.run(40.0, 0.01)
    for name in ["a_wb", "DLC", "z_susp_rms"]:
        assert rel(s.get(name), uniform.get(name)) < 2e-3, name


def sine_road_run(slave, h, derivatives, f=2.0, amplitude=0.01, duration=10.0):
    s = slave().start(stop_time=duration, roadSource=2, evaluationStart=2.0)
    w = 2 * np.pi * f
    vq, vdq = s.vars["q_in"].valueReference, s.vars["dq_in"].valueReference
    n = int(round(duration / h))
    for k in range(n):
        t = k * h
        q, dq, ddq, dddq = amplitude * np.array(
            [np.sin(w * t), w * np.cos(w * t), -w * w * np.sin(w * t), -(w**3) * np.cos(w * t)]
        )
        s.fmu.setReal([vq, vdq], [q, dq])
        if derivatives:
            s.fmu.setRealInputDerivatives([vq, vq, vdq, vdq], [1, 2, 1, 2], [dq, ddq, ddq, dddq])
        s.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    return s


def test_input_derivatives_make_a_coarse_step_match_the_fine_road(slave):
    fine = sine_road_run(slave, 1e-3, derivatives=True)
    reference = [fine.get(n) for n in ("a_wb", "DLC", "z_s")]
    coarse = sine_road_run(slave, 0.02, derivatives=True)
    held = sine_road_run(slave, 0.02, derivatives=False)
    with_derivatives = [coarse.get(n) for n in ("a_wb", "DLC", "z_s")]
    holding = [held.get(n) for n in ("a_wb", "DLC")]
    assert rel(with_derivatives[0], reference[0]) < 2e-3 and rel(with_derivatives[1], reference[1]) < 2e-3
    assert abs(with_derivatives[2] - reference[2]) < 1e-3 * 0.03  # 0.1 % of the body's amplitude
    # Holding the inputs over 20 ms is visibly worse (documented: without derivatives, hold).
    assert rel(holding[1], reference[1]) > 5 * rel(with_derivatives[1], reference[1])


def test_without_derivatives_the_input_is_held_and_with_them_extrapolated(slave):
    s = slave().start(stop_time=1.0, roadSource=2)
    vq = s.vars["q_in"].valueReference
    s.fmu.setReal([vq], [0.01])
    s.step(0.1)
    assert s.get("q") == 0.01
    s.fmu.setRealInputDerivatives([vq, vq], [1, 2], [0.2, -4.0])
    s.step(0.1)
    assert abs(s.get("q") - (0.01 + 0.2 * 0.1 - 0.5 * 4.0 * 0.01)) < 1e-15
    s.step(0.1)  # derivatives apply to one step; then the input is held again
    assert s.get("q") == 0.01
    with pytest.raises(FMICallException):
        s.fmu.setRealInputDerivatives([vq], [3], [1.0])
    assert "orders 1 to 2" in s.log.text()
    with pytest.raises(FMICallException):
        s.fmu.setRealInputDerivatives([s.vars["v"].valueReference], [1], [1.0])


def test_discard_reports_last_successful_time_and_terminated(slave):
    s = slave().start(stop_time=10.0, roadSource=2, airSpring=2, tyreLiftOff=False)
    assert s.fmu.getBooleanStatus(fmi2Terminated) is False or s.fmu.getBooleanStatus(fmi2Terminated) == 0
    s.set(q_in=1.0)
    t = 0.0
    with pytest.raises(FMICallException) as e:
        while True:
            s.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=0.05)
            t += 0.05
    assert e.value.status == 2
    last_ok = s.fmu.getRealStatus(fmi2LastSuccessfulTime)
    assert t <= last_ok < t + 0.05
    assert s.fmu.getBooleanStatus(fmi2Terminated)
    with pytest.raises(FMICallException):
        s.fmu.doStep(currentCommunicationPoint=last_ok, communicationStepSize=0.01)
    assert "state StepFailed" in s.log.text()
    s.fmu.terminate()


def test_status_functions_answer_per_the_standard(slave):
    s = slave().start(stop_time=1.0)
    s.step(0.1)
    assert abs(s.fmu.getRealStatus(fmi2LastSuccessfulTime) - 0.1) < 1e-15
    with pytest.raises(FMICallException) as e:
        s.fmu.getStatus(0)  # fmi2DoStepStatus: nothing pending
    assert e.value.status == 2
    with pytest.raises(FMICallException) as e:
        s.fmu.getIntegerStatus(0)
    assert e.value.status == 2
    with pytest.raises(FMICallException):
        s.fmu.cancelStep()
    assert "synchronously" in s.log.text()
    s.step(0.1)


def test_eight_threads_match_sequential_runs_bit_for_bit(slave):
    configs = [dict(v=5.0 + 3 * i, roadSeed=i, roadClass=1 + i % 4, evaluationStart=1.0) for i in range(8)]

    def run(s):
        s.run(8.0, 0.005)
        return outputs(s)

    sequential = [run(slave(name=f"seq{i}").start(stop_time=8.0, **c)) for i, c in enumerate(configs)]
    parallel_instances = [slave(name=f"par{i}").start(stop_time=8.0, **c) for i, c in enumerate(configs)]
    results = [None] * 8

    def worker(i):
        results[i] = run(parallel_instances[i])

    threads = [threading.Thread(target=worker, args=(i,)) for i in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results == sequential


def test_two_axle_composition(fmu_path):
    from qcar import QuarterCar
    from qcar.master import two_axle

    with QuarterCar(fmu_path) as car:
        r = two_axle(car, v=20.0, wheelbase=4.0, stop_time=20.0, step=0.005, evaluationStart=5.0)
    s = r["series"]
    delay_steps = int(round(r["delay"] / 0.005))
    # The rear wheel meets the front's road exactly wheelbase / v later.
    assert np.allclose(s["rear.q"][delay_steps:], s["front.q"][:-delay_steps], rtol=0, atol=1e-12)
    front, rear = r["summary"]["front"], r["summary"]["rear"]
    assert rel(front["a_wb"], rear["a_wb"]) < 0.15 and rel(front["DLC"], rear["DLC"]) < 0.15
    # The NumPy road has the ISO 8608 class B variance.
    n_min, n_max = car.info["n_min"].start, car.info["n_max"].start
    assert rel(r["road"].rms(), np.sqrt(64e-6 * 0.01 * (1 / n_min - 1 / n_max))) < 1e-6


def test_default_substep_is_converged_against_a_16_times_finer_one(simulate):
    """The convergence study of scripts/convergence.py, shortened: 1 ms against 1/16 ms."""
    default = simulate(stop_time=60.0, output_interval=60.0, outputs=["a_wb", "DLC", "z_susp_rms"])
    fine = simulate(
        stop_time=60.0, output_interval=60.0, outputs=["a_wb", "DLC", "z_susp_rms"], maxSolverStep=1e-3 / 16
    )
    for name in ["a_wb", "DLC", "z_susp_rms"]:
        assert rel(last(default, name), last(fine, name)) < 1e-3, name
