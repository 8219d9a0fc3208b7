"""Fixed points of the step map S (eq. (3)), their Jacobian (eq. (4)), continuation in gamma (Fig. 3).

Dimensionless units (time in sqrt(l/g)). Newton-Raphson on F(x) = S(x) - x with x = (theta, theta_dot)
(Section II-B); the Jacobian J = dS/dx of eq. (4) by central differences of the compiled step map at tight
tolerance; stability from the eigenvalues of J (Section II-C).

Two period-1 gaits exist for small slopes (Garcia et al. 1998): the *long*-period gait (stable for small
gamma, step time ~3.81) and the *short*-period gait (unstable, step time ~pi). Initial guesses come from
Garcia's small-slope asymptotics theta* ~ Theta0 gamma^(1/3) (long: Theta0 = 0.970956, Theta1 = -0.270837);
the short gait is found by Newton from a scan of theta_dot at the same theta.
"""

import math
from dataclasses import dataclass, field

import numpy as np

from mike_ros.analysis.stepmap import FIXED_ATOL, FIXED_RTOL, step_map
from mike_ros.errors import UserError
from mike_ros.models.simplest import WALK, SimplestParams

LONG_THETA0, LONG_THETA1 = 0.970956, -0.270837  # Garcia et al. 1998 asymptotics (PHYSICS_NOTES)


@dataclass
class FixedPoint:
    theta: float
    theta_dot: float
    step_time: float
    jacobian: np.ndarray
    eigenvalues: np.ndarray
    params: SimplestParams
    gait: str = "long"
    iterations: int = 0
    residual: float = 0.0

    @property
    def stable(self):
        return bool(np.all(np.abs(self.eigenvalues) < 1.0))

    def to_json(self):
        p = self.params
        return {
            "model": "simplest",
            "gamma": p.gamma,
            "k": p.k,
            "phi_sp": p.phi_sp,
            "c": p.damping,
            "gait": self.gait,
            "theta": self.theta,
            "theta_dot": self.theta_dot,
            "step_time": self.step_time,
            "eigenvalues": [{"re": float(e.real), "im": float(e.imag)} for e in self.eigenvalues],
            "stable": self.stable,
            "residual": self.residual,
        }


def _S(x, params):
    r = step_map(x[0], x[1], params, FIXED_RTOL, FIXED_ATOL)
    if r.outcome != WALK:
        return None, r
    return np.array([r.theta, r.theta_dot]), r


def jacobian(x, params, h=1e-6):
    """J of eq. (4) by central differences (each column: one perturbed initial condition)."""
    J = np.empty((2, 2))
    for j in range(2):
        d = np.zeros(2)
        d[j] = h
        fp, _ = _S(x + d, params)
        fm, _ = _S(x - d, params)
        if fp is None or fm is None:
            raise UserError("the step map is not defined around the fixed point (a neighbouring step fails)")
        J[:, j] = (fp - fm) / (2 * h)
    return J


def newton(x0, params, tol=1e-13, max_iter=40):
    """Newton-Raphson on S(x) - x = 0 from x0; returns (x, iterations, residual) or None."""
    x = np.array(x0, dtype=float)
    for it in range(max_iter):
        fx, _ = _S(x, params)
        if fx is None:
            return None
        F = fx - x
        res = float(np.max(np.abs(F)))
        if res < tol:
            return x, it, res
        try:
            J = jacobian(x, params, h=1e-7)
        except UserError:
            return None
        A = J - np.eye(2)
        try:
            dx = np.linalg.solve(A, -F)
        except np.linalg.LinAlgError:
            return None
        # damped step: keep theta > 0, theta_dot < 0
        lam = 1.0
        for _ in range(20):
            xn = x + lam * dx
            if xn[0] > 0 and xn[1] < 0:
                fn, _ = _S(xn, params)
                if fn is not None and np.max(np.abs(fn - xn)) < max(res, 1e-14) * 1.5 + 1e-12:
                    break
            lam *= 0.5
        x = x + lam * dx
    fx, _ = _S(x, params)
    if fx is None:
        return None
    res = float(np.max(np.abs(fx - x)))
    return (x, max_iter, res) if res < 1e-9 else None


def long_guess(gamma):
    th = LONG_THETA0 * gamma ** (1.0 / 3.0) + LONG_THETA1 * gamma
    return np.array([th, -th * (1.0 + 0.02)])


def _finish(x, it, res, params, gait):
    _, r = _S(x, params)
    J = jacobian(x, params)
    ev = np.linalg.eigvals(J)
    ev = ev[np.argsort(-np.abs(ev))]
    return FixedPoint(float(x[0]), float(x[1]), r.step_time, J, ev, params, gait, it, res)


def find_fixed_point(params=SimplestParams(), gait="long", guess=None):
    """The fixed point of ``gait`` ("long" or "short") at ``params``; UserError if there is none."""
    if gait not in ("long", "short"):
        raise UserError(f"gait must be 'long' or 'short' (got '{gait}')")
    if guess is not None:
        sol = newton(guess, params)
        if sol is None:
            raise UserError(f"Newton did not converge from {list(guess)} at gamma={params.gamma}")
        return _finish(*sol, params, gait)
    cands = find_all_fixed_points(params)
    if not cands:
        raise UserError(_no_fp_message(params))
    cands.sort(key=lambda fp: -fp.step_time)
    if gait == "long":
        return cands[0]
    if len(cands) < 2 or abs(cands[-1].step_time - cands[0].step_time) < 1e-3:
        raise UserError(f"no short-period gait found at gamma={params.gamma}; try the long gait")
    fp = cands[-1]
    fp.gait = "short"
    return fp


def _no_fp_message(params):
    if params.k == 0:
        return (f"no period-1 fixed point found at gamma={params.gamma} (the continued gaits end near "
                f"gamma={LAST_GAMMA_PASSIVE}; stable walking only below ~0.0151); give a smaller positive gamma")
    return (f"no period-1 fixed point at gamma={params.gamma}, k={params.k}, phi_sp={params.phi_sp}; "
            f"try a smaller slope or the paper's phi_sp=0.3")


# The last slope with a period-1 fixed point that natural-parameter continuation of the long gait reaches
# (0.0005 -> 0.2575 in 700 geometric steps): beyond ~0.2576 Newton no longer converges (the gait's largest
# eigenvalue is ~54 there). Stable period-1 walking ends much earlier, at the period doubling (~0.0151).
LAST_GAMMA_PASSIVE = 0.2575


def find_all_fixed_points(params):
    """All distinct period-1 fixed points found from a set of initial guesses (long/short, controlled)."""
    gamma = params.gamma
    base = long_guess(gamma)
    guesses = [base]
    if params.k > 0:
        guesses.append(np.array([params.phi_sp / 2, -params.phi_sp / 2]))
    th = base[0]
    for f in (0.95, 0.7, 0.85, 1.0, 1.15, 1.3, 1.6):  # the short gait: theta ~ 0.94 theta_long at small slopes
        for s in (1.08, 0.8, 0.95, 1.05, 1.2, 1.5):
            guesses.append(np.array([th * f, -th * f * s]))
    found = []
    for g in guesses:
        sol = newton(g, params, max_iter=25)
        if sol is None:
            continue
        x, it, res = sol
        if any(abs(fp.theta - x[0]) < 1e-7 and abs(fp.theta_dot - x[1]) < 1e-7 for fp in found):
            continue
        try:
            found.append(_finish(x, it, res, params, "long"))
        except UserError:
            continue
        if params.k == 0 and len(found) >= 2:
            break
    return found


@dataclass
class Branch:
    gait: str
    gamma: list = field(default_factory=list)
    theta: list = field(default_factory=list)
    theta_dot: list = field(default_factory=list)
    step_time: list = field(default_factory=list)
    eig_abs_max: list = field(default_factory=list)
    eig_min_re: list = field(default_factory=list)
    stable: list = field(default_factory=list)


def continuation(gamma_min, gamma_max, n=60, gait="long", params=SimplestParams(), progress=None):
    """Natural-parameter continuation of one gait in gamma (secant predictor, Newton corrector)."""
    gammas = np.geomspace(gamma_min, gamma_max, n) if gamma_min > 0 else np.linspace(gamma_min, gamma_max, n)
    br = Branch(gait)
    xs = []
    for i, g in enumerate(gammas):
        p = SimplestParams(gamma=float(g), k=params.k, phi_sp=params.phi_sp, c=params.c)
        if len(xs) >= 2:
            g1, g0 = br.gamma[-1], br.gamma[-2]
            guess = xs[-1] + (xs[-1] - xs[-2]) * (g - g1) / (g1 - g0)
        elif len(xs) == 1:
            guess = xs[-1]
        else:
            guess = None
        try:
            fp = find_fixed_point(p, gait=gait, guess=guess)
        except UserError:
            if guess is None:
                continue
            break
        xs.append(np.array([fp.theta, fp.theta_dot]))
        br.gamma.append(float(g))
        br.theta.append(fp.theta)
        br.theta_dot.append(fp.theta_dot)
        br.step_time.append(fp.step_time)
        br.eig_abs_max.append(float(np.max(np.abs(fp.eigenvalues))))
        br.eig_min_re.append(float(np.min(fp.eigenvalues.real)))
        br.stable.append(fp.stable)
        if progress:
            progress(i, len(gammas), g)
    return br


def period_doubling_gamma(lo=0.0140, hi=0.0160, tol=1e-6):
    """Slope where an eigenvalue of the long gait crosses -1 (bisection); returns gamma."""

    def crit(g):
        fp = find_fixed_point(SimplestParams(gamma=g), gait="long", guess=_pd_guess(g))
        return float(np.min(fp.eigenvalues.real)) + 1.0, fp

    f_lo, _ = crit(lo)
    f_hi, _ = crit(hi)
    if f_lo * f_hi > 0:
        raise UserError(f"no period doubling of the long gait between gamma={lo} and {hi}")
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        f_mid, _ = crit(mid)
        if f_mid * f_lo > 0:
            lo, f_lo = mid, f_mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


_PD_CACHE = {}


def _pd_guess(g):
    # continuation from the asymptotic guess keeps Newton on the long branch near the bifurcation
    if not _PD_CACHE:
        fp = find_fixed_point(SimplestParams(gamma=0.012), gait="long")
        _PD_CACHE[0.012] = np.array([fp.theta, fp.theta_dot])
        fp = find_fixed_point(SimplestParams(gamma=0.014), gait="long", guess=_PD_CACHE[0.012])
        _PD_CACHE[0.014] = np.array([fp.theta, fp.theta_dot])
    a, b = _PD_CACHE[0.012], _PD_CACHE[0.014]
    return b + (b - a) * (g - 0.014) / 0.002


def orbit_diagram(gammas, n_transient=150, n_keep=64, x0=None, progress=None):
    """Iterate S at each slope from the long gait (or x0) and keep the last theta values (Fig. 3 cascade).

    Returns a list of (gamma, array of theta) with an empty array when the walker falls."""
    out = []
    x = None
    for i, g in enumerate(gammas):
        p = SimplestParams(gamma=float(g))
        if x is None:
            try:
                fp = find_fixed_point(p, gait="long") if x0 is None else None
                x = np.array([fp.theta, fp.theta_dot]) if fp is not None else np.array(x0, float)
            except UserError:
                out.append((float(g), np.array([])))
                continue
        xs = []
        ok = True
        y = x.copy()
        for n in range(n_transient + n_keep):
            r = step_map(y[0], y[1], p, 1e-10, 1e-12)
            if r.outcome != WALK:
                ok = False
                break
            y = np.array([r.theta, r.theta_dot])
            if n >= n_transient:
                xs.append(r.theta)
        if ok:
            x = y
            out.append((float(g), np.array(xs)))
        else:
            out.append((float(g), np.array([])))
            x = None
        if progress:
            progress(i, len(gammas), g)
    return out


def check_gamma(gamma):
    """UserError unless 0 < gamma < the last passive fixed point."""
    if not (isinstance(gamma, (int, float)) and math.isfinite(gamma)) or gamma <= 0:
        raise UserError(f"gamma must be a positive slope in rad (got {gamma}); e.g. --gamma 0.004")
    if gamma > LAST_GAMMA_PASSIVE:
        raise UserError(f"gamma={gamma} is beyond the last fixed point of the simplest walker "
                        f"(gamma ~ {LAST_GAMMA_PASSIVE}); give 0 < gamma < {LAST_GAMMA_PASSIVE}")
