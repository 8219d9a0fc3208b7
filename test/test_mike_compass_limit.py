"""Issue 10 item 8: Mike's model in its rigid-knee, point-foot limit against an independent compass walker
with leg mass (Goswami, Thuilot & Espiau 1998, "A study of the passive gait of a compass-like biped robot",
IJRR 17(12); Garcia et al. 1998 for the simplest-walker limit of the same equations), passive, on a slope.

The compass walker below is written from its own equations, NOT from the model's code or generator:
hip point mass M_h, two rigid legs of length l, mass m, CoM at c below the hip, inertia I about the CoM;
point feet; angles q of the hip->foot direction from the downward slope normal, counter-clockwise positive
(the model's convention); x along the slope (downhill), gravity g (sin gamma, -cos gamma).

Lagrangian, stance foot at the origin, e(q) = (sin q, -cos q), n(q) = de/dq = (cos q, sin q):
    hip H = -l e(q1), stance CoM -(l - c) e(q1), swing CoM H + c e(q2)
    T = 1/2 [M_h l^2 + m (l - c)^2 + m l^2 + I] u1^2 - m l c cos(q1 - q2) u1 u2 + 1/2 (m c^2 + I) u2^2
    V = g K cos(q1 - gamma) - g m c cos(q2 - gamma),   K = M_h l + m (l - c) + m l
    M11 u1' + M12 u2' - m l c sin(q1 - q2) u2^2 - g K sin(q1 - gamma) = 0
    M12 u1' + M22 u2' + m l c sin(q1 - q2) u1^2 + g m c sin(q2 - gamma) = 0
Heel strike (inelastic, no slip, no double support; legs swap): the whole walker's angular momentum about
the new contact point and the trailing leg's about the hip are conserved.
"""

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

from mike_ros.analysis.mike_gait import fixed_point


class Compass:
    def __init__(self, M_h, m, l, c, I, g, gamma):
        self.M_h, self.m, self.l, self.c, self.I, self.g, self.gamma = M_h, m, l, c, I, g, gamma
        self.K = M_h * l + m * (l - c) + m * l

    def mass(self, q1, q2):
        M_h, m, l, c, I = self.M_h, self.m, self.l, self.c, self.I
        m12 = -m * l * c * math.cos(q1 - q2)
        return np.array([[M_h * l**2 + m * (l - c) ** 2 + m * l**2 + I, m12], [m12, m * c**2 + I]])

    def rhs(self, t, s):
        q1, q2, u1, u2 = s
        m, l, c, g, ga = self.m, self.l, self.c, self.g, self.gamma
        sn = math.sin(q1 - q2)
        f = np.array([m * l * c * sn * u2**2 + g * self.K * math.sin(q1 - ga),
                      -m * l * c * sn * u1**2 - g * m * c * math.sin(q2 - ga)])
        a = np.linalg.solve(self.mass(q1, q2), f)
        return [u1, u2, a[0], a[1]]

    def energy(self, s):
        q1, q2, u1, u2 = s
        u = np.array([u1, u2])
        return 0.5 * u @ self.mass(q1, q2) @ u + self.g * self.K * math.cos(q1 - self.gamma) \
            - self.g * self.m * self.c * math.cos(q2 - self.gamma)

    def bodies(self, q_st, q_sw, u_st, u_sw, foot):
        """(mass, inertia, position, velocity, rate, leg) of hip, stance leg, swing leg; stance foot at foot."""
        e = lambda q: np.array([math.sin(q), -math.cos(q)])
        n = lambda q: np.array([math.cos(q), math.sin(q)])
        l, c = self.l, self.c
        H, vH = foot - l * e(q_st), -l * n(q_st) * u_st
        return [(self.M_h, 0.0, H, vH, 0.0, None),
                (self.m, self.I, foot - (l - c) * e(q_st), -(l - c) * n(q_st) * u_st, u_st, "stance"),
                (self.m, self.I, H + c * e(q_sw), vH + c * n(q_sw) * u_sw, u_sw, "swing")]

    @staticmethod
    def ang_mom(bodies, about, legs=None):
        h = 0.0
        for m, I, r, v, w, leg in bodies:
            if legs is None or leg in legs:
                d = r - about
                h += m * (d[0] * v[1] - d[1] * v[0]) + I * w
        return h

    def heel_strike(self, s):
        """Post-impact (q1, q2, u1, u2) in the new labels (new stance = old swing leg)."""
        q1, q2, u1, u2 = s
        foot0 = np.zeros(2)
        pre = self.bodies(q1, q2, u1, u2, foot0)
        H = pre[0][2]
        foot1 = H + self.l * np.array([math.sin(q2), -math.cos(q2)])
        # the two momenta after the impact are linear in (U1, U2): columns from unit velocities
        def post(U1, U2):
            b = self.bodies(q2, q1, U1, U2, foot1)
            return np.array([self.ang_mom(b, foot1), self.ang_mom(b, H, legs=("swing",))])

        A = np.column_stack([post(1.0, 0.0), post(0.0, 1.0)])
        rhs = np.array([self.ang_mom(pre, foot1), self.ang_mom(pre, H, legs=("stance",))])
        U = np.linalg.solve(A, rhs)
        return np.array([q2, q1, U[0], U[1]])

    def step(self, x, interleg=0.05):
        """Map (theta, theta_dot, swing_rate) just after heel strike -> the same after the next one."""
        s0 = [x[0], -x[0], x[1], x[2]]
        opts = dict(method="DOP853", rtol=1e-12, atol=1e-13)
        ahead = lambda t, s: (s[1] - s[0]) - interleg  # swing foot clearly in front
        ahead.terminal, ahead.direction = True, 1
        r1 = solve_ivp(self.rhs, (0, 20), s0, events=ahead, **opts)
        heel = lambda t, s: s[0] + s[1]  # both point feet on the slope line: q2 = -q1
        heel.terminal, heel.direction = True, -1
        r2 = solve_ivp(self.rhs, (r1.t[-1], 20), r1.y[:, -1], events=heel, **opts)
        assert r2.status == 1, "no heel strike"
        post = self.heel_strike(r2.y[:, -1])
        return np.array([post[0], post[2], post[3]]), r2.t[-1]


def compass_of(p):
    """The compass walker equivalent to Mike's rigid-knee point-foot limit: straight leg = thigh + shank."""
    m = p.m_t + p.m_s
    c = (p.m_t * p.c_t + p.m_s * (p.l_t + p.c_s)) / m
    I = p.I_t + p.m_t * (p.c_t - c) ** 2 + p.I_s + p.m_s * (p.l_t + p.c_s - c) ** 2
    return Compass(p.M_h, m, p.l_t + p.l_s, c, I, p.g, p.gamma)


def limit_params(params, gamma):
    """Mike's parameters, knees locked, point feet, no actuation, damping or friction, on a slope."""
    return replace(params.without_actuation(), R=0.0, gamma=gamma, knees_locked=True, knee_buckling=False,
                   scuff_tol=-1.0, rtol=1e-12, atol=1e-14, h_max=0.01, max_step_time=20.0, fall_angle=1.4).validate()


def test_compass_reference_conserves_what_it_should(params):
    """The reference itself: energy conserved along its swing (gamma folded into V) and its impact loses
    kinetic energy while keeping both angular momenta."""
    cw = compass_of(limit_params(params, 0.03))
    s0 = [0.2, -0.2, -1.0, -0.5]
    r = solve_ivp(cw.rhs, (0, 0.3), s0, method="DOP853", rtol=1e-12, atol=1e-13)
    assert abs(cw.energy(r.y[:, -1]) - cw.energy(s0)) < 1e-9 * abs(cw.energy(s0))
    pre = np.array([-0.2, 0.2, -1.0, 0.3])
    post = cw.heel_strike(pre)
    T = lambda s: 0.5 * np.array(s[2:]) @ cw.mass(s[0], s[1]) @ np.array(s[2:])
    assert T(post) < T(pre)


def compass_jacobian(cw, x, d=1e-6):
    J = np.zeros((3, 3))
    for j in range(3):
        e = np.zeros(3)
        e[j] = d
        J[:, j] = (cw.step(x + e)[0] - cw.step(x - e)[0]) / (2 * d)
    return J


@pytest.mark.parametrize("gamma, guess", [(0.03, (0.25, -1.2, -0.8)), (0.04, (0.288, -1.28, -0.73)),
                                          (0.04, (0.27, -1.34, -0.88))])
def test_rigid_knee_point_foot_limit_is_the_compass_walker(params, gamma, guess):
    """Fixed points of Mike's model (R = 0, knees locked, passive, slope gamma) and of the independent
    compass walker agree to 1e-6 (measured ~1e-12), and so do their step times and the eigenvalues of the
    mechanical part of the step map (Mike's Jacobian is block-triangular: the muscle pressures do not act
    on the passive mechanics). 0.04 rad has the two period-one gaits of the compass walker (Goswami 1998):
    the long-period stable one and the short-period unstable one."""
    cw = compass_of(limit_params(params, gamma))
    x_c = fsolve(lambda x: cw.step(x)[0] - x, np.array(guess), xtol=1e-13)
    assert np.max(np.abs(cw.step(x_c)[0] - x_c)) < 1e-10
    assert x_c[0] > 0.05, "need a real step (not the trivial standing solution)"
    _, T_c = cw.step(x_c)
    pl = limit_params(params, gamma)
    fp = fixed_point(pl, 0.1, x0=np.concatenate([x_c, np.zeros(4)]), converge_steps=0)
    assert fp["converged"]
    assert abs(fp["theta"] - x_c[0]) < 1e-6
    assert abs(fp["theta_dot"] - x_c[1]) < 1e-6
    assert abs(fp["swing_rate"] - x_c[2]) < 1e-6
    assert abs(fp["step_time"] - T_c) < 1e-6
    ev_c = np.sort(np.abs(np.linalg.eigvals(compass_jacobian(cw, x_c))))
    ev_m = np.sort(np.abs(np.linalg.eigvals(fp["jacobian"][:3, :3])))
    assert np.max(np.abs(ev_c - ev_m)) < 1e-4 * max(1.0, ev_c[-1])


# Drake 1.51.1's CompassGait limit cycle (default parameters, accuracy 1e-11), printed by `make bench-peers`
# on 2026-12-23: post-impact (stance, swing, stancedot, swingdot) in Drake's coordinates, and the period [s]
DRAKE_FIXED_POINT = (-0.218774617941921, 0.3237746179886, 1.0928668104534551, 0.37613459316884695)
DRAKE_PERIOD_S = 0.7344606213502303


def test_bench_peers_mike_half_runs_and_meets_drakes_cycle():
    """bench/peers.py needs Drake only for Drake's half; its configuration of our model must stay valid
    (a parameter check added later refused it once: knee_psi_ref = 0), and its cycle is Drake's to 1e-8."""
    import importlib.util
    import os

    path = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "bench", "peers.py")
    spec = importlib.util.spec_from_file_location("bench_peers", path)
    peers = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(peers)
    impacts, _t, _wall, fall = peers.mike_cycle(30.0, 1e-10, peers.DRAKE_START)
    assert fall is None, fall
    fp, period = peers.fixed_point(impacts)
    got = (fp["stance"], fp["swing"], fp["stancedot"], fp["swingdot"])
    assert np.max(np.abs(np.array(got) - DRAKE_FIXED_POINT)) < 1e-8, got
    assert abs(period - DRAKE_PERIOD_S) < 1e-8
