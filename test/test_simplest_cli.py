"""The simplest-walker commands through the CLI in a subprocess: JSON, PNG, one-line errors."""

import json
import os
import subprocess
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def cli(*args, timeout=300):
    env = dict(os.environ, PYTHONPATH=REPO, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "mike_ros.cli", *args], capture_output=True, text=True,
                          timeout=timeout, env=env, cwd=REPO)


def test_fixed_point_json():
    p = cli("fixed-point", "--model", "simplest", "--gamma", "0.004", "--json")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert set(d) >= {"theta", "theta_dot", "step_time", "eigenvalues", "stable"}
    assert abs(d["theta"] - 0.1534) < 1e-4 and abs(d["theta_dot"] + 0.1561) < 1e-4 and d["stable"]
    assert all(set(e) == {"re", "im"} for e in d["eigenvalues"]) and len(d["eigenvalues"]) == 2


def test_fixed_point_controlled_and_rimless():
    d = json.loads(cli("fixed-point", "--gamma", "0.004", "--k", "100", "--phi-sp", "0.3", "--json").stdout)
    assert d["stable"] and d["k"] == 100 and abs(d["theta"] - 0.1534) < 0.01
    d = json.loads(cli("fixed-point", "--model", "rimless", "--json").stdout)
    assert d["theta"] == 0.15 and abs(d["eigenvalues"][0]["re"] - 0.9126678074548391) < 1e-12


def test_basin_json_and_plot(tmp_path):
    png = tmp_path / "b.png"
    p = cli("basin", "--model", "simplest", "--gamma", "0.004", "--k", "50", "--grid", "120", "--json",
            "--plot", str(png))
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert set(d) >= {"grid", "window", "cells", "feasible_cells", "basin_cells", "fraction_of_feasible",
                      "attractors", "sink_counts", "seconds"}
    assert set(d["sink_counts"]) >= {"forward", "backward", "running"}
    assert d["grid"] == 120 and d["cells"] == 14400 and 0.2 < d["fraction_of_feasible"] < 0.8
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    d = json.loads(cli("basin", "--model", "rimless", "--grid", "100", "--json", "--quiet").stdout)
    assert d["model"] == "rimless" and d["fraction_of_feasible"] > 0.9


def test_bifurcation_plot(tmp_path):
    png = tmp_path / "f3.png"
    p = cli("bifurcation", "--gamma-min", "0.010", "--gamma-max", "0.0160", "--points", "8", "--orbit-points", "6",
            "--json", "--plot", str(png))
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert 0.0150 < d["period_doubling_gamma"] < 0.0152
    assert png.exists()


@pytest.mark.parametrize("args,needle", [
    (["fixed-point", "--gamma", "0"], "gamma"),
    (["fixed-point", "--gamma", "-0.01"], "gamma"),
    (["fixed-point", "--gamma", "0.3"], "beyond the last fixed point"),
    (["basin", "--gamma", "0.4", "--grid", "10"], "beyond the last fixed point"),
    (["basin", "--grid", "100000"], "memory"),
    (["basin", "--k", "-5", "--grid", "10"], "k must be >= 0"),
    (["fixed-point", "--k", "-1"], "k must be >= 0"),
    (["fixed-point", "--gamma", "nan"], "finite"),
    (["bifurcation", "--gamma-min", "0.01", "--gamma-max", "0.005"], "gamma-min"),
])
def test_bad_input_is_one_line(args, needle):
    p = cli(*args)
    assert p.returncode == 2
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, p.stderr
    assert needle in lines[0] and "Traceback" not in p.stderr
    assert p.stdout == ""
