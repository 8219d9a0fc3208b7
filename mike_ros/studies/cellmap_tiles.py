"""Hsu cell mapping of the simplest walker on the study engine, split into tiles.

The costly part of :func:`mike_ros.analysis.cellmap.cell_map` is the image of every cell (one step map
per cell centre); it is independent per cell, so it runs as a study: trial = cell (id = its index in the
row-major grid of :class:`~mike_ros.analysis.cellmap.Grid`), batch = a tile of consecutive cells. Each tile
returns the image cell (or sink) of its cells. The labelling (:func:`~mike_ros.analysis.cellmap.hsu_label`)
follows sequences across the whole grid, so it stays global: it runs once on the client over the images
read back in trial-id order. The labels are those of the single-process code, cell for cell: the same
centres (same floating-point expression), the same compiled step map (``kernel``, default the lane-batched
one, :mod:`mike_ros.models.simplest_lanes`), the same image rule.

Dimensionless units (time in sqrt(l/g)), as in :mod:`mike_ros.analysis.cellmap`.
"""

import time

import numpy as np

from mike_ros.studies.engine import Study

CELL_COST_S = 5e-6  # CPU seconds per cell (bench/basin.py: ~10^6 cells in a few seconds on two cores)


def _grid(ctx):
    from mike_ros.analysis.cellmap import Grid

    return Grid(*ctx["grid"])


def tile_centres(grid, ids):
    """Centres of cells ``ids``: the same expression as Grid.centres() (theta fast, theta_dot slow)."""
    i = ids % grid.n_theta
    j = ids // grid.n_theta
    th = grid.theta_min + (i.astype(np.float64) + 0.5) * grid.d_theta
    thd = grid.theta_dot_min + (j.astype(np.float64) + 0.5) * grid.d_theta_dot
    return th, thd


def trial_batch(ctx, ids, seeds):
    """Images of a tile of cells (>= 0 a cell, -1-s sink s) and their first-step outcome code."""
    from mike_ros.analysis import cellmap, stepmap
    from mike_ros.models.simplest import SimplestParams

    _one_thread_on_a_dask_worker()
    grid = _grid(ctx)
    params = SimplestParams(**ctx["params"])
    th, thd = tile_centres(grid, ids)
    code, th1, thd1, _ = stepmap.step_map_batch(th, thd, params, ctx["rtol"], ctx["atol"],
                                                kernel=ctx.get("kernel", "lanes"))
    R = float(getattr(params, "foot_radius", 0.0))  # circular feet (when the model has them)
    img = cellmap.images(grid, code, th1, thd1, params.gamma, R) if R else cellmap.images(grid, code, th1, thd1,
                                                                                         params.gamma)
    return {"image": img.astype(np.int64), "code": code.astype(np.int8)}


def _one_thread_on_a_dask_worker():
    """On a Dask worker the engine parallelises over tiles (one worker thread per core): run numba's
    prange kernel on one thread there so that workers do not oversubscribe the cores."""
    try:
        from distributed import get_worker

        get_worker()
    except (ImportError, ValueError):
        return
    import numba

    numba.set_num_threads(1)


def make_study(n, params, window=None, rtol=None, atol=None, tile_cells=None, kernel="lanes"):
    from dataclasses import asdict

    from mike_ros.analysis import cellmap, stepmap

    stepmap.check_kernel(kernel)
    R = float(getattr(params, "foot_radius", 0.0))
    grid = cellmap.make_grid(n, window, R) if R else cellmap.make_grid(n, window)
    rt = stepmap.BASIN_RTOL if rtol is None else rtol
    at = stepmap.BASIN_ATOL if atol is None else atol
    n_cells = grid.n
    if tile_cells is None:
        tile_cells = int(min(1_000_000, max(10_000, -(-n_cells // 64))))
    p = asdict(params)  # every field, so that a field added to SimplestParams travels to the workers too
    g = [grid.n_theta, grid.n_theta_dot, grid.theta_min, grid.theta_max, grid.theta_dot_min, grid.theta_dot_max]
    # the kernel is not part of the spec: both give the same images (test/test_basin_lanes.py)
    ctx = {"grid": g, "params": p, "rtol": rt, "atol": at, "kernel": kernel}
    spec = {"model": "simplest", "grid": g, "params": p, "rtol": rt, "atol": at}
    return Study(name="simplest-cellmap", n_trials=n_cells, batch_size=tile_cells, trial_batch=trial_batch,
                 context=ctx, spec=spec, cost_s=CELL_COST_S), grid


def simplest_basin_tiled(n, params, out, window=None, rtol=None, atol=None, tile_cells=None, progress=None,
                         kernel="lanes", **engine_kw):
    """:func:`mike_ros.analysis.cellmap.simplest_basin` with the images computed in tiles on the engine.

    Returns (BasinResult, StudyResult)."""
    from mike_ros.analysis import cellmap, stepmap
    from mike_ros.analysis import feasible as fz
    from mike_ros.studies.engine import run_study

    t0 = time.perf_counter()
    study, grid = make_study(n, params, window, rtol, atol, tile_cells, kernel)
    run = run_study(study, out, desc="cell images", **engine_kw)
    img = np.ascontiguousarray(run.table.column("image").to_numpy())
    code = run.table.column("code").to_numpy()
    if progress:
        progress("following sequences (global)")
    group, cyc_start, cyc_cells = cellmap.hsu_label(img, cellmap.N_SINKS)
    th_c, thd_c = grid.centres()
    R = float(getattr(params, "foot_radius", 0.0))
    feas = fz.feasible(th_c, thd_c, R) if R else fz.feasible(th_c, thd_c)
    raw = cellmap._attractor_list(grid, group, cyc_start, cyc_cells, th_c, thd_c, feas, max_list=10 ** 9)
    rt, at = study.context["rtol"], study.context["atol"]

    def fn(th, thd):
        return stepmap.step_map_batch(th, thd, params, rt, at, kernel=kernel)

    def it(th, thd, n_iter, n_keep):
        return stepmap.iterate_batch(th, thd, n_iter, n_keep, params, rt, at)

    atts = cellmap.refine_attractors(raw, fn, iterate_fn=it)[:20]
    meta = {"gamma": params.gamma, "k": params.k, "phi_sp": params.phi_sp, "c": params.damping}
    if R:
        meta["foot_radius"] = R
    res = cellmap.BasinResult(grid, group, feas, atts, time.perf_counter() - t0, "simplest", meta, first_code=code)
    res.n_cell_cycles = len(raw)
    return res, run
