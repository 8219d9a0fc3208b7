"""``mike-ros animate``: the stick figure of Mike walking, as a GIF (Pillow) or MP4 (imageio-ffmpeg's ffmpeg).

    mike-ros animate BAG [--t0 S --t1 S] --out walk.gif
    mike-ros animate --model mike --pressure 0.55 --steps 10 [--step-down H@X] --out walk.mp4

From a bag: its ``sim/markers`` (or, without them, ``sim/walker`` + ``joint_states``); the floor and its
step-down from the trial's ``/experiment/trial`` record. From the model: a closed-loop walk from the hand
launch (as ``mike-ros walk``). Drawn at true scale (see :mod:`mike_ros.analysis.animation`).
"""

import argparse
import json
import os
import sys

from mike_ros.errors import UserError


def main(argv, prog="mike-ros animate"):
    p = argparse.ArgumentParser(prog=prog, description="Draw Mike walking (stick figure, floor, step-downs) from a "
                                "bag or from the model, as .gif or .mp4.")
    p.add_argument("bag", nargs="?", help="an MCAP bag of a trial (sim/markers or sim/walker + joint_states)")
    p.add_argument("--model", choices=["mike"], help="animate the pure model instead of a bag")
    p.add_argument("--pressure", type=float, default=0.55, help="regulator pressure [MPa] (--model), default 0.55")
    p.add_argument("--steps", type=int, default=10, help="heel strikes to walk (--model), default 10")
    p.add_argument("--step-down", action="append", default=[], metavar="H@X",
                   help="a step-down of H m at x = X m (--model; repeatable)")
    p.add_argument("--t0", type=float, help="start this long after the trial's start [s]")
    p.add_argument("--t1", type=float, help="stop this long after the trial's start [s]")
    p.add_argument("--fps", type=float, default=15.0, help="frames per second of simulated time (default 15)")
    p.add_argument("--source", choices=["markers", "walker"], default="markers",
                   help="bag topic to draw from when both are there (default markers)")
    p.add_argument("--out", required=True, help="output file, .gif or .mp4")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    a = p.parse_args(argv)
    if (a.bag is None) == (a.model is None):
        raise UserError("give either a BAG or --model mike")
    from mike_ros.fsutil import check_output_file, require_regular_file

    ext = os.path.splitext(a.out)[1].lower()
    if ext not in (".gif", ".mp4"):
        raise UserError(f"--out {a.out}: give a .gif or .mp4 file name")
    check_output_file(a.out, "--out", ext)
    if not (0.5 <= a.fps <= 50):
        raise UserError(f"--fps {a.fps} must be between 0.5 and 50")
    if a.bag is not None:
        require_regular_file(a.bag, "bag")
    from mike_ros.analysis import animation as an
    from mike_ros.progress import bar

    if a.model:
        from mike_ros.commands.mike_commands import _step_down_arg
        from mike_ros.models.mike import check_pressure, load_params
        from mike_ros.models.terrain import Floor

        if not (1 <= a.steps <= 200):
            raise UserError(f"--steps {a.steps} must be between 1 and 200 for an animation")
        params = load_params()
        check_pressure(a.pressure, params)
        try:
            sd = [_step_down_arg(s) for s in a.step_down]
        except argparse.ArgumentTypeError as exc:
            raise UserError(str(exc)) from None
        floor = Floor(sd, leg_length=params.leg_length)
        with bar(total=a.steps, desc="walk", unit="step", quiet=a.quiet) as b:
            anim = an.frames_from_model(a.pressure, a.steps, floor=floor, fps=a.fps, params=params,
                                        progress=b.update)
    else:
        anim = an.frames_from_bag(a.bag, fps=a.fps, prefer=a.source)
        for w in anim.get("warnings", []):
            sys.stderr.write(f"{prog}: warning: {w}\n")
    if a.t0 is not None or a.t1 is not None:
        t00 = anim.get("t_origin", 0.0)  # a bag's sim clock runs on across resets
        anim = an.window(anim, None if a.t0 is None else t00 + a.t0, None if a.t1 is None else t00 + a.t1)
    with bar(total=len(anim["frames"]), desc="frames", unit="frame", quiet=a.quiet) as b:
        res = an.render(anim, a.out, progress=b.update)  # playback rate from the frames: real time
    out = dict(path=a.out, frames=res["frames"], simulated_s=res["seconds"], fps=res["fps"], source=anim["source"],
               fell=anim["fell"], fall_reason=anim["fall_reason"],
               step_downs=[dict(x_m=x, height_m=h) for x, h in anim["floor"].step_downs])
    if a.json:
        json.dump(out, sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        print(f"{a.out}: {res['frames']} frames, {res['seconds']:.2f} s of {anim['source']}"
              + (f"; fell ({anim['fall_reason']})" if anim["fell"] else ""))
    return 0
