"""The hip-pressure study of issue 10 item 7 (mike_ros.studies.hip_study): its rows are pure functions of
the gait found, computed through the one step-down bisection; the engine gives the same rows in-process and
on a LocalCluster; the tool is a thin shell over the module; the verdicts follow from the rows."""

import json
import os
import subprocess

import pytest

from conftest import PYTHON, REPO
from mike_ros.studies import engine, hip_study as hs

SMALL = dict(h_hi=0.004, h_tol=0.0005, launch_grid=(2, 1))  # a coarse bisection, two launches


@pytest.fixture(scope="module")
def gaits(params):
    return hs.gait_chain(params, (0.55, 0.45), "fixed", 0.55)


def test_rows_use_the_one_bisection_and_are_pure(params, gaits, tmp_path):
    from mike_ros.analysis import mike_gait as mg

    g = gaits[0]
    assert g["gait"] and g["knee_pressure_mpa"] == 0.55
    a = hs.row_rest(params, g, **SMALL)
    assert a == hs.row_rest(params, g, **SMALL)
    lim = mg.step_down_limit(params, 0.55, x_fp=g["x"], h_hi=SMALL["h_hi"], tol=SMALL["h_tol"], knee_pressure_mpa=0.55)
    assert a["max_step_down_mm"] == 1e3 * lim["max_step_down_m"] == 1e3 * mg.max_step_down(
        params, 0.55, x_fp=g["x"], h_hi=SMALL["h_hi"], tol=SMALL["h_tol"], knee_pressure_mpa=0.55)
    if lim["first_fall_m"] is not None:
        r = mg.step_down_outcome(params, 0.55, lim["first_fall_m"], g["x"], knee_pressure_mpa=0.55)
        assert not r["survives"] and a["step_down_failure"]["mode"] == r["fall"]["mode"]
    assert 0.0 <= a["launch_fraction"] <= 1.0 and a["ledger_j"]["balance"] == pytest.approx(0.0, abs=1e-6)


def test_engine_rows_equal_in_process_and_on_a_local_cluster(params, gaits, tmp_path):
    st = hs.make_study(params, gaits, **SMALL)
    a = engine.run_study(st, str(tmp_path / "a"), executor="inprocess", quiet=True)
    b = engine.run_study(hs.make_study(params, gaits, **SMALL), str(tmp_path / "b"), executor="local", workers=2,
                         quiet=True)
    assert b.executor.startswith("local") and engine.tables_identical(a.table, b.table)
    rows = [json.loads(j) for j in a.table.column("row_json").to_pylist()]
    assert rows[0] == hs.row_rest(params, gaits[0], **SMALL)


def test_the_tool_is_a_thin_shell_over_the_module(params, tmp_path):
    argv = [PYTHON, os.path.join(REPO, "tools", "mike_hip_study.py"), "--pressures", "0.55", "--knee", "fixed",
            "--h-hi", str(SMALL["h_hi"]), "--h-tol", str(SMALL["h_tol"]), "--launch-grid", "2", "1",
            "--executor", "inprocess", "--quiet", "--out", str(tmp_path / "tool")]
    p = subprocess.run(argv, capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=REPO), timeout=900)
    assert p.returncode == 0, p.stderr[-2000:]
    out = json.loads(p.stdout)
    ref = hs.run(params, (0.55,), ("fixed",), 0.55, out_dir=str(tmp_path / "mod"), executor="inprocess", quiet=True,
                 **SMALL)
    assert out["rows"] == ref["rows"] and out["verdicts"] == hs.verdicts(ref["rows"])


def test_verdicts_follow_from_the_rows():
    def row(p, gait, sd=None, mode="knee collapse"):
        r = {"knee_study": "fixed", "hip_pressure_mpa": p, "knee_pressure_mpa": 0.55, "gait": gait}
        if gait:
            r.update(max_step_down_mm=sd, first_failing_step_down_mm=sd + 0.05, step_down_failure={"mode": mode})
        else:
            r["level_floor_failure"] = {"mode": "scuff"}
        return r

    rows = [row(0.55, True, 1.5), row(0.45, True, 1.2), row(0.35, True, 1.0, "forward"), row(0.25, False)]
    v = hs.verdicts(rows, 0.35)["fixed"]
    assert v["lowest_stable_mpa"] == 0.35 and v["highest_unstable_below_mpa"] == 0.25
    assert v["paper_threshold_relation"] == "inside the study's limit interval"
    assert v["step_down_grows_with_hip_pressure"] and v["step_down_failure_modes"] == "forward, knee collapse"
    assert "0.25 MPa: no gait, scuff on the level floor" in v["what_fails"]
    assert hs.verdicts(rows, 0.45)["fixed"]["paper_threshold_relation"].startswith("above")
    assert hs.verdicts(rows, 0.20)["fixed"]["paper_threshold_relation"].startswith("below")
    rows[1]["max_step_down_mm"] = 2.0  # not monotone: the trend does not hold
    assert not hs.verdicts(rows, 0.35)["fixed"]["step_down_grows_with_hip_pressure"]
