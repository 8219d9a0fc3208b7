"""Benchmark of the study engine (issue 11). Prints one JSON line on stdout.

    PYTHONPATH=. nice -n 10 .venv/bin/python bench/studies.py [--grid 10] [--basin-grid 20]

- trials/s of one Mike basin study (grid x grid cells at 0.55 MPa, the same trials every time):
  in-process, and on a LocalCluster with 1 and with 2 single-threaded workers (the cluster is started and
  its workers warmed up first -- numba loads the compiled model once per process -- and the study then
  runs on it through the engine's scheduler path; the start-up is reported separately);
- scaling efficiency 1 -> 2 workers = (rate_2 / rate_1) / 2;
- engine overhead = in-process engine time / plain loop over the same trials - 1 (the plain loop calls
  the trial function directly on all ids: no batches, no Parquet, no manifest). Both paths are warmed
  first (one untimed run each), then run `--repeat` times alternately (plain first on even repetitions,
  engine first on odd ones, so that a drift of the machine's load hits both); the figure is the median
  over the repetitions, from CPU time (time.process_time: less affected by the other processes on a shared
  machine) and from wall time. The engine runs with its automatic batch size (a pilot measures the trial
  cost), and again with `--fixed-batch-size` (64) for comparison;
  `engine_overhead_paired` is the median of the per-repetition ratios, and `engine_overhead_direct` the
  median of (engine run CPU time - the CPU time the batches report inside the trial function) / the latter:
  the engine's own cost, free of the run-to-run noise of the trials' CPU time;
- wall time of a Mike basin slice on the LocalCluster of 2 workers: a basin_grid x basin_grid slice,
  extrapolated linearly in the number of cells to 100 x 100 when basin_grid < 100 (stated in the output).

Wall-clock figures depend on the machine's load: the load average before and after is part of the
output, with the CPU seconds the batches report.
"""

import argparse
import json
import logging
import os
import shutil
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _warm():
    """Load the compiled Mike model in a worker (numba cache) and run a step."""
    from mike_ros.analysis import mike_gait as mg
    from mike_ros.models.mike import load_params

    p = load_params()
    S = mg.StepMap(p, 0.55)
    S(mg.default_section_guess(S.pressure))
    return os.getpid()


def _cpu(res):
    return sum(b.get("cpu_seconds", 0.0) for b in res.manifest["batches"].values())


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    # 60 x 60: since the Mike model got ~1.6x faster a cell costs ~0.55 ms, and 900 cells (the former 30 x 30)
    # were ~0.5 s of work on one worker, where the cluster's task latency and start-up of the run weigh more
    # than in any real study (that small a study runs in-process by default). Measured near idle: 1 -> 2
    # workers 0.76 at 30 x 30 / batches of 32, 0.97 at 60 x 60 / batches of 64.
    ap.add_argument("--grid", type=int, default=60, help="cells per axis of the rate study (default 60: 3600 trials)")
    ap.add_argument("--fixed-batch-size", type=int, default=64,
                    help="cells per batch of the comparison run in-process and of the LocalCluster runs (default 64: "
                         "57 batches); the main in-process figure uses the engine's automatic size")
    ap.add_argument("--basin-grid", type=int, default=40, help="slice measured for the 100 x 100 estimate")
    ap.add_argument("--repeat", type=int, default=7, help="repetitions of the in-process figures (median)")
    args = ap.parse_args()
    import numpy as np
    from distributed import Client, LocalCluster

    from mike_ros.analysis.mike_gait import fixed_point
    from mike_ros.models.mike import load_params
    from mike_ros.studies import engine
    from mike_ros.studies import mike_basin as mb

    load0 = list(os.getloadavg())
    tmp = tempfile.mkdtemp(prefix="bench-studies-")
    try:
        params = load_params()
        _warm()
        fp = [float(v) for v in fixed_point(params, 0.55)["x"]]
        study = mb.make_study(params, [0.55], args.grid, batch_size=args.fixed_batch_size, fixed_points=[fp])[0]
        auto = mb.make_study(params, [0.55], args.grid, batch_size=None, fixed_points=[fp])[0]
        n = study.n_trials
        out = {"trials": n, "batch_size": "automatic in-process (inprocess_auto_batch_sizes)",
               "fixed_batch_size": study.batch_size, "trial": f"Mike basin cell, {args.grid}x{args.grid} slice at 0.55 MPa",
               "machine": {"cpus": os.cpu_count(), "load_average_start": load0}}

        # plain loop: the trial function on every id, nothing else. Same trials as the engine runs.
        ids = np.arange(n, dtype=np.int64)
        seeds = engine.trial_seeds(study.seed, ids)

        def plain():
            return mb.trial_batch(study.context, ids, seeds)

        runs = {"plain": plain,
                "engine": lambda d: engine.run_study(auto, d, executor="inprocess", quiet=True),
                "engine_fixed": lambda d: engine.run_study(study, d, executor="inprocess", quiet=True)}
        ref = plain()  # warm-up of the plain loop
        for name in ("engine", "engine_fixed"):  # warm-up of both engine paths (imports, pyarrow, the store)
            r = runs[name](os.path.join(tmp, f"warm-{name}"))
            assert np.array_equal(r.column("outcome"), ref["outcome"])
        times = {k: {"wall": [], "cpu": []} for k in runs}
        own = {"engine": [], "engine_fixed": []}  # CPU time of the run outside the trial function / inside it
        chosen = []
        for rep in range(args.repeat):
            order = ["plain", "engine", "engine_fixed"] if rep % 2 == 0 else ["engine_fixed", "engine", "plain"]
            for name in order:
                w, c = time.perf_counter(), time.process_time()
                r = runs[name]() if name == "plain" else runs[name](os.path.join(tmp, f"{name}{rep}"))
                times[name]["cpu"].append(time.process_time() - c)
                times[name]["wall"].append(time.perf_counter() - w)
                got = r["outcome"] if name == "plain" else r.column("outcome")
                assert np.array_equal(got, ref["outcome"])  # the same trials, the same results
                if name != "plain":
                    inside = _cpu(r)
                    own[name].append((times[name]["cpu"][-1] - inside) / inside)
                if name == "engine":
                    chosen.append(r.manifest["batch_size"])
                    r_in = r
        med = {k: {m: float(np.median(v[m])) for m in v} for k, v in times.items()}
        out["repetitions"] = args.repeat
        out["plain_loop_seconds"], out["plain_loop_cpu_seconds"] = med["plain"]["wall"], med["plain"]["cpu"]
        out["inprocess_seconds"], out["inprocess_cpu_seconds"] = med["engine"]["wall"], med["engine"]["cpu"]
        out["inprocess_auto_batch_sizes"] = chosen
        out["trials_per_s_inprocess"] = n / med["engine"]["wall"]
        out["trials_per_cpu_s_inprocess"] = n / med["engine"]["cpu"]
        out["engine_overhead"] = med["engine"]["cpu"] / med["plain"]["cpu"] - 1.0
        out["engine_overhead_wall"] = med["engine"]["wall"] / med["plain"]["wall"] - 1.0
        out[f"engine_overhead_batch{study.batch_size}"] = med["engine_fixed"]["cpu"] / med["plain"]["cpu"] - 1.0
        out[f"engine_overhead_wall_batch{study.batch_size}"] = med["engine_fixed"]["wall"] / med["plain"]["wall"] - 1.0
        paired = [e / p - 1.0 for e, p in zip(times["engine"]["cpu"], times["plain"]["cpu"])]
        out["engine_overhead_paired"] = float(np.median(paired))
        out["engine_overhead_wall_paired"] = float(np.median([e / p - 1.0 for e, p in zip(times["engine"]["wall"],
                                                                                        times["plain"]["wall"])]))
        out["engine_overhead_direct"] = float(np.median(own["engine"]))
        out[f"engine_overhead_direct_batch{study.batch_size}"] = float(np.median(own["engine_fixed"]))
        out["engine_overhead_direct_how"] = ("median of (CPU time of the engine run - CPU time inside the trial "
                                             "function, summed over its batches) / the latter: what the engine adds, "
                                             "without the noise of the trials' own CPU time between runs")
        out["engine_overhead_how"] = ("median CPU time (process_time) of the in-process engine run with the automatic "
                                      "batch size / median of the plain loop - 1, both warmed, alternated, "
                                      f"{args.repeat} repetitions; _wall: the same from wall time")
        out["inprocess_repetitions"] = {k: {m: [round(x, 4) for x in v[m]] for m in v} for k, v in times.items()}

        rates = {}
        for w in (1, 2):
            t = time.perf_counter()
            cluster = LocalCluster(n_workers=w, threads_per_worker=1, processes=True, dashboard_address=":0",
                                   silence_logs=logging.CRITICAL)
            client = Client(cluster)
            client.run(_warm)
            startup = time.perf_counter() - t
            try:
                t = time.perf_counter()
                r = engine.run_study(study, os.path.join(tmp, f"w{w}"), scheduler=cluster.scheduler_address, quiet=True)
                dt = time.perf_counter() - t
                assert engine.tables_identical(r.table, r_in.table)
                rates[w] = n / dt
                out[f"trials_per_s_local_{w}_worker{'s' if w > 1 else ''}"] = n / dt
                out[f"local_{w}_startup_seconds"] = startup
                out[f"local_{w}_batch_cpu_seconds"] = _cpu(r)
                out[f"local_{w}_seconds"] = dt
                if w == 2:
                    bg = args.basin_grid
                    sb = mb.make_study(params, [0.55], bg, fixed_points=[fp])[0]
                    t = time.perf_counter()
                    rb = engine.run_study(sb, os.path.join(tmp, "basin"), scheduler=cluster.scheduler_address, quiet=True)
                    tb = time.perf_counter() - t
                    est = tb * (100 * 100) / (bg * bg)
                    walks = float((rb.column("outcome") == mb.WALKS).mean())
                    out["basin_slice"] = {"grid": bg, "seconds": tb, "walk_fraction": walks,
                                          "batch_cpu_seconds": _cpu(rb),
                                          "seconds_100x100": est if bg < 100 else tb,
                                          "how": ("measured" if bg >= 100 else
                                                  f"extrapolated from {bg}x{bg} (x{(100 * 100) / (bg * bg):g} cells)")
                                          + " on a warmed LocalCluster of 2 workers, excluding start-up"}
            finally:
                client.close()
                cluster.close()
        out["scaling_efficiency_1_to_2"] = rates[2] / rates[1] / 2.0
        out["targets"] = {"scaling_efficiency_1_to_2": ">= 0.8", "engine_overhead": "<= 0.10"}
        out["machine"]["load_average_end"] = list(os.getloadavg())
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
