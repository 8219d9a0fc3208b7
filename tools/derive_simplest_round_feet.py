#!/usr/bin/env python3
"""Derive the simplest walking model with circular (arc) feet with sympy, and check the compiled model
(:mod:`mike_ros.models.simplest`, ``foot_radius`` R > 0) against it.

Model (dimensionless: leg length l = 1 from the hip to the bottom of the foot, g = 1, hip mass M = 1):
Garcia et al. 1998 (paper eqs. (1)-(2)) with each leg ending in a circular arc of radius R whose centre
lies on the leg, 1 - R from the hip (McGeer 1990, "Passive dynamic walking", IJRR 9(2), Section 3 and
Fig. 3: the arc foot rolls, so the contact point moves by R*theta along the slope; Wisse et al. 2005
Section V-C: round feet "smoothen the hip trajectory"; the same geometry as Mike's arc feet in
:mod:`mike_ros.models.mike`). Foot masses m sit at the legs' ends (1 from the hip), as in Garcia et al.;
the equations are taken in the limit m / M -> 0 with the hip torque scaled by m (paper, below eq. (10)).

Coordinates as in :mod:`mike_ros.models.simplest`: x along the slope (downhill), y along its normal,
gravity (sin gamma, -cos gamma); theta = stance-leg angle from the slope normal, phi = stance minus swing
leg angle (swing leg at psi = theta - phi). Rolling without slip puts the stance arc's centre at
C = (x0 - R theta, R) and the hip at H = C + (1 - R)(-sin theta, cos theta).

What it derives (printed, and with ``--json`` as one JSON object):

1. the equations of motion by Lagrange for finite m, then their limit m -> 0;
2. the contact (normal) force on the stance foot, the swing-foot clearance (heel strike at phi = 2 theta,
   as for point feet: the swing arc's centre is then as high as the stance arc's);
3. the heel-strike impact map: angular momentum of the whole walker about the new contact point, and of
   the old stance leg about the hip (the only impulse on it acts at the hip), conserved; limit m -> 0;
4. the hip's stance-phase energy (swing leg massless: the stance phase conserves it, slope work included).

Checks (``--check``, needs the compiled model): the hand-written kernels equal the derived expressions at
random states (to round-off), R = 0 gives the paper's equations exactly (symbolically), and the fixed
point of a round-foot walker found by Newton on the compiled Dormand-Prince step map equals the one found
with scipy's DOP853 integrating the sympy expressions (an independent integrator and independent code).
"""

import argparse
import json
import os
import sys

import sympy as sp

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def derive():
    t = sp.symbols("t")
    gamma, R, m, T = sp.symbols("gamma R m T", real=True)
    th, ph = sp.Function("theta")(t), sp.Function("phi")(t)
    rho = 1 - R
    x0 = sp.symbols("x0", real=True)
    e = lambda a: sp.Matrix([sp.sin(a), -sp.cos(a)])  # hip -> foot direction of a leg at angle a
    C = sp.Matrix([x0 - R * th, R])  # stance arc centre (rolling: contact point moves by R theta)
    H = C - rho * e(th)
    Q = C + R * e(th)  # stance leg end (foot mass)
    psi = th - ph
    F = H + e(psi)  # swing leg end (foot mass)
    gvec = sp.Matrix([sp.sin(gamma), -sp.cos(gamma)])
    vel = lambda P: P.diff(t)
    KE = sp.Rational(1, 2) * (vel(H).dot(vel(H)) + m * vel(F).dot(vel(F)) + m * vel(Q).dot(vel(Q)))
    PE = -(H + m * F + m * Q).dot(gvec)
    L = KE - PE
    q = [th, ph]
    # generalized forces: hip torque m*T on the relative angle phi (paper: T scaled with the foot mass)
    Qgen = [0, m * T]
    eqs = [sp.diff(L.diff(qi.diff(t)), t) - L.diff(qi) - Qi for qi, Qi in zip(q, Qgen)]
    a_th, a_ph = sp.symbols("a_theta a_phi")
    sub_acc = {th.diff(t, 2): a_th, ph.diff(t, 2): a_ph}
    th_s, thd_s, ph_s, phd_s = sp.symbols("theta theta_dot phi phi_dot", real=True)
    plain = {th.diff(t): thd_s, ph.diff(t): phd_s}
    to_plain = lambda ex: ex.subs(sub_acc).subs(plain).subs({th: th_s, ph: ph_s})
    # limit m -> 0: the theta equation at m = 0; the phi equation is O(m) (swing mass and torque m T):
    # divide by m first. Both are polynomial in m, so the limits are substitutions.
    eq_th = sp.expand(to_plain(eqs[0])).subs(m, 0)
    eq_ph = sp.expand(sp.expand(to_plain(eqs[1])) / m).subs(m, 0)
    sol = sp.solve([eq_th, eq_ph], [a_th, a_ph], dict=True)[0]
    thdd = sp.trigsimp(sp.factor(sol[a_th]))
    phdd = sol[a_ph].subs(a_th, thdd)

    # contact force on the stance foot, m -> 0: N = normal component of (H'' - g)
    Ncoef = sp.expand(to_plain((H.diff(t, 2) - gvec)[1]))  # with theta'' as the symbol a_theta
    N = Ncoef.subs(a_th, thdd)
    clearance = sp.trigsimp(sp.expand(to_plain((H + rho * e(psi))[1] - R)))  # swing arc's lowest point above the slope

    # heel strike: pre-impact state (theta, theta_dot, phi = 2 theta, phi_dot); post: theta+ = theta - phi
    thm, thdm, phdm = sp.symbols("theta_m theta_dot_m phi_dot_m", real=True)
    thdp, phdp = sp.symbols("theta_dot_p phi_dot_p", real=True)
    rho_ = 1 - R

    def kin(theta, theta_dot, phi, phi_dot):
        """Positions and velocities (hip, stance end, swing end) with the stance contact at x0 = 0."""
        s = {th: theta, ph: phi}
        d = {th.diff(t): theta_dot, ph.diff(t): phi_dot}
        pos = [P.subs(x0, 0) for P in (H, Q, F)]
        vels = [vel(P).subs(d).subs(s) for P in (H, Q, F)]
        return [P.subs(s) for P in pos], vels

    (Hm, Qm, Fm), (vHm, vQm, vFm) = kin(thm, thdm, 2 * thm, phdm)
    thp = -thm  # new stance leg = old swing leg (psi- = theta- - phi- = -theta-)
    (Hp, Qp, Fp), (vHp, vQp, vFp) = kin(thp, thdp, 2 * thp, phdp)
    # the post-impact kinematics place the new stance (= old swing) end at Qp; the old stance end is Fp.
    # Shift them onto the pre-impact positions (same configuration, other contact point)
    shift = Fm - Qp
    Pnew = sp.Matrix([Fm[0] - R * sp.sin(thp), 0])  # new contact point: below the swing arc's centre
    cross = lambda a, b: a[0] * b[1] - a[1] * b[0]
    masses_m = [(1, Hm, vHm), (m, Qm, vQm), (m, Fm, vFm)]
    masses_p = [(1, Hp + shift, vHp), (m, Fp + shift, vFp), (m, Qp + shift, vQp)]  # order: hip, old stance, old swing
    L_before = sum(mi * cross(P - Pnew, v) for mi, P, v in masses_m)
    L_after = sum(mi * cross(P - Pnew, v) for mi, P, v in masses_p)
    # old stance leg (becomes the swing leg: its end is F after the impact) about the hip
    Lleg_before = cross(Qm - Hm, vQm) * m
    Lleg_after = cross(Fp + shift - (Hp + shift), vFp) * m
    # (Q - H) x m dv_Q = 0  <=>  (Q - H) x m v_Q conserved (the positions do not change in the impact)
    # m -> 0: whole-walker balance at m = 0, the leg's balance (homogeneous in m) divided by m
    imp = sp.solve([sp.expand(L_after - L_before).subs(m, 0), sp.expand((Lleg_after - Lleg_before) / m)],
                   [thdp, phdp], dict=True)[0]
    thdp_s = sp.factor(sp.trigsimp(imp[thdp]))
    phdp_s = imp[phdp]
    E = sp.trigsimp(sp.expand(to_plain(sp.Rational(1, 2) * vel(H).dot(vel(H)) - H.dot(gvec)).subs(x0, 0)))
    syms = dict(theta=th_s, theta_dot=thd_s, phi=ph_s, phi_dot=phd_s, gamma=gamma, R=R, T=T, theta_m=thm,
                theta_dot_m=thdm, phi_dot_m=phdm, a_theta=a_th)
    return dict(theta_dd=thdd, phi_dd=phdd, contact_force=N, contact_force_of_acc=Ncoef, clearance=clearance,
                theta_dot_plus=thdp_s, phi_dot_plus=phdp_s, energy=E, syms=syms)


def compact_forms(d):
    """The compact forms the compiled model uses (mike_ros.models.simplest: _rhs, contact_force_r, impact_r),
    written with rho = 1 - R and d^2 = R^2 + rho^2 + 2 R rho cos(theta) (squared contact-to-hip distance)."""
    s = d["syms"]
    th, thd, ph, g, R, T = s["theta"], s["theta_dot"], s["phi"], s["gamma"], s["R"], s["T"]
    thm, thdm = s["theta_m"], s["theta_dot_m"]
    rho = 1 - R
    d2 = R ** 2 + rho ** 2 + 2 * R * rho * sp.cos(th)
    thdd = (R * rho * sp.sin(th) * thd ** 2 - sp.sin(g) * (R + rho * sp.cos(th)) + rho * sp.cos(g) * sp.sin(th)) / d2
    phdd = (thdd * (1 - R * sp.cos(th - ph) - rho * sp.cos(ph)) + sp.sin(th - ph - g) + rho * thd ** 2 * sp.sin(ph) + T)
    N = sp.cos(g) - rho * (sp.sin(th) * thdd + sp.cos(th) * thd ** 2)
    base = R ** 2 + 2 * R * rho * sp.cos(thm)
    thdp = thdm * (base + rho ** 2 * sp.cos(2 * thm)) / (base + rho ** 2)
    phdp = thdp * (1 - R * sp.cos(thm) - rho * sp.cos(2 * thm)) - thdm * R * (1 - sp.cos(thm))
    E = sp.Rational(1, 2) * d2 * thd ** 2 + sp.cos(g) * (R + rho * sp.cos(th)) + sp.sin(g) * (R * th + rho * sp.sin(th))
    clear = rho * (sp.cos(th) - sp.cos(th - ph))
    return dict(theta_dd=thdd, phi_dd=phdd, contact_force=N, theta_dot_plus=thdp, phi_dot_plus=phdp, energy=E,
                clearance=clear)


def compare_compact(d, n=400):
    """max |derived - compact| over random states (the derived forms are not simplified symbolically)."""
    import random

    s = d["syms"]
    comp = compact_forms(d)
    names = [s[k] for k in ("theta", "theta_dot", "phi", "phi_dot", "gamma", "R", "T", "theta_m", "theta_dot_m")]
    rnd = random.Random(2)
    out = {}
    for key, ex in comp.items():
        f = sp.lambdify(names, d[key] - ex, "math")
        worst = 0.0
        for _ in range(n):
            v = [rnd.uniform(-0.8, 0.8), rnd.uniform(-1.5, 1.0), rnd.uniform(-1.0, 1.0), rnd.uniform(-3, 3),
                 rnd.uniform(0, 0.05), rnd.uniform(0, 0.95), rnd.uniform(-5, 5), rnd.uniform(-0.7, 0.0),
                 rnd.uniform(-1.5, 0.0)]
            worst = max(worst, abs(f(*v)))
        out[key] = worst
    return comp, out


def point_foot_limit(d):
    """Symbolic R = 0 check against the paper's eqs. (1), (2), (7) and (9)."""
    s = d["syms"]
    th, thd, ph, phd, g, T = s["theta"], s["theta_dot"], s["phi"], s["phi_dot"], s["gamma"], s["T"]
    thm, thdm = s["theta_m"], s["theta_dot_m"]
    paper = dict(theta_dd=sp.sin(th - g),
                 phi_dd=sp.sin(ph) * (thd ** 2 - sp.cos(th - g)) + sp.sin(th - g) + T,
                 contact_force=-sp.cos(th) * (thd ** 2 - sp.cos(th - g)),
                 theta_dot_plus=sp.cos(2 * thm) * thdm,
                 phi_dot_plus=sp.cos(2 * thm) * (1 - sp.cos(2 * thm)) * thdm)
    return {k: bool(sp.simplify(sp.expand_trig(d[k].subs(s["R"], 0) - v)) == 0) for k, v in paper.items()}


def numeric(d):
    """Lambdified derived expressions: rhs(y, gamma, R, k, c, phsp) and impact(theta-, theta_dot-, R)."""
    s = d["syms"]
    args = (s["theta"], s["theta_dot"], s["phi"], s["phi_dot"], s["gamma"], s["R"], s["T"])
    f_thdd = sp.lambdify(args, d["theta_dd"], "math")
    f_phdd = sp.lambdify(args, d["phi_dd"], "math")
    f_N = sp.lambdify(args, d["contact_force"], "math")
    f_E = sp.lambdify(args[:2] + (s["gamma"], s["R"]), d["energy"], "math")
    iargs = (s["theta_m"], s["theta_dot_m"], s["R"])
    f_thp = sp.lambdify(iargs, d["theta_dot_plus"], "math")
    f_php = sp.lambdify(iargs, d["phi_dot_plus"], "math")

    def rhs(y, gamma, R, k, c, phsp):
        T = -k * (y[2] - phsp) - c * y[3]
        a = (y[0], y[1], y[2], y[3], gamma, R, T)
        return [y[1], f_thdd(*a), y[3], f_phdd(*a)]

    def impact(theta_m, theta_dot_m, R):
        return -theta_m, f_thp(theta_m, theta_dot_m, R), f_php(theta_m, theta_dot_m, R)

    return dict(rhs=rhs, impact=impact, contact_force=lambda y, gamma, R: f_N(y[0], y[1], y[2], y[3], gamma, R, 0.0),
                energy=f_E)


def scipy_step(num, theta, theta_dot, gamma, R, k, c, phsp, rtol=1e-12, atol=1e-13):
    """One step with scipy DOP853 on the sympy expressions: (theta+, theta_dot+) or None if it fails.
    The initial swing rate follows from the impact map that produced (theta, theta_dot)."""
    from scipy.integrate import solve_ivp

    # pre-impact theta_dot of the previous step: theta_dot+ is linear in theta_dot-
    th_m = -theta
    ratio = num["impact"](th_m, 1.0, R)[1]
    thd_m = theta_dot / ratio
    _, thd_p, phd_p = num["impact"](th_m, thd_m, R)
    y0 = [theta, thd_p, 2 * theta, phd_p]

    def ev(t, y):
        return y[2] - 2 * y[0]

    ev.direction = 1.0

    def f(t, y):
        return num["rhs"](y, gamma, R, k, c, phsp)

    t0 = 0.0
    while True:
        ev.terminal = True
        sol = solve_ivp(f, (t0, 40.0), y0, method="DOP853", rtol=rtol, atol=atol, events=[ev], max_step=0.02)
        if not len(sol.t_events[0]):
            return None
        ye, te = sol.y_events[0][0], sol.t_events[0][0]
        if ye[2] < 0:
            break
        t0, y0 = te + 1e-6, solve_ivp(f, (te, te + 1e-6), ye, method="DOP853", rtol=rtol, atol=atol).y[:, -1]
    th_p, thd_p, _ = num["impact"](ye[0], ye[1], R)
    return th_p, thd_p, te, ye


def fixed_point_scipy(num, guess, gamma, R, k, c, phsp):
    x = list(guess)
    for _ in range(20):
        f0 = scipy_step(num, x[0], x[1], gamma, R, k, c, phsp)
        r = [f0[0] - x[0], f0[1] - x[1]]
        if max(abs(v) for v in r) < 1e-12:
            break
        J = []
        for i in range(2):
            h = 1e-7
            xp = list(x)
            xp[i] += h
            fp = scipy_step(num, xp[0], xp[1], gamma, R, k, c, phsp)
            J.append([(fp[0] - xp[0] - r[0]) / h, (fp[1] - xp[1] - r[1]) / h])
        # J[i] = d residual / d x_i (columns)
        a, b, cc, d = J[0][0], J[1][0], J[0][1], J[1][1]
        det = a * d - b * cc
        dx0 = (d * r[0] - b * r[1]) / det
        dx1 = (-cc * r[0] + a * r[1]) / det
        x = [x[0] - dx0, x[1] - dx1]
    return x


def check(d, out):
    import random

    import numpy as np

    from mike_ros.analysis.fixed_point import find_fixed_point
    from mike_ros.models import simplest as sm
    from mike_ros.models.simplest import SimplestParams

    num = numeric(d)
    rnd = random.Random(1)
    worst = dict(rhs=0.0, contact_force=0.0, impact=0.0)
    buf = np.empty(4)
    for _ in range(2000):
        R = rnd.choice([0.0, rnd.uniform(0.0, 0.9)])
        y = np.array([rnd.uniform(-0.8, 0.8), rnd.uniform(-1.5, 0.5), rnd.uniform(-1.0, 1.0), rnd.uniform(-3, 3)])
        g, k, c, phsp = rnd.uniform(0, 0.02), rnd.choice([0.0, 25.0, 100.0]), rnd.uniform(0, 20), rnd.uniform(-0.3, 0.3)
        sm._rhs(y, g, k, c, phsp, R, buf)
        ref = num["rhs"](y, g, R, k, c, phsp)
        worst["rhs"] = max(worst["rhs"], max(abs(a - b) / max(1.0, abs(b)) for a, b in zip(buf, ref)))
        worst["contact_force"] = max(worst["contact_force"], abs(sm.contact_force_r(y[0], y[1], g, R)
                                                                  - num["contact_force"](y, g, R)))
        thm, thdm = -abs(y[0]), -abs(y[1])
        a = sm.impact_r(thm, thdm, R)
        b = num["impact"](thm, thdm, R)
        worst["impact"] = max(worst["impact"], max(abs(u - v) for u, v in zip(a, b)))
    out["kernel_vs_sympy_max_rel_diff"] = worst
    # fixed points by two integrators
    fps = []
    for R, k in ((0.1, 0.0), (0.3, 0.0), (0.3, 25.0), (0.5, 100.0)):
        p = SimplestParams(gamma=0.004, k=k, phi_sp=0.3, foot_radius=R)
        try:
            f = find_fixed_point(p)
        except Exception as exc:  # noqa: BLE001 -- reported, not hidden
            fps.append(dict(R=R, k=k, error=str(exc)))
            continue
        # Newton from 3 % off the compiled fixed point, with the other integrator and the other equations
        xs = fixed_point_scipy(num, (1.03 * f.theta, 1.03 * f.theta_dot), 0.004, R, k, p.damping, p.phi_sp_model)
        r = scipy_step(num, xs[0], xs[1], 0.004, R, k, p.damping, p.phi_sp_model)
        fps.append(dict(R=R, k=k, compiled=[f.theta, f.theta_dot], scipy_sympy=xs,
                        scipy_residual=max(abs(r[0] - xs[0]), abs(r[1] - xs[1])),
                        diff=max(abs(f.theta - xs[0]), abs(f.theta_dot - xs[1])),
                        eigenvalues=[abs(complex(v)) for v in f.eigenvalues] if hasattr(f, "eigenvalues") else None))
    out["fixed_points"] = fps


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", action="store_true", help="one JSON object on stdout")
    ap.add_argument("--check", action="store_true", help="also compare with the compiled model")
    a = ap.parse_args(argv)
    d = derive()
    comp, diffs = compare_compact(d)
    out = {"equations (compact form; rho = 1 - R)": {k: str(v) for k, v in comp.items()},
           "max_abs_diff_derived_vs_compact": diffs,
           "derived_size_ops": {k: int(sp.count_ops(v)) for k, v in d.items() if k != "syms"},
           "heel_strike_condition": "clearance = 0 with phi < 0: phi = 2 theta, as for point feet",
           "point_foot_limit_exact": point_foot_limit(d)}
    if a.check:
        check(d, out)
    if a.json:
        print(json.dumps(out, default=float))
    else:
        for k, v in out.items():
            print(f"{k}: {v}")
    ok = all(out["point_foot_limit_exact"].values()) and max(diffs.values()) < 1e-12
    if a.check:
        ok = ok and max(out["kernel_vs_sympy_max_rel_diff"].values()) < 1e-12 and all(
            f.get("diff", 1.0) < 1e-8 for f in out["fixed_points"])
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
