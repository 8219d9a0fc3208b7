"""The Mike model's results do not change with its speed-ups (issue 13 item 4, issue 10 item 9): the
heel-strike times, the Poincare section after each heel strike and the pre-impact state of a 10-step
closed-loop walk from the config's hand launch equal the values recorded before the optimisation.

REFERENCE values: produced on main at commit 6df1def (before any speed change of mike_core) with
    m = MikeModel(load_params(), pressure_mpa=P)
    ctl = start_closed_loop(m, InitialCondition(theta=L["theta_rad"], theta_dot=L["theta_dot_rad_s"],
                                                swing_rate=L["swing_rate_rad_s"]))   # L = params.launch
    heels = run_closed_loop(m, ctl, n_steps=10)
printing repr() of (h.t, h.data["section"], h.data["pre"]["q"], h.data["pre"]["u"]) for each heel strike,
at P = 0.55 and 0.35 MPa (config/mike.yaml of that commit; rtol 1e-9, atol 1e-11). The parameters of that
commit are frozen in test/data/mike_params_6df1def.json (dataclasses.asdict of load_params()) and laid
over today's, so that a later re-estimate in config/mike.yaml does not move the reference; a parameter
added since keeps today's value (a new mechanism that is not off by default changes the walk, and the
reference must then be re-recorded). The integrator's own
error against rtol 1e-12 is ~7e-8 s in the heel-strike times, so the tolerances below (1e-10 s / rad /
rad/s, 1e-4 Pa) were meant to catch any change of the step sequence. If a deliberate change of the model or its parameters moves these values,
re-record them the same way and say why in the commit.

A second reference, test/data/mike_walk40_98b26a1.json: 40-step walks at 0.55 and 0.35 MPa and the fall at
0.25 MPa (same frozen parameters), recorded on main at 98b26a1, before the second round of speed-ups (numba
error_model="numpy", scalar/tuple forms of the generated EOM and of the muscle terms, the parameters as a
tuple: fewer atomic reference counts per right-hand side). On this machine those walks were bit for bit the
same (heel-strike times, sections, pre-impact states, final state and the integrator's step counts); the
test allowed 1e-9 relative (1e-12 absolute) for a libm that rounds a last bit differently elsewhere.

Another machine is not bit for bit, and a last bit does not stay a last bit (found 2026-12-23 on an AVX-512
AMD EPYC host, where all four walks failed those tolerances: heel-strike times off by up to 8e-8 s). The
adaptive integrator turns any one-ulp difference into a different step sequence, and so into a difference
of the size of its own error. Measured on that host, 54 launches each nudged by -5..5 ulp in theta and
-2..2 ulp in theta_dot, 40 steps: the walks spread by at most 2.2e-7 s in heel-strike times, 5.2e-8 rad or
rad/s in the section's kinematics, 0.10 Pa in the pressures, 1.7e-8 rad in pre-impact q and 5.1e-7 rad/s in
pre-impact u. The host's walks differ from the references by less than that (8.0e-8 s, 1.3e-8, 0.0098 Pa,
3.6e-9, 1.4e-7). So the tolerances (TOL) are about five times those spreads. They still refuse a model
change: a hip mass 1e-5 larger moves the heel strikes by 1.2e-5 s, 12 times TOL (test below), hip damping
1e-4 larger by 4.3e-6 s, a 10 um knee offset by 3.8e-6 s. Same-machine bit-for-bit claims (two lockstep
runs, the graph against the in-process rig) are tested elsewhere and are unaffected.
"""

import dataclasses
import json
import os

import numpy as np
import pytest

from mike_ros.analysis.mike_gait import run_closed_loop, start_closed_loop
from mike_ros.models.mike import InitialCondition, MikeModel

# host-independent tolerances (module docstring): heel-strike time [s], section kinematics (theta [rad],
# theta_dot, swing_rate [rad/s]), pressures [Pa], pre-impact q [rad], pre-impact u [rad/s]
TOL = dict(t=1e-6, kin=3e-7, p=1.0, q=1e-7, u=3e-6)
# columns of a heel-strike row [t, section (7), q (3), u (3)] and their tolerances
ROW_TOL = np.array([TOL["t"]] + [TOL["kin"]] * 3 + [TOL["p"]] * 4 + [TOL["q"]] * 3 + [TOL["u"]] * 3)
# the end state (mike_core.Y_*): q, u; 4 pressures [Pa]; gas from the regulator [kg], work [J], gas vented
# [kg]; the energy ledger [J] (5); stance-knee flexion and rate. Spread over the nudged launches at most 7e-8
# in q, u, 5e-3 Pa, 1e-10 kg, 2.4e-8 J of work, 9.8e-5 J in the ledger (the fall at 0.25 MPa).
Y_END_TOL = np.array([TOL["u"]] * 6 + [TOL["p"]] * 4 + [1e-9, 1e-6, 1e-9] + [1e-3] * 5 + [TOL["u"]] * 2)

# (heel-strike time [s], section after it (theta, theta_dot, swing_rate [rad, rad/s], 4 pressures [Pa]),
#  pre-impact q [rad], pre-impact u [rad/s])
REF_055 = [
    (0.6841177018190405,
     [0.12372997099289537, -0.6266775307644381, -0.5892920891245451, -3.437261542880264, 550001.981804043, 550000.0, 549985.9764741069],
     [-0.12372997099289537, 0.12372997099289537, 0.12372997099289537],
     [-0.6453262481204454, -0.7219621058436873, -0.7219621058436873]),
    (1.2718803205456592,
     [0.12188319290590557, -0.6051392279740659, -0.576810515634657, 14.406066691993573, 549990.8087380258, 550000.0, 481744.6361598411],
     [-0.1218831929059047, 0.12188319290590557, 0.12188319290590557],
     [-0.6123083416232002, -0.35820391650799416, -0.35820391650799416]),
    (1.8907138809716977,
     [0.12343170752145677, -0.5976314472469507, -0.5665742683620139, 8.295483618765891, 549995.0084752552, 550000.0, 523758.0554572225],
     [-0.12343170752145595, 0.12343170752145677, 0.12343170752145677],
     [-0.6085313467368004, -0.46622239178482733, -0.46622239178482733]),
    (2.5405842704759665,
     [0.12325188707067165, -0.5882093669261572, -0.5558403872482415, 3.1686615934787747, 549998.0901666466, 550000.0, 546428.6595497312],
     [-0.1232518870706725, 0.12325188707067165, 0.12325188707067165],
     [-0.6018103418503395, -0.5540411955865973, -0.5540411955865973]),
    (3.210778946582488,
     [0.12232565105991025, -0.5789714999742132, -0.5465909920272368, 0.44261212712914144, 549999.7168003118, 550000.0, 549841.8965411069],
     [-0.12232565105990989, 0.12232565105991025, 0.12232565105991025],
     [-0.593686801460861, -0.5958182157541954, -0.5958182157541954]),
    (3.894332788267037,
     [0.12144041277832943, -0.5716946854296486, -0.5395958897708512, -1.0855876877084343, 550000.6862335512, 550000.0, 549984.52463521],
     [-0.1214404127783281, 0.12144041277832943, 0.12144041277832943],
     [-0.5869131379458377, -0.6174869135753058, -0.6174869135753058]),
    (4.587178018642656,
     [0.12071225471988223, -0.5662335864629401, -0.5344315728818038, -2.063854973122836, 550001.346728228, 550000.0, 549996.9532564089],
     [-0.12071225471988258, 0.12071225471988223, 0.12071225471988223],
     [-0.5817229177030614, -0.6306013151251584, -0.6306013151251584]),
    (5.286501719834435,
     [0.12015432390964333, -0.5622536747888914, -0.5307038646331707, -2.7040701811300885, 550001.8021244148, 550000.0, 549999.0193958445],
     [-0.12015432390964224, 0.12015432390964333, 0.12015432390964333],
     [-0.577893665635311, -0.6387494030574874, -0.6387494030574874]),
    (5.990341798860658,
     [0.11974259860680135, -0.5594041169389635, -0.5280506816108766, -3.128998630616148, 550002.1168533802, 550000.0, 549999.5548364845],
     [-0.11974259860680155, 0.11974259860680135, 0.11974259860680135],
     [-0.5751308068257761, -0.6439353897566579, -0.6439353897566579]),
    (6.6973252657004645,
     [0.11944555444889964, -0.5573871778959333, -0.5261799104009556, -3.4140168424762805, 550002.3343970167, 550000.0, 549999.7430503217],
     [-0.11944555444889886, 0.11944555444889964, 0.11944555444889964],
     [-0.5731654017233097, -0.6473016748555335, -0.6473016748555335]),
]

REF_035 = [
    (0.6769169525320472,
     [0.11376028666321136, -0.5886011293473913, -0.5601114847188984, 0.4623435192306379, 349999.72236646304, 350000.0, 349987.7172642227],
     [-0.11376028666321263, 0.11376028666321136, 0.11376028666321136],
     [-0.6015416109838314, -0.6042152984692034, -0.6042152984692034]),
    (1.2162812429989607,
     [0.09738573299306004, -0.5209375568457192, -0.5124041542127459, 23.826871632266307, 349977.8948665299, 350000.0, 245185.48474751908],
     [-0.09738573299305889, 0.09738573299306004, 0.09738573299306004],
     [-0.5140413193749866, -0.02964443356904333, -0.02964443356904333]),
    (1.7439989481291864,
     [0.09252809524688656, -0.4898874833189615, -0.48517634418222666, 25.65870359250183, 349973.41728934593, 350000.0, 226778.8892223489],
     [-0.0925280952469006, 0.09252809524688656, 0.09252809524688656],
     [-0.4801435736127488, 0.05534204581342682, 0.05534204581342682]),
    (2.306613367819838,
     [0.09901796279645725, -0.49614903991505327, -0.4863719232032034, 20.32195079616573, 349981.91195085173, 350000.0, 278731.65885661443],
     [-0.0990179627964544, 0.09901796279645725, 0.09901796279645725],
     [-0.49147049257245196, -0.08185875729758765, -0.08185875729758765]),
    (2.932916937853298,
     [0.10656237874120134, -0.5109092673729434, -0.49321023413986553, 10.146543485754604, 349992.61056319106, 350000.0, 340261.22027470765],
     [-0.10656237874119219, 0.10656237874120134, 0.10656237874120134],
     [-0.5146088406385493, -0.3214391364242642, -0.3214391364242642]),
    (3.606919851739171,
     [0.10751453606660305, -0.5081153843012008, -0.4874382413712307, 3.500273533850849, 349997.5297763864, 350000.0, 349979.3668587103],
     [-0.10751453606660351, 0.10751453606660305, 0.10751453606660305],
     [-0.5160980014810865, -0.45514885179842285, -0.45514885179842285]),
    (4.300844927945506,
     [0.10679966102352137, -0.5017381738711333, -0.480759931198449, 1.3492745173800065, 349999.02736743464, 350000.0, 349999.3667983162],
     [-0.10679966102351675, 0.10679966102352137, 0.10679966102352137],
     [-0.5107906688500552, -0.4919358439003465, -0.4919358439003465]),
    (5.005386271159864,
     [0.1062053835256513, -0.49696349196679357, -0.4760440779323002, 0.4013841529965075, 349999.7020575588, 350000.0, 349999.9006838189],
     [-0.10620538352565258, 0.1062053835256513, 0.1062053835256513],
     [-0.5063992191315404, -0.5060419119954137, -0.5060419119954137]),
    (5.717357362290791,
     [0.10573288225717443, -0.49343628059331146, -0.47260411363669136, -0.20550247941162153, 350000.1453145096, 350000.0, 349999.9730110854],
     [-0.1057328822571725, 0.10573288225717443, 0.10573288225717443],
     [-0.503097934563548, -0.5147259439893762, -0.5147259439893762]),
    (6.434484585349598,
     [0.10537864919490869, -0.49089441972069925, -0.47014167160439524, -0.6058296140997643, 350000.4439668964, 350000.0, 349999.9890263196],
     [-0.10537864919490726, 0.10537864919490869, 0.10537864919490869],
     [-0.5006968968540324, -0.5203103301081322, -0.5203103301081322]),
]


FROZEN = os.path.join(os.path.dirname(__file__), "data", "mike_params_6df1def.json")


@pytest.fixture(scope="module")
def ref_params(params):
    with open(FROZEN) as f:
        frozen = json.load(f)
    names = {f.name for f in dataclasses.fields(params)}
    return dataclasses.replace(params, **{k: v for k, v in frozen.items() if k in names}).validate()


def _walk10(params, pressure):
    L = params.launch
    m = MikeModel(params, pressure_mpa=pressure)
    ctl = start_closed_loop(m, InitialCondition(theta=L["theta_rad"], theta_dot=L["theta_dot_rad_s"],
                                                swing_rate=L["swing_rate_rad_s"]))
    return m, run_closed_loop(m, ctl, n_steps=10)


@pytest.mark.parametrize("pressure, ref", [(0.55, REF_055), (0.35, REF_035)])
def test_ten_step_walk_equals_pre_optimisation_reference(ref_params, pressure, ref):
    m, heels = _walk10(ref_params, pressure)
    assert not m.fallen, m.fall_reason
    assert len(heels) == len(ref) == 10
    for h, (t, sec, q, u) in zip(heels, ref):
        assert abs(h.t - t) <= TOL["t"], (h.data["step"], h.t, t)
        s = np.asarray(h.data["section"], dtype=float)
        np.testing.assert_allclose(s[:3], sec[:3], rtol=0, atol=TOL["kin"])
        np.testing.assert_allclose(s[3:], sec[3:], rtol=0, atol=TOL["p"])
        np.testing.assert_allclose(h.data["pre"]["q"], q, rtol=0, atol=TOL["q"])
        np.testing.assert_allclose(h.data["pre"]["u"], u, rtol=0, atol=TOL["u"])


WALK40 = os.path.join(os.path.dirname(__file__), "data", "mike_walk40_98b26a1.json")


def record_walk40(params, pressure, n_steps=40):
    """(fallen, fall reason, t, y, heels) of an n_steps closed-loop walk; heels: per heel strike
    [t, section (7), pre-impact q (3), u (3)] (the layout of test/data/mike_walk40_98b26a1.json)."""
    L = params.launch
    m = MikeModel(params, pressure_mpa=pressure)
    ctl = start_closed_loop(m, InitialCondition(theta=L["theta_rad"], theta_dot=L["theta_dot_rad_s"],
                                                swing_rate=L["swing_rate_rad_s"]))
    heels = run_closed_loop(m, ctl, n_steps=n_steps)
    rows = [[float(h.t)] + [float(v) for v in h.data["section"]] + [float(v) for v in h.data["pre"]["q"]]
            + [float(v) for v in h.data["pre"]["u"]] for h in heels]
    return bool(m.fallen), str(getattr(m, "fall_reason", "")), float(m.t), np.array(m.y, dtype=float), rows


@pytest.mark.parametrize("pressure", ["0.55", "0.35", "0.25"])
def test_forty_step_walks_equal_the_reference(ref_params, pressure):
    with open(WALK40) as f:
        ref = json.load(f)["walks"][pressure]
    fallen, reason, t, y, heels = record_walk40(ref_params, float(pressure))
    assert (fallen, reason) == (ref["fallen"], ref["reason"])
    assert len(heels) == len(ref["heels"])
    d = np.abs(np.array(heels) - np.array(ref["heels"]))
    assert np.all(d <= ROW_TOL), [(i, j, d[i, j]) for i, j in zip(*np.nonzero(d > ROW_TOL))][:5]
    assert abs(t - ref["t_end"]) <= TOL["t"]
    d = np.abs(y - np.array(ref["y_end"]))
    assert np.all(d <= Y_END_TOL), [(i, d[i]) for i in np.nonzero(d > Y_END_TOL)[0]]


def test_the_tolerances_refuse_a_small_model_change(ref_params):
    """The host-independent tolerances still see a parameter change of 1e-5 (the hip mass)."""
    with open(WALK40) as f:
        ref = json.load(f)["walks"]["0.55"]
    p = dataclasses.replace(ref_params, M_h=ref_params.M_h * (1 + 1e-5))
    _fallen, _reason, _t, _y, heels = record_walk40(p, 0.55)
    d = np.abs(np.array(heels) - np.array(ref["heels"]))[:, 0]
    assert d.max() > 5 * TOL["t"], d.max()
