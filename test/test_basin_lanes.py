"""Issue 13, item 2: the lane-batched step map (mike_ros/models/simplest_lanes.py) gives the cell mapping the
same labels as the reference kernel (one cell at a time, mike_ros/models/simplest.py), cell for cell, at
grids 300 and 1000, k = 0 and 100; the direct method too.

Both kernels run in each test (the reference is the implementation the labels were computed with before the
lanes kernel existed). Grid 1000 runs 10^6 cells through both kernels: ~15 s CPU for k = 100 and ~7 s for
k = 0 on an idle 2-core machine, a few times that under load; k = 100 (the benchmark's case) runs always,
k = 0 at grid 1000 with MIKE_ROS_LONG_TESTS=1.
"""

import math
import os

import numpy as np
import pytest

from mike_ros.analysis import cellmap, direct, stepmap
from mike_ros.models.simplest import WALK, SimplestParams

LONG = bool(os.environ.get("MIKE_ROS_LONG_TESTS"))


def _both(n, k):
    p = SimplestParams(gamma=0.004, k=k)
    ref = cellmap.simplest_basin(n, p, kernel="reference")
    new = cellmap.simplest_basin(n, p, kernel="lanes")
    return p, ref, new


@pytest.mark.parametrize("n,k", [(300, 0.0), (300, 100.0), (1000, 100.0),
                                 pytest.param(1000, 0.0, marks=pytest.mark.skipif(
                                     not LONG, reason="10^6 cells, both kernels; MIKE_ROS_LONG_TESTS=1 runs it"))])
def test_lanes_kernel_gives_the_reference_labels(n, k):
    p, ref, new = _both(n, k)
    assert np.array_equal(ref.first_code, new.first_code)  # every cell's first-step outcome
    assert np.array_equal(ref.group, new.group)  # every cell's label (sink or attractor number)
    a, b = ref.summary(), new.summary()
    for s in (a, b):
        s.pop("seconds")
    assert a == b  # fractions, sink counts, attractors (refined with the same iteration)
    assert a["basin_cells"] > 0 and a["cell_cycles"] >= 1


def test_lanes_step_map_equals_the_reference_to_round_off():
    """Same outcome for every cell and, for walking cells, the same post-impact state to round-off; failed
    cells' end states may differ more (a different step sequence after a rounding-level change), but only the
    outcome of a failed step enters the labels."""
    th, thd = cellmap.make_grid(200).centres()
    for k in (0.0, 100.0):
        p = SimplestParams(gamma=0.004, k=k)
        c0, a0, b0, t0 = stepmap.step_map_batch(th, thd, p, kernel="reference")
        c1, a1, b1, t1 = stepmap.step_map_batch(th, thd, p, kernel="lanes")
        assert np.array_equal(c0, c1)
        w = c0 == WALK
        assert w.sum() > 1000
        assert np.max(np.abs(a0[w] - a1[w])) < 1e-10 and np.max(np.abs(b0[w] - b1[w])) < 1e-10
        assert np.max(np.abs(t0[w] - t1[w])) < 1e-9
        assert not np.array_equal(a0[w], a1[w])  # two implementations, not one called twice


def test_in_line_sincos_is_within_two_ulp_of_libm():
    from numba import njit

    from mike_ros.models.simplest_lanes import _sincos

    @njit
    def ev(x, s, c):
        for i in range(x.size):
            s[i], c[i] = _sincos(x[i])

    x = np.concatenate([np.random.default_rng(5).uniform(-8.0, 8.0, 200_000), np.linspace(-1.6, 1.6, 20_001),
                        [0.0, -0.0, 1e-300, math.pi / 4, math.pi / 2, -math.pi]])
    s = np.empty_like(x)
    c = np.empty_like(x)
    ev(x, s, c)
    for mine, ref in ((s, np.sin(x)), (c, np.cos(x))):
        ulp = np.spacing(np.maximum(np.abs(ref), 1e-300))
        big = np.abs(ref) > 1e-3  # near a zero the relative error of any reduction by a rounded pi/2 grows
        assert np.max(np.abs(mine - ref)[big] / ulp[big]) <= 2.0
        assert np.max(np.abs(mine - ref)) < 1e-15


def test_unknown_kernel_is_one_line_user_error():
    from mike_ros.errors import UserError

    with pytest.raises(UserError, match="kernel must be one of"):
        stepmap.step_map_batch([0.2], [-0.3], kernel="fast")


@pytest.mark.parametrize("n,k", [(300, 0.0), (40, 100.0)])
def test_direct_method_lanes_kernel_gives_the_reference_labels(n, k):
    """Direct simulation of the cell centres (every basin cell iterated to convergence: at k = 100 that is
    ~150 s CPU at grid 300 with the reference kernel, so grid 40 there)."""
    p = SimplestParams(gamma=0.004, k=k)
    ref = direct.direct_basin(n, p, kernel="reference")
    new = direct.direct_basin(n, p, kernel="lanes")
    assert np.array_equal(ref.first_code, new.first_code)
    assert np.array_equal(ref.group, new.group)
    assert ref.unresolved == new.unresolved
    assert ref.summary()["fraction_of_feasible"] == new.summary()["fraction_of_feasible"] > 0
    th, thd = cellmap.make_grid(n).centres()
    feas = ref.feasible
    c0, s0, p0, a0, b0 = direct.iterate_until(th[feas], thd[feas], p, kernel="reference")
    c1, s1, p1, a1, b1 = direct.iterate_until(th[feas], thd[feas], p, kernel="lanes")
    assert np.array_equal(c0, c1) and np.array_equal(p0, p1)
    assert np.max(np.abs(s0.astype(int) - s1.astype(int))) <= 1  # a convergence test at tol may flip one step
    assert np.max(np.abs(a0 - a1)) < 1e-6 and np.max(np.abs(b0 - b1)) < 1e-6


def test_cli_kernel_reference_gives_the_same_basin():
    import json
    import subprocess
    import sys

    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = dict(os.environ, PYTHONPATH=repo, MPLBACKEND="Agg")
    outs = []
    for kern in ("lanes", "reference"):
        r = subprocess.run([sys.executable, "-m", "mike_ros.cli", "basin", "--k", "25", "--grid", "80", "--json",
                            "--quiet", "--no-check", "--kernel", kern], capture_output=True, text=True, env=env,
                           timeout=600, cwd=repo)
        assert r.returncode == 0, r.stderr
        o = json.loads(r.stdout)
        o.pop("seconds")
        outs.append(o)
    assert outs[0] == outs[1] and outs[0]["basin_cells"] > 0
    r = subprocess.run([sys.executable, "-m", "mike_ros.cli", "basin", "--grid", "20", "--kernel", "fast"],
                       capture_output=True, text=True, env=env, timeout=300, cwd=repo)
    assert r.returncode == 2 and "Traceback" not in r.stderr
