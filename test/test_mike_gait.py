"""Mike's closed-loop gait on level floor (issue 4): fixed point, eigenvalues, hand-launch convergence,
pressure threshold and step-down trend."""

import numpy as np

from mike_ros.analysis.mike_gait import fixed_point, max_step_down, walk
from mike_ros.models.mike import InitialCondition


def test_level_gait_at_055_is_stable(fp55, params):
    assert fp55["converged"] and fp55["residual"] < 1e-8
    assert fp55["max_abs_eig"] < 1.0
    assert fp55["stable"]
    assert 0.05 < fp55["theta"] < 0.3 and fp55["theta_dot"] < 0
    # the section is complete: the 400 ms knee timer has expired before the next heel strike
    assert fp55["step_time"] > params.knee_release_s
    # gravity does no net work on level floor: the muscles replace the heel-strike loss
    assert fp55["energy_loss_heel"] > 0
    assert params.gamma == 0.0


def test_hand_launch_converges_within_about_ten_steps(fp55, params):
    L = params.launch
    res = walk(params, 0.55, n_steps=14, ic=InitialCondition(theta=L["theta_rad"], theta_dot=L["theta_dot_rad_s"],
                                                              swing_rate=L["swing_rate_rad_s"]))
    assert not res["fell"], res["fall_reason"]
    err = [abs(s["theta"] - fp55["theta"]) + abs(s["theta_dot"] - fp55["theta_dot"]) for s in res["steps"]]
    e0 = abs(L["theta_rad"] - fp55["theta"]) + abs(L["theta_dot_rad_s"] - fp55["theta_dot"])
    assert err[9] < 0.1 * e0  # after ten steps within 10 % of the launch error (Fig. 9)
    assert err[-1] < err[9]


def test_hand_launch_needs_pressure(params):
    """The model's threshold: the level gait's basin shrinks with pressure and the hand launch leaves it
    between 0.2 and 0.55 MPa (reported: ~0.276 MPa vs the paper's 0.35 MPa; ~0.31 MPa before the knee
    damper's sign was corrected). The level gait itself stays stable down to ~0.15 MPa, where the stance
    knee buckles (test_mike_knee_buckling.py)."""
    L = params.launch
    ic = InitialCondition(theta=L["theta_rad"], theta_dot=L["theta_dot_rad_s"], swing_rate=L["swing_rate_rad_s"])
    assert not walk(params, 0.55, n_steps=20, ic=ic)["fell"]
    low = walk(params, 0.2, n_steps=20, ic=ic)
    assert low["fell"]
    assert "fell" in low["fall_reason"] or "stumbled" in low["fall_reason"]


def test_launch_basin_grows_with_pressure(params):
    from mike_ros.analysis.mike_gait import launch_basin

    th = np.linspace(0.08, 0.30, 8)
    thd = np.linspace(-0.3, -1.5, 9)
    f_low, _ = launch_basin(params, 0.15, th, thd, n_steps=12)
    f_high, _ = launch_basin(params, 0.55, th, thd, n_steps=12)
    assert f_high > f_low


def test_step_down_grows_with_pressure(params):
    x = None
    hs = []
    for p in (0.55, 0.4, 0.25):
        fp = fixed_point(params, p, x0=x)
        x = fp["x"]
        hs.append(max_step_down(params, p, x_fp=x, h_hi=0.05, tol=1e-4))
    assert hs[0] > hs[1] > hs[2] >= 0.0


def test_estimated_dry_friction_gives_no_threshold(params):
    """Pressure-independent dry friction at its estimate (config/mike.yaml: 0.05 N m hip, 0.03 N m knee; off
    by default) leaves a stable level gait far below the paper's 0.35 MPa: friction is not what sets the
    paper's threshold in this model (issue 4 report)."""
    from dataclasses import replace

    p = replace(params, hip_f_dry=0.05, knee_f_dry=0.03)
    x = None
    for pr in (0.55, 0.5, 0.45, 0.4, 0.35, 0.3, 0.25, 0.2):
        fp = fixed_point(p, pr, x0=x)
        assert fp["converged"] and fp["stable"], pr
        x = fp["x"]
    assert fp["max_abs_eig"] < 0.9
