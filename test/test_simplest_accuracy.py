"""Integration accuracy: compiled batched integrator vs a tight-tolerance scipy reference (DOP853 with events).

On a random sample of cells the first step is mapped by both; the cell's label from the reference is the
label of the cell its reference image lands in (the rest of the cell map is shared). >= 99.9 % agree.
"""

import numpy as np
import pytest

from mike_ros.analysis import cellmap
from mike_ros.analysis.stepmap import reference_step
from mike_ros.models.simplest import SimplestParams, WALK, _EV_HEEL, _advance_kernel, contact_force

N_SAMPLE = 1000


def _labels(res):
    return np.where(res.group >= cellmap.N_SINKS, cellmap.N_SINKS, res.group)


@pytest.mark.parametrize("k", [0.0, 100.0])
def test_labels_agree_with_reference_integrator(k):
    params = SimplestParams(gamma=0.004, k=k)
    res = cellmap.simplest_basin(400, params)
    lab = _labels(res)
    th, thd = res.grid.centres()
    rng = np.random.default_rng(2005)
    idx = rng.choice(res.grid.n, N_SAMPLE, replace=False)
    same_label = same_step = 0
    for i in idx:
        r = reference_step(th[i], thd[i], params)
        img = cellmap.images(res.grid, np.array([r.outcome], np.int8), np.array([r.theta]), np.array([r.theta_dot]),
                             params.gamma)[0]
        ref_label = min(res.group[img], cellmap.N_SINKS) if img >= 0 else -1 - img
        same_label += ref_label == lab[i]
        fast_img = cellmap.images(res.grid, res.first_code[i:i + 1], *_fast_image(res, params, i))[0]
        same_step += fast_img == img
    assert same_label >= 0.999 * N_SAMPLE
    assert same_step >= 0.995 * N_SAMPLE


def _fast_image(res, params, i):
    from mike_ros.analysis.stepmap import step_map_batch

    th, thd = res.grid.centres()
    _, a, b, _ = step_map_batch(th[i:i + 1], thd[i:i + 1], params)
    return a, b, params.gamma


def test_heel_strike_is_located_to_machine_precision():
    p = SimplestParams(gamma=0.004)
    th, thd = 0.1534, -0.1561
    y = np.array([th, thd, 2 * th, (1 - np.cos(2 * th)) * thd])
    code, t, h, ran = _advance_kernel(y, 0.0, 10.0, 0.05, p.gamma, 0.0, 0.0, 0.0, 1e-9, 1e-11)
    assert code == _EV_HEEL and not ran
    assert abs(y[2] - 2 * y[0]) < 1e-14  # g = phi - 2 theta at the located event
    assert y[2] < 0 and contact_force(y[0], y[1], p.gamma) > 0
    r = reference_step(th, thd, p, rtol=1e-12, atol=1e-13)
    assert r.outcome == WALK and abs(t - r.step_time) < 1e-7
