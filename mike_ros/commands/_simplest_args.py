"""Shared argparse helpers of the simplest-walker commands (fixed-point, basin, bifurcation, figures)."""

import json
import math
import sys

from mike_ros.errors import CliParser, UserError


_Parser = CliParser  # argparse whose errors are UserErrors (one line, exit 2, through mike_ros.cli)


def parser(prog, description):
    return _Parser(prog=prog, description=description)


def defaults():
    """config/simplest.yaml, with the built-in values if the file cannot be found."""
    from mike_ros.config import load_yaml

    try:
        return load_yaml("simplest.yaml")
    except UserError:
        return {}


def finite(name, value):
    if value is not None and not math.isfinite(value):
        raise UserError(f"--{name} must be a finite number (got {value})")
    return value


def add_model_args(p, cfg, with_k=True):
    m = cfg.get("model", {})
    p.add_argument("--gamma", type=float, default=m.get("gamma", 0.004), help="slope in rad (default 0.004)")
    if with_k:
        p.add_argument("--k", type=float, default=m.get("k", 0.0), help="hip stiffness, eq. (10); 0 = passive")
        p.add_argument("--phi-sp", type=float, default=m.get("phi_sp", 0.3),
                       help="hip setpoint, rad in front of the stance leg (paper: 0.3)")
        p.add_argument("--c", type=float, default=m.get("c"), help="hip damping (default 2 sqrt(k), eq. (11))")


def add_foot_radius(p, cfg):
    p.add_argument("--foot-radius", type=float, default=cfg.get("model", {}).get("foot_radius", 0.0) or 0.0,
                   help="radius R of circular feet in leg lengths, 0 <= R < 1 (default 0: the paper's point feet; "
                        "Mike's arc feet: 0.2)")


def params_from(args):
    from mike_ros.models.simplest import SimplestParams

    for n in ("gamma", "k", "phi_sp", "c", "foot_radius"):
        finite(n.replace("_", "-"), getattr(args, n, None))
    if args.k < 0:
        raise UserError(f"hip stiffness k must be >= 0 (got {args.k}); k = 0 is the passive walker")
    from mike_ros.analysis.fixed_point import check_gamma

    check_gamma(args.gamma)
    R = getattr(args, "foot_radius", 0.0) or 0.0
    if not 0.0 <= R < 1.0:
        raise UserError(f"--foot-radius must be in [0, 1) leg lengths (got {R}); 0 = point feet")
    return SimplestParams(gamma=args.gamma, k=args.k, phi_sp=args.phi_sp, c=args.c, foot_radius=float(R))


def check_plot(args):
    """Refuse (one line, before any work) a ``--plot FILE`` that cannot be written as a PNG."""
    if getattr(args, "plot", None) is not None:
        from mike_ros.fsutil import check_output_file

        check_output_file(args.plot, "--plot", ".png")


def emit_json(obj):
    json.dump(obj, sys.stdout, indent=None, separators=(",", ": "))
    sys.stdout.write("\n")


def progress(msg):
    print(msg, file=sys.stderr, flush=True)
