"""Issue 13, item 3: right answers on coarse grids. Hsu's cell mapping loses a basin thinner than a cell; the
direct method follows the true step map from every cell centre, and ``basin`` reports a resolution check."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from mike_ros.analysis import direct
from mike_ros.analysis.stepmap import BASIN_ATOL, BASIN_RTOL, step_map
from mike_ros.models.simplest import WALK, SimplestParams

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PASSIVE = SimplestParams(gamma=0.004)


@pytest.mark.parametrize("kernel", ["reference", "lanes"])
def test_kernel_matches_the_scalar_step_map(kernel):
    """Outcome and end state of the compiled iteration equal a plain loop over the scalar step map: bit for bit
    with the reference kernel, to round-off (1e-10, cells are 1e-3) with the lanes kernel (its in-line sin/cos
    are within 2 ulp of libm's); the outcomes and step counts exactly."""
    rng = np.random.default_rng(3)
    th = rng.uniform(0.14, 0.17, 40)
    thd = rng.uniform(-0.17, -0.14, 40)
    code, steps, period, th_e, thd_e = direct.iterate_until(th, thd, PASSIVE, n_max=60, kernel=kernel)
    tol = 0.0 if kernel == "reference" else 1e-10
    for i in range(th.size):
        a, b = th[i], thd[i]
        for n in range(int(steps[i])):
            r = step_map(a, b, PASSIVE, rtol=BASIN_RTOL, atol=BASIN_ATOL)
            if r.outcome != WALK:
                assert code[i] == r.outcome and n == steps[i] - 1
                break
            a, b = r.theta, r.theta_dot
        else:
            assert code[i] in (WALK, direct.UNRESOLVED)
            assert abs(a - th_e[i]) <= tol and abs(b - thd_e[i]) <= tol


def test_direct_converges_where_hsu_does_not():
    """Passive walker, gamma = 0.004 (a basin a few cells thin): at grid 300 Hsu's fraction is far below the
    finer-grid value and the check says so; direct simulation at grid 300 is within 10 % of grid 600."""
    chk = direct.resolution_check(300, PASSIVE)
    fine = direct.fraction(direct.direct_basin(600, PASSIVE))
    assert chk["direct_unresolved_cells"] == 0
    assert abs(chk["direct_fraction"] - fine) <= 0.10 * fine
    assert chk["hsu_fraction"] < 0.75 * fine
    assert chk["relative_uncertainty"] > 0.10 and chk["verdict"].startswith("UNDER-RESOLVED")
    # the direct method's own check (grid 150 against 300) reports its uncertainty instead of hiding it
    d300 = direct.direct_basin(300, PASSIVE)
    own = direct.resolution_check(300, PASSIVE, direct_result=d300)
    assert own["method"] == "direct" and own["relative_uncertainty"] == pytest.approx(
        abs(own["direct_fraction_half_grid"] - own["direct_fraction"]) / own["direct_fraction"])


def test_direct_finds_one_period1_attractor():
    d = direct.direct_basin(200, PASSIVE)
    atts = d.summary()["attractors"]
    assert len(atts) == 1 and atts[0]["period"] == 1
    from mike_ros.analysis.fixed_point import find_fixed_point

    fp = find_fixed_point(PASSIVE)
    assert abs(atts[0]["theta"] - fp.theta) < 1e-5 and abs(atts[0]["theta_dot"] - fp.theta_dot) < 1e-5


def test_cli_method_direct_reports_the_check():
    env = dict(os.environ, PYTHONPATH=REPO, MPLBACKEND="Agg")
    r = subprocess.run([sys.executable, "-m", "mike_ros.cli", "basin", "--method", "direct", "--grid", "120",
                        "--json", "--quiet"], capture_output=True, text=True, env=env, timeout=900, cwd=REPO)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["method"] == "direct" and out["unresolved_cells"] == 0
    c = out["resolution_check"]
    assert c["method"] == "direct" and c["direct_fraction"] == pytest.approx(out["fraction_of_feasible"])
    r = subprocess.run([sys.executable, "-m", "mike_ros.cli", "basin", "--model", "rimless", "--method", "direct",
                        "--grid", "50"], capture_output=True, text=True, env=env, timeout=300, cwd=REPO)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
