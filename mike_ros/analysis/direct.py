"""Direct simulation of cell centres: the basin without Hsu's cell-to-cell approximation (issue 13).

Simple cell mapping (Hsu 1987; paper Section II-D) replaces each state by the centre of its cell after every
step. A basin thinner than a cell is then lost: at grid 300 the passive basin of the simplest walker comes
out at 0.12 % of the feasible region, while following the true step map from every cell centre gives
0.22 % (0.20 % at grid 1000). Here each feasible cell centre is iterated with the step map S (eq. (3)) until
its orbit repeats within ``tol`` (period 1..16: it has converged to an attractor) or it fails (forward,
backward, running). Most cells fail in their first step, so this costs little more than one Hsu map.

Dimensionless units (time in sqrt(l/g)), as in :mod:`mike_ros.models.simplest`.
"""

import math
import time

import numpy as np
from numba import njit, prange

from mike_ros.analysis import feasible as fz
from mike_ros.analysis.cellmap import N_SINKS, SINK_OF, BasinResult, make_grid
from mike_ros.models.simplest import WALK, _step_one

UNRESOLVED = -1  # still walking after n_max steps without a repeating orbit
MAX_PERIOD = 16


@njit(cache=True, parallel=True)
def iterate_until_kernel(theta, theta_dot, gamma, k, c, phsp, R, rtol, atol, t_max, n_max, tol, spread_tol,
                         code_out, steps_out, period_out, th_out, thd_out):
    """Iterate S from each start until the orbit repeats (period <= MAX_PERIOD within tol) or fails.

    code_out: WALK (converged, period in period_out), a failure code, or UNRESOLVED; steps_out: steps taken;
    th_out/thd_out: the last state (on the attractor when converged)."""
    n = theta.size
    for i in prange(n):
        K = np.empty((8, 4))
        y = np.empty(4)
        ynew = np.empty(4)
        ytmp = np.empty(4)
        yev = np.empty(4)
        hth = np.empty(MAX_PERIOD + 1)
        hthd = np.empty(MAX_PERIOD + 1)
        th = theta[i]
        thd = theta_dot[i]
        code_out[i] = UNRESOLVED
        period_out[i] = 0
        steps_out[i] = n_max
        for it in range(n_max):
            code, th1, thd1, _t = _step_one(th, thd, gamma, k, c, phsp, R, rtol, atol, t_max, K, y, ynew, ytmp, yev)
            if code != WALK:
                code_out[i] = code
                steps_out[i] = it + 1
                break
            th = th1
            thd = thd1
            slot = it % (MAX_PERIOD + 1)
            hth[slot] = th
            hthd[slot] = thd
            found = 0
            for p in range(1, MAX_PERIOD + 1):
                if it - p < 0:
                    break
                s = (it - p) % (MAX_PERIOD + 1)
                if abs(hth[s] - th) < tol and abs(hthd[s] - thd) < tol:
                    found = p
                    break
            if found > 1:
                # a slowly spiralling approach to a fixed point can repeat at p > 1 before consecutive iterates
                # agree within tol: an "orbit" whose states all lie within spread_tol is the fixed point
                spread = 0.0
                for q in range(1, found):
                    s = (it - q) % (MAX_PERIOD + 1)
                    spread = max(spread, abs(hth[s] - th) + abs(hthd[s] - thd))
                if spread < spread_tol:
                    found = 1
            if found > 0:
                code_out[i] = WALK
                period_out[i] = found
                steps_out[i] = it + 1
                break
        th_out[i] = th
        thd_out[i] = thd


def iterate_until(theta, theta_dot, params, n_max=400, tol=1e-7, rtol=None, atol=None, kernel="lanes"):
    """Follow each start (arrays) to convergence or failure -> (code, steps, period, theta, theta_dot).

    ``kernel``: "lanes" (point feet: :func:`mike_ros.models.simplest_lanes.iterate_until_lanes_kernel`, the
    step map vectorised across starts) or "reference" (:func:`iterate_until_kernel`, one start at a time)."""
    from mike_ros.analysis import stepmap

    stepmap.check_kernel(kernel)
    theta = np.ascontiguousarray(theta, dtype=np.float64).ravel()
    theta_dot = np.ascontiguousarray(theta_dot, dtype=np.float64).ravel()
    n = theta.size
    code = np.empty(n, np.int8)
    steps = np.empty(n, np.int32)
    period = np.empty(n, np.int32)
    th = np.empty(n)
    thd = np.empty(n)
    g, k, c, ph, R = stepmap._pars(params)  # R: foot radius (0: point feet)
    rt = stepmap.BASIN_RTOL if rtol is None else rtol
    at = stepmap.BASIN_ATOL if atol is None else atol
    if kernel == "lanes" and R == 0.0 and int(n_max) >= 1:
        from mike_ros.models import simplest_lanes

        simplest_lanes.iterate_until_lanes_kernel(theta, theta_dot, g, k, c, ph, rt, at, stepmap.T_MAX, int(n_max),
                                                  float(tol), 1e3 * float(tol), code, steps, period, th, thd)
    else:
        iterate_until_kernel(theta, theta_dot, g, k, c, ph, R, rt, at, stepmap.T_MAX, int(n_max), float(tol),
                             1e3 * float(tol), code, steps, period, th, thd)
    return code, steps, period, th, thd


def _group_attractors(th, thd, period, conv, tol=1e-4):
    """Group converged end states into attractors (same period, states within tol): (label per start, list)."""
    label = np.full(th.size, -1, np.int64)
    atts = []
    idx = np.flatnonzero(conv)
    # an end state lies somewhere on its orbit: compare orbits by their period and the nearest end states
    for i in idx:
        for a, att in enumerate(atts):
            if att["period"] == period[i] and min(abs(th[i] - t) + abs(thd[i] - d) for t, d in att["states"]) < tol:
                label[i] = a
                att["basin_cells"] += 1
                if len(att["states"]) < att["period"] and all(abs(th[i] - t) + abs(thd[i] - d) > 1e-9
                                                              for t, d in att["states"]):
                    att["states"].append((float(th[i]), float(thd[i])))
                break
        else:
            label[i] = len(atts)
            atts.append({"period": int(period[i]), "states": [(float(th[i]), float(thd[i]))], "basin_cells": 1})
            if len(atts) > 50:  # pathological: many distinct orbits; the rest stay unlabelled attractors
                break
    return label, atts


def direct_basin(n, params, window=None, n_max=400, tol=1e-7, progress=None, kernel="lanes"):
    """Basin of the simplest walker by direct simulation of every feasible cell centre.

    Returns a :class:`~mike_ros.analysis.cellmap.BasinResult` (group: sink index for failures, N_SINKS + a for
    attractor a) with ``unresolved`` (cells still walking without convergence after ``n_max`` steps,
    counted as not in the basin) and ``method = "direct"``."""
    R = float(getattr(params, "foot_radius", 0.0))
    grid = make_grid(n, window, R)
    t0 = time.perf_counter()
    th_c, thd_c = grid.centres()
    feas = fz.feasible(th_c, thd_c, R)
    if progress:
        progress(f"direct simulation of {int(feas.sum())} feasible cell centres")
    code, steps, period, th_e, thd_e = iterate_until(th_c, thd_c, params, n_max, tol, kernel=kernel)
    group = np.full(grid.n, N_SINKS - 1, np.int64)  # placeholder, overwritten below
    for c, s in SINK_OF.items():
        group[code == c] = s
    conv = code == WALK
    unresolved = code == UNRESOLVED
    lab, atts = _group_attractors(th_e, thd_e, period, conv)
    group[conv] = N_SINKS + lab[conv]
    group[conv & (lab < 0)] = N_SINKS + len(atts)
    # unresolved cells are not in the basin; they are shown as "outside" and counted on their own
    group[unresolved] = N_SINKS - 1
    secs = time.perf_counter() - t0
    meta = {"gamma": params.gamma, "k": params.k, "phi_sp": params.phi_sp, "c": params.damping}
    if R:
        meta["foot_radius"] = R
    attractors = [{"period": a["period"], "theta": min(a["states"])[0], "theta_dot": min(a["states"])[1],
                   "orbit": [list(s) for s in sorted(a["states"])], "converged": True,
                   "basin_cells": a["basin_cells"], "basin_cells_feasible": int((feas & (lab == i)).sum())}
                  for i, a in enumerate(atts)]
    attractors.sort(key=lambda a: -a["basin_cells"])
    res = BasinResult(grid, group, feas, attractors, secs, "simplest", meta, first_code=code)
    res.method = "direct"
    res.unresolved = int((unresolved & feas).sum())
    res.steps_mean = float(steps[feas].mean()) if feas.any() else 0.0
    res.n_cell_cycles = len(atts)
    return res


def fraction(res):
    """Basin fraction of the feasible cells of a basin result."""
    s = res.summary()
    return s["fraction_of_feasible"]


def resolution_check(n, params, window=None, hsu_fraction=None, direct_result=None, progress=None, kernel="lanes"):
    """How far a grid-``n`` basin fraction can be trusted: Hsu's cell mapping and direct simulation of the
    cell centres, each at grid n and n/2. ``relative_uncertainty`` is for the method that was reported
    (``direct_result`` given: direct, else Hsu): for direct, |f(n) - f(n/2)| / f(n); for Hsu, its distance to
    the direct fraction of the same cell centres, |f_hsu(n) - f_direct(n)| / f_direct(n)."""
    from mike_ros.analysis import cellmap

    half = max(2, n // 2)
    if hsu_fraction is None:
        hsu_fraction = fraction(cellmap.simplest_basin(n, params, window, kernel=kernel))
    hsu_half = fraction(cellmap.simplest_basin(half, params, window, kernel=kernel))
    d = (direct_result if direct_result is not None
         else direct_basin(n, params, window, progress=progress, kernel=kernel))
    f_direct = fraction(d)
    f_direct_half = fraction(direct_basin(half, params, window, kernel=kernel))

    def rel(a, b):
        return abs(a - b) / b if b > 0 else (0.0 if a == b else math.inf)

    if direct_result is not None:
        method, f, unc = "direct", f_direct, rel(f_direct_half, f_direct)
    else:
        method, f = "hsu", hsu_fraction
        unc = rel(hsu_fraction, f_direct)
    return {
        "method": method,
        "grid": n,
        "half_grid": half,
        "hsu_fraction": hsu_fraction,
        "hsu_fraction_half_grid": hsu_half,
        "direct_fraction": f_direct,
        "direct_fraction_half_grid": f_direct_half,
        "direct_unresolved_cells": d.unresolved,
        "relative_uncertainty": unc,
        "verdict": (f"resolved: the {method} fraction {100 * f:.3f} % is within 10 % by this check" if unc <= 0.10
                    else f"UNDER-RESOLVED: the {method} fraction {100 * f:.3f} % is uncertain by about "
                         f"{100 * unc:.0f} % (Hsu {100 * hsu_fraction:.3f} %, direct {100 * f_direct:.3f} % at grid {n}; "
                         f"Hsu {100 * hsu_half:.3f} %, direct {100 * f_direct_half:.3f} % at grid {half}); "
                         + ("use a finer grid" if method == "direct" else "use a finer grid or --method direct")),
    }
