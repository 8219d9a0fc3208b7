"""The simplest walker with circular feet (foot_radius R; tools/derive_simplest_round_feet.py).

- R = 0 is today's point-foot model exactly: the basin label for label and the step map (reference kernel)
  bit for bit equal those of the code before feet had a radius (hashes recorded from commit a2ae287), and the CLI's
  ``--foot-radius 0`` output equals the default one;
- R -> 0 is continuous: a tiny radius runs the round-foot code path and gives the point-foot basin;
- invariants: the stance phase conserves the hip's energy including the slope's work on the rolling foot;
- the fixed point of the compiled integrator is one of scipy's DOP853 too, and the compiled kernels equal
  the sympy derivation (the tool's ``--check``)."""

import hashlib
import json
import math
import os

import numpy as np
import pytest

from conftest import PYTHON, REPO, run
from mike_ros.analysis import cellmap, stepmap
from mike_ros.models.simplest import WALK, SimplestParams

CLI = [PYTHON, "-m", "mike_ros.cli"]
ENV = {"PYTHONPATH": REPO}

# sha256 of BasinResult.label_image().astype(int8) for gamma 0.004, phi_sp 0.3, default window, computed
# with the point-foot code of commit a2ae287 (before foot_radius existed)
LABELS_BEFORE = {
    (0.0, 150): "18ee3c88fb617d9f1231f8abd5264077e8c01b8f54121beef2077fa756cdbf0b",
    (25.0, 150): "0ac6684d2cca6837bd7fe7e86f672280ec2a79d8e75d3feb9ec90aea2a91f326",
    (100.0, 150): "7515c68cbf2a5bd6b2f3fcb6524918ea076483fd7875048d91f9e8e2dd21ab07",
    (25.0, 300): "6424ce36c160d8a8009788e452420e7daa20d3054055bd0f9f04cbfbc6d55313",
}
# sha256 of the step map's (code, theta+, theta_dot+, time) bytes over the 100 x 100 cell centres
STEPMAP_BEFORE = {
    0.0: "460af34a9c05dc8447221a44f9047462c1467dcf3a7746946fbb49466a94e7ac",
    25.0: "68c8d6b2f0d7080ca8ffa506ead216d03bafda8e350588982fbfa053dadc9cda",
    100.0: "c2c0204101fba95db971b2b1e06171076df18dd3b25c7f4e1bb85c5bbd388860",
}


def _labels(res):
    return hashlib.sha256(res.label_image().astype(np.int8).tobytes()).hexdigest()


@pytest.mark.parametrize("k,grid", sorted(LABELS_BEFORE))
def test_point_foot_limit_is_todays_basin_label_for_label(k, grid):
    res = cellmap.simplest_basin(grid, SimplestParams(gamma=0.004, k=k, phi_sp=0.3, foot_radius=0.0))
    assert _labels(res) == LABELS_BEFORE[(k, grid)]


@pytest.mark.parametrize("k", sorted(STEPMAP_BEFORE))
def test_point_foot_step_map_bit_for_bit(k):
    """The reference kernel (the lanes kernel is compared with it in test/test_basin_lanes.py: same labels,
    states equal to round-off, not bit for bit)."""
    th, thd = cellmap.make_grid(100).centres()
    code, a, b, t = stepmap.step_map_batch(th, thd, SimplestParams(k=k, foot_radius=0.0), kernel="reference")
    h = hashlib.sha256(code.tobytes() + a.tobytes() + b.tobytes() + t.tobytes()).hexdigest()
    assert h == STEPMAP_BEFORE[k]


def test_tiny_radius_runs_the_round_foot_path_and_gives_the_point_foot_basin():
    p0 = SimplestParams(k=25.0)
    r0 = cellmap.simplest_basin(150, p0)
    r1 = cellmap.simplest_basin(150, SimplestParams(k=25.0, foot_radius=1e-9), window=r0.grid.window())
    th, thd = r0.grid.centres()
    a = stepmap.step_map_batch(th, thd, p0)
    b = stepmap.step_map_batch(th, thd, SimplestParams(k=25.0, foot_radius=1e-9))
    walk = (a[0] == WALK) & (b[0] == WALK)
    assert not np.array_equal(a[1], b[1])  # a different code path (other floating-point operations) ...
    assert np.max(np.abs(a[1][walk] - b[1][walk])) < 1e-6  # ... converging to the point-foot step map
    same = np.mean(r0.label_image() == r1.label_image())
    assert same > 0.999, same
    assert abs(r0.summary()["fraction_of_feasible"] - r1.summary()["fraction_of_feasible"]) < 2e-3


def _energy(theta, theta_dot, gamma, R):
    """Hip energy in stance (M = g = l = 1): kinetic about the rolling contact + gravity, including the
    slope's work on the contact point's travel R theta (derivation: tools/derive_simplest_round_feet.py)."""
    rho = 1.0 - R
    d2 = R * R + rho * rho + 2 * R * rho * np.cos(theta)
    return (0.5 * d2 * theta_dot ** 2 + math.cos(gamma) * (R + rho * np.cos(theta))
            + math.sin(gamma) * (R * theta + rho * np.sin(theta)))


@pytest.mark.parametrize("R,k,theta0,theta_dot0", [(0.2, 0.0, 0.19, -0.18), (0.35, 25.0, 0.2, -0.25),
                                                    (0.5, 100.0, 0.2, -0.25)])
def test_stance_phase_conserves_energy_with_the_slope_work(R, k, theta0, theta_dot0):
    p = SimplestParams(gamma=0.004, k=k, foot_radius=R)
    # along a whole step (scipy DOP853 dense output)
    t, y = stepmap.step_trajectory(theta0, theta_dot0, p, n_points=400)
    E = _energy(y[0], y[1], p.gamma, R)
    assert t[-1] > 1.0 and np.ptp(E) < 1e-8, np.ptp(E)
    # ... and at the compiled integrator's heel strike: the pre-impact state from the impact map
    r = stepmap.step_map(theta0, theta_dot0, p)
    assert r.outcome == WALK
    from mike_ros.models.simplest import impact_r

    th_m = -r.theta
    thd_m = r.theta_dot / impact_r(th_m, 1.0, R)[1]
    assert abs(_energy(th_m, thd_m, p.gamma, R) - _energy(theta0, theta_dot0, p.gamma, R)) < 1e-9
    # the impact only loses energy (the hip's speed about the contact point drops)
    assert abs(r.theta_dot) < abs(thd_m)


@pytest.mark.parametrize("R,k", [(0.2, 0.0), (0.3, 25.0)])
def test_fixed_point_agrees_with_scipy(R, k):
    from mike_ros.analysis.fixed_point import find_fixed_point

    p = SimplestParams(gamma=0.004, k=k, foot_radius=R)
    fp = find_fixed_point(p)
    ref = stepmap.reference_step(fp.theta, fp.theta_dot, p, rtol=1e-12, atol=1e-13)
    assert ref.outcome == WALK
    assert abs(ref.theta - fp.theta) < 1e-8 and abs(ref.theta_dot - fp.theta_dot) < 1e-8


def test_derivation_tool_agrees_with_the_compiled_model():
    r = run([PYTHON, os.path.join(REPO, "tools", "derive_simplest_round_feet.py"), "--check", "--json"],
            env=ENV, cwd=REPO, timeout=1500)
    assert r.returncode == 0, r.stderr[-2000:]
    out = json.loads(r.stdout)
    assert all(out["point_foot_limit_exact"].values())
    assert max(out["max_abs_diff_derived_vs_compact"].values()) < 1e-12
    assert max(out["kernel_vs_sympy_max_rel_diff"].values()) < 1e-12
    for f in out["fixed_points"]:
        assert "error" not in f, f
        assert f["diff"] < 1e-8 and f["scipy_residual"] < 1e-10, f


def test_cli_foot_radius(tmp_path):
    def basin(*extra):
        r = run(CLI + ["basin", "--model", "simplest", "--k", "25", "--grid", "60", "--json", "--quiet", *extra],
                env=ENV, cwd=REPO, timeout=300)
        assert r.returncode == 0, r.stderr
        out = json.loads(r.stdout)
        out.pop("seconds")
        return out

    assert basin("--foot-radius", "0") == basin()
    png = tmp_path / "b.png"
    out = basin("--foot-radius", "0.3", "--plot", str(png))
    assert out["foot_radius"] == 0.3 and out["window"][1] > 0.85  # its own, larger feasible box
    assert 0 < out["fraction_of_feasible"] < 1 and png.stat().st_size > 5000
    r = run(CLI + ["basin", "--foot-radius", "1.2"], env=ENV, cwd=REPO)
    assert r.returncode == 2 and "foot-radius" in r.stderr and "Traceback" not in r.stderr
