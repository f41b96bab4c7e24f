"""The FMU foundation (issue 2): archive, model description, exported API, state machine,
logging, instances, reset and the physics checks, all through fmpy on the packaged .fmu."""

from __future__ import annotations

import ctypes
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2LastSuccessfulTime
from fmpy.validation import validate_fmu

import linear_theory
from conftest import Slave, last, rel

CS_FUNCTIONS = """fmi2GetTypesPlatform fmi2GetVersion fmi2SetDebugLogging fmi2Instantiate
fmi2FreeInstance fmi2SetupExperiment fmi2EnterInitializationMode fmi2ExitInitializationMode
fmi2Terminate fmi2Reset fmi2GetReal fmi2GetInteger fmi2GetBoolean fmi2GetString fmi2SetReal
fmi2SetInteger fmi2SetBoolean fmi2SetString fmi2GetFMUstate fmi2SetFMUstate fmi2FreeFMUstate
fmi2SerializedFMUstateSize fmi2SerializeFMUstate fmi2DeSerializeFMUstate
fmi2GetDirectionalDerivative fmi2SetRealInputDerivatives fmi2GetRealOutputDerivatives
fmi2DoStep fmi2CancelStep fmi2GetStatus fmi2GetRealStatus fmi2GetIntegerStatus
fmi2GetBooleanStatus fmi2GetStringStatus""".split()


def test_fmpy_validate_finds_no_problem(fmu_path):
    assert validate_fmu(str(fmu_path)) == []


def test_archive_layout(fmu_path):
    names = zipfile.ZipFile(fmu_path).namelist()
    assert "modelDescription.xml" in names
    assert "binaries/linux64/QuarterCarAirSuspension.so" in names


def test_model_description_is_complete(md, fmu_path):
    assert md.fmiVersion == "2.0"
    assert md.coSimulation.modelIdentifier == "QuarterCarAirSuspension"
    assert md.coSimulation.canHandleVariableCommunicationStepSize
    units = {u.name for u in md.unitDefinitions}
    assert {"m", "m/s", "m/s2", "kg", "N", "N/m", "N.s/m", "Pa", "m2", "m3", "Hz"} <= units
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real" and v.causality != "local":
            assert v.unit or v.declaredType, v.name
    # Switches are Integers (libcosim and Ecos ignore Enumerations); the item names are in the
    # vendor annotation, and min/max span the items.
    assert not [t for t in md.typeDefinitions if t.type == "Enumeration"]
    root = ET.fromstring(zipfile.ZipFile(fmu_path).read("modelDescription.xml"))
    switches = {
        s.get("variable"): [(i.get("name"), int(i.get("value"))) for i in s.iter("Item")]
        for s in root.findall("VendorAnnotations/Tool[@name='qcar']/Switches/Switch")
    }
    assert [n for n, _ in switches["airSpring"]] == ["Nonlinear", "Linear"]
    assert [n for n, _ in switches["roadSource"]] == ["Internal", "External"]
    assert [n for n, _ in switches["roadClass"]] == list("ABCDEFGH")
    assert len(switches["comfortLevel"]) == 6
    by_name = {v.name: v for v in md.modelVariables}
    for name, items in switches.items():
        v = by_name[name]
        assert v.type == "Integer", name
        assert (int(v.min), int(v.max)) == (items[0][1], items[-1][1]), name
        assert all(f"{value} = {item}" in v.description for item, value in items), name
    assert float(md.defaultExperiment.stopTime) >= 100
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    assert [u.variable for u in md.outputs] == outputs
    # Outputs that are continuous states depend on themselves (Model Exchange knowns); the others
    # carry no dependency list (they may depend on every state and input).
    direct = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs if u.dependencies}
    assert direct == {"z_s": {"z_s"}, "z_u": {"z_u"}, "vz_s": {"vz_s"}, "vz_u": {"vz_u"}}


def test_issue_variable_names_exist(md):
    names = {v.name for v in md.modelVariables}
    public = """m_s m_u c k_t c_t p_a p_0 V_0 A_0 n alpha beta g airSpring levelling tyreLiftOff
    roadSource v maxSolverStep p_static k_air0 f_body f_wheel q_in dq_in z_s z_u vz_s vz_u a_s z_susp
    F_air p_e k_air F_t contact q roadClass roadSeed n_min n_max a_w a_wb DLC F_t_rms comfortLevel
    VDV MTVV crestFactor z_susp_rms liftOffFraction evaluationStart""".split()
    assert set(public) <= names


def test_every_cs_function_is_exported(unzipdir):
    lib = ctypes.CDLL(str(Path(unzipdir) / "binaries" / "linux64" / "QuarterCarAirSuspension.so"))
    for name in CS_FUNCTIONS:
        assert hasattr(lib, name), name
    lib.fmi2GetTypesPlatform.restype = ctypes.c_char_p
    lib.fmi2GetVersion.restype = ctypes.c_char_p
    assert lib.fmi2GetTypesPlatform() == b"default"
    assert lib.fmi2GetVersion() == b"2.0"


def test_wrong_guid_is_refused(md, unzipdir):
    class Wrong:
        guid = "{00000000-0000-0000-0000-000000000000}"
        coSimulation = md.coSimulation
        modelVariables = md.modelVariables

    with pytest.raises(Exception, match="instantiate"):
        Slave(Wrong, unzipdir)


def test_default_experiment_gives_the_evaluation(simulate):
    r = simulate(output_interval=1.0)
    a_wb, dlc = last(r, "a_wb"), last(r, "DLC")
    assert 0.1 < a_wb < 3.0 and 0.01 < dlc < 0.5
    level = int(last(r, "comfortLevel"))
    bounds = [0.315, 0.63, 1.0, 1.6, 2.5]
    assert level == 1 + sum(a_wb >= b for b in bounds)
    assert np.all(np.isfinite([r[n] for n in r.dtype.names if n != "time"]))


def test_calls_in_the_wrong_state_are_errors_that_say_why(slave):
    s = slave()
    with pytest.raises(FMICallException):
        s.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.01)
    assert "fmi2DoStep must not be called in state Instantiated" in s.log.text()
    assert "allowed in: StepComplete" in s.log.text()
    with pytest.raises(FMICallException):
        s.fmu.exitInitializationMode()
    with pytest.raises(FMICallException):
        s.get("a_wb")  # getting values needs initialization mode or later
    s.start(stop_time=1.0)
    with pytest.raises(FMICallException):
        s.fmu.setupExperiment(startTime=0.0)
    with pytest.raises(FMICallException):
        s.fmu.enterInitializationMode()
    s.step(0.01)  # the instance is still usable after refused calls
    s.fmu.terminate()
    with pytest.raises(FMICallException):
        s.step(0.01)
    assert "state Terminated" in s.log.text()


def test_setting_outputs_and_fixed_parameters_after_init_is_refused(slave):
    s = slave().start(stop_time=1.0)
    with pytest.raises(FMICallException):
        s.set(a_wb=1.0)
    assert "a_wb is an output and cannot be set" in s.log.text()
    with pytest.raises(FMICallException):
        s.set(m_s=1000.0)
    assert "m_s is a fixed parameter" in s.log.text()
    with pytest.raises(FMICallException):
        s.set(k_air0=1.0)
    assert "calculated parameter" in s.log.text()
    s.set(q_in=0.001)  # inputs may be set at communication points
    s.step(0.01)


def test_bad_values_are_refused_with_the_allowed_range(slave, start):
    s = slave()
    with pytest.raises(FMICallException):
        s.set(n=1.6)
    assert "n = 1.6" in s.log.text() and "[1, 1.4]" in s.log.text()
    with pytest.raises(FMICallException):
        s.set(airSpring=5)
    assert "1 (Nonlinear), 2 (Linear)" in s.log.text()
    with pytest.raises(FMICallException):
        s.set(m_s=float("nan"))
    with pytest.raises(FMICallException):
        s.fmu.setReal([999999], [1.0])
    assert "999999 is not the value reference" in s.log.text()
    with pytest.raises(FMICallException):
        s.set(m_s=-5.0)  # below the XML minimum
    assert "m_s = -5 kg is out of range: allowed (0, 1000000]" in s.log.text()
    with pytest.raises(FMICallException):
        s.set(m_s=0.0)  # the XML says min = 0, the source's range (0, inf) is open
    s.set(p_0=-2e5)  # in range alone, but not above -p_a: refused at initialization
    s.fmu.setupExperiment(startTime=0.0, stopTime=1.0)
    s.fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        s.fmu.exitInitializationMode()
    assert "p_0 = -200000 Pa (gauge) is invalid: it must be > -p_a" in s.log.text()
    s.set(p_0=start["p_0"])  # corrected, initialization succeeds
    s.fmu.exitInitializationMode()
    s.step(0.01)


def test_log_categories(slave):
    s = slave(logging_on=False)
    with pytest.raises(FMICallException):
        s.fmu.setDebugLogging(True, ["logNoSuchThing"])
    assert "unknown log category" in s.log.text() and "logSolver" in s.log.text()
    s.log.clear()
    s.fmu.setDebugLogging(True, ["logSolver"])
    s.start(stop_time=10.0)
    cats = {c for _, c, _ in s.log.messages}
    assert cats == {"logSolver"}, s.log.messages
    assert "road: class B" in s.log.text()
    s.log.clear()
    s.fmu.setDebugLogging(True, ["logCalls"])
    s.step(0.01)
    assert ("logCalls" in {c for _, c, _ in s.log.messages}) and "fmi2DoStep" in s.log.text()
    s.log.clear()
    s.fmu.setDebugLogging(False, [])
    s.log.clear()
    s.step(0.01)
    assert s.log.messages == []


def test_two_instances_interleaved_are_independent(slave):
    a = slave(name="a").start(stop_time=30, v=10.0, roadSeed=3, evaluationStart=2.0)
    b = slave(name="b").start(stop_time=30, v=25.0, roadClass=3, evaluationStart=2.0)
    for _ in range(1000):
        a.step(0.01)
        b.step(0.01)
    got = (a.get("a_wb"), b.get("a_wb"))
    alone_a = slave(name="a2").start(stop_time=30, v=10.0, roadSeed=3, evaluationStart=2.0)
    alone_a.run(10.0, 0.01)
    alone_b = slave(name="b2").start(stop_time=30, v=25.0, roadClass=3, evaluationStart=2.0)
    alone_b.run(10.0, 0.01)
    assert got == (alone_a.get("a_wb"), alone_b.get("a_wb"))
    assert got[0] != got[1]


def test_reset_restores_start_values(slave):
    s = slave().start(stop_time=10, v=5.0, roadClass=4)
    s.run(2.0, 0.01)
    s.fmu.reset()
    s.fmu.setupExperiment(startTime=0.0, stopTime=10.0)
    s.fmu.enterInitializationMode()
    assert s.get("v") == 20.0 and s.get("roadClass") == 2
    s.fmu.exitInitializationMode()
    s.time = 0.0
    s.run(1.0, 0.01)
    fresh = slave().start(stop_time=10)
    fresh.run(1.0, 0.01)
    for name in ["z_s", "a_s", "F_t", "q"]:
        assert s.get(name) == fresh.get(name)


def test_calculated_parameters(slave, start):
    s = slave()
    s.fmu.setupExperiment(startTime=0.0, stopTime=10.0)
    s.fmu.enterInitializationMode()
    k0 = s.get("k_air0")  # available in initialization mode
    assert rel(k0, linear_theory.k_air0(start)) < 1e-12
    assert s.get("p_static") == start["p_0"]
    ms, mu, kt, g, a0 = (start[n] for n in ("m_s", "m_u", "k_t", "g", "A_0"))
    b = k0 / ms + (k0 + kt) / mu
    c = k0 * kt / (ms * mu)
    w = np.sqrt([(b - np.sqrt(b * b - 4 * c)) / 2, (b + np.sqrt(b * b - 4 * c)) / 2]) / (2 * np.pi)
    assert rel(s.get("f_body"), w[0]) < 1e-9 and rel(s.get("f_wheel"), w[1]) < 1e-9
    assert rel(s.get("F_s"), (ms + mu) * g) < 1e-12
    s.set(levelling=True)
    assert rel(s.get("p_static"), ms * g / a0) < 1e-12
    s.fmu.exitInitializationMode()


def test_static_equilibrium_stays_put(slave, start):
    s = slave().start(stop_time=20, roadSource=2)
    s.run(20.0, 0.01)
    for name in ["z_s", "z_u", "vz_s", "vz_u", "a_s", "a_u", "F_t", "z_susp"]:
        assert s.get(name) == 0.0, name
    assert s.get("p_e") == start["p_0"] + start["p_a"] and s.get("contact")


@pytest.mark.parametrize("spring", [1, 2])
def test_step_input_settles_to_the_static_solution(slave, start, spring):
    # A 10 mm road step: statically the whole car rises by 10 mm, springs back at design height.
    s = slave().start(stop_time=30, roadSource=2, airSpring=spring)
    s.set(q_in=0.01)
    s.run(30.0, 0.01)
    assert abs(s.get("z_s") - 0.01) < 1e-7 and abs(s.get("z_u") - 0.01) < 1e-7
    assert abs(s.get("F_t")) < 1e-2 and abs(s.get("z_susp")) < 1e-8
    assert abs(s.get("F_air") - start["p_0"] * start["A_0"]) < 1e-2


def test_halving_the_substep_changes_results_by_less_than_0_1_percent(simulate):
    coarse = simulate(stop_time=60, output_interval=60, maxSolverStep=1e-3)
    fine = simulate(stop_time=60, output_interval=60, maxSolverStep=5e-4)
    for name in ["a_wb", "DLC", "z_susp_rms", "F_t_rms", "VDV"]:
        assert rel(last(coarse, name), last(fine, name)) < 1e-3, name


def test_air_spring_collapse_is_a_discard(slave):
    s = slave().start(stop_time=10, roadSource=2, airSpring=2, tyreLiftOff=False)
    s.set(q_in=1.0)
    with pytest.raises(FMICallException) as e:
        s.run(2.0, 0.01)
    assert e.value.status == 2  # fmi2Discard
    assert "air-spring volume collapsed" in s.log.text()
    assert s.get("V_e") > 0.0 and np.isfinite(s.get("a_s"))


def test_readme_variable_table_is_current():
    import variables_table  # scripts/ is on pytest's pythonpath (pyproject.toml)

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    assert variables_table.table() in readme


def test_outputs_read_late_are_those_of_every_step(slave, md):
    """fmi2DoStep leaves the outputs to the first read after it: read every 37th step (with an
    FMU state taken and restored between reads, and an external road fed with derivatives), they
    are, to the last bit, those an instance that reads every output after every step sees."""
    outputs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    for road in ({}, {"roadSource": "External"}):
        every = slave(name="every").start(stop_time=5, evaluationStart=0.1, **road)
        late = slave(name="late").start(stop_time=5, evaluationStart=0.1, **road)
        seen = {}
        for k in range(600):
            if road:
                t = k * 1e-3
                for s in (every, late):
                    s.feed_road(0.01 * np.sin(7 * t), 0.07 * np.cos(7 * t), -0.49 * np.sin(7 * t))
            every.step(1e-3)
            late.step(1e-3)
            seen[k] = every.get_reals(*outputs)
            if k == 200:
                state = late.fmu.getFMUstate()
                late.step(1e-3)
                late.step(1e-3)
                late.fmu.setFMUstate(state)
                late.time -= 2e-3
                late.fmu.freeFMUstate(state)
            if k % 37 == 36 or k == 200:
                assert late.get_reals(*outputs) == seen[k], (road, k)


def test_reads_of_a_few_outputs_are_those_of_reads_of_all(slave, md):
    """fmi2GetReal of up to 4 values answers from values published after the step or the last
    read, without the busy bit (docs/performance.md, "sixth session"): a master that reads a few
    outputs, twice and in another order, gets bit for bit what one that reads every output (too
    many to publish: always the guarded call) gets, also when it reads an Integer output and a
    status between them (calls that only read leave the published values); with logCalls on,
    every read is logged."""
    outputs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    assert len(outputs) > 4
    few = ["a_s", "F_t", "z_susp", "a_wb"]
    fast = slave(name="fast").start(stop_time=5, roadClass="D", evaluationStart=0.1)
    guarded = slave(name="guarded").start(stop_time=5, roadClass="D", evaluationStart=0.1)
    for k in range(500):
        fast.step(1e-3)
        guarded.step(1e-3)
        every = dict(zip(outputs, guarded.get_reals(*outputs)))
        assert fast.get_reals(*few) == [every[n] for n in few], k
        assert fast.get("comfortLevel") == guarded.get("comfortLevel"), k
        assert fast.fmu.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx((k + 1) * 1e-3)
        assert fast.get_reals(*few[::-1]) == [every[n] for n in few[::-1]], k
        assert fast.get("F_t") == every["F_t"], k
    fast.fmu.setDebugLogging(True, ["logCalls"])
    fast.step(1e-3)
    fast.log.clear()
    for _ in range(3):
        fast.get_reals(*few)
    assert fast.log.text().count("fmi2GetReal") == 3, fast.log.text()
