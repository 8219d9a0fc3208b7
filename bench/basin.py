"""Benchmark of the cell-mapping basin (issues 3, 13): cells per second for the passive and the k = 100 walker
at grid 1000x1000, where the time goes (step map versus labelling), and how it grows with the grid size.
Prints one JSON object on stdout.

    PYTHONPATH=. .venv/bin/python bench/basin.py [--grids 125 250 500 1000] [--repeat 1] [--kernels lanes reference]

Timings include mapping every cell (compiled Dormand-Prince with heel-strike location, both cores), Hsu's
sequence following, and the attractor refinement; numba compilation is excluded (a warm-up run first).
Per run: ``seconds`` (wall, all of it), ``cells_per_second`` (cells / seconds), ``map_s`` (cell centres and one
step map per cell), ``label_s`` (image cells, Hsu's sequence following, feasible mask, attractor list),
``refine_s`` (iterating the true map from the attractors), their shares of ``seconds``, and the same as CPU
seconds (``*_cpu_s``, ``time.process_time``: both threads; on a loaded machine wall time grows, CPU time much
less). ``--kernels``: the step-map kernels to time, alternately in one run ("lanes", the default, and
"reference", the kernel it is tested against); the labels of both are compared cell by cell.
"""

import argparse
import json
import os
import platform
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grids", type=int, nargs="*", default=[125, 250, 500, 1000])
    ap.add_argument("--repeat", type=int, default=1, help="best of N runs per point")
    ap.add_argument("--kernels", nargs="+", choices=["lanes", "reference"], default=["lanes"])
    args = ap.parse_args()
    import numba
    import numpy as np

    from mike_ros.analysis import cellmap, stepmap
    from mike_ros.models.simplest import SimplestParams

    cases = {"passive": SimplestParams(gamma=0.004), "k100": SimplestParams(gamma=0.004, k=100.0)}
    t0 = time.perf_counter()
    for p in cases.values():  # warm-up: compile or load the cached kernels (every one a timed run calls)
        for kern in args.kernels:
            cellmap.simplest_basin(20, p, kernel=kern)
            cellmap.refine_attractors([{"cells": [[0.15, -0.16]], "period": 1, "basin_cells": 1,
                                        "basin_cells_feasible": 1}], None,
                                      iterate_fn=lambda th, thd, a, b: stepmap.iterate_batch(th, thd, a, b, p))
    warm = time.perf_counter() - t0
    out = {"machine": {"cpus": os.cpu_count(), "numba_threads": numba.get_num_threads(),
                       "python": platform.python_version(), "numba": numba.__version__,
                       "load_average": list(os.getloadavg())},
           "warmup_seconds": warm, "rtol": stepmap.BASIN_RTOL, "kernels": args.kernels, "scaling": {}}
    for name, p in cases.items():
        rows = {kern: [] for kern in args.kernels}
        for n in args.grids:
            best = {}
            groups = {}
            for _ in range(args.repeat):
                for kern in args.kernels:
                    tim = {}
                    c0 = time.process_time()
                    r = cellmap.simplest_basin(n, p, kernel=kern, timings=tim)
                    cpu = time.process_time() - c0
                    s = r.summary()
                    secs = s["seconds"]
                    rec = {"kernel": kern, "grid": n, "cells": n * n, "seconds": secs, "cpu_seconds": cpu,
                           "cells_per_second": n * n / secs, "cells_per_cpu_second": n * n / cpu, **tim,
                           "map_share": tim["map_s"] / secs, "label_share": tim["label_s"] / secs,
                           "refine_share": tim["refine_s"] / secs,
                           "fraction_of_feasible": s["fraction_of_feasible"],
                           "load_average_1min": os.getloadavg()[0]}
                    groups[kern] = r.group
                    if kern not in best or rec["seconds"] < best[kern]["seconds"]:
                        best[kern] = rec
            if len(groups) > 1:
                ref = groups.get("reference")
                for kern, g in groups.items():
                    if ref is not None and kern != "reference":
                        best[kern]["label_diff_vs_reference"] = int(np.count_nonzero(g != ref))
            for kern in args.kernels:
                rows[kern].append(best[kern])
                b = best[kern]
                print(f"{name} {kern} grid {n}: {b['seconds']:.2f} s wall ({b['cpu_seconds']:.2f} s CPU), "
                      f"map {b['map_s']:.2f} s, label {b['label_s']:.2f} s, refine {b['refine_s']:.2f} s, "
                      f"{b['cells_per_second']:.0f} cells/s", file=sys.stderr, flush=True)
        out["scaling"][name] = rows if len(args.kernels) > 1 else rows[args.kernels[0]]
        for kern in args.kernels:
            big = [r for r in rows[kern] if r["grid"] == 1000]
            if big:
                key = f"{name}_1000" if kern == args.kernels[0] else f"{name}_1000_{kern}"
                out[key] = {k: big[0][k] for k in ("kernel", "seconds", "cpu_seconds", "cells_per_second", "map_s",
                                                   "label_s", "refine_s", "map_cpu_s", "label_cpu_s", "refine_cpu_s",
                                                   "map_share", "label_share", "refine_share")}
                if "label_diff_vs_reference" in big[0]:
                    out[key]["label_diff_vs_reference"] = big[0]["label_diff_vs_reference"]
    out["load_average_end"] = list(os.getloadavg())
    json.dump(out, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
