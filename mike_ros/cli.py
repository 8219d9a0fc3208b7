"""``mike-ros <command>``: one entry point, the same functions as ``ros2 run mike_ros <command>``.

Each command is a ``main(argv) -> int`` function in its own module, imported only when run so that
``mike-ros --help`` stays fast and ROS-free commands never load rclpy. The ``ros2 run`` executables
installed in ``lib/mike_ros/`` are two-line scripts that call :func:`run_command` with their own name.
"""

import argparse
import importlib
import sys

from mike_ros.errors import UserError

# name -> (module, one-line description). Order is the order of `mike-ros --help`.
COMMANDS = {
    "sim": ("mike_ros.nodes.sim", "simulator node: integrates Mike (or the simplest walker), publishes foot switches and joints"),
    "controller": ("mike_ros.nodes.controller", "valve-controller node: feet-forward hip switching and the 400 ms knee timer"),
    "experiment": ("mike_ros.nodes.experiment", "experiment node: launch and step-down protocols, one MCAP bag per trial"),
    "record": ("mike_ros.nodes.record", "record topics into a rosbag2-compatible MCAP file"),
    "replay": ("mike_ros.nodes.replay", "play an MCAP bag back onto the ROS graph"),
    "analyze": ("mike_ros.commands.analyze", "offline Poincare analysis of recorded bags (return map, fixed point, eigenvalues)"),
    "fixed-point": ("mike_ros.commands.fixed_point", "fixed point, step time and eigenvalues of a gait (simplest walker or Mike)"),
    "basin": ("mike_ros.commands.basin", "basin of attraction: cell mapping (simplest walker, rimless wheel) or Mike's section slice (on Dask)"),
    "bifurcation": ("mike_ros.commands.bifurcation", "fixed point versus slope and the period-doubling cascade (paper Fig. 3)"),
    "walk": ("mike_ros.commands.walk", "simulate N steps of Mike with a given regulator pressure (no ROS)"),
    "figures": ("mike_ros.commands.figures", "regenerate the paper's Figs. 3-7 as PNG files"),
    "uncertainty": ("mike_ros.commands.uncertainty", "Latin-hypercube uncertainty and sensitivity of Mike's gait over the EST parameters (on Dask)"),
    "demo": ("mike_ros.commands.demo", "the main job: launch protocol and step-down sweep, bags and report in runs/"),
}


def _load(name):
    module_name, _ = COMMANDS[name]
    return importlib.import_module(module_name)


def run_command(name, argv=None):
    """Run command ``name`` with ``argv``; map :class:`UserError` to one line and a non-zero exit."""
    prog = f"mike-ros {name}"
    if argv is None:
        argv = sys.argv[1:]
    try:
        module = _load(name)
        return int(module.main(list(argv), prog=prog) or 0)
    except UserError as exc:
        # one line, whatever the message holds (a value with a newline, a multi-line library message)
        print(f"{prog}: error: {' '.join(str(exc).split()) or type(exc).__name__}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        return 0


def build_parser():
    parser = argparse.ArgumentParser(
        prog="mike-ros",
        description="ROS 2 emulation of the biped Mike (Wisse et al., IEEE T-RO 2005) and its science.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="commands:\n" + "\n".join(f"  {n:<13} {d}" for n, (_, d) in COMMANDS.items())
        + "\n\n'mike-ros <command> --help' for a command's options.",
    )
    from mike_ros import __version__

    parser.add_argument("--version", action="version", version=f"mike_ros {__version__}")
    parser.add_argument("command", nargs="?", help="one of the commands below")
    parser.add_argument("args", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
    return parser


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser()
    if not argv or argv[0] in ("-h", "--help"):
        parser.print_help()
        return 0 if argv else 2
    if argv[0] == "--version":
        parser.parse_args(argv)
    name = argv[0]
    if name not in COMMANDS:
        print(f"mike-ros: error: unknown command '{name}'; run 'mike-ros --help' for the list", file=sys.stderr)
        return 2
    return run_command(name, argv[1:])


if __name__ == "__main__":
    sys.exit(main())
