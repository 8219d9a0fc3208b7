"""Mike CLI and input validation (issue 4): JSON keys, one-line errors naming the parameter."""

import copy
import json

import pytest

from mike_ros.errors import UserError


def run_cli(capsys, *argv):
    from mike_ros.cli import main

    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_fixed_point_json(capsys):
    from mike_ros.commands.mike_commands import fixed_point_main

    rc = fixed_point_main(["--model", "mike", "--pressure", "0.55", "--json"], prog="mike-ros fixed-point")
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    for key in ("theta", "theta_dot", "step_time", "eigenvalues", "stable", "section", "step_length", "speed",
                "co2_g_per_s"):
        assert key in out
    assert out["section"][:3] == ["theta", "theta_dot", "swing_rate"]
    assert len(out["section"]) == len(out["section_state"]) == len(out["eigenvalues"])
    assert set(out["eigenvalues"][0]) == {"re", "im"}
    assert out["stable"] is True


def test_fixed_point_near_the_buckling_threshold(capsys, tmp_path):
    """With a buckle ending the walk (an overlay of the default config: knee.stance_knee_yields false):
    just above the threshold (0.158 MPa with the McKibben muscles and valve flows; 0.152 with the linear
    springs and the 50 ms lag) the gait is found (by continuation where the default guess's first step
    buckles); just below it the answer is one line naming the buckled knee."""
    cfg = tmp_path / "locked_knee.yaml"
    cfg.write_text("extends: mike.yaml\nknee:\n  stance_knee_yields: false\n")
    rc, out, err = run_cli(capsys, "fixed-point", "--model", "mike", "--pressure", "0.17", "--json",
                           "--config", str(cfg))
    assert rc == 0, err
    d = json.loads(out)
    assert d["stable"] and d["converged"] and 0.06 < d["theta"] < 0.09
    rc, out, err = run_cli(capsys, "fixed-point", "--model", "mike", "--pressure", "0.14", "--config", str(cfg))
    assert rc == 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "stance knee buckled" in lines[0] and "0.14" in lines[0]


def test_fixed_point_two_regulators(capsys):
    """Hip 0.35 / knee 0.55 MPa: the section's hip group sits at the hip regulator, both knee groups at the
    knee regulator; the stiffness read-outs follow the hip pressure."""
    from mike_ros.models.mike import load_params
    from mike_ros.models.pneumatics import hip_stiffness

    rc, out, err = run_cli(capsys, "fixed-point", "--model", "mike", "--hip-pressure", "0.35", "--knee-pressure",
                           "0.55", "--json")
    assert rc == 0, err
    d = json.loads(out)
    assert (d["hip_pressure_mpa"], d["knee_pressure_mpa"]) == (0.35, 0.55) and d["stable"]
    x = d["section_state"]
    assert abs(x[4] - 0.35e6) < 1e3 and abs(x[5] - 0.55e6) < 1e3 and abs(x[6] - 0.55e6) < 1e3
    assert abs(d["hip_stiffness_at_setpoint"] - hip_stiffness(load_params(), 0.35e6)) < 1e-12
    assert 0.0 < d["hip_angle_at_heel_strike"] < d["hip_setpoint"]


def test_walk_json_and_plot(capsys, tmp_path):
    png = tmp_path / "walk.png"
    rc, out, err = run_cli(capsys, "walk", "--model", "mike", "--pressure", "0.55", "--steps", "4", "--json",
                           "--plot", str(png))
    assert rc == 0, err
    d = json.loads(out)
    assert d["steps_taken"] == 4 and not d["fell"]
    assert png.stat().st_size > 1000
    assert d["co2_g_per_s"] > 0


@pytest.mark.parametrize("argv, word", [
    (["walk", "--pressure", "0.7"], "--pressure"),
    (["walk", "--pressure", "0.05"], "--pressure"),
    (["walk", "--pressure", "nan"], "--pressure"),
    (["walk", "--knee-pressure", "0.7"], "--knee-pressure"),
    (["fixed-point", "--model", "mike", "--hip-pressure", "0.05"], "--hip-pressure"),
    (["walk", "--step-down", "0.7@1.0"], "step-down"),
    (["walk", "--step-down=-0.01@1.0"], "step-down"),
    (["walk", "--steps", "0"], "--steps"),
    (["walk", "--theta", "-0.1"], "--theta"),
    (["fixed-point", "--model", "mike", "--pressure", "0.61"], "--pressure"),
])
def test_bad_input_is_one_line(capsys, argv, word):
    rc, out, err = run_cli(capsys, *argv)
    assert rc == 2
    lines = [l for l in err.splitlines() if l.strip()]
    assert len(lines) == 1 and word in lines[0] and "Traceback" not in err


def test_config_validation_names_the_key():
    from mike_ros.config import load_yaml
    from mike_ros.models.mike import params_from_config

    cfg = load_yaml("mike.yaml")
    params_from_config(cfg)  # the shipped file is valid
    bad = copy.deepcopy(cfg)
    bad["geometry"]["foot_radius_frac"] = 0.9  # foot radius longer than the shank: impossible geometry
    with pytest.raises(UserError, match="R"):
        params_from_config(bad)
    bad = copy.deepcopy(cfg)
    del bad["hip"]["setpoint_rad"]
    with pytest.raises(UserError, match="hip.setpoint_rad"):
        params_from_config(bad)
    bad = copy.deepcopy(cfg)
    bad["mass"]["total_kg"] = "heavy"
    with pytest.raises(UserError, match="mass.total_kg"):
        params_from_config(bad)
    bad = copy.deepcopy(cfg)
    bad["geometry"]["leg_length_m"] = 2.0
    with pytest.raises(UserError, match="leg_length_m"):
        params_from_config(bad)


def test_paper_figures_in_config():
    from mike_ros.config import load_yaml
    from mike_ros.models.mike import load_params

    cfg = load_yaml("mike.yaml")
    assert cfg["mass"]["total_kg"] == 7.0
    assert (cfg["geometry"]["height_m"], cfg["geometry"]["width_m"]) == (0.7, 0.4)
    assert cfg["hip"]["stiffness_at_max_nm_per_rad"] == 5.0 and cfg["hip"]["max_pressure_mpa"] == 0.6
    assert cfg["knee"]["release_s"] == 0.4
    assert (cfg["pneumatics"]["regulator_min_mpa"], cfg["pneumatics"]["regulator_max_mpa"]) == (0.1, 0.6)
    p = load_params()
    assert abs(p.total_mass - 7.0) < 1e-12
    from mike_ros.models.pneumatics import hip_stiffness

    assert abs(hip_stiffness(p, 0.6e6) - 5.0) < 1e-12  # the hip geometry is calibrated to it
    I, rhs, holds = p.eq12()  # eq. (12): the swing leg decelerates the stance leg
    assert holds
