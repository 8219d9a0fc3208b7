"""Cell-mapping basins (paper Section II-D, Figs. 4, 5, 7): Hsu's algorithm and the Done-when numbers."""

import numpy as np
import pytest

from mike_ros.analysis import cellmap
from mike_ros.analysis import feasible as fz
from mike_ros.analysis.fixed_point import find_fixed_point
from mike_ros.errors import UserError
from mike_ros.models.simplest import SimplestParams

_CACHE = {}


def basin(n, k=0.0, phi_sp=0.3, gamma=0.004):
    key = (n, k, phi_sp, gamma)
    if key not in _CACHE:
        _CACHE[key] = cellmap.simplest_basin(n, SimplestParams(gamma=gamma, k=k, phi_sp=phi_sp))
    return _CACHE[key]


def test_hsu_labels_sinks_merges_and_period_k_cycles():
    S = cellmap.N_SINKS
    # 0 -> 1 -> 2 -> 0 (period 3); 3 -> 1 (merges); 4 -> sink 'backward'; 5 -> 5 (period 1); 6 -> 4 (merges into sink)
    img = np.array([1, 2, 0, 1, -2, 5, 4], dtype=np.int64)
    group, cs, cc = cellmap.hsu_label(img, S)
    assert list(group) == [S, S, S, S, 1, S + 1, 1]
    assert list(np.diff(cs)) == [3, 1]
    assert sorted(cc[cs[0]:cs[1]]) == [0, 1, 2] and list(cc[cs[1]:cs[2]]) == [5]


def test_feasible_region_lines():
    assert abs(fz.THETA_CORNER - np.arccos(2 / 3)) < 1e-15
    assert abs(fz.line1(fz.THETA_CORNER) - fz.line2(fz.THETA_CORNER)) < 1e-12
    assert fz.feasible(0.2, -0.5) and not fz.feasible(0.2, -0.1) and not fz.feasible(0.2, -0.995)
    assert not fz.feasible(-0.1, -0.5)
    g = cellmap.make_grid(1000)
    th, thd = g.centres()
    area = fz.feasible(th, thd).sum() * g.d_theta * g.d_theta_dot
    assert abs(area - fz.feasible_area()) < 2e-3


def test_passive_basin_is_a_thin_sliver_and_converges_with_the_grid():
    f500 = basin(500).summary()["fraction_of_feasible"]
    f1000 = basin(1000).summary()["fraction_of_feasible"]
    # paper: 0.3 % of the maximally achievable basin; "a fraction of a percent"
    assert 0.0005 < f500 < 0.01 and 0.0005 < f1000 < 0.01
    assert abs(f1000 - f500) / f1000 < 0.20
    s = basin(1000).summary()
    # most feasible cells fall forward (Fig. 4: F is the large area), some backward, few run
    sc = s["sink_counts"]
    assert sc["forward"] > sc["backward"] > sc["running"] > 0
    att = s["attractors"][0]
    assert att["period"] == 1 and abs(att["theta"] - 0.1534) < 1e-4 and abs(att["theta_dot"] + 0.1561) < 1e-4


def test_passive_basin_lies_along_line_1_through_the_fixed_point():
    r = basin(500)
    th, thd = r.grid.centres()
    m = r.basin_mask
    # thin: within a narrow band around Line (1), the fixed point inside (Figs. 4, 5)
    assert np.all(np.abs(np.abs(thd[m]) - fz.line1(th[m])) < 0.06)
    fp = find_fixed_point(SimplestParams(gamma=0.004))
    c = r.grid.cell_of(fp.theta, fp.theta_dot)
    assert m[c]


def test_hip_spring_basin_grows_with_k():
    passive = basin(300).summary()["fraction_of_feasible"]
    fr = [basin(300, k=k).summary()["fraction_of_feasible"] for k in (25, 50, 100)]
    assert passive < 0.01 < fr[0] < fr[1] < fr[2]
    assert fr[2] > 0.5  # Fig. 7: k = 100 covers most of the feasible region
    # nested as in Fig. 7: each basin contains (nearly all of) the smaller ones
    m = [basin(300, k=k).basin_mask for k in (25, 50, 100)]
    assert (m[0] & ~m[1]).sum() < 0.01 * m[0].sum() and (m[1] & ~m[2]).sum() < 0.01 * m[1].sum()
    # the only walking attractor is the controlled fixed point, close to the passive one (Fig. 7 "+")
    for k in (25, 50, 100):
        a = basin(300, k=k).summary()["attractors"][0]
        assert a["period"] == 1 and abs(a["theta"] - 0.1534) < 0.01 and abs(a["theta_dot"] + 0.1561) < 0.01


def test_controlled_walker_walks_only_with_the_setpoint_in_front():
    """DESIGN.md sign trap: phi_sp = +0.3 (in front) walks; the wrong sign pulls the leg back and the basin collapses."""
    good = basin(300, k=100, phi_sp=0.3).summary()["fraction_of_feasible"]
    bad = basin(300, k=100, phi_sp=-0.3).summary()["fraction_of_feasible"]
    assert good > 0.5 and bad < 0.001


def test_k100_basin_at_grid_1000():
    r = basin(1000, k=100)
    s = r.summary()
    assert s["cells"] == 10 ** 6
    assert abs(s["fraction_of_feasible"] - basin(300, k=100).summary()["fraction_of_feasible"]) < 0.02
    assert set(s) >= {"grid", "window", "cells", "feasible_cells", "basin_cells", "fraction_of_feasible",
                      "attractors", "sink_counts", "seconds"}
    assert set(s["sink_counts"]) >= {"forward", "backward", "running"}


def test_grid_validation():
    with pytest.raises(UserError):
        cellmap.make_grid(100000)
    with pytest.raises(UserError):
        cellmap.make_grid(2)
    with pytest.raises(UserError):
        cellmap.make_grid(10, window=(0.5, 0.1, -1, 0))


def test_cell_mapping_finds_the_period_two_gait_beyond_the_doubling():
    """Section II-D: period-k gaits are attractors too; at gamma = 0.016 the long gait has doubled."""
    s = basin(400, gamma=0.016).summary()
    att = s["attractors"][0]
    assert att["converged"] and att["period"] == 2
    (a1, b1), (a2, b2) = att["orbit"]
    assert abs(a1 - a2) > 1e-3  # two distinct steps alternate


def test_attractor_iteration_copies_an_exact_cycle_bit_for_bit():
    """iterate_batch (the attractor refinement's kernel) stops computing once an iterate repeats one of the
    last 16 bit for bit and copies the cycle (issue 13): the history equals applying the step map n_iter times."""
    from mike_ros.analysis import stepmap
    from mike_ros.models.simplest import WALK

    p = SimplestParams(gamma=0.004, k=100.0)
    rng = np.random.default_rng(11)
    th = np.concatenate([[0.2003109, 0.2003], rng.uniform(0.1, 0.3, 10)])  # the k = 100 gait, and around it
    thd = np.concatenate([[-0.1998325, -0.2], rng.uniform(-0.35, -0.1, 10)])
    n_iter, n_keep = 400, 17  # the refinement's (its orbits reach an exact fixed point between ~150 and 400)
    alive, hth, hthd = stepmap.iterate_batch(th, thd, n_iter, n_keep, p)
    a, b, ok = th.copy(), thd.copy(), np.ones(th.size, bool)
    ref_th, ref_thd = np.full((n_keep, th.size), np.nan), np.full((n_keep, th.size), np.nan)
    for it in range(n_iter):  # the same step map, one iteration at a time
        code, a1, b1, _ = stepmap.step_map_batch(a, b, p, kernel="reference")
        ok &= code == WALK
        a, b = np.where(ok, a1, a), np.where(ok, b1, b)
        if it >= n_iter - n_keep:
            ref_th[it - (n_iter - n_keep)], ref_thd[it - (n_iter - n_keep)] = a, b
    assert np.array_equal(alive, ok) and alive.sum() >= 2
    assert np.array_equal(hth[:, alive], ref_th[:, alive]) and np.array_equal(hthd[:, alive], ref_thd[:, alive])
    cycled = [i for i in np.flatnonzero(alive) if any(hth[-1, i] == hth[-1 - q, i] and hthd[-1, i] == hthd[-1 - q, i]
                                                      for q in range(1, 17))]
    assert cycled  # orbits reach an exact cycle before the end, so the copy path ran (and gave the same history)
