"""Issue 10 item 4: the knee-hinge and arc-foot-centre offsets (config ``geometry.knee_axis_offset_m`` and
``geometry.foot_centre_offset_m``; derivation ``tools/derive_mike_eom.py``, generated ``mike_eom_generated``).

The energy and impact-momentum invariants with nonzero offsets are the parametrised tests of
``test_mike_mechanics.py`` and ``test_mike_yielding_knee.py``; this file checks the geometry itself, the
bit-for-bit zero-offset limit, the embedding used by the impacts, and the stance knee's holding moment."""

import math
from dataclasses import replace

import numpy as np
import pytest

from mike_ros.errors import UserError
from mike_ros.models import mike_core as core
from mike_ros.models.mike import InitialCondition, MikeModel, est_ranges, params_from_config
from mike_ros.models.mike_eom_generated import float_feet, float_kinematics, stance4_energy, stance4_points, \
    stance_energy, stance_points

# Heel strikes (t, theta, theta_dot, swing_rate, contact x) of the 10-step walk at 0.55 MPa from the config's hand
# launch, recorded on main at 6df1def (before the offsets existed) with
#   PYTHONPATH=. .venv/bin/python -c "from mike_ros.analysis.mike_gait import walk; \
#       from mike_ros.models.mike import load_params; r = walk(load_params(), 0.55, n_steps=10); \
#       print([(s['t'], s['theta'], s['theta_dot'], s['swing_rate'], s['x']) for s in r['steps']])"
# With both offsets 0 the branch's result was byte-for-byte the same (cmp of the printed JSON, 2026-12-15).
REF_MAIN_10_STEPS = [
    (0.6841177018190405, 0.12372997099289537, -0.6266775307644381, -0.5892920891245451, 0.1573255293421587),
    (1.2718803205456592, 0.12188319290590557, -0.6051392279740659, -0.576810515634657, 0.3035174873356812),
    (1.8907138809716977, 0.12343170752145677, -0.5976314472469507, -0.5665742683620139, 0.4511490589674935),
    (2.5405842704759665, 0.12325188707067165, -0.5882093669261572, -0.5558403872482415, 0.5987735577119453),
    (3.210778946582488, 0.12232565105991025, -0.5789714999742132, -0.5465909920272368, 0.7453828378937699),
    (3.894332788267037, 0.12144041277832943, -0.5716946854296486, -0.5395958897708512, 0.8909312169314779),
    (4.587178018642656, 0.12071225471988223, -0.5662335864629401, -0.5344315728818038, 1.0355920741517926),
    (5.286501719834435, 0.12015432390964333, -0.5622536747888914, -0.5307038646331707, 1.1795668667614136),
    (5.990341798860658, 0.11974259860680135, -0.5594041169389635, -0.5280506816108766, 1.3230328843432895),
    (6.6973252657004645, 0.11944555444889964, -0.5573871778959333, -0.5261799104009556, 1.4661307240720747),
]

OFFSETS = (0.008, 0.015)  # (knee_axis_offset, foot_centre_offset) [m]: both nonzero, inside the config ranges


def _walk10(params):
    from mike_ros.analysis.mike_gait import walk

    r = walk(params, 0.55, n_steps=10)
    return r, np.array([(s["t"], s["theta"], s["theta_dot"], s["swing_rate"], s["x"]) for s in r["steps"]])


# Host-independent tolerances (t [s], theta [rad], theta_dot, swing_rate [rad/s], x [m]). The walk was bit for
# bit the same where it was recorded, but another CPU rounds some last bit differently, and the adaptive
# integrator turns that into a different step sequence (test_mike_speed_regression's docstring). Measured on
# an AVX-512 host, launches nudged by -3..3 ulp spread this walk by at most 5.1e-8 s, 4.1e-9 rad, 8.3e-9 rad/s,
# 4.5e-9 rad/s and 6.6e-9 m; the tolerances are about 20 times that.
WALK10_TOL = np.array([1e-6, 1e-7, 2e-7, 1e-7, 1e-7])


def test_zero_offsets_reproduce_the_collinear_model(params):
    """Bit for bit where recorded; elsewhere within the last-bit spread (WALK10_TOL). A 0.1 mm knee offset
    moves the walk by more (next test)."""
    assert params.knee_axis_offset == 0.0 and params.foot_centre_offset == 0.0
    r, got = _walk10(params)
    assert not r["fell"] and got.shape == (10, 5)
    d = np.abs(got - np.array(REF_MAIN_10_STEPS))
    assert np.all(d <= WALK10_TOL), d.max(axis=0)


def test_a_tiny_offset_moves_the_walk(params):
    """The reference test can fail: a 0.1 mm knee offset moves the heel strikes by more than its tolerance
    (3.3e-6 s, measured), and a 1 mm offset by about ten times that (2.8e-5 s): the offset terms are live and
    continuous at zero. Compared with the zero-offset walk on this machine."""
    _r, zero = _walk10(params)
    d = [np.max(np.abs(_walk10(replace(params, knee_axis_offset=off))[1] - zero)[:, 0]) for off in (1e-4, 1e-3)]
    assert WALK10_TOL[0] < d[0] < 1e-4 and 5 < d[1] / d[0] < 20, d


def _pair(params):
    return replace(params, knee_axis_offset=OFFSETS[0], foot_centre_offset=OFFSETS[1])


def _e(q):
    return np.array([math.sin(q), -math.cos(q)])


def _n(q):
    return np.array([math.cos(q), math.sin(q)])


def _signed_distance(point, a, b):
    """Signed distance [m] of ``point`` from the line a -> b, positive to the left of the direction (= forward
    for a line pointing down the leg)."""
    d = (b - a) / np.linalg.norm(b - a)
    r = point - a
    return d[0] * r[1] - d[1] * r[0]


def test_offset_geometry_of_the_generated_points(params):
    """A straight swing leg: the knee hinge is knee_axis_offset forward of the hip -> arc-centre line, the arc
    centre foot_centre_offset forward of the shank's axis; a flexed knee keeps the hinge and the shank rigid."""
    p = _pair(params)
    P = p.P()
    for q2, q3 in ((-0.2, -0.2), (0.1, 0.1), (0.3, -0.4)):
        pts = stance_points(np.array([0.15, q2, q3]), 0.0, 0.0, P)
        H, K2, C2 = pts[0:2], pts[2:4], pts[4:6]
        # the thigh: hip -> hinge is l_t along the thigh axis and d_k forward of it
        assert np.allclose(K2 - H, p.l_t * _e(q2) + p.knee_hinge_offset * _n(q2), atol=1e-14)
        # the shank: its axis passes d_k behind the hinge; the arc centre is l_s - R down it and d_f forward
        S2 = K2 - p.knee_hinge_offset * _n(q3)
        assert np.allclose(C2 - S2, (p.l_s - p.R) * _e(q3) + p.foot_centre_offset * _n(q3), atol=1e-14)
        if q2 == q3:
            assert _signed_distance(K2, H, C2) == pytest.approx(p.knee_axis_offset, abs=1e-14)
    # the stance leg (3-DOF: straight) and the 4-DOF stance agree, and its hinge sits at the same offset
    q3d, u3d = np.array([0.12, -0.2, -0.5]), np.array([-0.7, 1.1, 2.0])
    q4, u4 = np.array([0.12, 0.12, -0.2, -0.5]), np.array([-0.7, -0.7, 1.1, 2.0])
    assert np.allclose(stance4_points(q4, 0.3, 0.01, P)[:8], stance_points(q3d, 0.3, 0.01, P), atol=1e-14)
    assert np.allclose(stance4_energy(q4, u4, 0.3, 0.01, P), stance_energy(q3d, u3d, 0.3, 0.01, P), atol=1e-13)
    p4 = stance4_points(q4, 0.3, 0.01, P)
    assert _signed_distance(p4[8:10], p4[0:2], p4[6:8]) == pytest.approx(p.knee_axis_offset, abs=1e-14)


def test_both_soles_on_the_floor_at_the_start(params):
    """InitialCondition(swing=None) puts the swing arc centre at the stance one's height also with a
    foot-centre offset (the arc-centre lines, not the leg axes, are symmetric)."""
    m = MikeModel(_pair(params), pressure_mpa=0.55)
    m.reset(InitialCondition(theta=0.2, theta_dot=-0.9, swing_rate=-0.9))
    pts = m.points()
    assert pts["swing_foot"][1] == pytest.approx(pts["stance_foot"][1], abs=1e-14)
    assert m.y[1] == pytest.approx(-0.2 - 2.0 * math.atan2(OFFSETS[1], params.leg_length - params.R), abs=1e-15)


@pytest.mark.parametrize("yielding", [False, True])
def test_embedding_matches_the_stance_kinematics(params, yielding):
    """The floating coordinates the impacts are solved in (MikeModel.embed, hip velocity written by hand)
    agree with the generated stance geometry: the feet are where stance_points puts them, the hip velocity
    is the time derivative of the generated hip position, and the stance foot rolls (centre velocity
    (-R omega_shank, 0))."""
    p = _pair(params)
    m = MikeModel(p, pressure_mpa=0.55)
    m.reset(InitialCondition(theta=0.15, theta_dot=-0.8, swing=-0.1, swing_rate=1.2, knee=0.3, knee_rate=0.7))
    if yielding:
        m._set_yielding(True)
        m.y[core.Y_PSI_ST], m.y[core.Y_DPSI_ST] = 0.05, 0.9
        m.y[0] += 0.05
    y = m.y.copy()
    pf, pd = m.embed(y)
    feet = float_feet(pf, m._P)
    pts = core.points(y, m._C, m._P)
    assert np.allclose(feet[0:2], pts[6:8], atol=1e-14)  # leg a = stance
    assert np.allclose(feet[2:4], pts[4:6], atol=1e-14)
    hq = 1e-6

    def hip_at(dt):
        z = y.copy()
        z[0:3] += dt * y[3:6]
        z[core.Y_PSI_ST] += dt * y[core.Y_DPSI_ST]
        return core.points(z, m._C, m._P)[0:2]

    v_fd = (hip_at(hq) - hip_at(-hq)) / (2 * hq)
    assert np.allclose(pd[0:2], v_fd, atol=1e-8)
    k = float_kinematics(pf, pd, m._P).reshape(5, 7)
    # the stance foot's centre velocity from the floating Jacobian: rolling without slip
    from mike_ros.models.mike_eom_generated import float_foot_jac

    vc = float_foot_jac(pf, m._P)[0:2] @ pd
    assert np.allclose(vc, [-p.R * pd[3], 0.0], atol=1e-12)
    assert np.all(np.isfinite(k))


def _static_demand(p):
    """Extending torque [N m] the straight stance knee must transmit, standing still on it upright
    (stance axis vertical) with the swing leg straight 0.2 rad behind."""
    m = MikeModel(p, pressure_mpa=0.55)
    m.reset(InitialCondition(theta=0.0, theta_dot=0.0, swing=-0.2, swing_rate=0.0))
    m.locked = True
    m.y[2], m.y[5] = m.y[1], m.y[4]
    return m.stance_knee_hold()


def test_knee_ahead_of_the_load_line_needs_more_extensor(params):
    """The mechanism of the knee offset: the load above the knee acts (at rest) along the line to the floor
    contact, so a hinge e ahead of that line carries a flexing moment ~ W_above e that the extensor must add,
    and a hinge behind it is pushed onto its stop. Measured: the demand grows by W_above per metre of offset
    (64.4 N: 7 kg less one shank pair), within 2 %."""
    w_above = (params.total_mass - params.m_s) * params.g
    e = 0.005
    d = {k: _static_demand(replace(params, knee_axis_offset=k))[0] for k in (-e, 0.0, e)}
    assert d[-e] < d[0.0] < d[e]
    slope = (d[e] - d[-e]) / (2 * e)
    assert slope == pytest.approx(w_above, rel=0.02)


def test_holding_margin_along_the_gait_follows_the_knee_offset(params):
    """Along three steps from the hand launch at 0.55 MPa, the smallest stance-knee holding margin (extensor
    supply - demand) is larger with the hinge 1 cm behind the load line than on it, and smaller 1 cm ahead."""
    from mike_ros.analysis.mike_gait import run_closed_loop, start_closed_loop

    def min_margin(p):
        m = MikeModel(p, pressure_mpa=0.55)
        L = p.launch
        ctl = start_closed_loop(m, InitialCondition(theta=L["theta_rad"], theta_dot=L["theta_dot_rad_s"],
                                                    swing_rate=L["swing_rate_rad_s"]))
        lo = math.inf
        while not m.fallen and m.steps < 3:
            run_closed_loop(m, ctl, n_steps=3 - m.steps, t_end=m.t + 0.005)
            if not m.yielding and not m.fallen:
                dem, sup = m.stance_knee_hold()
                lo = min(lo, sup - dem)
        assert not m.fallen, m.fall_reason
        return lo

    behind, on, ahead = (min_margin(replace(params, knee_axis_offset=k)) for k in (-0.01, 0.0, 0.01))
    assert behind > on > ahead
    assert 0.3 < behind - on < 1.0 and 0.3 < on - ahead < 1.0  # ~W_above x 1 cm = 0.64 N m


def test_offsets_are_in_the_config_with_ranges():
    from mike_ros.config import load_yaml
    from mike_ros.studies.uncertainty import config_ranges

    cfg = load_yaml("mike.yaml")
    r = est_ranges(cfg)
    for key in ("geometry.knee_axis_offset_m", "geometry.foot_centre_offset_m", "mass.thigh_fraction",
                "mass.shank_fraction", "geometry.leg_length_m", "geometry.thigh_length_frac",
                "geometry.thigh_com_frac", "geometry.thigh_gyration_frac", "geometry.shank_com_frac",
                "geometry.shank_gyration_frac", "geometry.foot_radius_frac", "launch.theta_rad",
                "launch.theta_dot_rad_s", "launch.swing_rate_rad_s"):
        v, lo, hi = r[key]
        assert lo <= v <= hi and lo < hi, key
    assert "mass.total_kg" not in r  # PAPER
    sampled = config_ranges(cfg)
    assert "geometry.knee_axis_offset_m" in sampled and "mass.thigh_fraction" in sampled
    assert not any(k.startswith("launch.") for k in sampled)  # a protocol's input, not Mike's


def test_every_sampled_range_corner_builds_or_names_its_key():
    """The uncertainty study rebuilds the model at each sample: every range's ends give valid parameters
    (one key at a time at its end, the rest nominal)."""
    import copy

    from mike_ros.config import load_yaml
    from mike_ros.studies.uncertainty import _set, config_ranges

    cfg = load_yaml("mike.yaml")
    for key, (lo, hi) in config_ranges(cfg).items():
        for v in (lo, hi):
            c = copy.deepcopy(cfg)
            _set(c, key, v)
            params_from_config(c)


@pytest.mark.parametrize("key, value, words", [
    ("knee_axis_offset_m", 0.5, "knee_axis_offset"),
    ("foot_centre_offset_m", -0.2, "foot_centre_offset"),
    ("knee_axis_offset_m", "1 cm", "knee_axis_offset_m' must be a number"),
    ("foot_centre_offset_m", True, "foot_centre_offset_m' must be a number"),
])
def test_bad_offsets_are_refused_by_name(key, value, words):
    import copy

    from mike_ros.config import load_yaml

    cfg = copy.deepcopy(load_yaml("mike.yaml"))
    cfg["geometry"][key] = value
    with pytest.raises(UserError, match=words):
        params_from_config(cfg)
    cfg["geometry"].pop(key)
    with pytest.raises(UserError, match=f"missing key 'geometry.{key}'"):
        params_from_config(cfg)
