"""Fixed points of the simplest walker (paper Sections II-B/C, Fig. 3; Garcia et al. 1998)."""

import numpy as np
import pytest

from mike_ros.analysis import fixed_point as fpm
from mike_ros.analysis.stepmap import reference_step, step_map
from mike_ros.errors import UserError
from mike_ros.models.simplest import WALK, SimplestParams


def test_fixed_point_gamma_0004_as_printed_in_the_paper():
    fp = fpm.find_fixed_point(SimplestParams(gamma=0.004))
    assert abs(fp.theta - 0.1534) < 1e-4
    assert abs(fp.theta_dot - (-0.1561)) < 1e-4
    assert fp.stable


def test_garcia_1998_long_gait_at_gamma_0009():
    fp = fpm.find_fixed_point(SimplestParams(gamma=0.009), gait="long")
    assert abs(fp.theta - 0.2003109) < 1e-6
    assert abs(fp.theta_dot - (-0.1998325)) < 1e-6
    # Garcia's own code: 0.20031090049483, -0.19983247291764 (PHYSICS_NOTES): we are much closer than 1e-6
    assert abs(fp.theta - 0.20031090049483) < 1e-8
    assert abs(fp.theta_dot - (-0.19983247291764)) < 1e-8
    ev = sorted(fp.eigenvalues, key=lambda z: z.imag)
    assert abs(ev[0] - complex(-0.191, -0.556)) < 2e-3
    assert abs(ev[1] - complex(-0.191, 0.556)) < 2e-3
    assert 3.8 < fp.step_time < 3.95
    assert fp.stable


def test_short_gait_exists_and_is_unstable():
    p = SimplestParams(gamma=0.009)
    long_, short = fpm.find_fixed_point(p, "long"), fpm.find_fixed_point(p, "short")
    assert short.step_time < long_.step_time - 0.5
    assert not short.stable
    assert abs(short.theta - long_.theta) > 1e-3


def test_fixed_point_agrees_with_scipy_reference():
    fp = fpm.find_fixed_point(SimplestParams(gamma=0.009))
    r = reference_step(fp.theta, fp.theta_dot, SimplestParams(gamma=0.009), rtol=1e-12, atol=1e-13)
    assert r.outcome == WALK
    assert abs(r.theta - fp.theta) < 1e-9 and abs(r.theta_dot - fp.theta_dot) < 1e-9
    assert abs(r.step_time - fp.step_time) < 1e-8


def test_period_doubling_between_0150_and_0152():
    g = fpm.period_doubling_gamma()
    assert 0.0150 < g < 0.0152
    below = fpm.find_fixed_point(SimplestParams(gamma=0.0150), guess=fpm._pd_guess(0.0150))
    above = fpm.find_fixed_point(SimplestParams(gamma=0.0152), guess=fpm._pd_guess(0.0152))
    assert below.stable and np.min(below.eigenvalues.real) > -1
    assert not above.stable and np.min(above.eigenvalues.real) < -1
    assert abs(np.max(np.abs(above.eigenvalues.imag))) < 1e-12  # real eigenvalue through -1


def test_period_two_orbit_after_the_doubling():
    (g, thetas), = fpm.orbit_diagram([0.0160], n_transient=200, n_keep=32)
    distinct = np.unique(np.round(thetas, 6))
    assert len(distinct) == 2


def test_continuation_reproduces_fig3_scaling():
    br = fpm.continuation(0.001, 0.014, 12, "long")
    g = np.array(br.gamma)
    th = np.array(br.theta)
    assert len(g) == 12 and all(br.stable)
    assert np.all(np.diff(th) > 0)
    # Garcia's asymptotics theta* ~ 0.970956 gamma^(1/3) - 0.270837 gamma
    assert np.max(np.abs(th - (0.970956 * g ** (1 / 3) - 0.270837 * g))) < 0.01


@pytest.mark.parametrize("k", [25, 50, 100])
def test_controlled_walker_keeps_a_stable_fixed_point_close_to_the_passive_one(k):
    passive = fpm.find_fixed_point(SimplestParams(gamma=0.004))
    fp = fpm.find_fixed_point(SimplestParams(gamma=0.004, k=k, phi_sp=0.3))
    assert fp.stable
    assert abs(fp.theta - passive.theta) < 0.01
    assert abs(fp.theta_dot - passive.theta_dot) < 0.01


def test_no_fixed_point_beyond_the_last_one():
    with pytest.raises(UserError):
        fpm.check_gamma(0.3)
    with pytest.raises(UserError):
        fpm.check_gamma(0.0)
    with pytest.raises(UserError):
        SimplestParams(gamma=-0.01)
    with pytest.raises(UserError):
        SimplestParams(gamma=0.004, k=-1)


def test_step_map_fixed_point_residual():
    fp = fpm.find_fixed_point(SimplestParams(gamma=0.004))
    r = step_map(fp.theta, fp.theta_dot, SimplestParams(gamma=0.004))
    assert abs(r.theta - fp.theta) < 1e-12 and abs(r.theta_dot - fp.theta_dot) < 1e-12
