"""`mike-ros analyze BAG... [--json] [--plot DIR] [--hardware-only]`: offline Poincare analysis of bags.

Reads the bags alone (no simulator): heel-strike section states, the return map, a least-squares
fixed point and Jacobian per regulator pressure with its eigenvalues, steps to converge after the launch
and to recover after a step-down, and the step-down table when step-down bags are given. A bag with only
the hardware-contract topics (``foot_switches``, ``joint_states``, ``valve_command``) is analysed from
those; the output says which quantities were reconstructed and which could not be. See
:mod:`mike_ros.analysis.bag_analysis`.

A BAG may be a rosbag2 bag directory (with ``metadata.yaml``: one bag, its split files together) or a
directory of bags (each ``*.mcap`` analysed on its own). Damaged bags are analysed as far as they are
readable, and say so: a warning line per problem on stderr, a ``DAMAGED`` line in the report, and in the
JSON ``damaged``, ``warnings`` and ``messages_lost_estimate`` (per bag and in all). A trial whose bag lost
messages or its end gets no "walks" verdict (the fall may be among the lost messages); a fall that was
read still counts. Two recordings concatenated in one file are analysed as two bags (``FILE#1``,
``FILE#2``); the same recording given twice is analysed once. A bag that is not MCAP, or has nothing to
analyse, is one line on stderr; the exit status is 2 when no bag could be analysed.
"""

import glob
import json
import os
import sys

from mike_ros.errors import CliParser, UserError


def expand(paths):
    out = []
    for p in paths:
        if os.path.isdir(p) and os.path.isfile(os.path.join(p, "metadata.yaml")):
            out.append(p)  # one rosbag2 bag (its split files read together)
        elif os.path.isdir(p):
            files = sorted(glob.glob(os.path.join(glob.escape(p), "*.mcap")))
            if not files:
                raise UserError(f"no .mcap files in directory {p}")
            out.extend(files)
        else:
            from mike_ros.fsutil import require_regular_file

            out.append(require_regular_file(p, "bag"))  # a FIFO named x.mcap would block open() for ever
    return out


def text_report(res):
    from mike_ros.analysis.bag_analysis import bag_name

    lines = []
    for b in res["bags"]:
        name = bag_name(b)
        if not b.get("source"):
            continue
        p = b.get("pressure_mpa")
        h = b["step_down_m"]
        outcome = ("walks" if b.get("walked") else f"falls ({(b.get('fall') or {}).get('mode', '?')})") \
            if b.get("walked") is not None else (b.get("verdict_refused") or "outcome unknown")
        extra = ""
        if b.get("steps_to_converge") is not None:
            extra = f", converged (1%) from step {b['steps_to_converge']}"
        if b.get("steps_to_recover") is not None:
            extra = f", recovered (1%) {b['steps_to_recover']} steps after the step-down"
        lines.append(f"{name}: {b['source']}, {len(b.get('theta') or [])} heel strikes"
                     + (f", {p:.3f} MPa" if p is not None else "") + (f", step-down {h * 1e3:.3f} mm" if h else "")
                     + f": {outcome}{extra}")
        if b["damaged"]:
            lost = b["messages_lost_estimate"]
            lines.append(f"  DAMAGED: {len(b['warnings'])} problem(s) reading the bag"
                         + (f", at least {lost} message(s) lost" if lost else "")
                         + ("" if b["complete"] else ", its end is missing")
                         + "; the numbers above are from what was readable")
        if b["source"] == "hardware":
            lines.append("  reconstructed: " + "; ".join(b["reconstructed"]))
            lines.append("  not reconstructed: " + "; ".join(b["not_reconstructed"]))
    for f in res["fits"]:
        p = f.get("pressure_mpa")
        head = f"fit {f['source']} " + (f"{p:.3f} MPa" if p is not None else "(pressure unknown)")
        if "error" in f:
            lines.append(f"{head}: {f['error']}")
            continue
        fp = ", ".join(f"{n} = {v:.6g} +- {t:.2g}" for n, v, t in zip(f["coordinates"], f["fixed_point"],
                                                                     f["tolerance"]))
        eig = ", ".join(f"{re:.4f}" + (f"{im:+.4f}i" if abs(im) > 1e-12 else "") for re, im in f["eigenvalues"])
        lines.append(f"{head}: {f['n_pairs']} step pairs; fixed point {fp}; eigenvalues {eig} "
                     f"(max |lambda| {f['max_abs_eig']:.4f})"
                     + (f"; from damaged bag(s) {', '.join(f['damaged_bags'])}" if f.get("damaged_bags") else ""))
    if res["step_down_table"]:
        lines.append("step-down table: pressure [MPa], walks, largest survived [mm], smallest fall [mm]")
        for r in res["step_down_table"]:
            def mm(v):
                return "-" if v is None else f"{v * 1e3:.3f}"
            lines.append(f"  {r['pressure_mpa']:.3f}  {str(r['walks']):5}  {mm(r['max_step_down_m']):>7}  "
                         f"{mm(r['min_fall_m']):>7}")
    return "\n".join(lines)


def main(argv, prog="mike-ros analyze"):
    ap = CliParser(prog=prog, description=__doc__.split("\n\n")[0])
    ap.add_argument("bags", nargs="+", metavar="BAG", help="MCAP bag files or directories")
    ap.add_argument("--json", action="store_true", help="print the full result as JSON on stdout")
    ap.add_argument("--plot", metavar="DIR", help="write return_map.png, convergence.png (and step_down.png) here")
    ap.add_argument("--hardware-only", action="store_true",
                    help="ignore the simulator's topics (analyse as a bag from the real robot)")
    a = ap.parse_args(argv)
    if a.plot is not None:
        from mike_ros.fsutil import ensure_dir

        ensure_dir(a.plot, "--plot")
    from mike_ros.analysis.bag_analysis import analyze_bags, jsonable

    paths = expand(a.bags)
    res, errors = analyze_bags(paths, prefer="hardware" if a.hardware_only else "truth")
    for e in errors:
        print(f"{prog}: error: {e}", file=sys.stderr)
    useful = [b for b in res["bags"] if b.get("source")]
    from mike_ros.analysis.bag_analysis import bag_name

    for n in res["notes"]:
        print(f"{prog}: warning: {n}", file=sys.stderr)
    for b in res["bags"]:
        for w in b["warnings"]:
            print(f"{prog}: warning: {bag_name(b)}: {w}", file=sys.stderr)
        for pr in b["problems"]:
            print(f"{prog}: {'warning' if b.get('source') else 'error'}: {bag_name(b)}: {pr}", file=sys.stderr)
    if not useful:
        if not errors and not any(b["problems"] for b in res["bags"]):
            print(f"{prog}: error: nothing to analyse in the given bags", file=sys.stderr)
        return 2
    if a.plot:
        from mike_ros.analysis.report import plot_analysis

        for f in plot_analysis(res, a.plot):
            print(f"{prog}: wrote {f}", file=sys.stderr)
    if a.json:
        out = jsonable(res)
        json.dump(out, sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        print(text_report(res))
    return 0
