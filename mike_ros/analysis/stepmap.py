"""Step-to-step map S of the simplest walker, eq. (3), scalar, batched and a scipy reference.

Dimensionless units (time in sqrt(l/g)). The state at the start of a step is (theta, theta_dot) with
phi = 2 theta and phi_dot = (1 - cos 2 theta) theta_dot (eq. (2)); see :mod:`mike_ros.models.simplest` for
the heel-strike rule, the failure classification and the setpoint sign convention.

- :func:`step_map` -- one step, compiled Dormand-Prince 5(4) with located heel strike.
- :func:`step_map_batch` -- many initial conditions at once (numba ``prange`` over both cores): the kernel
  behind the cell mapping. ``kernel="lanes"`` (default, point feet): cells advanced in lockstep with a
  vectorised trial step and step control (:mod:`mike_ros.models.simplest_lanes`, ~3x less CPU, same cell-mapping labels);
  ``kernel="reference"``: one cell after the other (:func:`mike_ros.models.simplest.step_map_batch_kernel`),
  the reference the lanes kernel is tested against. Circular feet always run the reference.
- :func:`reference_step` -- the same step with scipy ``solve_ivp`` (DOP853, tight tolerances, event
  functions), an independent check of the compiled integrator.
"""

import math
from dataclasses import dataclass

import numpy as np

from mike_ros.models import simplest as sm
from mike_ros.models.simplest import BACKWARD, FORWARD, OUTCOME_NAMES, RUNNING, WALK, SimplestParams

# tolerances: the cell mapping needs labels, the fixed points need digits
BASIN_RTOL, BASIN_ATOL = 1e-8, 1e-10
FIXED_RTOL, FIXED_ATOL = 1e-13, 1e-14
T_MAX = 40.0  # a step longer than this is "stalled at the apex" -> backward (passive step ~3.8)
KERNELS = ("lanes", "reference")


@dataclass
class StepResult:
    outcome: int  # WALK, FORWARD, BACKWARD, RUNNING
    theta: float  # next step's theta (post impact) if WALK, else the state where the step failed
    theta_dot: float
    step_time: float

    @property
    def name(self):
        return OUTCOME_NAMES[self.outcome]


def _pars(params):
    return params.gamma, params.k, params.damping, params.phi_sp_model, float(params.foot_radius)


def step_map(theta, theta_dot, params=SimplestParams(), rtol=FIXED_RTOL, atol=FIXED_ATOL, t_max=T_MAX):
    """S of eq. (3) for one initial condition -> :class:`StepResult`."""
    g, k, c, ph, R = _pars(params)
    code, th, thd, t = sm.step_map_scalar(float(theta), float(theta_dot), g, k, c, ph, rtol, atol, t_max, R)
    return StepResult(int(code), float(th), float(thd), float(t))


def check_kernel(kernel):
    from mike_ros.errors import UserError

    if kernel not in KERNELS:
        raise UserError(f"kernel must be one of {', '.join(KERNELS)} (got {kernel!r})")
    return kernel


def step_map_batch(theta, theta_dot, params=SimplestParams(), rtol=BASIN_RTOL, atol=BASIN_ATOL, t_max=T_MAX,
                   kernel="lanes"):
    """S of eq. (3) for arrays of initial conditions -> (outcome int8, theta+, theta_dot+, step_time).

    ``kernel``: "lanes" (vectorised across cells; circular feet fall back to the reference) or "reference"."""
    check_kernel(kernel)
    theta = np.ascontiguousarray(theta, dtype=np.float64).ravel()
    theta_dot = np.ascontiguousarray(theta_dot, dtype=np.float64).ravel()
    n = theta.size
    code = np.empty(n, dtype=np.int8)
    th1 = np.empty(n)
    thd1 = np.empty(n)
    t1 = np.empty(n)
    g, k, c, ph, R = _pars(params)
    if kernel == "lanes" and R == 0.0:
        from mike_ros.models import simplest_lanes

        simplest_lanes.step_map_lanes_kernel(theta, theta_dot, g, k, c, ph, rtol, atol, t_max, code, th1, thd1, t1)
    else:
        sm.step_map_batch_kernel(theta, theta_dot, g, k, c, ph, rtol, atol, t_max, R, code, th1, thd1, t1)
    return code, th1, thd1, t1


def iterate_batch(theta, theta_dot, n_iter, n_keep, params=SimplestParams(), rtol=BASIN_RTOL, atol=BASIN_ATOL,
                  t_max=T_MAX):
    """Apply S n_iter times to each start -> (alive bool, last n_keep thetas, last n_keep theta_dots),
    the histories shaped (n_keep, n_starts), row -1 the last iterate."""
    theta = np.ascontiguousarray(theta, dtype=np.float64).ravel()
    theta_dot = np.ascontiguousarray(theta_dot, dtype=np.float64).ravel()
    n_keep = min(n_keep, n_iter)
    alive = np.zeros(theta.size, dtype=np.bool_)
    hth = np.full((n_keep, theta.size), np.nan)
    hthd = np.full((n_keep, theta.size), np.nan)
    g, k, c, ph, R = _pars(params)
    sm.iterate_batch_kernel(theta, theta_dot, n_iter, g, k, c, ph, rtol, atol, t_max, R, alive, hth, hthd)
    return alive, hth, hthd


def step_trajectory(theta, theta_dot, params=SimplestParams(), n_points=200):
    """Dense trajectory of one step (for plots): returns (t, y[4, n]) with scipy, until heel strike/failure."""
    res, sol = _reference(theta, theta_dot, params, 1e-10, 1e-12, T_MAX, dense=True)
    t_end = res.step_time if res.step_time > 0 else 0.0
    t = np.linspace(0.0, t_end, n_points)
    return t, (sol(t) if sol is not None else np.zeros((4, n_points)))


def reference_step(theta, theta_dot, params=SimplestParams(), rtol=1e-11, atol=1e-12, t_max=T_MAX, max_step=0.02):
    """The step map with scipy ``solve_ivp`` (DOP853) and event functions; slow, for checking only.

    Running is detected as any zero crossing of f_v (eq. (7)) before heel strike (an event function),
    i.e. continuously in time, whereas the compiled integrator checks at accepted steps. ``max_step``
    keeps solve_ivp from stepping over a brief dip of g = phi - 2 theta below zero (sign changes are only
    seen between steps)."""
    res, _ = _reference(theta, theta_dot, params, rtol, atol, t_max, dense=False, max_step=max_step)
    return res


def _reference(theta, theta_dot, params, rtol, atol, t_max, dense, max_step=0.02):
    from scipy.integrate import solve_ivp

    gamma, k, c, phsp, R = _pars(params)
    if theta_dot >= 0.0:
        return StepResult(BACKWARD, theta, theta_dot, 0.0), None
    if sm.contact_force_r(theta, theta_dot, gamma, R) < 0.0:
        return StepResult(RUNNING, theta, theta_dot, 0.0), None

    def f(t, y):
        if R:  # circular feet: the compiled right-hand side (derived in tools/derive_simplest_round_feet.py)
            out = np.empty(4)
            sm._rhs(np.asarray(y, dtype=float), gamma, k, c, phsp, R, out)
            return out
        s = math.sin(y[0] - gamma)
        return [y[1], s, y[3], math.sin(y[2]) * (y[1] ** 2 - math.cos(y[0] - gamma)) + s
                - k * (y[2] - phsp) - c * y[3]]

    def ev_heel(t, y):  # g = phi - 2 theta, upward crossings (filtered on phi < 0 below)
        return y[2] - 2.0 * y[0]

    ev_heel.direction = 1.0

    def ev_back(t, y):
        return y[1]

    ev_back.direction = 1.0
    ev_back.terminal = True

    def ev_fwd(t, y):
        return y[0] + 0.5 * math.pi

    ev_fwd.direction = -1.0
    ev_fwd.terminal = True

    def ev_run(t, y):
        return sm.contact_force_r(y[0], y[1], gamma, R)

    ev_run.direction = -1.0

    c2 = math.cos(2.0 * theta)
    y0 = np.array([theta, theta_dot, 2.0 * theta, (1.0 - c2) * theta_dot])
    if R:  # swing rate from the impact map that gives (theta, theta_dot): theta_dot+ is linear in theta_dot-
        ratio = sm.impact_r(-theta, 1.0, R)[1]
        if ratio == 0.0:
            return StepResult(BACKWARD, theta, theta_dot, 0.0), None
        y0[3] = sm.impact_r(-theta, theta_dot / ratio, R)[2]
    t0 = 0.0
    ran = False
    pieces = []
    while True:
        # heel strike is terminal here; an upward crossing with phi >= 0 is not a heel strike: go on
        def ev_heel_t(t, y):
            return ev_heel(t, y)

        ev_heel_t.direction = 1.0
        ev_heel_t.terminal = True
        sol = solve_ivp(f, (t0, t_max), y0, method="DOP853", rtol=rtol, atol=atol, max_step=max_step,
                        events=[ev_heel_t, ev_back, ev_fwd, ev_run], dense_output=dense)
        if dense:
            pieces.append(sol.sol)
        if len(sol.t_events[3]):
            ran = True
        if sol.status == 1 and len(sol.t_events[0]):
            te = sol.t_events[0][0]
            ye = sol.y_events[0][0]
            if ye[2] < 0.0:
                if sm.contact_force_r(ye[0], ye[1], gamma, R) < 0.0:
                    ran = True
                th_p, thd_p, _ = sm.impact_r(ye[0], ye[1], R)
                out = (StepResult(RUNNING, ye[0], ye[1], te) if ran else StepResult(WALK, th_p, thd_p, te))
                return out, _join(pieces)
            # crossing with phi >= 0 (scuffing side): restart just after it
            t0 = te
            y0 = ye
            sol2 = solve_ivp(f, (t0, min(t0 + 1e-6, t_max)), y0, method="DOP853", rtol=rtol, atol=atol)
            t0 = sol2.t[-1]
            y0 = sol2.y[:, -1]
            continue
        if sol.status == 1 and len(sol.t_events[1]):
            ye = sol.y_events[1][0]
            return StepResult(BACKWARD, ye[0], ye[1], sol.t_events[1][0]), _join(pieces)
        if sol.status == 1 and len(sol.t_events[2]):
            ye = sol.y_events[2][0]
            return StepResult(FORWARD, ye[0], ye[1], sol.t_events[2][0]), _join(pieces)
        return StepResult(BACKWARD, sol.y[0, -1], sol.y[1, -1], sol.t[-1]), _join(pieces)


def _join(pieces):
    if not pieces:
        return None
    if len(pieces) == 1:
        return pieces[0]

    def sol(t):
        t = np.atleast_1d(t)
        out = np.empty((4, t.size))
        for p in pieces:
            m = (t >= p.t_min - 1e-12) & (t <= p.t_max + 1e-12)
            if m.any():
                out[:, m] = p(t[m])
        return out

    return sol
