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


def default_section_guess(pressure_pa, theta=0.12, theta_dot=-0.6, swing_rate=-0.57, knee_pressure_pa=None):
    pk = pressure_pa if knee_pressure_pa is None else knee_pressure_pa
    return np.array([theta, theta_dot, swing_rate, 0.0, pressure_pa, pk, pk])


class StepMap:
    """The heel-strike Poincare map S(x) of the closed-loop walker at one hip (and knee) regulator pressure
    (``knee_pressure_mpa`` None = the same as the hip's)."""

    def __init__(self, params, pressure_mpa, floor=None, knee_pressure_mpa=None):
        self.params = params
        self.model = MikeModel(params, floor=floor or Floor(), pressure_mpa=pressure_mpa,
                               knee_pressure_mpa=knee_pressure_mpa)
        self.pressure = self.model.pressure
        self.knee_pressure = self.model.knee_pressure
        self.last = None

    def __call__(self, x):
        m = self.model
        ctl = start_closed_loop(m, ic_from_section(x, self.pressure))
        heels = run_closed_loop(m, ctl, n_steps=1)
        if m.fallen or not heels:
            raise Fell(m.fall_reason or "no heel strike")
        self.last = heels[0]
        return np.array(heels[0].data["section"], dtype=float)


def _scales(pressure_pa, knee_pressure_pa=None):
    """Scales of the section coordinates for convergence tests and finite differences. The pressures are
    scaled by the regulator pressure itself: the valve flows make them a strongly contracting part of the
    map, known to the integrator's pressure accuracy (~1e-3 Pa) only, so a finer scale would make Newton
    and the Jacobian chase integration noise."""
    pk = pressure_pa if knee_pressure_pa is None else knee_pressure_pa
    return np.array([0.01, 0.05, 0.05, pressure_pa, pressure_pa, pk, pk])


def jacobian(S, x, rel=1e-5):
    """Central-difference Jacobian of the map S at x (perturbations scaled per coordinate)."""
    sc = _scales(S.pressure, S.knee_pressure)
    n = len(x)
    J = np.zeros((n, n))
    for j in range(n):
        d = rel * sc[j]
        xp, xm = x.copy(), x.copy()
        xp[j] += d
        xm[j] -= d
        J[:, j] = (S(xp) - S(xm)) / (2 * d)
    return J


def fixed_point(params, pressure_mpa, x0=None, tol=1e-10, max_iter=30, converge_steps=60, knee_pressure_mpa=None):
    """Period-1 fixed point of the closed-loop gait on level floor.

    Strategy: iterate the map (the gait is attracting where it is stable) to get close, then Newton on
    S(x) - x with a finite-difference Jacobian. Returns a dict with the section state, eigenvalues, step
    time/length, speed, CO2 use; raises :class:`Fell` if no gait is found from x0."""
    S = StepMap(params, pressure_mpa, knee_pressure_mpa=knee_pressure_mpa)
    x = (default_section_guess(S.pressure, knee_pressure_pa=S.knee_pressure) if x0 is None
         else np.array(x0, dtype=float))
    sc = _scales(S.pressure, S.knee_pressure)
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
        # the map's noise floor: with the valve flows and the pull-only muscles the right-hand side has
        # kinks (a muscle going slack, the end of a fill), so the integrator (rtol 1e-9) repeats a step only
        # to ~1e-9 rad; a residual of 1e-6 scaled units (1e-8 rad, 0.5 Pa) is a converged gait
        fx = S(x) - x
        converged = bool(np.max(np.abs(fx / sc)) < 1e-6)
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
        hip_pressure_mpa=S.pressure / MPA, knee_pressure_mpa=S.knee_pressure / MPA,
        co2_vented_g_per_s=float(e.gas_vented_kg * 1e3 / step_time),
        hip_angle_at_heel_strike=float(d["pre"]["q"][1] - d["pre"]["q"][0]),
        knee_timer_pending=bool(step_time < params.knee_release_s), jacobian=J,
    )


def fixed_point_continued(params, pressure_mpa, p_start=0.55, step=0.025, knee_pressure_mpa=None):
    """:func:`fixed_point`, and where the default guess falls (near the buckling threshold the first step
    from it can buckle the knee while the gait itself exists), by continuation along the gait branch
    from ``p_start`` down to ``pressure_mpa``, each fixed point the guess for the next pressure."""
    try:
        return fixed_point(params, pressure_mpa, knee_pressure_mpa=knee_pressure_mpa)
    except Fell:
        if pressure_mpa >= p_start:
            raise
    n = int(math.ceil((p_start - pressure_mpa) / step - 1e-9))
    x = None
    # the knee regulator follows the hip's along the branch when it equals it, else it stays where it is
    follows = knee_pressure_mpa is None or knee_pressure_mpa == pressure_mpa
    for pr in [p_start - step * i for i in range(n)] + [pressure_mpa]:
        fp = fixed_point(params, pr, x0=x, knee_pressure_mpa=None if follows else knee_pressure_mpa)
        x = fp["x"]
    return fp


def walk(params, pressure_mpa, n_steps=20, ic=None, floor=None, t_end=math.inf, record=False, dt_record=0.01,
         knee_pressure_mpa=None, on_step=None):
    """Closed-loop walk of ``n_steps`` steps at hip regulator ``pressure_mpa`` (and knee regulator
    ``knee_pressure_mpa``, None = the same); returns a dict with the heel strikes (and a sampled trajectory
    when ``record``). ``on_step(event)`` is called at every heel strike (progress bars)."""
    model = MikeModel(params, floor=floor or Floor(), pressure_mpa=pressure_mpa, knee_pressure_mpa=knee_pressure_mpa)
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
                co2_kg=model.co2_used_kg, gas_vented_kg=model.gas_vented_kg, trajectory=traj, model=model)


def _step_down_run(params, pressure_mpa, height, x_fp, steps_before, steps_after, knee_pressure_mpa):
    """Walk from the level-floor section state ``x_fp``, meet a step-down of ``height`` [m] mid-stride of
    step ``steps_before`` (edge position from the fixed-point step length), ``steps_after`` more steps.
    Returns (survived, model, heels)."""
    model = MikeModel(params, pressure_mpa=pressure_mpa, knee_pressure_mpa=knee_pressure_mpa)
    ic = ic_from_section(x_fp, model.pressure)
    S = StepMap(params, pressure_mpa, knee_pressure_mpa=knee_pressure_mpa)
    S(np.asarray(x_fp))
    x_edge = (steps_before + 0.5) * S.last.data["step_length"]
    model.floor = Floor([(x_edge, height)], leg_length=params.leg_length) if height > 0 else Floor()
    ctl = start_closed_loop(model, ic)
    heels = run_closed_loop(model, ctl, n_steps=steps_before + steps_after + 1)
    stepped = any(e.data["floor"] < -0.5 * height for e in heels) if height > 0 else True
    return (not model.fallen) and stepped, model, heels


def survives_step_down(params, pressure_mpa, height, x_fp=None, steps_before=2, steps_after=12,
                       knee_pressure_mpa=None):
    """Walk from the level-floor fixed point, meet a step-down of ``height`` [m] after ``steps_before``
    steps, and report whether the walker is still walking ``steps_after`` steps later: (survived,
    fall_reason, heel strikes)."""
    if x_fp is None:
        x_fp = fixed_point(params, pressure_mpa, knee_pressure_mpa=knee_pressure_mpa)["x"]
    ok, model, heels = _step_down_run(params, pressure_mpa, height, x_fp, steps_before, steps_after,
                                      knee_pressure_mpa)
    return ok, model.fall_reason, heels


def step_down_outcome(params, pressure_mpa, height, x_fp, steps_before=2, steps_after=12, knee_pressure_mpa=None):
    """:func:`survives_step_down` with the classified fall: dict(survives, fall (model.fall_info or None),
    steps (heel strikes after the start))."""
    ok, model, heels = _step_down_run(params, pressure_mpa, height, x_fp, steps_before, steps_after,
                                      knee_pressure_mpa)
    return dict(survives=ok, fall=model.fall_info, steps=len(heels))


def step_down_limit(params, pressure_mpa, x_fp=None, h_hi=0.1, tol=5e-4, knee_pressure_mpa=None):
    """Largest survivable step-down from the fixed point, by the experiment protocol's bisection
    (:func:`mike_ros.experiments.protocols.bisect_step_down`) over :func:`step_down_outcome`: its dict
    (max_step_down_m, first_fall_m, fall = the classified fall at first_fall_m, at_upper_bound, trials)."""
    from mike_ros.experiments.protocols import bisect_step_down

    kp = dict(knee_pressure_mpa=knee_pressure_mpa)
    if x_fp is None:
        x_fp = fixed_point(params, pressure_mpa, **kp)["x"]

    def outcome(h):
        r = step_down_outcome(params, pressure_mpa, h, x_fp, **kp)
        return r["survives"], r["fall"]

    return bisect_step_down(outcome, h_hi, tol)


def max_step_down(params, pressure_mpa, x_fp=None, h_hi=0.1, tol=5e-4, knee_pressure_mpa=None):
    """Largest survivable step-down [m] at a pressure (:func:`step_down_limit`)."""
    return step_down_limit(params, pressure_mpa, x_fp, h_hi, tol, knee_pressure_mpa)["max_step_down_m"]


def eig_json(eig):
    return [{"re": float(np.real(v)), "im": float(np.imag(v))} for v in eig]


def simplest_limit_params(base, mu=1e-4, gamma=0.004):
    """Mike's model reduced towards the simplest walking model (paper eq. (1)-(2), Garcia et al. 1998):
    knees locked, foot radius 0, unit leg length, unit hip mass, unit g, the leg mass ``mu`` as a point
    mass at each foot (m/M -> 0 is the simplest walker's limit), no actuation, slope ``gamma``."""
    from dataclasses import replace

    return replace(base.without_actuation(), M_h=1.0, m_t=0.0, m_s=mu, l_t=0.5, l_s=0.5, c_t=0.0, c_s=0.5,
                   I_t=0.0, I_s=0.0, R=0.0, g=1.0, gamma=gamma, knees_locked=True, scuff_tol=-1.0,
                   max_step_time=20.0, fall_angle=1.4, rtol=1e-11, atol=1e-13, h_max=0.05)


def simplest_limit_fixed_point(base, mu=1e-4, gamma=0.004, x0=(0.1534, -0.1561)):
    """Fixed point (theta, theta_dot) of Mike's model in the simplest-walker limit (dimensionless, since
    l = g = M = 1)."""
    p = simplest_limit_params(base, mu, gamma)
    # the post-impact swing rate follows from theta, theta_dot (eq. (2)); start Newton from the paper's values
    th, thd = x0
    guess = np.array([th, thd, thd * math.cos(2 * th), 0.0, 0.1 * MPA, 0.1 * MPA, 0.1 * MPA])
    return fixed_point(p, 0.1, x0=guess, converge_steps=0)


def _try_fixed_point(params, pressure_mpa, x0, knee_pressure_mpa=None):
    """fixed_point from x0 (None: the default guess); (fp, reason): fp None when no converged gait."""
    try:
        fp = fixed_point(params, pressure_mpa, x0=x0, knee_pressure_mpa=knee_pressure_mpa)
    except Fell as exc:
        return None, str(exc)
    except np.linalg.LinAlgError:
        return None, "singular Newton step"
    if not fp["converged"]:
        return None, "no convergence"
    return fp, None


def gait_at(params, pressure_mpa, neighbours=(), launch_steps=30, knee_pressure_mpa=None):
    """Is there a stable level-floor gait at this pressure, found from ANY of: each neighbour's fixed point
    (continuation), the default section guess, the hand launch (walked ``launch_steps`` steps, then Newton
    from where it got)? Returns dict(walks, fp, source, reasons, fall): ``fp`` the first stable fixed point
    found (or the last converged unstable one), ``reasons`` why each start failed, ``fall`` the hand launch's
    classified fall (or None). The answer does not depend on the order the pressures are visited in."""
    starts = [("neighbour %.4f MPa" % pn, np.asarray(x)) for pn, x in neighbours if x is not None]
    starts.append(("default guess", None))
    reasons = {}
    unstable = None
    for name, x0 in starts:
        fp, why = _try_fixed_point(params, pressure_mpa, x0, knee_pressure_mpa)
        if fp is not None and fp["stable"]:
            return dict(walks=True, fp=fp, source=name, reasons=reasons, fall=None)
        reasons[name] = why if fp is None else "unstable (|lambda|max %.4f)" % fp["max_abs_eig"]
        unstable = fp or unstable
    r = walk(params, pressure_mpa, n_steps=launch_steps, knee_pressure_mpa=knee_pressure_mpa)
    fall = r["model"].fall_info
    if not r["fell"]:
        fp, why = _try_fixed_point(params, pressure_mpa, r["model"].section(), knee_pressure_mpa)
        if fp is not None and fp["stable"]:
            return dict(walks=True, fp=fp, source="hand launch", reasons=reasons, fall=None)
        reasons["hand launch"] = why if fp is None else "unstable (|lambda|max %.4f)" % fp["max_abs_eig"]
        unstable = fp or unstable
    else:
        reasons["hand launch"] = r["fall_reason"]
    return dict(walks=False, fp=unstable, source=None, reasons=reasons, fall=fall)


def _failure_reason(res):
    """One line: why no stable gait (from gait_at's reasons; the default guess's first)."""
    rs = res["reasons"]
    return rs.get("default guess") or next(iter(rs.values()), "no gait")


def pressure_threshold(params, p_hi=0.55, step=0.025, tol=0.0025, p_lo=None, seeds=(), knee_pressure_mpa=None):
    """Lowest regulator pressure [MPa] with a stable level-floor gait, independent of a continuation path:

    1. scan the grid p_hi, p_hi - step, ..., p_lo; at each pressure a gait counts if it is found from the
       neighbouring grid pressure's fixed point OR the default guess OR the hand launch (:func:`gait_at`);
    2. refine by bisection between the lowest walking grid pressure and the grid pressure just below it,
       each midpoint tried from both bracketing fixed points, the default guess and the hand launch;
    3. extend: while the failing end walks when continued from the walking end's fixed point (now within
       ``tol``), step down by ``tol`` (so a gait that only a close neighbour reaches is not missed).
    ``seeds``: extra (pressure, section state) starts tried at every pressure (e.g. a known gait).

    Returns dict(threshold_mpa, reason, branch, holes, grid): ``reason`` = what ends the gait just below
    the threshold (a fall or 'unstable'), ``branch`` (pressure, |lambda|max, step time) of the walking grid
    pressures, ``holes`` the grid pressures above the threshold without a stable gait, ``grid`` per grid
    pressure (walks, source, reason)."""
    p_lo = params.p_min / MPA if p_lo is None else p_lo
    n = int(math.floor((p_hi - p_lo) / step + 1e-9))
    ps = [round(p_hi - step * i, 9) for i in range(n + 1)]
    res = {}
    prev = None
    for p in ps:  # downwards, each from its upper neighbour (when that walked), the guess and the hand launch
        nb = [] if prev is None or res[prev]["fp"] is None else [(prev, res[prev]["fp"]["x"])]
        res[p] = gait_at(params, p, nb + list(seeds), knee_pressure_mpa=knee_pressure_mpa)
        prev = p
    # and upwards: a pressure that failed gets a second chance from its lower neighbour's gait
    for i in range(len(ps) - 2, -1, -1):
        p, lower = ps[i], ps[i + 1]
        if not res[p]["walks"] and res[lower]["walks"]:
            res[p] = gait_at(params, p, [(lower, res[lower]["fp"]["x"])] + list(seeds),
                             knee_pressure_mpa=knee_pressure_mpa)
    walking = [p for p in ps if res[p]["walks"]]
    branch = [(p, res[p]["fp"]["max_abs_eig"], res[p]["fp"]["step_time"]) for p in walking]
    grid = [dict(pressure_mpa=p, walks=res[p]["walks"], source=res[p]["source"],
                 reason=None if res[p]["walks"] else _failure_reason(res[p])) for p in ps]
    if not walking:
        return dict(threshold_mpa=None, reason=_failure_reason(res[ps[-1]]), branch=branch, holes=ps, grid=grid)
    p_w = min(walking)
    holes = [p for p in ps if p > p_w and not res[p]["walks"]]
    k = ps.index(p_w)
    if k == len(ps) - 1:
        return dict(threshold_mpa=p_w, reason="stable down to the regulator minimum", branch=branch, holes=holes,
                    grid=grid)
    lo, hi = ps[k + 1], p_w
    x_hi = res[hi]["fp"]["x"]
    x_lo = None if res[lo]["fp"] is None else res[lo]["fp"]["x"]
    reason = _failure_reason(res[lo])
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        r = gait_at(params, mid, [(hi, x_hi), (lo, x_lo)] + list(seeds), knee_pressure_mpa=knee_pressure_mpa)
        if r["walks"]:
            hi, x_hi = mid, r["fp"]["x"]
        else:
            lo, reason = mid, _failure_reason(r)
            if r["fp"] is not None:
                x_lo = r["fp"]["x"]
    while lo >= p_lo - 1e-12:
        fp, why = _try_fixed_point(params, lo, x_hi, knee_pressure_mpa)
        if fp is None or not fp["stable"]:
            if fp is None:
                reason = why
            break
        hi, x_hi, lo = lo, fp["x"], lo - tol
    return dict(threshold_mpa=hi, reason=reason, branch=branch, holes=holes, grid=grid)


def x_stance(x):
    """The stance leg a section state is started with by :class:`StepMap` / :func:`step_ledger`."""
    return "inner"


def step_ledger(params, pressure_mpa, x, floor=None, dt_sample=5e-4, knee_pressure_mpa=None):
    """Energy ledger and fall margins of ONE closed-loop step from the section state ``x`` (the fixed point
    for a steady step), integrated from heel strike to heel strike.

    Ledger [J]: work of hip group A, hip group B, the swing-knee extensors (with their passive springs),
    viscous damping, dry friction (integrated powers, state entries y[12:17]); kinetic energy lost at the
    heel strike and at knee strikes; ``balance`` = sum of works - losses - (E_end - E_start), zero to
    integrator tolerance (E = kinetic + potential; at a level-floor fixed point E_end = E_start).

    Margins (sampled every ``dt_sample`` s and at every event): the smallest stance-knee holding margin
    (extensor supply - demand [N m]), the smallest swing-foot clearance [m] while the swing foot passes the
    stance foot (its arc centre within 0.15 rad of the stance foot's, seen from the hip), the smallest normal
    force [N], the smallest forward stance-leg rate [rad/s], the time the swing leg was straight before the
    heel strike [s] (its lead in time), the hip angle at the heel strike (against the setpoint)."""
    m = MikeModel(params, floor=floor or Floor(), pressure_mpa=pressure_mpa, knee_pressure_mpa=knee_pressure_mpa)
    ctl = start_closed_loop(m, ic_from_section(x, m.pressure))
    E0 = m.energy()["total"]
    mins = dict(hold=(math.inf, 0.0), clearance=(math.inf, 0.0), normal=(math.inf, 0.0), rate=(math.inf, 0.0))
    knee_t = []
    heels = []

    def sample():
        t = m.t
        d, s_ = m.stance_knee_hold()
        if s_ - d < mins["hold"][0]:
            mins["hold"] = (s_ - d, t)
        ahead = m.swing_foot_ahead()
        if abs(ahead) <= 0.15:
            gap = float(m._ev()[0])
            if gap < mins["clearance"][0]:
                mins["clearance"] = (gap, t)
        fn = m.normal_force()[1]
        if fn < mins["normal"][0]:
            mins["normal"] = (fn, t)
        if -m.y[3] < mins["rate"][0]:
            mins["rate"] = (float(-m.y[3]), t)

    def on_event(e):
        if e.kind == "knee_strike":
            knee_t.append(e.t)
        elif e.kind == "heel_strike":
            heels.append(e)
        elif not heels and e.kind != "fall":
            sample()

    sample()
    while not heels and not m.fallen:
        run_closed_loop(m, ctl, n_steps=1, t_end=m.t + dt_sample, on_event=on_event)
        if not heels and not m.fallen:
            sample()
    if m.fallen:
        raise Fell(m.fall_reason)
    h = heels[0]
    L = m.ledger()
    E1 = m.energy()["total"]
    works = ("hip_a", "hip_b", "knee_extensors", "damping", "friction")
    W = sum(L[k] for k in works)
    losses = L["heel_strike_loss"] + L["knee_strike_loss"]
    pre = h.data["pre"]
    fwd, back = ("hip_b", "hip_a") if x_stance(x) == "inner" else ("hip_a", "hip_b")
    L["hip_swing_fwd"], L["hip_stance_fwd"] = L[fwd], L[back]  # mirrored names: the group pulling the swing leg
    ledger = dict(L, work_total=W, impact_losses=losses, energy_start=E0, energy_end=E1, energy_change=E1 - E0,
                  balance=W - losses - (E1 - E0), knee_strikes=len(knee_t))
    phi_hs = (pre["q"][0] - pre["q"][1]) if h.data["stance"] == "outer" else (pre["q"][1] - pre["q"][0])
    margins = dict(
        stance_knee_hold_margin_min_nm=mins["hold"][0], stance_knee_hold_margin_min_t=mins["hold"][1],
        swing_foot_clearance_min_m=mins["clearance"][0] if math.isfinite(mins["clearance"][0]) else None,
        swing_foot_clearance_min_t=mins["clearance"][1],
        normal_force_min_n=mins["normal"][0], normal_force_min_t=mins["normal"][1],
        stance_leg_rate_min_rad_s=mins["rate"][0], stance_leg_rate_min_t=mins["rate"][1],
        swing_straight_before_heel_strike_s=(h.t - knee_t[-1]) if knee_t else None,
        hip_angle_at_heel_strike_rad=float(abs(phi_hs)), hip_setpoint_rad=params.phi_sp,
        step_time=h.data["step_time"], sample_interval_s=dt_sample)
    return dict(ledger=ledger, margins=margins)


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
