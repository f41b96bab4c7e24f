"""ISO 2631-1 / DLC evaluation inside the FMU (issue 3), checked through fmpy against
independent truth: Table 3 of ISO 2631-1, statistics recomputed from the sampled signals, and
the frequency-domain theory of the linear quarter car."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

import linear_theory as theory
from conftest import REFERENCE, last, rel


def table3():
    with open(REFERENCE / "iso2631-1_wk_table3.csv") as f:
        rows = list(csv.reader(line for line in f if not line.startswith("#")))
    return [(float(a), float(b) / 1000) for a, b in rows[1:]]


def test_independent_wk_formula_reproduces_table3():
    # Guards the theory used below: the Annex A filter at the nominal centres, within 1 %.
    for f, w in table3():
        assert rel(abs(theory.wk(f)), w) < 0.01, f


@pytest.mark.parametrize("f", [f for f, _ in table3()])
def test_wk_response_through_the_fmu_matches_table3(slave, f):
    """A sinusoidal external road at f; the FMU's a_w over its a_s at f (least-squares sine fit
    over whole periods) is the gain of its Wk filter, compared with Table 3 within 1 % at every
    centre 0.1-400 Hz. The communication step (the road is held over it) is at most 1 ms and
    f h <= 0.01, well inside the sample-rate limit f h <= 0.1 of the internal substeps."""
    w_table = dict(table3())[f]
    h = min(1e-3, 0.01 / f)
    s = slave().start(stop_time=None, roadSource=2, airSpring=2, evaluationStart=0.0, maxSolverStep=h)
    n_settle = int(round(max(2.0, 4 / f) / h))
    n_measure = int(round(10 / f / h))
    omega = 2 * np.pi * f
    vr_q, vr_dq = s.vars["q_in"].valueReference, s.vars["dq_in"].valueReference
    vr_out = [s.vars["a_s"].valueReference, s.vars["a_w"].valueReference]
    acc = np.zeros((n_measure, 2))
    t = 0.0
    for k in range(n_settle + n_measure):
        tm = t + h / 2  # the held value represents the step's midpoint
        s.fmu.setReal([vr_q, vr_dq], [1e-3 * np.sin(omega * tm), 1e-3 * omega * np.cos(omega * tm)])
        s.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        t += h
        if k >= n_settle:
            acc[k - n_settle] = s.fmu.getReal(vr_out)
    times = (np.arange(n_measure) + n_settle + 1) * h
    basis = np.column_stack([np.sin(omega * times), np.cos(omega * times), np.ones(n_measure)])
    fit = np.linalg.lstsq(basis, acc, rcond=None)[0]
    gain = np.hypot(*fit[:2, 1]) / np.hypot(*fit[:2, 0])
    assert rel(gain, w_table) < 0.01


def test_a_configuration_beyond_the_sample_rate_limit_is_refused(slave):
    s = slave()
    s.set(v=30.0, n_max=4.0)  # excites up to 120 Hz, beyond f h <= 0.1 at 1 ms
    s.fmu.setupExperiment(startTime=0.0, stopTime=10.0)
    s.fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        s.fmu.exitInitializationMode()
    assert "sample-rate limit" in s.log.text() and "120.0 Hz" in s.log.text()
    with pytest.raises(FMICallException):
        s.set(maxSolverStep=2e-3)  # beyond the declared maximum
    assert "allowed [0.0000001, 0.001]" in s.log.text()


@pytest.fixture(scope="module")
def sampled(simulate):
    """A class C run sampled at every internal step (1 ms), with the FMU's own statistics."""
    r = simulate(
        stop_time=40.0,
        output_interval=1e-3,
        roadClass=3,
        v=25.0,
        evaluationStart=5.0,
        outputs=[
            "a_w",
            "F_t",
            "z_susp",
            "contact",
            "a_wb",
            "DLC",
            "F_t_rms",
            "VDV",
            "MTVV",
            "crestFactor",
            "z_susp_rms",
            "liftOffFraction",
            "comfortLevel",
            "evaluationTime",
            "F_s",
        ],
    )
    return r


def window(r, start=5.0):
    sel = r["time"] >= start - 1e-9
    return {name: r[name][sel] for name in r.dtype.names}


def trapezoid_mean(y, t):
    return np.trapezoid(y, t) / (t[-1] - t[0])


def test_statistics_match_the_sampled_signals(sampled):
    w = window(sampled)
    t = w["time"]
    assert rel(last(sampled, "evaluationTime"), t[-1] - t[0]) < 1e-9
    a_wb = np.sqrt(trapezoid_mean(w["a_w"] ** 2, t))
    assert rel(last(sampled, "a_wb"), a_wb) < 2e-3
    f_t_rms = np.sqrt(trapezoid_mean(w["F_t"] ** 2, t))
    assert rel(last(sampled, "F_t_rms"), f_t_rms) < 2e-3
    assert rel(last(sampled, "DLC"), f_t_rms / last(sampled, "F_s")) < 2e-3
    assert rel(last(sampled, "z_susp_rms"), np.sqrt(trapezoid_mean(w["z_susp"] ** 2, t))) < 2e-3
    vdv = np.trapezoid(w["a_w"] ** 4, t) ** 0.25  # ISO 2631-1 eq. 5
    assert rel(last(sampled, "VDV"), vdv) < 2e-3
    assert rel(last(sampled, "crestFactor"), np.max(np.abs(w["a_w"])) / a_wb) < 2e-3
    # MTVV: maximum of the 1 s running r.m.s. (ISO 2631-1 eq. 4, linear integration).
    e = np.concatenate([[0.0], np.cumsum((w["a_w"][1:] ** 2 + w["a_w"][:-1] ** 2) / 2 * np.diff(t))])
    per_10ms = e[::10]
    running = np.sqrt((per_10ms[100:] - per_10ms[:-100]) / 1.0)
    assert rel(last(sampled, "MTVV"), running.max()) < 5e-3
    level = int(last(sampled, "comfortLevel"))
    assert level == 1 + sum(last(sampled, "a_wb") >= b for b in [0.315, 0.63, 1.0, 1.6, 2.5])


def test_statistics_are_zero_before_the_window(sampled):
    before = sampled["time"] < 5.0 - 1e-9
    for name in ["a_wb", "DLC", "VDV", "MTVV", "evaluationTime", "liftOffFraction"]:
        assert np.all(sampled[name][before] == 0.0), name


def test_the_start_does_not_kick(simulate):
    r = simulate(stop_time=0.01, output_interval=0.001, outputs=["z_s", "z_u", "vz_s", "vz_u", "q", "a_s"])
    assert r["z_s"][0] == r["q"][0] == r["z_u"][0] != 0.0
    assert r["vz_s"][0] == r["vz_u"][0] == r["a_s"][0] == 0.0


def test_lift_off_is_counted_and_the_tyre_never_pulls(simulate):
    r = simulate(
        stop_time=30.0,
        output_interval=1e-3,
        roadClass=5,
        v=25.0,
        evaluationStart=2.0,
        outputs=["F_t", "contact", "liftOffFraction", "F_s", "time"],
    )
    total = r["F_t"] + last(r, "F_s")
    assert total.min() >= -1e-6
    sel = r["time"] >= 2.0
    off = 1.0 - np.mean(r["contact"][sel])
    assert 0.0 < last(r, "liftOffFraction") < 1.0
    assert abs(last(r, "liftOffFraction") - off) < 0.01
    smooth = simulate(stop_time=30.0, output_interval=30.0, roadClass=1, outputs=["liftOffFraction"])
    assert last(smooth, "liftOffFraction") == 0.0


# --- the cross-check against the linear theory -------------------------------------------------

CASES = [("A", 20.0), ("B", 20.0), ("C", 20.0)] + [("B", v) for v in (5.0, 10.0, 15.0, 25.0, 30.0)]


@pytest.mark.parametrize("road_class,v", CASES)
def test_linear_model_matches_frequency_domain_theory(simulate, start, road_class, v):
    stop = 400.0
    values = {"a_wb": [], "DLC": [], "z_susp_rms": []}
    for seed in (1, 2, 3):
        r = simulate(
            stop_time=stop,
            output_interval=stop,
            airSpring=2,
            roadClass="ABCDEFGH".index(road_class) + 1,
            v=v,
            roadSeed=seed,
            outputs=list(values),
        )
        for name in values:
            values[name].append(last(r, name))
    expected = theory.responses(start, v=v, road_class=road_class)
    for name, got in values.items():
        assert rel(np.mean(got), expected[name]) < 0.03, (name, np.mean(got), expected[name])


def test_linear_model_scales_with_the_square_root_of_gd(simulate):
    runs = [
        simulate(
            stop_time=60.0,
            output_interval=60.0,
            airSpring=2,
            tyreLiftOff=False,
            roadClass=c,
            outputs=["a_wb", "DLC", "z_susp_rms"],
        )
        for c in (2, 3, 4)
    ]
    for name in ["a_wb", "DLC", "z_susp_rms"]:
        assert rel(last(runs[1], name), 2 * last(runs[0], name)) < 1e-9
        assert rel(last(runs[2], name), 2 * last(runs[1], name)) < 1e-9


def test_evaluation_off_leaves_the_motion_unchanged(simulate):
    names = ["z_s", "z_u", "a_s", "F_t", "a_w", "a_wb", "DLC", "VDV"]
    on = simulate(stop_time=20.0, output_interval=0.5, outputs=names)
    off = simulate(stop_time=20.0, output_interval=0.5, outputs=names, evaluation=False)
    for name in ["z_s", "z_u", "a_s", "F_t"]:
        assert np.array_equal(on[name], off[name]), name
    for name in ["a_w", "a_wb", "DLC", "VDV"]:
        assert np.all(off[name] == 0.0) and np.any(on[name] != 0.0), name
