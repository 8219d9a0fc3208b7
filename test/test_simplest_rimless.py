"""The rimless wheel (paper Section III-B, Fig. 6): exact step map, fixed point, eigenvalue cos^2(2 alpha)."""

import math

import pytest
from scipy.integrate import solve_ivp

from mike_ros.analysis import cellmap
from mike_ros.errors import UserError
from mike_ros.models import rimless
from mike_ros.models.simplest import BACKWARD, RUNNING, WALK


@pytest.mark.parametrize("alpha,gamma", [(0.15, 0.004), (0.1, 0.01), (0.2, 0.02)])
def test_eigenvalue_is_cos2_2alpha(alpha, gamma):
    th, thd = rimless.fixed_point(gamma, alpha)
    h = 1e-6
    _, _, up = rimless.step_map(alpha, thd + h, gamma, alpha)
    _, _, dn = rimless.step_map(alpha, thd - h, gamma, alpha)
    lam = (up - dn) / (2 * h)
    assert abs(lam - math.cos(2 * alpha) ** 2) < 1e-9
    assert rimless.eigenvalue(alpha) == pytest.approx(math.cos(2 * alpha) ** 2, abs=1e-15)


@pytest.mark.parametrize("alpha,gamma", [(0.15, 0.004), (0.1, 0.01)])
def test_fixed_point_closed_form(alpha, gamma):
    th, thd = rimless.fixed_point(gamma, alpha)
    c2 = math.cos(2 * alpha)
    closed = -math.sqrt(4 * c2 ** 2 * math.sin(alpha) * math.sin(gamma) / (1 - c2 ** 2))
    assert th == alpha
    assert abs(thd - closed) < 1e-15
    code, th1, thd1 = rimless.step_map(th, thd, gamma, alpha)
    assert code == WALK and th1 == alpha and abs(thd1 - thd) < 1e-14
    # PHYSICS_NOTES: omega-^2 = omega+^2 + 4 sin(alpha) sin(gamma), omega+ = cos(2 alpha) omega-
    wm2 = thd ** 2 + 4 * math.sin(alpha) * math.sin(gamma)
    assert abs(thd1 - c2 * -math.sqrt(wm2)) < 1e-15


def test_step_map_matches_integrating_the_stance_equation():
    """theta_dd = sin(theta - gamma) (eq. (1)) integrated to theta = -alpha, then omega+ = cos(2a) omega-."""
    alpha, gamma = 0.15, 0.004
    for th0, thd0 in [(0.1, -0.3), (0.15, -0.2), (0.4, -0.5), (0.02, -0.05)]:
        ev = lambda t, y: y[0] + alpha  # noqa: E731
        ev.terminal = True
        sol = solve_ivp(lambda t, y: [y[1], math.sin(y[0] - gamma)], (0, 50), [th0, thd0], events=ev,
                        rtol=1e-12, atol=1e-13)
        code, th1, thd1 = rimless.step_map(th0, thd0, gamma, alpha)
        assert code == WALK
        assert abs(thd1 - math.cos(2 * alpha) * sol.y_events[0][0][1]) < 1e-9


def test_failures():
    alpha, gamma = 0.15, 0.004
    assert rimless.step_map(0.5, -0.1, gamma, alpha)[0] == BACKWARD  # below Line 1
    assert rimless.step_map(0.1, -0.999, gamma, alpha)[0] == RUNNING  # f_v < 0 at the end of the step
    # Section III-B: at gamma = 0.004 an interspoke angle 2 alpha = 0.4 cannot keep walking, 0.3 can
    rimless.fixed_point(0.004, 0.15)
    with pytest.raises(UserError):
        rimless.fixed_point(0.004, 0.2)


def test_rimless_basin_nearly_fills_the_feasible_region():
    res = cellmap.rimless_basin(300, 0.004, 0.15)
    s = res.summary()
    assert s["fraction_of_feasible"] > 0.95
    att = s["attractors"][0]
    assert att["period"] == 1 and att["converged"]
    fth, fthd = rimless.fixed_point(0.004, 0.15)
    assert abs(att["theta"] - fth) < 1e-12 and abs(att["theta_dot"] - fthd) < 1e-8
    assert att["basin_cells_feasible"] == s["basin_cells"]  # one attractor: all cell cycles merge into it
