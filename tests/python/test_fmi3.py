"""The FMI 3.0 FMU (issue 16): target/fmu/fmi3/QuarterCarAirSuspension.fmu, the same binary and
model as the FMI 2.0 FMU. fmpy validates it, simulates Co-Simulation (bit-identical to FMI 2.0)
and Model Exchange (CVode); the state machine, arguments, FMU states and partial derivatives are
driven through fmpy's FMU3Slave/FMU3Model and raw ctypes calls."""

from __future__ import annotations

import ctypes
import os
import shutil
import tempfile
import threading
from ctypes import byref, c_bool, c_double, c_int32, c_size_t, c_uint8, c_uint32, c_void_p
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Model, FMU3Slave, fmi3LogMessageCallback
from fmpy.validation import validate_fmu

from conftest import FMU_PATH, Logger

OK, WARNING, DISCARD, ERROR, FATAL = range(5)
FMU3_PATH = Path(os.environ.get("QCAR_FMU3", FMU_PATH.parent / "fmi3" / FMU_PATH.name))


@pytest.fixture(scope="module")
def fmu3() -> Path:
    if not FMU3_PATH.exists():
        pytest.fail(f"{FMU3_PATH} is missing: run scripts/build_fmu.sh first")
    return FMU3_PATH


@pytest.fixture(scope="module")
def md3(fmu3):
    return read_model_description(str(fmu3))


@pytest.fixture(scope="module")
def vr3(md3):
    return {v.name: v.valueReference for v in md3.modelVariables}


@pytest.fixture(scope="module")
def unzip3(fmu3):
    d = tempfile.mkdtemp(prefix="qcar_fmi3_")
    extract(str(fmu3), unzipdir=d)
    yield d
    shutil.rmtree(d, ignore_errors=True)


class Log:
    """Collects (status, category, message) of fmi3 logMessage calls."""

    def __init__(self):
        self.messages: list[tuple[int, str, str]] = []

    def __call__(self, env, status, category, message):
        self.messages.append((status, category.decode(), message.decode()))

    def text(self) -> str:
        return "\n".join(m for _, _, m in self.messages)


def floats(n: int):
    return (c_double * n)()


def make(md3, unzip3, cls=FMU3Slave, **kwargs):
    log = Log()
    fmu = cls(
        guid=md3.guid,
        unzipDirectory=unzip3,
        modelIdentifier=md3.coSimulation.modelIdentifier,
        instanceName="t",
    )
    fmu.instantiate(logMessage=log, **kwargs)
    return fmu, log


# ------------------------------------------------------------------------------------------
# Model description
# ------------------------------------------------------------------------------------------


def test_fmpy_validates_the_fmi3_fmu(fmu3):
    assert validate_fmu(str(fmu3)) == []


def test_same_variables_names_references_and_defaults_as_fmi2(md, md3):
    by_name = {v.name: v for v in md3.modelVariables}
    types = {"Real": "Float64", "Integer": "Int32", "Enumeration": "Int32", "Boolean": "Boolean"}
    for v2 in md.modelVariables:
        v3 = by_name[v2.name]
        assert v3.valueReference == v2.valueReference, v2.name
        assert (v3.causality, v3.variability) == (v2.causality, v2.variability), v2.name
        assert v3.start == v2.start, v2.name
        unit3 = v3.declaredType.unit if v3.declaredType is not None and v3.type == "Float64" else v3.unit
        assert unit3 == v2.unit, v2.name
        assert v3.type == types[v2.type], v2.name  # switches are Int32 as in FMI 2.0
    assert md3.fmiVersion == "3.0" and md3.guid == md.guid
    assert md3.coSimulation and md3.modelExchange


def test_switches_are_int32_with_their_items_declared(md3):
    by_name = {v.name: v for v in md3.modelVariables}
    road_class = by_name["roadClass"]
    assert road_class.type == "Int32" and (road_class.min, road_class.max) == ("1", "8")
    types = {t.name: t for t in md3.typeDefinitions}
    assert [(i.name, int(i.value)) for i in types["RoadClass"].items] == [(c, k + 1) for k, c in enumerate("ABCDEFGH")]
    assert types["ComfortLevel"].items[0].name == "NotUncomfortable"


def test_fmi3_structure_time_states_event_indicators_display_units(md3, md):
    by_name = {v.name: v for v in md3.modelVariables}
    independent = [v for v in md3.modelVariables if v.causality == "independent"]
    assert [v.name for v in independent] == ["time"]
    assert len(md3.derivatives) == len(md.derivatives) == 17
    assert [d.variable.name for d in md3.derivatives] == [d.variable.name for d in md.derivatives]
    assert [e.variable.name for e in md3.eventIndicators] == ["tyreLoad", "bagVolume"]
    assert {o.variable.name for o in md3.outputs} == {o.variable.name for o in md.outputs}
    units = {u.name: u for u in md3.unitDefinitions}
    assert {d.name: d.factor for d in units["Pa"].displayUnits}["bar"] == 1e-5
    assert by_name["v"].declaredType.unit == "m/s" and by_name["v"].declaredType.displayUnit == "km/h"
    assert md3.coSimulation.hasEventMode and not md3.coSimulation.providesIntermediateUpdate


# ------------------------------------------------------------------------------------------
# Simulation through fmpy
# ------------------------------------------------------------------------------------------

OUTPUTS = [
    "z_s",
    "z_u",
    "a_s",
    "F_t",
    "a_w",
    "a_wb",
    "DLC",
    "F_t_rms",
    "VDV",
    "MTVV",
    "crestFactor",
    "comfortLevel",
    "contact",
    "wk_x1",  # a state: read from the state vector, as FMI 2.0 does
    "der(int_aw2)",
]


@pytest.mark.parametrize(
    "start",
    [
        dict(roadClass=3, v=25.0),
        dict(roadClass=5, airSpring=2, roadSeed=4),  # lift-off, linear spring
    ],
)
def test_co_simulation_equals_fmi2_bit_for_bit(fmu_path, fmu3, start):
    kw = dict(stop_time=15.0, output_interval=0.01, output=OUTPUTS, start_values=start, fmi_type="CoSimulation")
    r2 = simulate_fmu(str(fmu_path), **kw)
    r3 = simulate_fmu(str(fmu3), **kw)
    assert np.array_equal(r2["time"], r3["time"])
    for name in OUTPUTS:
        assert np.array_equal(r2[name].astype(float), r3[name].astype(float)), name
    assert r3["a_wb"][-1] > 0


def test_model_exchange_with_cvode_agrees_with_co_simulation(fmu3):
    start = dict(roadClass=3, v=25.0)
    names = ["a_wb", "DLC", "z_susp_rms"]
    cs = simulate_fmu(
        str(fmu3), stop_time=30.0, output_interval=0.01, output=names, start_values=start, fmi_type="CoSimulation"
    )
    me = simulate_fmu(
        str(fmu3),
        stop_time=30.0,
        output_interval=0.01,
        output=names,
        start_values=start,
        fmi_type="ModelExchange",
        solver="CVode",
        relative_tolerance=1e-6,
    )
    for name in names:
        assert me[name][-1] == pytest.approx(cs[name][-1], rel=5e-3), name


def test_model_exchange_lift_off_events_are_located(fmu3):
    me = simulate_fmu(
        str(fmu3),
        stop_time=12.0,
        output_interval=0.01,
        output=["tyreLoad", "contact", "liftOffFraction"],
        start_values=dict(roadClass=6, v=25.0),
        fmi_type="ModelExchange",
        solver="CVode",
        relative_tolerance=1e-6,
    )
    assert not np.all(me["contact"]) and me["liftOffFraction"][-1] > 0


# ------------------------------------------------------------------------------------------
# State machine and arguments through fmpy
# ------------------------------------------------------------------------------------------


def test_do_step_reports_its_outputs_and_the_state_machine(md3, unzip3, vr3):
    fmu, log = make(md3, unzip3)
    with pytest.raises(FMICallException):
        fmu.doStep(0.0, 0.01)
    assert "fmi3DoStep must not be called in state Instantiated; it is allowed in: StepMode" in log.text()
    fmu.enterInitializationMode(startTime=0.0, stopTime=1.0)
    assert fmu.getFloat64([vr3["F_s"]])[0] == pytest.approx((4871 + 1554) * 9.81)
    fmu.exitInitializationMode()
    event, terminate, early, last = fmu.doStep(0.0, 0.5)
    assert (event, terminate, early, last) == (False, False, False, 0.5)
    assert fmu.getFloat64([vr3["time"]]) == [0.5]
    with pytest.raises(FMICallException):
        fmu.enterEventMode()  # eventModeUsed = False
    with pytest.raises(FMICallException):
        fmu.setFloat64([vr3["m_s"]], [1000.0])  # fixed parameter after initialization
    assert "m_s is a fixed parameter" in log.text()
    with pytest.raises(FMICallException):
        FMU3Model.getContinuousStateDerivatives(fmu, floats(17), 17)  # an ME call on a CS instance
    assert "is a Model Exchange function; this instance was instantiated for Co-Simulation" in log.text()
    fmu.terminate()
    with pytest.raises(FMICallException):
        fmu.doStep(0.5, 0.5)
    assert "state Terminated" in log.text()
    fmu.reset()
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    fmu.doStep(0.0, 0.1)
    fmu.freeInstance()


def test_co_simulation_event_mode(md3, unzip3, vr3):
    fmu, log = make(md3, unzip3, eventModeUsed=True)
    fmu.enterInitializationMode(startTime=0.0, stopTime=1.0)
    fmu.exitInitializationMode()
    with pytest.raises(FMICallException):
        fmu.doStep(0.0, 0.1)
    assert "state EventMode" in log.text()
    assert fmu.updateDiscreteStates() == (False, False, False, False, False, 0.0)
    fmu.enterStepMode()
    assert fmu.doStep(0.0, 0.1)[0] is False  # eventHandlingNeeded: lift-off is resolved inside
    fmu.enterEventMode()
    fmu.enterStepMode()
    fmu.doStep(0.1, 0.1)
    fmu.terminate()
    fmu.freeInstance()


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda f, v: f.setFloat64([v["m_s"]], [float("nan")]), "not allowed: values must be finite"),
        (lambda f, v: f.setFloat64([v["n"]], [2.0]), "out of range"),
        (lambda f, v: f.setInt32([v["roadClass"]], [9]), "allowed: 1 (A)"),
        (lambda f, v: f.setInt64([v["roadClass"]], [2]), "is a Int32 variable"),
        (lambda f, v: f.getInt32([v["roadClass"]]), "must not be called in state Instantiated"),
        (lambda f, v: f.setFloat64([v["a_wb"]], [1.0]), "is an output and cannot be set"),
        (lambda f, v: f.setFloat64([v["time"]], [1.0]), "independent variable"),
        (lambda f, v: f.setFloat64([v["tyreLoad"]], [1.0]), "event indicator"),
        (lambda f, v: f.setFloat64([99999], [1.0]), "not the value reference of any Float64"),
        (lambda f, v: f.setFloat32([v["m_s"]], [1.0]), "no Float32 variables"),
        (lambda f, v: f.setDebugLogging(True, ["logNothing"]), "unknown log category"),
        (lambda f, v: f.enterConfigurationMode(), "no structural parameters"),
    ],
)
def test_bad_calls_are_errors_with_a_message(md3, unzip3, vr3, call, message):
    fmu, log = make(md3, unzip3)
    with pytest.raises(FMICallException) as e:
        call(fmu, vr3)
    assert e.value.status == ERROR
    assert message in log.text(), log.text()
    # the instance is unharmed: it still initializes and steps
    fmu.enterInitializationMode(startTime=0.0, stopTime=1.0)
    fmu.exitInitializationMode()
    fmu.doStep(0.0, 0.1)
    fmu.freeInstance()


def test_wrong_token_and_intermediate_variables_are_refused(md3, unzip3):
    log = Log()
    bad = FMU3Slave(
        guid="{wrong}", unzipDirectory=unzip3, modelIdentifier=md3.coSimulation.modelIdentifier, instanceName="t"
    )
    with pytest.raises(Exception, match="Failed to instantiate"):
        bad.instantiate(logMessage=log)
    assert "does not match" in log.text()
    fmu = FMU3Slave(
        guid=md3.guid, unzipDirectory=unzip3, modelIdentifier=md3.coSimulation.modelIdentifier, instanceName="t"
    )
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(logMessage=log, requiredIntermediateVariables=[1])
    assert "providesIntermediateUpdate = false" in log.text()


# ------------------------------------------------------------------------------------------
# Raw ctypes: null pointers, count mismatches, booleans that are not 0 or 1
# ------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def lib(unzip3):
    so = ctypes.CDLL(str(Path(unzip3) / "binaries" / "x86_64-linux" / "QuarterCarAirSuspension.so"))
    so.fmi3InstantiateCoSimulation.restype = c_void_p
    so.fmi3InstantiateModelExchange.restype = c_void_p
    so.fmi3FreeInstance.argtypes = [c_void_p]
    so.fmi3FreeInstance.restype = None
    so.fmi3DoStep.argtypes = [c_void_p, c_double, c_double, c_uint8] + [c_void_p] * 4
    so.fmi3EnterInitializationMode.argtypes = [c_void_p, c_uint8, c_double, c_double, c_uint8, c_double]
    for name in ["fmi3GetFloat64", "fmi3SetFloat64", "fmi3SetBoolean", "fmi3GetInt32", "fmi3SetInt32"]:
        getattr(so, name).argtypes = [c_void_p, c_void_p, c_size_t, c_void_p, c_size_t]
    so.fmi3ExitInitializationMode.argtypes = [c_void_p]
    so.fmi3GetFMUState.argtypes = [c_void_p, c_void_p]
    so.fmi3SetFMUState.argtypes = [c_void_p, c_void_p]
    so.fmi3FreeFMUState.argtypes = [c_void_p, c_void_p]
    so.fmi3DeserializeFMUState.argtypes = [c_void_p, c_void_p, c_size_t, c_void_p]
    so.fmi3GetDirectionalDerivative.argtypes = [
        c_void_p,
        c_void_p,
        c_size_t,
        c_void_p,
        c_size_t,
        c_void_p,
        c_size_t,
        c_void_p,
        c_size_t,
    ]
    so.fmi3UpdateDiscreteStates.argtypes = [c_void_p] + [c_void_p] * 6
    so.fmi3GetVersion.restype = ctypes.c_char_p
    return so


@pytest.fixture
def raw(lib, md3):
    log = Log()
    callback = fmi3LogMessageCallback(log)
    c = lib.fmi3InstantiateCoSimulation(
        b"raw",
        md3.guid.encode(),
        None,
        c_bool(False),
        c_bool(False),
        c_bool(False),
        c_bool(False),
        None,
        c_size_t(0),
        None,
        callback,
        None,
    )
    assert c
    yield c, log
    lib.fmi3FreeInstance(c)


def test_raw_null_pointers_and_counts(lib, raw, vr3):
    c, log = raw
    assert lib.fmi3GetVersion() == b"3.0"
    vr = (c_uint32 * 1)(vr3["m_s"])
    assert lib.fmi3SetFloat64(c, vr, 1, None, 1) == ERROR
    assert "null pointer" in log.text()
    value = (c_double * 1)(5000.0)
    assert lib.fmi3SetFloat64(c, vr, 1, value, 2) == ERROR
    assert "nValues = 2 but nValueReferences = 1" in log.text()
    flag = (c_uint8 * 1)(7)
    assert lib.fmi3SetBoolean(c, (c_uint32 * 1)(vr3["levelling"]), 1, flag, 1) == ERROR
    assert "is not a Boolean" in log.text()
    assert lib.fmi3EnterInitializationMode(c, 0, 0.0, 0.0, 1, 1.0) == OK
    assert lib.fmi3ExitInitializationMode(c) == OK
    assert lib.fmi3DoStep(c, 0.0, 0.1, 0, None, None, None, None) == ERROR
    assert "null pointer" in log.text()
    outs = [c_uint8(), c_uint8(), c_uint8(), c_double()]
    assert lib.fmi3DoStep(c, 0.0, float("nan"), 0, *[byref(o) for o in outs]) == ERROR
    assert lib.fmi3DoStep(c, 0.3, 0.1, 0, *[byref(o) for o in outs]) == ERROR
    assert "does not match the FMU's time" in log.text()
    assert lib.fmi3DoStep(c, 0.0, 0.1, 0, *[byref(o) for o in outs]) == OK
    assert outs[3].value == pytest.approx(0.1)
    garbage = c_void_p(12345678)
    assert lib.fmi3SetFMUState(c, garbage) == ERROR
    assert "not a state of this instance" in log.text()
    assert lib.fmi3GetFMUState(c, None) == ERROR
    junk = (c_uint8 * 64)(*range(64))
    state = c_void_p()
    assert lib.fmi3DeserializeFMUState(c, junk, 64, byref(state)) == ERROR
    assert lib.fmi3DeserializeFMUState(c, None, 64, byref(state)) == ERROR
    assert lib.fmi3UpdateDiscreteStates(c, *([None] * 6)) == ERROR
    assert lib.fmi3GetDirectionalDerivative(c, None, 1, None, 1, None, 1, None, 1) == ERROR
    assert lib.fmi3DoStep(None, 0.1, 0.1, 0, *[byref(o) for o in outs]) == ERROR


def test_discard_sets_terminate_simulation_and_last_successful_time(lib, raw, vr3):
    c, log = raw
    assert lib.fmi3SetInt32(c, (c_uint32 * 1)(vr3["roadSource"]), 1, (c_int32 * 1)(2), 1) == OK
    assert lib.fmi3EnterInitializationMode(c, 0, 0.0, 0.0, 1, 1.0) == OK
    assert lib.fmi3ExitInitializationMode(c) == OK
    outs = [c_uint8(), c_uint8(), c_uint8(), c_double()]
    assert lib.fmi3DoStep(c, 0.0, 0.1, 0, *[byref(o) for o in outs]) == OK
    # a 3 m step in the road crushes the bag within the next step
    assert lib.fmi3SetFloat64(c, (c_uint32 * 1)(vr3["q_in"]), 1, (c_double * 1)(3.0), 1) == OK
    assert lib.fmi3DoStep(c, 0.1, 0.5, 0, *[byref(o) for o in outs]) == DISCARD
    event, terminate, early, last = (o.value for o in outs)
    assert (event, terminate, early) == (0, 1, 0)
    assert 0.1 <= last < 0.6
    names = ["time", "z_s", "F_air", "V_e"]
    values = (c_double * 4)()
    assert lib.fmi3GetFloat64(c, (c_uint32 * 4)(*[vr3[n] for n in names]), 4, values, 4) == OK
    assert values[0] == last and values[3] > 0 and np.all(np.isfinite(list(values)))
    assert "air-spring volume collapsed" in log.text() and "terminateSimulation is set" in log.text()


# ------------------------------------------------------------------------------------------
# FMU state and partial derivatives
# ------------------------------------------------------------------------------------------


def test_fmu_state_restores_bit_for_bit_also_serialized_in_another_instance(md3, unzip3, vr3):
    outs = [vr3[n] for n in ["z_s", "a_wb", "DLC", "MTVV", "VDV"]]
    a, _ = make(md3, unzip3)
    a.setInt32([vr3["roadClass"]], [4])
    a.enterInitializationMode(startTime=0.0, stopTime=20.0)
    a.exitInitializationMode()
    t = 0.0
    for _ in range(120):
        a.doStep(t, 0.1)
        t += 0.1
    state = a.getFMUState()
    blob = a.serializeFMUState(state)
    assert b"fmi.standard" in blob and b"fmi3.state" in blob
    for _ in range(30):
        a.doStep(t, 0.1)
        t += 0.1
    reference = a.getFloat64(outs)
    a.setFMUState(state)
    t = a.getFloat64([vr3["time"]])[0]
    for _ in range(30):
        a.doStep(t, 0.1)
        t += 0.1
    assert a.getFloat64(outs) == reference
    b, _ = make(md3, unzip3)
    restored = b.deserializeFMUState(blob)
    b.setFMUState(restored)
    t = b.getFloat64([vr3["time"]])[0]
    for _ in range(30):
        b.doStep(t, 0.1)
        t += 0.1
    assert b.getFloat64(outs) == reference
    a.freeFMUState(state)
    b.freeFMUState(restored)
    a.freeInstance()
    b.freeInstance()


def test_fmi2_states_are_refused_by_fmi3_and_the_other_way(md3, unzip3, fmu_path, vr3):
    from fmpy.fmi2 import FMU2Slave

    d2 = tempfile.mkdtemp(prefix="qcar_fmi2_")
    try:
        extract(str(fmu_path), unzipdir=d2)
        s2 = FMU2Slave(
            guid=md3.guid, unzipDirectory=d2, modelIdentifier=md3.coSimulation.modelIdentifier, instanceName="s2"
        )
        s2.instantiate()
        s2.setupExperiment(startTime=0.0)
        s2.enterInitializationMode()
        s2.exitInitializationMode()
        s2.doStep(0.0, 0.1)
        blob2 = s2.serializeFMUstate(s2.getFMUstate())
        f3, log = make(md3, unzip3)
        with pytest.raises(FMICallException):
            f3.deserializeFMUState(blob2)
        assert "saved through the FMI 2.0 interface" in log.text()
        f3.enterInitializationMode(startTime=0.0)
        f3.exitInitializationMode()
        blob3 = f3.serializeFMUState(f3.getFMUState())
        with pytest.raises(FMICallException):
            s2.deSerializeFMUstate(blob3)
        f3.freeInstance()
        s2.freeInstance()
    finally:
        shutil.rmtree(d2, ignore_errors=True)


def test_adjoint_derivative_is_the_transpose_of_the_directional_one(md3, unzip3, vr3):
    fmu, _ = make(md3, unzip3, cls=FMU3Model)
    fmu.enterInitializationMode(startTime=0.0, stopTime=5.0)
    fmu.exitInitializationMode()
    fmu.enterContinuousTimeMode()
    x17 = floats(17)
    fmu.getContinuousStates(x17, 17)
    x = np.array(list(x17))
    x[0:4] = [0.01, -0.2, 0.004, 0.3]
    fmu.setContinuousStates((c_double * 17)(*x), 17)
    knowns = [d.variable.derivative.valueReference for d in md3.derivatives][:4]
    unknowns = [vr3[n] for n in ["a_s", "a_u", "F_t", "F_air", "z_susp"]]
    jacobian = np.array([fmu.getDirectionalDerivative(unknowns, knowns, list(np.eye(4)[j])) for j in range(4)]).T
    seed = [1.0, -2.0, 0.5, 3.0, 0.25]
    adjoint = fmu.getAdjointDerivative(unknowns, knowns, seed, nSensitivity=len(knowns))  # one per known
    assert np.allclose(adjoint, np.array(seed) @ jacobian, rtol=1e-13, atol=0)
    # finite-difference check of one column (the body displacement z_s)
    h = 1e-7
    base = np.array(fmu.getFloat64(unknowns))
    fmu.setContinuousStates((c_double * 17)(*(x + h * np.eye(17)[0])), 17)
    fd = (np.array(fmu.getFloat64(unknowns)) - base) / h
    assert np.allclose(jacobian[:, 0], fd, rtol=1e-4, atol=1e-3)
    fmu.freeInstance()


def test_model_exchange_state_machine(md3, unzip3, vr3):
    fmu, log = make(md3, unzip3, cls=FMU3Model)
    with pytest.raises(FMICallException):
        fmu.enterContinuousTimeMode()
    assert "allowed in: EventMode" in log.text()
    fmu.enterInitializationMode(startTime=0.0)
    assert fmu.getNumberOfContinuousStates() == 17
    assert fmu.getNumberOfEventIndicators() == 2
    fmu.exitInitializationMode()
    assert fmu.updateDiscreteStates() == (False, False, False, False, True, 10.0)  # evaluation start
    with pytest.raises(FMICallException):
        FMU3Slave.doStep(fmu, 0.0, 0.1)  # a CS call on an ME instance
    assert "is a Co-Simulation function" in log.text()
    fmu.enterContinuousTimeMode()
    z2 = floats(2)
    fmu.getEventIndicators(z2, 2)
    z = list(z2)
    assert z[0] == pytest.approx((4871 + 1554) * 9.81, rel=0.05) and z[1] == pytest.approx(0.0333)
    assert fmu.getFloat64([vr3["tyreLoad"], vr3["bagVolume"]]) == z
    fmu.setTime(0.5)
    assert fmu.completedIntegratorStep() == (False, False)
    fmu.enterEventMode()
    fmu.terminate()
    fmu.freeInstance()


class HoldingLog(Log):
    """A logMessage that can stop a call inside the FMU: when `hold` is set, the first logCalls
    message blocks (outside the GIL) until `release` is set, after setting `inside`."""

    def __init__(self):
        super().__init__()
        self.hold, self.inside, self.release = threading.Event(), threading.Event(), threading.Event()

    def __call__(self, env, status, category, message):
        super().__call__(env, status, category, message)
        if self.hold.is_set() and category == b"logCalls":
            self.hold.clear()
            self.inside.set()
            self.release.wait(10.0)


def instantiate3(lib, md3, log):
    """A raw Co-Simulation instance; keeps the callback alive on the log."""
    log.callback = fmi3LogMessageCallback(log)
    args = [b"trust", md3.guid.encode(), None] + [c_bool(False)] * 4 + [None, c_size_t(0), None, log.callback, None]
    return lib.fmi3InstantiateCoSimulation(*args)


def test_fmi3_freed_foreign_shifted_and_fmi2_pointers_are_refused_unread(lib, md3, md, vr3):
    """As FMI 2.0 (issue 13): the FMI 3.0 instance is held by the same registry, so a pointer
    that is not a live FMI 3.0 instance is refused without being read or written."""
    lib.fmi3Terminate.argtypes = [c_void_p]
    log = Log()
    c = instantiate3(lib, md3, log)
    assert c
    vr = (c_uint32 * 1)(vr3["m_s"])
    value = floats(1)

    def get(p):
        return lib.fmi3GetFloat64(p, vr, 1, value, 1)

    outs = [c_uint8(), c_uint8(), c_uint8(), c_double()]
    try:
        assert lib.fmi3SetInt32(c, (c_uint32 * 1)(vr3["roadSource"]), 1, (c_int32 * 1)(2), 1) == OK
        assert lib.fmi3EnterInitializationMode(c, 0, 0.0, 0.0, 0, 0.0) == OK
        assert get(c) == OK, log.text()
        garbage = (ctypes.c_ubyte * 4096)(*([0xA5] * 4096))
        for p in [c + 8, ctypes.addressof(garbage), 12345678]:
            assert get(p) == ERROR
            assert lib.fmi3DoStep(p, 0.0, 0.1, 0, *[byref(o) for o in outs]) == ERROR
            assert lib.fmi3Terminate(p) == ERROR
        lib.fmi3FreeInstance(ctypes.addressof(garbage))
        assert all(b == 0xA5 for b in garbage), "the FMU wrote through a foreign pointer"
        # An FMI 2.0 instance of the same binary is not an FMI 3.0 instance.
        lib.fmi2Instantiate.restype = c_void_p
        lib.fmi2Instantiate.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p, c_void_p]
        lib.fmi2Instantiate.argtypes += [ctypes.c_int, ctypes.c_int]
        lib.fmi2FreeInstance.argtypes = [c_void_p]
        fmi2_log = Logger()
        fmi2 = lib.fmi2Instantiate(b"two", 1, md.guid.encode(), b"", ctypes.addressof(fmi2_log.callbacks), 0, 0)
        assert fmi2
        assert get(fmi2) == ERROR
        lib.fmi3FreeInstance(fmi2)
        lib.fmi2FreeInstance.restype = None
        lib.fmi2SetReal.argtypes = [c_void_p, c_void_p, c_size_t, c_void_p]
        mass = (c_double * 1)(4871.0)
        assert lib.fmi2SetReal(fmi2, vr, 1, mass) == OK, "fmi3FreeInstance freed an FMI 2.0 instance"
        assert lib.fmi2SetReal(c, vr, 1, mass) == ERROR, "an FMI 3.0 instance taken for an FMI 2.0 one"
        lib.fmi2FreeInstance(fmi2)
        # A freed FMI 3.0 instance: every call refused, a second free does nothing.
        other = instantiate3(lib, md3, Log())
        lib.fmi3FreeInstance(other)
        assert get(other) == ERROR
        assert lib.fmi3DoStep(other, 0.0, 0.1, 0, *[byref(o) for o in outs]) == ERROR
        lib.fmi3FreeInstance(other)
        # The live instance was not disturbed.
        assert get(c) == OK and value[0] == 4871.0
    finally:
        lib.fmi3FreeInstance(c)


def test_fmi3_a_second_thread_is_refused_while_a_call_runs(lib, md3, vr3):
    log = HoldingLog()
    c = instantiate3(lib, md3, log)
    assert c
    lib.fmi3SetDebugLogging.argtypes = [c_void_p, c_bool, c_size_t, c_void_p]
    category = (ctypes.c_char_p * 1)(b"logCalls")
    outs = [c_uint8(), c_uint8(), c_uint8(), c_double()]
    try:
        assert lib.fmi3SetDebugLogging(c, c_bool(True), 1, category) == OK
        assert lib.fmi3SetInt32(c, (c_uint32 * 1)(vr3["roadSource"]), 1, (c_int32 * 1)(2), 1) == OK
        assert lib.fmi3EnterInitializationMode(c, 0, 0.0, 0.0, 0, 0.0) == OK
        assert lib.fmi3ExitInitializationMode(c) == OK
        log.hold.set()
        result = {}
        value = floats(1)
        vr = (c_uint32 * 1)(vr3["z_s"])
        holder = threading.Thread(target=lambda: result.update(status=lib.fmi3GetFloat64(c, vr, 1, value, 1)))
        holder.start()  # stops inside fmi3GetFloat64, in its logCalls message
        assert log.inside.wait(10.0)
        # Meanwhile, from this thread: refused, and the instance is not freed under the call.
        assert lib.fmi3DoStep(c, 0.0, 0.005, 0, *[byref(o) for o in outs]) == ERROR
        lib.fmi3FreeInstance(c)
        log.release.set()
        holder.join(10.0)
        assert result["status"] == OK
        text = log.text()
        assert "fmi3DoStep: another call on this instance is running in another thread" in text
        assert "fmi3FreeInstance: another call on this instance is running" in text
        # Nothing of the refused calls took effect: the instance steps on from t = 0.
        assert lib.fmi3DoStep(c, 0.0, 0.005, 0, *[byref(o) for o in outs]) == OK
    finally:
        lib.fmi3FreeInstance(c)


def test_fmi3_outputs_follow_an_input_set_when_they_are_read(lib, md3, vr3):
    """Co-Simulation: fmi3SetFloat64 of an input leaves the outputs to be recomputed when next
    read (as FMI 2.0): a read right after the set gives the road and the tyre force of eq. 3 at
    the new input bit for bit; an input that leaves no finite outputs is refused at the read,
    with the model's reason, and its step is discarded."""
    log = Log()
    c = instantiate3(lib, md3, log)
    assert c
    outs = [c_uint8(), c_uint8(), c_uint8(), c_double()]

    def set_(name, v):
        return lib.fmi3SetFloat64(c, (c_uint32 * 1)(vr3[name]), 1, (c_double * 1)(v), 1)

    def get(name):
        out = floats(1)
        status = lib.fmi3GetFloat64(c, (c_uint32 * 1)(vr3[name]), 1, out, 1)
        return status, out[0]

    def value(name):
        status, v = get(name)
        assert status == OK, log.text()
        return v

    try:
        assert lib.fmi3SetInt32(c, (c_uint32 * 1)(vr3["roadSource"]), 1, (c_int32 * 1)(2), 1) == OK
        assert lib.fmi3EnterInitializationMode(c, 0, 0.0, 0.0, 0, 0.0) == OK
        assert lib.fmi3ExitInitializationMode(c) == OK
        assert lib.fmi3DoStep(c, 0.0, 0.01, 0, *[byref(o) for o in outs]) == OK
        k_t, c_t, z_u, vz_u = (value(n) for n in ("k_t", "c_t", "z_u", "vz_u"))
        for q, dq in [(0.02, 0.0), (-0.01, 0.3)]:
            assert set_("q_in", q) == OK and set_("dq_in", dq) == OK
            assert value("q") == q and value("dq") == dq
            assert value("F_t") == k_t * (q - z_u) + c_t * (dq - vz_u)
        for q in [0.5, -0.5, 0.005]:
            assert set_("q_in", q) == OK
        assert value("q") == 0.005
        assert set_("q_in", 1e306) == OK
        assert get("a_u")[0] != OK
        assert "not finite" in log.text()
        assert lib.fmi3DoStep(c, 0.01, 0.01, 0, *[byref(o) for o in outs]) != OK
    finally:
        lib.fmi3FreeInstance(c)


def on_class_d(md3, unzip3, vr3):
    """A Co-Simulation instance of a 5 s experiment on road class D, in Step Mode, and its log."""
    fmu, log = make(md3, unzip3)
    fmu.setInt32([vr3["roadClass"]], [4])
    fmu.enterInitializationMode(startTime=0.0, stopTime=5.0)
    fmu.exitInitializationMode()
    return fmu, log


def test_fmi3_outputs_read_late_are_those_of_every_step(md3, unzip3, vr3):
    """fmi3DoStep leaves the outputs to the first read after a step nobody read (as FMI 2.0): an
    instance read every 9th step gives, to the last bit, what one read after every step gives."""
    names = [v.name for v in md3.modelVariables if v.causality == "output" and v.type == "Float64"]
    refs = [vr3[n] for n in names]
    (every, _), (late, _) = on_class_d(md3, unzip3, vr3), on_class_d(md3, unzip3, vr3)
    try:
        for k in range(400):
            t = k * 1e-3
            every.doStep(t, 1e-3)
            late.doStep(t, 1e-3)
            seen = every.getFloat64(refs)
            if k % 9 == 8:
                assert late.getFloat64(refs) == seen, k
    finally:
        every.freeInstance()
        late.freeInstance()


def test_fmi3_reads_of_a_few_outputs_are_those_of_reads_of_all(md3, unzip3, vr3):
    """As FMI 2.0: fmi3GetFloat64 of up to 4 values answers from the values published after the
    step or the last read, bit for bit those of a read of every output (more than a block holds:
    the guarded call), also with an Int32 read between them (a call that only reads leaves the
    published values); with logCalls on, every read is logged."""
    names = [v.name for v in md3.modelVariables if v.causality == "output" and v.type == "Float64"]
    assert len(names) > 4
    few = [vr3[n] for n in ("a_s", "F_t", "z_susp", "a_wb")]
    every = [vr3[n] for n in names]
    (fast, log), (guarded, _) = on_class_d(md3, unzip3, vr3), on_class_d(md3, unzip3, vr3)
    try:
        for k in range(500):
            t = k * 1e-3
            fast.doStep(t, 1e-3)
            guarded.doStep(t, 1e-3)
            values = dict(zip(every, guarded.getFloat64(every)))
            assert fast.getFloat64(few) == [values[r] for r in few], k
            level = [vr3["comfortLevel"]]
            assert fast.getInt32(level) == guarded.getInt32(level), k
            assert fast.getFloat64(few[::-1]) == [values[r] for r in few[::-1]], k
        fast.setDebugLogging(True, ["logCalls"])
        fast.doStep(0.5, 1e-3)
        log.messages.clear()
        for _ in range(3):
            fast.getFloat64(few)
        assert log.text().count("fmi3GetFloat64") == 3, log.text()
    finally:
        fast.freeInstance()
        guarded.freeInstance()
