"""The paper's study from Python (issue 6): the qcar package, its commands, the Dask sweep
(LocalCluster of 2 workers), failures, reruns, and the design exploration."""

from __future__ import annotations

import pandas as pd
import pytest

from conftest import rel
from qcar import ParameterError


@pytest.fixture(scope="module")
def car(fmu_path):
    from qcar import QuarterCar

    with QuarterCar(fmu_path) as c:
        yield c


def test_run_returns_a_table_and_names_are_checked(car):
    r = car.run(stop_time=2.0, output_interval=0.5, outputs=["a_s", "q"], roadClass="C", airSpring="Linear")
    assert list(r.dtype.names) == ["time", "a_s", "q"] and len(r) == 5
    with pytest.raises(ParameterError, match="no_such_parameter is not a parameter"):
        car.run(stop_time=1.0, no_such_parameter=1.0)


def test_figures_4_and_5_and_the_increases(car, tmp_path):
    from qcar import study

    classes = study.fig4(car, tmp_path, seeds=(1, 2), stop_time=60.0)
    speeds = study.fig5(car, tmp_path, seeds=(1, 2), stop_time=60.0)
    for name in ["fig4_road_classes.csv", "fig4_road_classes.png", "fig5_speeds.csv", "fig5_speeds.png"]:
        assert (tmp_path / name).stat().st_size > 0
    assert list(classes.index) == list("ABCDE") and (classes["seeds"] == 2).all()
    assert (classes["a_wb_std"] > 0).all()  # the road's chance is visible
    inc = study.increases(classes, speeds).set_index(["quantity", "step"])
    # Each ISO 8608 class doubles the road's r.m.s.; a nearly linear car doubles its responses.
    assert abs(inc.loc[("a_wb", "class A -> B"), "ours_%"] - 100.0) < 3.0
    assert 0 < inc.loc[("DLC", "15 -> 20 m/s"), "ours_%"] < 30


def test_sweep_on_a_local_cluster_with_failures_and_reruns(fmu_path, tmp_path, car):
    from qcar.sweep import load_table, sweep

    table = tmp_path / "sweep.csv"
    grid = {"v": [10.0, 40.0], "roadSeed": [1, 2]}  # 40 m/s breaks the sample-rate limit
    first = sweep(fmu_path, grid, table, workers=2, stop_time=20.0, progress=False)
    assert first["total"] == 4 and first["ran"] == 4 and len(first["failed"]) == 2
    # The FMU's own reason is in the table, not only fmpy's status code.
    assert all(f["v"] == 40.0 and "sample" in f["error"] and "status 3" in f["error"] for f in first["failed"])
    rows = load_table(table)
    assert len(rows) == 4 and set(rows["status"]) == {"ok", "failed"}
    ok = rows[rows["status"] == "ok"].set_index("roadSeed")
    direct = car.summary(stop_time=20.0, v=10.0, roadSeed=2)
    assert ok.loc[2, "a_wb"] == pytest.approx(direct["a_wb"], rel=1e-12)
    # Rerun: the cases done are skipped, the failed ones tried again.
    second = sweep(fmu_path, grid, table, workers=2, stop_time=20.0, progress=False)
    assert second["skipped"] == 2 and second["ran"] == 2
    # A larger grid runs only what is new.
    third = sweep(fmu_path, {"v": [10.0, 20.0], "roadSeed": [1, 2]}, table, workers=2, stop_time=20.0, progress=False)
    assert third["skipped"] == 2 and third["ran"] == 2 and not third["failed"]


def test_design_exploration(fmu_path, tmp_path):
    from qcar.design import explore

    r = explore(
        fmu_path,
        tmp_path,
        V_0=[0.02, 0.05, 0.1],
        c=[1e4, 2.5e4],
        dlc_max=0.15,
        travel_max=0.01,
        workers=2,
        stop_time=40.0,
        progress=False,
    )
    assert (tmp_path / "design_pareto.png").stat().st_size > 0
    assert r["best"] is not None and r["feasible"] >= 1
    front = r["front"]
    # On the Pareto front, a lower a_wb costs a higher DLC.
    assert list(front["DLC"]) == sorted(front["DLC"], reverse=True)
    # Softer (larger volume) springs ride better here.
    grid = pd.read_csv(tmp_path / "design_grid.csv")
    at_c = grid[grid["c"] == 2.5e4].sort_values("V_0")
    assert at_c["a_wb"].is_monotonic_decreasing


def test_cli_fig3(fmu_path, tmp_path, capsys):
    from qcar.cli import main

    assert main(["--fmu", str(fmu_path), "fig3", "--out", str(tmp_path), "--stop-time", "30"]) == 0
    text = capsys.readouterr().out
    assert "a_wb" in text and "comfort level" in text
    assert (tmp_path / "fig3_time_history.png").stat().st_size > 0


def test_cli_two_axle(fmu_path, tmp_path, capsys):
    from qcar.cli import main

    assert main(["--fmu", str(fmu_path), "two-axle", "--stop-time", "12", "--out", str(tmp_path)]) == 0
    assert "rear" in capsys.readouterr().out and (tmp_path / "two_axle.png").exists()


def test_seed_spread_of_the_reference_case_covers_the_theory(car, start):
    import linear_theory

    values = [car.summary(stop_time=200.0, roadSeed=s)["a_wb"] for s in (1, 2, 3, 4)]
    theory = linear_theory.responses(start)["a_wb"]
    assert rel(sum(values) / len(values), theory) < 0.03


def test_cli_convergence(fmu_path, tmp_path, capsys):
    from qcar.cli import main

    assert main(["--fmu", str(fmu_path), "convergence", "--stop-time", "12", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "maxSolverStep" in text and "communication step" in text
    assert (tmp_path / "convergence.png").stat().st_size > 0
