"""Benchmark of the cell-mapping basin (issue 3): cells per second for the passive and the k = 100 walker at
grid 1000x1000, and how the time grows with the grid size. Prints one JSON object on stdout.

    PYTHONPATH=. .venv/bin/python bench/basin.py [--grids 125 250 500 1000] [--repeat 1]

Timings include mapping every cell (compiled Dormand-Prince with heel-strike location, both cores), Hsu's
sequence following, and the attractor refinement; numba compilation is excluded (a warm-up run first).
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
    args = ap.parse_args()
    import numba

    from mike_ros.analysis import cellmap, stepmap
    from mike_ros.models.simplest import SimplestParams

    cases = {"passive": SimplestParams(gamma=0.004), "k100": SimplestParams(gamma=0.004, k=100.0)}
    t0 = time.perf_counter()
    for p in cases.values():  # warm-up: compile or load the cached kernels
        cellmap.simplest_basin(20, p)
    warm = time.perf_counter() - t0
    out = {"machine": {"cpus": os.cpu_count(), "numba_threads": numba.get_num_threads(),
                       "python": platform.python_version(), "numba": numba.__version__,
                       "load_average": list(os.getloadavg())},
           "warmup_seconds": warm, "rtol": stepmap.BASIN_RTOL, "scaling": {}}
    for name, p in cases.items():
        rows = []
        for n in args.grids:
            best = None
            for _ in range(args.repeat):
                t = time.perf_counter()
                tm = time.perf_counter()
                th, thd = cellmap.make_grid(n).centres()
                stepmap.step_map_batch(th, thd, p)
                t_map = time.perf_counter() - tm
                r = cellmap.simplest_basin(n, p)
                total = time.perf_counter() - t
                s = r.summary()
                rec = {"grid": n, "cells": n * n, "seconds": s["seconds"], "map_only_seconds": t_map,
                       "cells_per_second": n * n / s["seconds"], "fraction_of_feasible": s["fraction_of_feasible"]}
                if best is None or rec["seconds"] < best["seconds"]:
                    best = rec
                del total
            rows.append(best)
            print(f"{name} grid {n}: {best['seconds']:.2f} s, {best['cells_per_second']:.0f} cells/s",
                  file=sys.stderr, flush=True)
        out["scaling"][name] = rows
        big = [r for r in rows if r["grid"] == 1000]
        if big:
            out[f"{name}_1000"] = {"seconds": big[0]["seconds"], "cells_per_second": big[0]["cells_per_second"]}
    out["load_average_end"] = list(os.getloadavg())
    json.dump(out, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
