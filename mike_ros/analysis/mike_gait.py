"""Mike's closed-loop gait: stepping, the heel-strike Poincare map, fixed points, eigenvalues, the
pressure threshold and the largest survivable step-down (paper Section IV-C, Figs. 9 and 11).

Closed loop = :class:`mike_ros.models.mike.MikeModel` driven by the feet-forward valve logic
(:class:`mike_ros.control.feet_forward.FeetForwardController`, Section IV-B): the model's foot-switch events
go to the controller and its valve states back to the model; the integration stops exactly at each
foot-switch change and at the controller's knee-timer deadline.

Section (see :mod:`mike_ros.models.mike`): just after heel strike, mirrored so that a symmetric (period-2
in inner/outer labels) gait is a period-1 fixed point:
    x = (theta [rad], theta_dot [rad/s], swing_rate [rad/s], p_swing_fwd, p_stance_fwd, p_knee_swing,
         p_knee_stance [Pa])
The step map S starts from x with the inner pair in stance and the valves as they are at the end of a
steady step (hip group of the previous swing leg on, knee groups on), applies the controller's reaction to
the inner foot-switch contact and integrates to the next heel strike.
"""

import math

import numpy as np

from mike_ros.control.feet_forward import FeetForwardController, ValveState
from mike_ros.errors import UserError
from mike_ros.models.mike import MPA, SECTION_NAMES, InitialCondition, MikeModel, mirrored_pressure_indices
from mike_ros.models.terrain import Floor


class Fell(Exception):
    """The walker fell (or stalled) during a step map evaluation."""


def steady_valves_before(stance):
    """Valve state just before a heel strike of leg ``stance`` in a steady gait (the previous step's)."""
    if stance == "inner":  # previous step: outer stance -> A on, B off; D re-extended after 400 ms
        return ValveState(a=True, b=False, c=True, d=True)
    return ValveState(a=False, b=True, c=True, d=True)


def start_closed_loop(model, ic, knee_release_s=None):
    """Reset ``model`` to ``ic`` (just after a heel strike of ic.stance) and make a controller that has
    just seen that foot-switch contact; returns the controller."""
    prev = steady_valves_before(ic.stance)
    model.reset(ic, valves=prev)
    ctl = FeetForwardController(knee_release_s=knee_release_s or model.params.knee_release_s, initial=prev)
    ctl.on_foot_switch(ic.stance, True, model.t)
    model.set_valves(ctl.valves)
    return ctl


def run_closed_loop(model, ctl, n_steps=None, t_end=math.inf, on_event=None):
    """Advance model + controller until ``n_steps`` heel strikes, ``t_end`` [s] or a fall.

    Returns the list of heel-strike events. ``on_event(event)`` is called for every model event."""
    heels = []
    if n_steps is None and not math.isfinite(t_end):
        raise UserError("run_closed_loop needs n_steps or a finite t_end")
    while not model.fallen and model.t < t_end:
        dl = ctl.next_deadline()
        target = t_end if dl is None else min(dl, t_end)
        if target > model.t:
            evs = model.advance(target)
        else:
            evs = []
        for e in evs:
            if on_event is not None:
                on_event(e)
            if e.kind == "foot_switch":
                v = ctl.on_foot_switch(e.data["leg"], e.data["contact"], e.t)
                if v is not None:
                    model.set_valves(v)
            elif e.kind == "heel_strike":
                heels.append(e)
        if dl is not None and model.t >= dl:
            v = ctl.on_time(model.t)
            if v is not None:
                model.set_valves(v)
        if n_steps is not None and len(heels) >= n_steps:
            break
    return heels


def ic_from_section(x, pressure_pa, stance="inner", t=0.0, xpos=0.0):
    idx = mirrored_pressure_indices(stance)
    pr = np.zeros(4)
    for k, i in enumerate(idx):
        pr[i] = x[3 + k]
    return InitialCondition(stance=stance, theta=float(x[0]), theta_dot=float(x[1]), swing_rate=float(x[2]),
                            pressures=tuple(pr), t=t, x=xpos)


def default_section_guess(pressure_pa, theta=0.12, theta_dot=-0.6, swing_rate=-0.57):
    return np.array([theta, theta_dot, swing_rate, 0.0, pressure_pa, pressure_pa, pressure_pa])


class StepMap:
    """The heel-strike Poincare map S(x) of the closed-loop walker at one regulator pressure."""

    def __init__(self, params, pressure_mpa, floor=None):
        self.params = params
        self.model = MikeModel(params, floor=floor or Floor(), pressure_mpa=pressure_mpa)
        self.pressure = self.model.pressure
        self.last = None

    def __call__(self, x):
        m = self.model
        ctl = start_closed_loop(m, ic_from_section(x, self.pressure))
        heels = run_closed_loop(m, ctl, n_steps=1)
        if m.fallen or not heels:
            raise Fell(m.fall_reason or "no heel strike")
        self.last = heels[0]
        return np.array(heels[0].data["section"], dtype=float)


def _scales(pressure_pa):
    return np.array([0.01, 0.05, 0.05, pressure_pa * 0.01, pressure_pa * 0.01, pressure_pa * 0.01,
                     pressure_pa * 0.01])


def jacobian(S, x, rel=1e-5):
    """Central-difference Jacobian of the map S at x (perturbations scaled per coordinate)."""
    sc = _scales(S.pressure)
    n = len(x)
    J = np.zeros((n, n))
    for j in range(n):
        d = rel * sc[j]
        xp, xm = x.copy(), x.copy()
        xp[j] += d
        xm[j] -= d
        J[:, j] = (S(xp) - S(xm)) / (2 * d)
    return J


def fixed_point(params, pressure_mpa, x0=None, tol=1e-10, max_iter=30, converge_steps=60):
    """Period-1 fixed point of the closed-loop gait on level floor.

    Strategy: iterate the map (the gait is attracting where it is stable) to get close, then Newton on
    S(x) - x with a finite-difference Jacobian. Returns a dict with the section state, eigenvalues, step
    time/length, speed, CO2 use; raises :class:`Fell` if no gait is found from x0."""
    S = StepMap(params, pressure_mpa)
    x = default_section_guess(S.pressure) if x0 is None else np.array(x0, dtype=float)
    sc = _scales(S.pressure)
    # forward iteration: cheap and robust for an attracting gait
    for _ in range(converge_steps):
        xn = S(x)
        if np.max(np.abs((xn - x) / sc)) < 1e-6:
            x = xn
            break
        x = xn
    converged = False
    for _ in range(max_iter):
        fx = S(x) - x
        if np.max(np.abs(fx / sc)) < tol:
            converged = True
            break
        J = jacobian(S, x)
        dx = np.linalg.solve(J - np.eye(len(x)), -fx)
        x = x + dx
    if not converged:
        fx = S(x) - x
        converged = bool(np.max(np.abs(fx / sc)) < 1e-7)
    J = jacobian(S, x)
    eig = np.linalg.eigvals(J)
    eig = eig[np.argsort(-np.abs(eig))]
    S(x)
    d = S.last.data
    e = S.model
    step_time = d["step_time"]
    return dict(
        x=x, section=SECTION_NAMES, theta=float(x[0]), theta_dot=float(x[1]), swing_rate=float(x[2]),
        pressures_pa=[float(v) for v in x[3:]], eigenvalues=eig, max_abs_eig=float(np.max(np.abs(eig))),
        stable=bool(np.max(np.abs(eig)) < 1.0), converged=converged, residual=float(np.max(np.abs(fx / sc))),
        step_time=float(step_time), step_length=float(d["step_length"]),
        speed=float(d["step_length"] / step_time), co2_g_per_s=float(d["co2_kg"] * 1e3 / step_time),
        energy_loss_heel=float(d["energy_loss"]), pressure_mpa=S.pressure / MPA,
        knee_timer_pending=bool(step_time < params.knee_release_s), jacobian=J,
    )


def fixed_point_continued(params, pressure_mpa, p_start=0.55, step=0.025):
    """:func:`fixed_point`, and where the default guess falls (near the buckling threshold the first step
    from it can buckle the knee while the gait itself exists), by continuation along the gait branch
    from ``p_start`` down to ``pressure_mpa``, each fixed point the guess for the next pressure."""
    try:
        return fixed_point(params, pressure_mpa)
    except Fell:
        if pressure_mpa >= p_start:
            raise
    n = int(math.ceil((p_start - pressure_mpa) / step - 1e-9))
    x = None
    for pr in [p_start - step * i for i in range(n)] + [pressure_mpa]:
        fp = fixed_point(params, pr, x0=x)
        x = fp["x"]
    return fp


def walk(params, pressure_mpa, n_steps=20, ic=None, floor=None, t_end=math.inf, record=False, dt_record=0.01,
         on_step=None):
    """Closed-loop walk of ``n_steps`` steps; returns a dict with the heel strikes (and a sampled trajectory
    when ``record``). ``on_step(event)`` is called at every heel strike (progress bars)."""
    model = MikeModel(params, floor=floor or Floor(), pressure_mpa=pressure_mpa)
    if ic is None:
        L = params.launch or {}
        ic = InitialCondition(stance="inner", theta=L.get("theta_rad", 0.15), theta_dot=L.get("theta_dot_rad_s", -0.6),
                              swing_rate=L.get("swing_rate_rad_s", 0.0))
    ctl = start_closed_loop(model, ic)
    traj = []

    def sample():
        js = model.joint_state()
        pts = model.points()
        traj.append(dict(t=model.t, hip=js["hip"], knee_inner=js["knee_inner"], knee_outer=js["knee_outer"],
                         stance=model.stance, stance_leg=js["stance_leg"], hip_x=pts["hip"][0], hip_y=pts["hip"][1],
                         energy=model.energy()["total"], **{f"p_{k}": v for k, v in model.pressures().items()}))

    heels = []
    on_event = None if on_step is None else (lambda e: on_step(e) if e.kind == "heel_strike" else None)
    if record:
        sample()
        while not model.fallen and len(heels) < n_steps and model.t < t_end:
            heels += run_closed_loop(model, ctl, n_steps=n_steps - len(heels), t_end=min(model.t + dt_record, t_end),
                                     on_event=on_event)
            sample()
    else:
        heels = run_closed_loop(model, ctl, n_steps=n_steps, t_end=t_end, on_event=on_event)
    steps = []
    for e in heels:
        d = e.data
        steps.append(dict(step=d["step"], t=e.t, stance=d["stance"], theta=float(d["section"][0]),
                          theta_dot=float(d["section"][1]), swing_rate=float(d["section"][2]),
                          step_time=float(d["step_time"]), step_length=float(d["step_length"]), x=d["x"],
                          floor=d["floor"], energy_loss=d["energy_loss"], co2_kg=d["co2_kg"]))
    return dict(steps=steps, fell=model.fallen, fall_reason=model.fall_reason, t=model.t,
                co2_kg=model.co2_used_kg, trajectory=traj, model=model)


def survives_step_down(params, pressure_mpa, height, x_fp=None, steps_before=2, steps_after=12):
    """Walk from the level-floor fixed point, meet a step-down of ``height`` [m] after ``steps_before``
    steps, and report whether the walker is still walking ``steps_after`` steps later."""
    if x_fp is None:
        x_fp = fixed_point(params, pressure_mpa)["x"]
    model = MikeModel(params, pressure_mpa=pressure_mpa)
    ic = ic_from_section(x_fp, model.pressure)
    # place the edge mid-stride of step `steps_before`: estimate the position from the fixed-point step length
    S = StepMap(params, pressure_mpa)
    S(np.asarray(x_fp))
    L = S.last.data["step_length"]
    x_edge = (steps_before + 0.5) * L
    floor = Floor([(x_edge, height)], leg_length=params.leg_length) if height > 0 else Floor()
    model.floor = floor
    ctl = start_closed_loop(model, ic)
    heels = run_closed_loop(model, ctl, n_steps=steps_before + steps_after + 1)
    stepped = any(e.data["floor"] < -0.5 * height for e in heels) if height > 0 else True
    return (not model.fallen) and stepped, model.fall_reason, heels


def max_step_down(params, pressure_mpa, x_fp=None, h_hi=0.1, tol=5e-4):
    """Largest survivable step-down [m] at a pressure (bisection on the height)."""
    if x_fp is None:
        x_fp = fixed_point(params, pressure_mpa)["x"]
    lo, hi = 0.0, h_hi
    ok, _, _ = survives_step_down(params, pressure_mpa, hi, x_fp)
    if ok:
        return hi
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        ok, _, _ = survives_step_down(params, pressure_mpa, mid, x_fp)
        if ok:
            lo = mid
        else:
            hi = mid
    return lo


def eig_json(eig):
    return [{"re": float(np.real(v)), "im": float(np.imag(v))} for v in eig]


def simplest_limit_params(base, mu=1e-4, gamma=0.004):
    """Mike's model reduced towards the simplest walking model (paper eq. (1)-(2), Garcia et al. 1998):
    knees locked, foot radius 0, unit leg length, unit hip mass, unit g, the leg mass ``mu`` as a point
    mass at each foot (m/M -> 0 is the simplest walker's limit), no actuation, slope ``gamma``."""
    from dataclasses import replace

    return replace(base, M_h=1.0, m_t=0.0, m_s=mu, l_t=0.5, l_s=0.5, c_t=0.0, c_s=0.5, I_t=0.0, I_s=0.0, R=0.0,
                   g=1.0, gamma=gamma, hip_k_per_pa=0.0, hip_c_per_pa=0.0, hip_c0=0.0, knee_T0=0.0, knee_Tk=0.0,
                   knee_kp0=0.0, knee_kp=0.0, knee_c=0.0, knees_locked=True, scuff_tol=-1.0, max_step_time=20.0,
                   fall_angle=1.4, rtol=1e-11, atol=1e-13, h_max=0.05)


def simplest_limit_fixed_point(base, mu=1e-4, gamma=0.004, x0=(0.1534, -0.1561)):
    """Fixed point (theta, theta_dot) of Mike's model in the simplest-walker limit (dimensionless, since
    l = g = M = 1)."""
    p = simplest_limit_params(base, mu, gamma)
    # the post-impact swing rate follows from theta, theta_dot (eq. (2)); start Newton from the paper's values
    th, thd = x0
    guess = np.array([th, thd, thd * math.cos(2 * th), 0.0, 0.1 * MPA, 0.1 * MPA, 0.1 * MPA])
    return fixed_point(p, 0.1, x0=guess, converge_steps=0)


def pressure_threshold(params, p_hi=0.55, step=0.025, tol=0.0025, p_lo=None):
    """Lowest regulator pressure [MPa] with a stable level-floor gait: continuation of the fixed point
    from ``p_hi`` downwards, then bisection. Returns dict(threshold_mpa, reason, branch) where ``reason`` is
    what ends the gait below the threshold (a fall mode, or 'unstable' when |lambda| reaches 1) and
    ``branch`` lists (pressure, max |eigenvalue|, step time) along the continuation."""
    p_lo = params.p_min / MPA if p_lo is None else p_lo
    x = None
    branch = []
    p = p_hi
    last_ok, last_x = None, None
    reason = None
    while p >= p_lo - 1e-12:
        try:
            fp = fixed_point(params, p, x0=x)
            if not (fp["converged"] and fp["stable"]):
                reason = "unstable" if fp["converged"] else "no convergence"
                break
            x = fp["x"]
            branch.append((round(p, 6), fp["max_abs_eig"], fp["step_time"]))
            last_ok, last_x = p, x
        except Fell as exc:
            reason = str(exc)
            break
        p -= step
    if last_ok is None:
        return dict(threshold_mpa=None, reason=reason, branch=branch)
    if reason is None:
        return dict(threshold_mpa=last_ok, reason="stable down to the regulator minimum", branch=branch)
    lo, hi = max(p, p_lo), last_ok  # lo fails, hi works
    x = last_x
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        try:
            fp = fixed_point(params, mid, x0=x)
            ok = fp["converged"] and fp["stable"]
        except Fell as exc:
            ok = False
            reason = str(exc)
        if ok:
            hi, x = mid, fp["x"]
        else:
            lo = mid
    return dict(threshold_mpa=hi, reason=reason, branch=branch)


def launch_basin(params, pressure_mpa, thetas=None, theta_dots=None, n_steps=20):
    """Fraction of hand launches (A-frame: swing rate = stance rate) on a grid that walk ``n_steps`` steps.

    Default grid: theta 0.08..0.30 rad x theta_dot -0.3..-1.5 rad/s (12 x 13). Returns (fraction, grid of
    booleans [theta_dot][theta])."""
    thetas = np.linspace(0.08, 0.30, 12) if thetas is None else thetas
    theta_dots = np.linspace(-0.3, -1.5, 13) if theta_dots is None else theta_dots
    grid = []
    for thd in theta_dots:
        row = []
        for th in thetas:
            r = walk(params, pressure_mpa, n_steps=n_steps,
                     ic=InitialCondition(theta=float(th), theta_dot=float(thd), swing_rate=float(thd)))
            row.append(not r["fell"])
        grid.append(row)
    g = np.array(grid)
    return float(g.mean()), g
