"""Does the swing knee bend? The knee extensors' vent time constant (mike_ros.analysis.knee_venting) checked
against the model's own orifice-flow integration, and the config overlay of the fast-vent scenario."""

import math

import pytest

from mike_ros.analysis import knee_venting as kv
from mike_ros.analysis import mike_gait as mg
from mike_ros.config import load_yaml
from mike_ros.errors import UserError
from mike_ros.models import mckibben
from mike_ros.models.mike import MPA, load_params


@pytest.fixture(scope="module")
def default_gait():
    p = load_params()
    return p, mg.fixed_point(p, 0.55)


def test_vent_follows_the_closed_form_exponential(default_gait):
    """While the flow is choked (p_abs > p_atm / r_cr) and the straight knee keeps its volume, the vented
    group's absolute pressure decays as exp(-t / tau_v): the integrated flow model must agree."""
    p, fp = default_gait
    tau = kv.knee_vent_time_constant(p)
    flex, p150 = kv.swing_knee_flexion(p, fp["x"], 0.55)
    assert flex < 0.01  # the knee stays straight: the volume is the straight knee's
    p0_abs = fp["pressures_pa"][2] + p.p_atm  # swing extensor at the heel strike (section order)
    predicted = (p0_abs * math.exp(-0.15 / tau) - p.p_atm) / MPA
    r_cr = mckibben.orifice_constants(p.gas_R * p.gas_T, p.gas_gamma)[0]
    assert predicted * MPA + p.p_atm > p.p_atm / r_cr  # still choked at 150 ms
    assert p150 == pytest.approx(predicted, rel=0.02)


def test_the_swing_knee_bends_only_when_the_vent_is_fast(default_gait):
    """The finding of issue 10: central estimates (tau_v ~ 257 ms) leave the swing knee straight; the
    fast end of the gas-side ranges (config/mike_fast_vent.yaml, tau_v ~ 42 ms) lets it bend."""
    p, fp = default_gait
    fast = load_params("mike_fast_vent.yaml")
    assert kv.knee_vent_time_constant(fast) < 0.25 * kv.knee_vent_time_constant(p)
    fpf = mg.fixed_point(fast, 0.55)
    flex, p150 = kv.swing_knee_flexion(fast, fpf["x"], 0.55)
    assert flex > 0.1 and p150 < 0.01
    assert kv.swing_knee_flexion(p, fp["x"], 0.55)[0] < 0.01
    assert fpf["co2_g_per_s"] < fp["co2_g_per_s"]  # less gas per step


def test_overlay_sets_values_keeps_ranges_and_refuses_unknown_keys(tmp_path):
    base = load_yaml("mike.yaml")
    over = load_yaml("mike_fast_vent.yaml")
    assert over["pneumatics"]["valve_orifice_diameter_mm"]["value"] == 2.5
    assert over["pneumatics"]["valve_orifice_diameter_mm"]["range"] == base["pneumatics"]["valve_orifice_diameter_mm"]["range"]
    assert over["mass"] == base["mass"] and "extends" not in over
    bad = tmp_path / "bad.yaml"
    bad.write_text("extends: mike.yaml\npneumatics:\n  valve_orifice_diameter: 2.0\n")
    with pytest.raises(UserError, match="pneumatics.valve_orifice_diameter' is not in the file it extends"):
        load_yaml(str(bad))
    loop = tmp_path / "loop.yaml"
    loop.write_text("extends: loop.yaml\n")
    with pytest.raises(UserError, match="deeper than 8"):
        load_yaml(str(loop))
