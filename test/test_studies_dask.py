"""Studies on a real Dask cluster: a `dask scheduler` and two `dask worker` processes on localhost, started
and stopped by each test (own process groups, killed at every exit path by the ``procs`` fixture).

- the results equal the in-process run bit for bit;
- SIGKILL of one worker mid-study gives the same result (Dask reschedules its batch);
- SIGKILL of the client (``mike-ros basin --model mike``) mid-study, then ``--resume``: same result, and the
  store shows that no stored trial ran twice (run number per row, untouched partition files).
"""

import hashlib
import json
import os
import signal

import numpy as np
import pytest

from conftest import PYTHON, REPO, wait_for
from mike_ros.studies import engine, store

pytest.importorskip("distributed")
DASK = os.path.join(os.path.dirname(PYTHON), "dask")
GRID = 10  # Mike basin cells per axis in these tests (100 trials: batches of 1 cell keep the kills mid-study)


class Cluster:
    """A scheduler and ``n`` single-threaded workers (no nanny: the worker is the process we kill)."""

    def __init__(self, procs, tmp_path, n=2):
        self.procs = procs
        self.file = str(tmp_path / "scheduler.json")
        env = {"PYTHONPATH": REPO}
        logs = tmp_path / "dask-logs"
        logs.mkdir()
        self.scheduler = procs.start([DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                      "--scheduler-file", self.file], env=env,
                                     stdout=open(logs / "scheduler.out", "w"), stderr=subprocess_stdout())
        assert wait_for(lambda: _has_address(self.file) or self.scheduler.poll() is not None, timeout=120), \
            "scheduler did not write its file"
        assert self.scheduler.poll() is None, "scheduler exited"
        self.address = json.load(open(self.file))["address"]
        self.workers = [procs.start([DASK, "worker", "--scheduler-file", self.file, "--nthreads", "1", "--no-nanny",
                                     "--no-dashboard", "--death-timeout", "120", "--name", f"w{i}"], env=env,
                                    stdout=open(logs / f"w{i}.out", "w"), stderr=subprocess_stdout())
                        for i in range(n)]
        from distributed import Client

        with Client(self.address, timeout="60s") as c:
            c.wait_for_workers(n, timeout=180)  # observed: the scheduler has registered n workers


def subprocess_stdout():
    import subprocess

    return subprocess.STDOUT


def _has_address(path):
    try:
        return bool(json.load(open(path)).get("address"))
    except (OSError, ValueError):
        return False


@pytest.fixture(scope="module")
def study_parts(params):
    """The Mike basin study of these tests and its in-process reference result."""
    from mike_ros.analysis.mike_gait import fixed_point

    return [float(v) for v in fixed_point(params, 0.55)["x"]]


def _study(params, fp, batch_size=2):
    from mike_ros.studies import mike_basin as mb

    return mb.make_study(params, [0.55], GRID, batch_size=batch_size, fixed_points=[fp])[0]


@pytest.fixture(scope="module")
def reference(params, study_parts, tmp_path_factory):
    return engine.run_study(_study(params, study_parts), str(tmp_path_factory.mktemp("ref")), executor="inprocess",
                            quiet=True)


def test_scheduler_and_two_workers_equal_inprocess_bit_for_bit(procs, tmp_path, params, study_parts, reference):
    cl = Cluster(procs, tmp_path)
    res = engine.run_study(_study(params, study_parts), str(tmp_path / "s"), scheduler=cl.address, quiet=True)
    assert res.workers == 2 and res.executor.startswith("scheduler")
    assert engine.tables_identical(res.table, reference.table)
    assert engine.tables_identical(res.table, store.read_table(res.store), ignore=())  # memory == disk
    m = store.read_manifest(res.store)
    assert len({b["pid"] for b in m["batches"].values()}) == 2  # both workers computed batches
    # the tiled cell mapping on the same cluster: labels equal the single-process result
    from mike_ros.analysis import cellmap
    from mike_ros.models.simplest import SimplestParams
    from mike_ros.studies.cellmap_tiles import simplest_basin_tiled

    p = SimplestParams(gamma=0.004, k=100.0)
    tiled, run = simplest_basin_tiled(120, p, str(tmp_path / "tiles"), scheduler=cl.address, quiet=True,
                                      tile_cells=1000)
    assert run.computed_batches == 15
    assert np.array_equal(tiled.group, cellmap.simplest_basin(120, p).group)


def test_sigkill_of_a_worker_mid_study_gives_the_same_result(procs, tmp_path, params, study_parts, reference):
    cl = Cluster(procs, tmp_path)
    victim = cl.workers[0]
    st = _study(params, study_parts, batch_size=1)  # 100 batches
    state = {"killed_at": None}

    def kill_first_worker(b, info):
        if state["killed_at"] is None:
            os.killpg(victim.pid, signal.SIGKILL)
            victim.wait(timeout=30)
            state["killed_at"] = len(os.listdir(os.path.join(str(tmp_path), "s"))) - 1

    res = engine.run_study(st, str(tmp_path / "s"), scheduler=cl.address, quiet=True, on_batch=kill_first_worker)
    assert victim.returncode == -signal.SIGKILL
    assert state["killed_at"] is not None and state["killed_at"] < st.n_batches  # it died mid-study
    assert engine.tables_identical(res.table, reference.table, ignore=("_run",))


def _sha(path):
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


def test_sigkill_of_the_client_then_resume(procs, tmp_path, params, study_parts, reference):
    cl = Cluster(procs, tmp_path)
    out = str(tmp_path / "s")
    argv = [PYTHON, "-m", "mike_ros.cli", "basin", "--model", "mike", "--hip-pressure", "0.55", "--grid", str(GRID), "--batch-size", "1",
            "--step-downs", "", "--scheduler", cl.address, "--out", out, "--quiet", "--json"]
    log = open(tmp_path / "client1.out", "w")
    client = procs.start(argv, env={"PYTHONPATH": REPO}, stdout=log, stderr=log)

    def parts():
        return sorted(f for f in os.listdir(out) if f.startswith("part-")) if os.path.isdir(out) else []

    assert wait_for(lambda: len(parts()) >= 3 or client.poll() is not None, timeout=300), "no batch was stored"
    os.killpg(client.pid, signal.SIGKILL)
    client.wait(timeout=30)
    assert client.returncode == -signal.SIGKILL, open(tmp_path / "client1.out").read()[-2000:]
    before = {f: _sha(os.path.join(out, f)) for f in parts()}
    n_batches = GRID * GRID
    assert 3 <= len(before) < n_batches, "the client finished before it was killed: make the study longer"

    log2 = open(tmp_path / "client2.out", "w")
    again = procs.start(argv + ["--resume"], env={"PYTHONPATH": REPO}, stdout=log2, stderr=open(tmp_path / "c2.err", "w"))
    again.wait(timeout=600)
    assert again.returncode == 0, open(tmp_path / "c2.err").read()[-3000:]
    summary = json.load(open(tmp_path / "client2.out"))
    assert summary["engine"]["batches_resumed"] == len(before)
    assert summary["engine"]["batches_computed"] == n_batches - len(before)
    for f, h in before.items():
        assert _sha(os.path.join(out, f)) == h  # no stored batch was rewritten
    t = store.read_table(out)
    ids = t.column("trial_id").to_numpy()
    assert np.array_equal(ids, np.arange(n_batches))  # every trial exactly once
    runs = t.column("_run").to_numpy()
    stored_first = np.array([int(f[5:11]) for f in before])
    assert set(runs[stored_first].tolist()) == {1}
    assert set(np.delete(runs, stored_first).tolist()) == {2}
    m = store.read_manifest(out)
    assert m["complete"] and [r["run"] for r in m["runs"]] == [1, 2]
    assert m["runs"][1]["batches_before"] == len(before) and m["runs"][1]["submitted"] == n_batches - len(before)
    assert engine.tables_identical(t, reference.table, ignore=("_run",))


def test_installed_command_starts_a_local_cluster(tmp_path):
    """The installed `mike-ros` script (not `python -m`) runs a study on a LocalCluster: Dask spawns its
    workers, which re-import the main script, so the script must guard its entry with __main__."""
    from conftest import MIKE_ROS, run

    r = run([MIKE_ROS, "basin", "--model", "simplest", "--grid", "40", "--executor", "local", "--workers", "1",
             "--out", str(tmp_path / "store"), "--json", "--quiet"], timeout=600,
            env={"PYTHONPATH": REPO, "MPLBACKEND": "Agg"})
    assert r.returncode == 0, r.stderr[-2000:]
    assert "bootstrapping phase" not in r.stderr and "Nanny failed" not in r.stderr
    assert json.loads(r.stdout)["cells"] == 1600
