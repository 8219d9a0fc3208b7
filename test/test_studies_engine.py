"""The study engine in-process: store, resume, batch-split independence, the tiled cell mapping.

The distributed executors (a real scheduler and workers, SIGKILLs) are in test_studies_dask.py."""

import json
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mike_ros.errors import UserError
from mike_ros.studies import engine, store


@pytest.fixture(scope="module")
def mike_fp(params):
    from mike_ros.analysis.mike_gait import fixed_point

    return [float(v) for v in fixed_point(params, 0.55)["x"]]


def _mike_study(params, fp, grid=4, batch_size=3):
    """A small slice centred on the fixed point: its inner cells walk, its outer ones fall (the walking band
    of the valve-flow model is too thin for a 4 x 4 grid over the default window)."""
    from mike_ros.studies import mike_basin as mb

    window = [fp[0] - 0.06, fp[0] + 0.06, fp[1] - 0.3, fp[1] + 0.3]
    return mb.make_study(params, [0.55], grid, batch_size=batch_size, fixed_points=[fp], max_steps=40,
                         window=window)[0]


def test_trial_seeds_are_per_trial_and_independent_of_the_split():
    ids = np.arange(100)
    s = engine.trial_seeds(7, ids)
    assert len(set(s.tolist())) == 100
    assert np.array_equal(engine.trial_seeds(7, ids[40:60]), s[40:60])
    assert not np.array_equal(engine.trial_seeds(8, ids), s)


def test_mike_basin_cells_do_not_depend_on_the_batch_split_or_model_reuse(params, mike_fp, tmp_path):
    """A process reuses one model for all its cells: every cell must still be a pure function of its own
    input, equal to the same cell run on a freshly built model."""
    from mike_ros.studies import mike_basin as mb

    st = _mike_study(params, mike_fp, batch_size=5)
    b = engine.run_study(st, str(tmp_path / "b"), executor="inprocess", quiet=True)
    fresh = []
    for i in range(st.n_trials):
        mb._MODELS.clear()
        ids = np.array([i], dtype=np.int64)
        fresh.append(mb.trial_batch(st.context, ids, engine.trial_seeds(st.seed, ids)))
    for col in ("outcome", "steps", "distance"):
        x = np.concatenate([f[col] for f in fresh])
        assert x.tobytes() == b.table.column(col).to_numpy().tobytes(), col
    out = b.table.column("outcome").to_numpy()
    assert out.shape == (16,) and set(out.tolist()) <= set(range(10))
    assert (out == mb.WALKS).any() and (out != mb.WALKS).any()  # the slice holds both walking and falling cells


class Crash(Exception):
    pass


def test_resume_after_a_crash_recomputes_no_stored_batch(params, mike_fp, tmp_path):
    st = _mike_study(params, mike_fp, grid=4, batch_size=2)  # 8 batches
    out = str(tmp_path / "s")
    seen = []

    def crash_after_three(b, info):
        seen.append(b)
        if len(seen) == 3:
            raise Crash()

    with pytest.raises(Crash):
        engine.run_study(st, out, executor="inprocess", quiet=True, on_batch=crash_after_three)
    files_before = {f: open(os.path.join(out, f), "rb").read() for f in os.listdir(out) if f.startswith("part-")}
    assert len(files_before) == 3
    # the manifest may lag the files (it is rewritten at most once a second): drop it, the files are the truth
    os.remove(os.path.join(out, store.MANIFEST))
    computed = []
    res = engine.run_study(st, out, executor="inprocess", quiet=True, resume=True,
                           on_batch=lambda b, info: computed.append(b))
    assert sorted(computed) == sorted(set(range(8)) - set(seen))
    for f, data in files_before.items():
        assert open(os.path.join(out, f), "rb").read() == data  # untouched
    ids = res.table.column("trial_id").to_numpy()
    assert np.array_equal(ids, np.arange(16))
    runs = res.table.column("_run").to_numpy()
    assert set(runs[np.isin(ids // 2, seen)].tolist()) == {1}
    assert set(runs[~np.isin(ids // 2, seen)].tolist()) == {2}
    ref = engine.run_study(st, str(tmp_path / "ref"), executor="inprocess", quiet=True)
    assert engine.tables_identical(res.table, ref.table)
    m = json.load(open(os.path.join(out, store.MANIFEST)))
    assert m["complete"] and m["runs"][-1]["batches_before"] == 3 and m["runs"][-1]["submitted"] == 5


def test_resume_refuses_another_study(params, mike_fp, tmp_path):
    out = str(tmp_path / "s")
    engine.run_study(_mike_study(params, mike_fp, grid=2, batch_size=2), out, executor="inprocess", quiet=True)
    with pytest.raises(UserError, match="another study"):
        engine.run_study(_mike_study(params, mike_fp, grid=3, batch_size=2), out, executor="inprocess", quiet=True,
                         resume=True)


def test_parquet_store_reads_with_plain_pyarrow(params, mike_fp, tmp_path):
    import pyarrow.parquet as pq

    out = str(tmp_path / "s")
    res = engine.run_study(_mike_study(params, mike_fp, grid=2, batch_size=1), out, executor="inprocess", quiet=True)
    t = pq.read_table(out).sort_by("trial_id")  # the manifest (_manifest.json) is skipped by Arrow
    assert t.num_rows == 4 and engine.tables_identical(t, res.table, ignore=())


# What runs where (issue 11: tiled labels == single-process labels):
# - every run (CI, `make test`): grid 300 in-process in 7 tiles that cut rows (below); a patch of cells as fine as
#   grid 1000's, with the default tile size (test_tiled_cell_mapping_at_grid_1000_resolution_...); a Hypothesis
#   property over grid sizes, windows, spring stiffness and tile sizes (test_tiled_cell_mapping_property);
#   grid 120 on a real `dask scheduler` + two workers (test_studies_dask.py);
# - MIKE_ROS_LONG_TESTS=1 only: the whole grid 1000 (10^6 cells, twice).
@pytest.mark.parametrize("grid", [300, pytest.param(1000, marks=pytest.mark.skipif(
    not os.environ.get("MIKE_ROS_LONG_TESTS"), reason="10^6 cells twice: minutes on a loaded 2-core machine; "
    "MIKE_ROS_LONG_TESTS=1 runs it"))])
def test_tiled_cell_mapping_labels_equal_the_single_process_result(grid, tmp_path):
    from mike_ros.analysis import cellmap
    from mike_ros.models.simplest import SimplestParams
    from mike_ros.studies.cellmap_tiles import simplest_basin_tiled

    p = SimplestParams(gamma=0.004, k=25.0)
    single = cellmap.simplest_basin(grid, p)
    tiled, run = simplest_basin_tiled(grid, p, str(tmp_path / "t"), executor="inprocess", quiet=True,
                                      tile_cells=grid * grid // 7 + 13)  # tiles that cut rows
    assert run.computed_batches == 7
    assert np.array_equal(single.group, tiled.group)
    s1, s2 = single.summary(), tiled.summary()
    s1.pop("seconds"), s2.pop("seconds")
    assert s1 == s2
    assert s1["basin_cells"] > 0


def _tiled_equals_single(grid, p, window, tile_cells, out):
    from mike_ros.analysis import cellmap
    from mike_ros.studies.cellmap_tiles import simplest_basin_tiled

    single = cellmap.simplest_basin(grid, p, window=window)
    tiled, run = simplest_basin_tiled(grid, p, out, window=window, executor="inprocess", quiet=True,
                                      tile_cells=tile_cells)
    assert np.array_equal(single.group, tiled.group)
    assert np.array_equal(single.first_code, tiled.first_code)
    s1, s2 = single.summary(), tiled.summary()
    s1.pop("seconds"), s2.pop("seconds")
    assert s1 == s2
    return single, run


def test_tiled_cell_mapping_at_grid_1000_resolution_with_the_default_tiles(tmp_path):
    """The long test's cells (grid 1000 over the default window: 0.00085 rad x 0.001 rad/s) on a 250 x 250
    patch around the k = 25 gait, tiled with the engine's default tile size: what grid 1000 adds over grid 300
    is the finer cells (longer sequences, more cells per cycle) and the default tiling, at 1/16 of its cost."""
    from mike_ros.analysis import cellmap, feasible as fz
    from mike_ros.models.simplest import SimplestParams

    p = SimplestParams(gamma=0.004, k=25.0)
    w = fz.default_window(0.0)
    d_th, d_thd = (w[1] - w[0]) / 1000, (w[3] - w[2]) / 1000
    gait = next(a for a in cellmap.simplest_basin(40, p).attractors if a["converged"])
    th0, thd0 = gait["theta"], gait["theta_dot"]
    window = (th0 - 125 * d_th, th0 + 125 * d_th, thd0 - 125 * d_thd, thd0 + 125 * d_thd)
    single, run = _tiled_equals_single(250, p, window, None, str(tmp_path / "t"))
    assert run.computed_batches == 7  # the default: 10^4-cell tiles (62 500 cells), the last one partial
    assert single.summary()["basin_cells"] > 0


# 5 examples, the same on every run (derandomize: a failure is reproducible, no example database written)
@settings(max_examples=5, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(grid=st.integers(4, 60), k=st.sampled_from([0.0, 25.0, 100.0]),
       window=st.tuples(st.floats(0.0, 0.3), st.floats(0.35, 0.85), st.floats(-1.0, -0.5), st.floats(-0.4, 0.0)),
       tile=st.integers(1, 4000))
def test_tiled_cell_mapping_property(grid, k, window, tile, tmp_path_factory):
    """Tiled == single process for any grid size, window, spring stiffness and tile size (one cell per tile
    up to the whole grid in one tile)."""
    from mike_ros.models.simplest import SimplestParams

    _tiled_equals_single(grid, SimplestParams(gamma=0.004, k=k), window, min(tile, grid * grid),
                         str(tmp_path_factory.mktemp("prop")))


@pytest.mark.parametrize("argv, needle", [
    (["basin", "--model", "mike", "--hip-pressure", "0.7"], "outside the regulator range"),
    (["basin", "--model", "mike", "--hip-pressure", "0.35,x"], "--hip-pressure"),
    (["basin", "--model", "mike", "--slice", "theta,foo"], "--slice"),
    (["basin", "--model", "mike", "--step-downs", "500"], "--step-downs"),
    (["basin", "--model", "mike", "--workers", "0"], "--workers"),
    (["basin", "--model", "mike", "--executor", "scheduler"], "--scheduler"),
    (["uncertainty", "--samples", "1"], "--samples"),
])
def test_study_commands_refuse_bad_input_in_one_line(argv, needle, capsys):
    from mike_ros.cli import main

    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"mike-ros {argv[0]}: error:") and needle in err[0], err


def test_uncertainty_study_reports_bands_and_a_ranking(tmp_path):
    """Three Latin-hypercube samples, in-process: every output has its 5/50/95 % and a ranking of all the
    varied parameters; the LHS plan is reproducible from its seed."""
    from mike_ros.config import load_yaml
    from mike_ros.studies import uncertainty as un

    cfg = load_yaml("mike.yaml")
    # the machinery needs walking samples among three: the mass and geometry estimates (ranges since issue 10
    # item 4; the foot-centre offset's range is mostly outside the band where the 0.55 MPa gait exists, -4..+8
    # mm) are held at their values, so the plan varies the muscle, valve, hip and knee estimates as before
    for sec in ("mass", "geometry"):
        for k, v in cfg[sec].items():
            if isinstance(v, dict) and "value" in v:
                cfg[sec][k] = v["value"]
    st, meta = un.make_study(cfg, 3, seed=3, p_step=0.1)
    st2, _ = un.make_study(cfg, 3, seed=3, p_step=0.1)
    assert st.spec_hash == st2.spec_hash and np.array_equal(st.context["X"], st2.context["X"])
    X = st.context["X"]
    for j, (lo, hi) in enumerate(meta["problem"]["bounds"]):
        assert np.all((X[:, j] >= lo) & (X[:, j] <= hi))
        assert len(set(np.floor((X[:, j] - lo) / (hi - lo) * 3).astype(int).tolist())) == 3  # one per stratum
    res = engine.run_study(st, str(tmp_path / "u"), executor="inprocess", quiet=True)
    ana = un.analyse(res.table, st, meta)
    assert ana["samples"] == 3
    for k in ("threshold_mpa", "max_step_down_m", "theta", "theta_dot"):
        o = ana["outputs"][k]
        assert o["n"] >= 1 and o["p5"] <= o["p50"] <= o["p95"], (k, o)
    th = ana["outputs"]["threshold_mpa"]
    assert 0.1 <= th["p5"] <= th["p95"] <= 0.55
    assert {s["parameter"] for s in ana["outputs"]["theta"]["sensitivity"]} == set(meta["problem"]["names"])


def test_tiled_cell_mapping_of_round_feet_equals_the_single_process_result(tmp_path):
    from mike_ros.analysis import cellmap
    from mike_ros.models.simplest import SimplestParams
    from mike_ros.studies.cellmap_tiles import simplest_basin_tiled

    if "foot_radius" not in SimplestParams.__dataclass_fields__:
        pytest.skip("this model has point feet only")
    p = SimplestParams(gamma=0.004, k=25.0, foot_radius=0.2)
    single = cellmap.simplest_basin(100, p)
    tiled, _ = simplest_basin_tiled(100, p, str(tmp_path / "t"), executor="inprocess", quiet=True, tile_cells=1700)
    assert np.array_equal(single.group, tiled.group)
    s1, s2 = single.summary(), tiled.summary()
    s1.pop("seconds"), s2.pop("seconds")
    assert s1 == s2 and s1["foot_radius"] == 0.2


def test_mike_basin_knee_regulator_held_while_the_hip_varies(tmp_path):
    """--knee-pressure holds the knee regulator (C, D) while --hip-pressure varies (A, B): the fixed point's
    knee pressures sit at the held value, the hip's at the varied one; a bad value is one line, exit 2."""
    import json

    from conftest import PYTHON, REPO, run

    cli = [PYTHON, "-m", "mike_ros.cli", "basin", "--model", "mike", "--grid", "3", "--step-downs", "",
           "--executor", "inprocess", "--quiet", "--json"]
    r = run(cli + ["--hip-pressure", "0.45", "--knee-pressure", "0.55", "--out", str(tmp_path / "s")],
            env={"PYTHONPATH": REPO}, cwd=REPO, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    out = json.loads(r.stdout)
    assert out["knee_pressure_mpa"] == 0.55 and "held at 0.55 MPa" in out["pressure_applies_to"]
    x = out["pressures"][0]["fixed_point"]
    assert abs(x[4] - 0.45e6) < 1e3 and abs(x[5] - 0.55e6) < 1e3 and abs(x[6] - 0.55e6) < 1e3
    r = run(cli + ["--knee-pressure", "nan", "--out", str(tmp_path / "t")], env={"PYTHONPATH": REPO}, cwd=REPO)
    assert r.returncode == 2 and "--knee-pressure" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
