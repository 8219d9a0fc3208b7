"""Simple cell mapping after Hsu (1987), as described in Section II-D of Wisse et al. 2005.

The (theta, theta_dot) window is divided into N = n x n regular cells; failures go to z = 3 sink cells
(falling forward, falling backward, running) plus, for a window smaller than the feasible region, an
"outside" sink for images that leave the window while still able to walk. The step map S is applied to
each cell's centre (batched, both cores); the image cell is the cell containing S(centre). Sinks map to
themselves. Starting from cell 1, the sequence of images is followed until it ends in a sink, in a cell
already labelled (the sequence merges with that cell's group), or in a cell of the current sequence (a new
periodic group: a period-1 or period-k attractor). Every cell ends up labelled.

Dimensionless units (time in sqrt(l/g)). Cells whose centre lies outside Lines (1)-(3) (eqs. (6), (8),
theta > 0) are mapped too (they fail at once: running beyond Line 2, backward below Line 1) so that the
figure shows all regions; the basin is reported as a fraction of the *feasible* cells, as in Section III-A.
"""

import math
import os
import time
from dataclasses import dataclass

import numpy as np
from numba import njit

from mike_ros.analysis import feasible as fz
from mike_ros.errors import UserError
from mike_ros.models.simplest import BACKWARD, FORWARD, RUNNING, WALK

N_SINKS = 4  # forward, backward, running, outside
SINK_OF = {FORWARD: 0, BACKWARD: 1, RUNNING: 2}
SINK_NAMES = ("forward", "backward", "running", "outside")
MAX_GRID = 20000  # absolute cap (4e8 cells)
BYTES_PER_CELL = 200  # centres, step outputs, images, labels, Hsu work arrays and temporaries (measured ~150)


def _available_memory():
    """Bytes this process may still allocate: free RAM, and below the address-space limit
    (``ulimit -v`` / ``prlimit --as``) less what the process already maps, whichever is smaller."""
    try:
        avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        avail = 4e9
    try:
        import resource

        soft = resource.getrlimit(resource.RLIMIT_AS)[0]
        unlimited = soft == resource.RLIM_INFINITY or soft < 0
    except (ImportError, OSError, ValueError):
        unlimited = True
    if not unlimited:
        avail = min(avail, max(0, soft - _mapped_bytes()))
    return avail


def _mapped_bytes():
    """The process's virtual size (what RLIMIT_AS counts), from /proc/self/statm."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


@dataclass
class Grid:
    n_theta: int
    n_theta_dot: int
    theta_min: float
    theta_max: float
    theta_dot_min: float
    theta_dot_max: float

    @property
    def n(self):
        return self.n_theta * self.n_theta_dot

    @property
    def d_theta(self):
        return (self.theta_max - self.theta_min) / self.n_theta

    @property
    def d_theta_dot(self):
        return (self.theta_dot_max - self.theta_dot_min) / self.n_theta_dot

    def centres(self):
        """Cell centres, flattened row-major with theta_dot the slow index: (theta, theta_dot)."""
        th = self.theta_min + (np.arange(self.n_theta) + 0.5) * self.d_theta
        thd = self.theta_dot_min + (np.arange(self.n_theta_dot) + 0.5) * self.d_theta_dot
        TH, THD = np.meshgrid(th, thd)
        return TH.ravel(), THD.ravel()

    def cell_of(self, theta, theta_dot):
        """Cell index of points (-1 outside the window)."""
        i = np.floor((np.asarray(theta) - self.theta_min) / self.d_theta).astype(np.int64)
        j = np.floor((np.asarray(theta_dot) - self.theta_dot_min) / self.d_theta_dot).astype(np.int64)
        inside = (i >= 0) & (i < self.n_theta) & (j >= 0) & (j < self.n_theta_dot)
        return np.where(inside, j * self.n_theta + i, -1)

    def window(self):
        return [self.theta_min, self.theta_max, self.theta_dot_min, self.theta_dot_max]


def make_grid(n, window=None, foot_radius=0.0):
    """n x n cells over window (theta_min, theta_max, theta_dot_min, theta_dot_max; default: the feasible
    region's bounding box for feet of radius ``foot_radius``); checks memory."""
    if not isinstance(n, (int, np.integer)) or n < 4:
        raise UserError(f"grid must be an integer >= 4 cells per axis (got {n})")
    need = n * n * BYTES_PER_CELL
    avail = _available_memory()
    if n > MAX_GRID or need > 0.8 * avail:
        fit = int(min(MAX_GRID, math.sqrt(0.8 * avail / BYTES_PER_CELL)))
        hint = f"use --grid {fit} or less" if fit >= 4 else "free memory or raise the process's memory limit"
        raise UserError(f"grid {n}x{n} needs about {need / 1e9:.1f} GB of memory ({avail / 1e9:.2f} GB available "
                        f"to this process: free RAM and its address-space limit); {hint}")
    w = fz.default_window(foot_radius) if window is None else tuple(float(v) for v in window)
    if len(w) != 4 or not (w[0] < w[1] and w[2] < w[3]) or not all(math.isfinite(v) for v in w):
        raise UserError(f"window must be theta_min theta_max theta_dot_min theta_dot_max, increasing (got {w})")
    return Grid(n, n, *w)


def images(grid, code, th1, thd1, gamma, foot_radius=0.0):
    """Image cell of each cell: >= 0 a cell, -1-s sink s. Walking images outside the window are judged by
    the start-of-step checks (theta_dot >= 0 -> backward, f_v < 0 -> running, below Line 1 -> backward)."""
    img = np.full(code.shape, -1 - SINK_OF[BACKWARD], dtype=np.int64)
    for c, s in SINK_OF.items():
        img[code == c] = -1 - s
    w = code == WALK
    cell = grid.cell_of(th1[w], thd1[w])
    out = cell < 0
    if out.any():
        tho, thdo = th1[w][out], thd1[w][out]
        sink = np.full(tho.shape, -1 - SINK_NAMES.index("outside"), dtype=np.int64)
        if foot_radius == 0.0:
            fv = -np.cos(tho) * (thdo ** 2 - np.cos(tho - gamma))
        else:
            from mike_ros.models.simplest import contact_force_r

            fv = np.array([contact_force_r(a, b, gamma, foot_radius) for a, b in zip(tho, thdo)])
        back = (thdo >= 0) | (np.abs(thdo) <= fz.line1(tho, foot_radius))
        sink[back] = -1 - SINK_OF[BACKWARD]
        sink[fv < 0] = -1 - SINK_OF[RUNNING]
        cell[out] = sink
    img[w] = cell
    return img


@njit(cache=True)
def hsu_label(img, n_sinks):
    """Follow each cell's sequence of images (Section II-D). Returns (group, cyc_start, cyc_cells).

    group[i] in 0..n_sinks-1: the sink reached; >= n_sinks: periodic group (attractor) number.
    The cycle cells of attractor a (group n_sinks + a) are cyc_cells[cyc_start[a]:cyc_start[a + 1]]."""
    n = img.size
    group = np.full(n, -1, dtype=np.int64)  # -1 unlabelled, -2 on the current sequence
    pos = np.zeros(n, dtype=np.int64)
    path = np.empty(n, dtype=np.int64)
    cyc_cells = np.empty(n, dtype=np.int64)
    cyc_start = np.zeros(n + 1, dtype=np.int64)
    n_att = 0
    n_cyc = 0
    for i0 in range(n):
        if group[i0] != -1:
            continue
        m = 0
        j = i0
        while True:
            if j < 0:  # sink
                g = -1 - j
                break
            gj = group[j]
            if gj >= 0:  # merges with a labelled sequence
                g = gj
                break
            if gj == -2:  # closes a cycle: new attractor
                g = n_sinks + n_att
                for q in range(pos[j], m):
                    cyc_cells[n_cyc] = path[q]
                    n_cyc += 1
                n_att += 1
                cyc_start[n_att] = n_cyc
                break
            group[j] = -2
            pos[j] = m
            path[m] = j
            m += 1
            j = img[j]
        for q in range(m):
            group[path[q]] = g
    return group, cyc_start[: n_att + 1].copy(), cyc_cells[:n_cyc].copy()


@dataclass
class BasinResult:
    grid: Grid
    group: np.ndarray  # per cell
    feasible: np.ndarray  # per cell (bool)
    attractors: list
    seconds: float
    model: str
    params: dict
    first_code: np.ndarray = None

    @property
    def basin_mask(self):
        return self.group >= N_SINKS

    def label_image(self):
        """Per cell: 0 forward, 1 backward, 2 running, 3 outside, 4 basin (any attractor), as (n_thd, n_th)."""
        lab = np.where(self.group >= N_SINKS, N_SINKS, self.group)
        return lab.reshape(self.grid.n_theta_dot, self.grid.n_theta)

    def summary(self):
        g = self.grid
        basin = self.basin_mask
        feas = self.feasible
        n_feas = int(feas.sum())
        n_basin = int((basin & feas).sum())
        sinks = {name: int(((self.group == s) & feas).sum()) for s, name in enumerate(SINK_NAMES)}
        if sinks["outside"] == 0:
            sinks.pop("outside")
        return {
            "model": self.model,
            **self.params,
            "grid": g.n_theta,
            "window": g.window(),
            "cells": g.n,
            "feasible_cells": n_feas,
            "basin_cells": n_basin,
            "basin_cells_in_window": int(basin.sum()),
            "fraction_of_feasible": (n_basin / n_feas) if n_feas else 0.0,
            "attractors": self.attractors,
            "cell_cycles": getattr(self, "n_cell_cycles", len(self.attractors)),
            "sink_counts": sinks,
            "seconds": self.seconds,
        }


def _attractor_list(grid, group, cyc_start, cyc_cells, th_c, thd_c, feas, max_list=20):
    n_att = cyc_start.size - 1
    counts = np.bincount(group[group >= N_SINKS] - N_SINKS, minlength=n_att) if n_att else np.zeros(0, int)
    feas_counts = (np.bincount(group[(group >= N_SINKS) & feas] - N_SINKS, minlength=n_att) if n_att
                   else np.zeros(0, int))
    order = np.argsort(-counts, kind="stable")
    out = []
    for a in order[:max_list]:
        cells = cyc_cells[cyc_start[a]:cyc_start[a + 1]]
        out.append({
            "period": int(cells.size),
            "cells": [[float(th_c[c]), float(thd_c[c])] for c in cells[:16]],
            "basin_cells": int(counts[a]),
            "basin_cells_feasible": int(feas_counts[a]),
        })
    return out


def _iterate_with(step_fn, th, thd, n_iter, n_keep):
    """Fallback iteration with a batch step function (used for the rimless wheel's exact numpy map)."""
    alive = np.ones(th.size, bool)
    hth = np.full((n_keep, th.size), np.nan)
    hthd = np.full((n_keep, th.size), np.nan)
    for it in range(n_iter):
        code, th1, thd1, _ = step_fn(th, thd)
        alive &= code == WALK
        th = np.where(alive, th1, th)
        thd = np.where(alive, thd1, thd)
        q = it - (n_iter - n_keep)
        if q >= 0:
            hth[q], hthd[q] = th, thd
    return alive, hth, hthd


def refine_attractors(raw, step_fn, n_iter=400, max_refine=60, tol=1e-6, iterate_fn=None):
    """Merge the cell cycles that belong to one true attractor.

    Cell mapping is only as accurate as its cells (Section II-D): near a slowly contracting fixed point
    several neighbouring cells map onto themselves. Iterate the true step map from one cell of each cycle
    (the largest ``max_refine`` basins) and group cycles by the orbit they converge to; its period is found
    by comparing the last iterates."""
    if not raw:
        return []
    todo = raw[:max_refine]
    th = np.array([a["cells"][0][0] for a in todo])
    thd = np.array([a["cells"][0][1] for a in todo])
    n_keep = 17
    if iterate_fn is None:
        alive, hth, hthd = _iterate_with(step_fn, th, thd, n_iter, n_keep)
    else:
        alive, hth, hthd = iterate_fn(th, thd, n_iter, n_keep)
    hist = list(zip(hth, hthd))
    merged = []
    for i, a in enumerate(todo):
        if not alive[i]:
            entry = {"period": None, "theta": None, "theta_dot": None, "converged": False}
        else:
            period = None
            for p in range(1, 17):
                a0, b0 = hist[-1][0][i], hist[-1][1][i]
                a1, b1 = hist[-1 - p][0][i], hist[-1 - p][1][i]
                if abs(a0 - a1) < tol and abs(b0 - b1) < tol:
                    period = p
                    break
            orbit = sorted(((float(hist[-1 - q][0][i]), float(hist[-1 - q][1][i])) for q in range(period or 1)))
            entry = {"period": period, "theta": orbit[0][0], "theta_dot": orbit[0][1], "converged": period is not None,
                     "orbit": [list(o) for o in orbit]}
        for m in merged:
            if (m["converged"] and entry["converged"] and m["period"] == entry["period"]
                    and abs(m["theta"] - entry["theta"]) < 1e-4 and abs(m["theta_dot"] - entry["theta_dot"]) < 1e-4):
                m["basin_cells"] += a["basin_cells"]
                m["basin_cells_feasible"] += a["basin_cells_feasible"]
                m["cell_cycles"].append(a["period"])
                break
        else:
            entry.update({"basin_cells": a["basin_cells"], "basin_cells_feasible": a["basin_cells_feasible"],
                          "cell_cycles": [a["period"]], "cells": a["cells"]})
            merged.append(entry)
    for a in raw[max_refine:]:
        merged.append({"period": None, "theta": None, "theta_dot": None, "converged": False,
                       "basin_cells": a["basin_cells"], "basin_cells_feasible": a["basin_cells_feasible"],
                       "cell_cycles": [a["period"]], "cells": a["cells"]})
    for m in merged:
        m["cell_cycle_count"] = len(m["cell_cycles"])
        m["cell_periods"] = sorted(set(m.pop("cell_cycles")))
    merged.sort(key=lambda m: -m["basin_cells"])
    return merged


def cell_map(grid, step_fn, gamma, model, params, progress=None, iterate_fn=None, foot_radius=0.0, timings=None):
    """Run the cell mapping with ``step_fn(theta, theta_dot) -> (code, theta+, theta_dot+, t)``; the feasible
    region (the fraction's reference) is that of feet of radius ``foot_radius``.

    ``timings`` (a dict, optional) receives wall and CPU (``time.process_time``, all threads) seconds of the
    phases: ``map`` (cell centres and one step map per cell), ``label`` (image cells, Hsu's sequence following,
    the feasible mask, the attractor list) and ``refine`` (iterating the true map from the attractors)."""
    t0 = time.perf_counter()
    marks = [(time.perf_counter(), time.process_time())]
    th_c, thd_c = grid.centres()
    if progress:
        progress(f"mapping {grid.n} cells")
    code, th1, thd1, _ = step_fn(th_c, thd_c)
    marks.append((time.perf_counter(), time.process_time()))
    img = images(grid, code, th1, thd1, gamma, foot_radius)
    if progress:
        progress("following sequences")
    group, cyc_start, cyc_cells = hsu_label(img, N_SINKS)
    feas = fz.feasible(th_c, thd_c, foot_radius)
    raw = _attractor_list(grid, group, cyc_start, cyc_cells, th_c, thd_c, feas, max_list=10 ** 9)
    marks.append((time.perf_counter(), time.process_time()))
    atts = refine_attractors(raw, step_fn, iterate_fn=iterate_fn)[:20]
    marks.append((time.perf_counter(), time.process_time()))
    secs = time.perf_counter() - t0
    if timings is not None:
        for q, name in enumerate(("map", "label", "refine")):
            timings[f"{name}_s"] = marks[q + 1][0] - marks[q][0]
            timings[f"{name}_cpu_s"] = marks[q + 1][1] - marks[q][1]
    res = BasinResult(grid, group, feas, atts, secs, model, params, first_code=code)
    res.n_cell_cycles = len(raw)
    return res


def simplest_basin(n, params, window=None, rtol=None, atol=None, progress=None, kernel="lanes", timings=None):
    """Basin of attraction of the simplest walker (k = 0 passive, k > 0 hip spring), Figs. 4, 5, 7; with
    circular feet if ``params.foot_radius`` > 0 (fraction of that walker's feasible region).

    ``kernel``: the step map's batch kernel ("lanes" or "reference", :func:`mike_ros.analysis.stepmap.step_map_batch`;
    same labels). ``timings``: a dict that receives the seconds of the phases (see :func:`cell_map`)."""
    from mike_ros.analysis import stepmap

    stepmap.check_kernel(kernel)
    R = float(params.foot_radius)
    grid = make_grid(n, window, R)
    rt = stepmap.BASIN_RTOL if rtol is None else rtol
    at = stepmap.BASIN_ATOL if atol is None else atol

    def fn(th, thd):
        return stepmap.step_map_batch(th, thd, params, rt, at, kernel=kernel)

    def it(th, thd, n_iter, n_keep):
        return stepmap.iterate_batch(th, thd, n_iter, n_keep, params, rt, at)

    meta = {"gamma": params.gamma, "k": params.k, "phi_sp": params.phi_sp, "c": params.damping}
    if R:
        meta["foot_radius"] = R
    return cell_map(grid, fn, params.gamma, "simplest", meta, progress, iterate_fn=it, foot_radius=R,
                    timings=timings)


def rimless_basin(n, gamma, alpha, window=None, progress=None):
    """Basin of the rimless wheel (interspoke angle 2 alpha, Fig. 6) with its exact step map."""
    from mike_ros.models import rimless

    grid = make_grid(n, window)

    def fn(th, thd):
        return rimless.step_map_batch(th, thd, gamma, alpha)

    meta = {"gamma": gamma, "alpha": alpha}
    return cell_map(grid, fn, gamma, "rimless", meta, progress)
