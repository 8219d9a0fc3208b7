"""Shared plumbing of the rclpy nodes: the Jazzy main() idiom, parameter declaration with clear
errors, time conversion and QoS profiles. No physics and no control logic here."""

import argparse

from mike_ros.errors import UserError

ROS_ARGS_HELP = ("ROS arguments go after --ros-args, e.g. --ros-args -p time_mode:=lockstep "
                 "--params-file config/sim.yaml -r foot_switches:=/mike/foot_switches")


def split_ros_args(argv):
    """(our argv, ROS argv) — everything from ``--ros-args`` on belongs to rclpy."""
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        return argv[:i], argv[i:]
    return argv, []


def parse_cli(argv, prog, description, add_arguments=None):
    """argparse for a node: handles --help; returns (args, ros_argv)."""
    ours, ros_argv = split_ros_args(list(argv))
    parser = argparse.ArgumentParser(prog=prog, description=description, epilog=ROS_ARGS_HELP)
    if add_arguments:
        add_arguments(parser)
    args = parser.parse_args(ours)
    return args, ros_argv


def stamp_to_s(stamp):
    return stamp.sec + stamp.nanosec * 1e-9


def s_to_stamp(t):
    from builtin_interfaces.msg import Time

    ns = int(round(t * 1e9))
    if ns < 0:
        ns = 0
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def reliable_qos(depth=50):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def declare(node, name, default, description, read_only=False):
    """Declare a parameter; a value of the wrong type becomes a one-line UserError naming it.

    Float parameters also take integers (``-p knee_release_s:=1`` means 1.0 s)."""
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

    is_float = isinstance(default, float)
    descriptor = ParameterDescriptor(description=description, read_only=read_only, dynamic_typing=is_float)
    try:
        node.declare_parameter(name, default, descriptor)
    except (InvalidParameterTypeException, InvalidParameterValueException):
        raise UserError(f"parameter '{name}' has the wrong type ({type(default).__name__} expected: "
                        f"{description}); fix the --params-file or -p {name}:=...") from None
    value = node.get_parameter(name).value
    if is_float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise UserError(f"parameter '{name}' must be a number ({description}), got {value!r}; "
                            f"fix the --params-file or -p {name}:=...")
        value = float(value)
    return value


def default_params_args(*names):
    """``--ros-args --params-file <config>/<name>`` for the package's default parameter files, to be put
    before the user's own ROS arguments (later files and -p overrides win)."""
    from mike_ros.config import find_config

    args = ["--ros-args"]
    for name in names:
        args += ["--params-file", find_config(name)]
    return args


# Real-time execution, shared by the nodes on the realtime path (sim, controller); the same two knobs as
# ros2_control's controller_manager (thread_priority, lock_memory). Off by default: they need privileges
# (root, CAP_SYS_NICE or an rtprio/memlock ulimit) that a first run should not ask for.
REALTIME_PARAMS = {
    "realtime_priority": (0, "SCHED_FIFO priority 1-99 for all of the node's threads, DDS ones included "
                             "(0 = ordinary scheduling); needs root, CAP_SYS_NICE or 'ulimit -r'"),
    "lock_memory": (False, "mlockall() the process so that no page fault stalls a callback; needs root, "
                           "CAP_IPC_LOCK or 'ulimit -l'"),
}


def apply_realtime(node, priority, lock_memory):
    """Apply ``realtime_priority`` and ``lock_memory`` to the running process (after rclpy created its
    threads; threads started later inherit the policy). A refusal is a one-line UserError; ``declare`` has
    already refused values of the wrong type."""
    import ctypes
    import os

    if not 0 <= priority <= 99:
        raise UserError(f"parameter realtime_priority must be an integer 0-99 (0 = off), got {priority!r}")
    if priority:
        try:
            for tid in os.listdir("/proc/self/task"):
                os.sched_setscheduler(int(tid), os.SCHED_FIFO, os.sched_param(priority))
        except PermissionError:
            raise UserError(f"realtime_priority:={priority} refused by the system (SCHED_FIFO needs root, "
                            f"CAP_SYS_NICE or an rtprio limit: 'ulimit -r {priority}'); or use realtime_priority:=0") \
                from None
    if lock_memory:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.mlockall(1 | 2) != 0:  # MCL_CURRENT | MCL_FUTURE
            raise UserError(f"lock_memory:=true refused by the system ({os.strerror(ctypes.get_errno())}; needs "
                            f"root, CAP_IPC_LOCK or 'ulimit -l unlimited'); or use lock_memory:=false")
    if priority or lock_memory:
        node.get_logger().info(f"real-time execution: SCHED_FIFO priority {priority or 'off'}, memory "
                               f"{'locked' if lock_memory else 'not locked'}")


class StoppableNode:
    """Mixin for the package's rclpy ``Node`` subclasses: a SIGINT or SIGTERM asks the node to stop
    (:meth:`request_stop`) and its spin loop returns at the next check of :meth:`running`, so that
    ``close()`` still runs with a live context (its log lines reach /rosout, its last messages go out)
    and nothing is published on a context that is already shut down."""

    _stop_requested = False

    def request_stop(self):
        self._stop_requested = True

    def running(self):
        return not self._stop_requested and self.context.ok()


class _StopOnSignal:
    """SIGINT/SIGTERM handler of :func:`run_node`. The first signal asks a :class:`StoppableNode` to stop;
    before there is one (start-up), for other nodes, and on a second signal it raises KeyboardInterrupt."""

    def __init__(self):
        self.node = None
        self.count = 0

    def __call__(self, signum, frame):
        self.count += 1
        node = self.node
        if self.count == 1 and node is not None and hasattr(node, "request_stop"):
            node.request_stop()
            return
        raise KeyboardInterrupt


def run_node(make_node, ros_argv, prog, default_params=()):
    """The ``main()`` of every node (demo_nodes_py's idiom: init, build the node, spin, destroy it,
    ``try_shutdown``), with one difference: rclpy's own signal handlers are off. rclpy's SIGINT handler
    shuts the context down at once, wherever the node is, and a callback that publishes after that raises
    ``RCLError``, and a log line no longer reaches /rosout. Here SIGINT and SIGTERM (what ``ros2 launch``
    sends) ask the node to stop; it leaves its spin loop, closes with a live context, and only then is the
    context shut down.

    ``make_node``: a callable returning the node (a class or a factory). ``default_params``: config/
    files loaded first, so that a node started with no arguments runs with the package defaults and every
    value can still be overridden with --params-file or -p."""
    import gc
    import signal

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    ros_argv = (default_params_args(*default_params) if default_params else []) + list(ros_argv)
    try:
        rclpy.init(args=["mike_ros"] + ros_argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # malformed --ros-args
        raise UserError(f"bad ROS arguments {' '.join(ros_argv)!r}: {exc}") from None
    stopper = _StopOnSignal()
    old = {sig: signal.signal(sig, stopper) for sig in (signal.SIGINT, signal.SIGTERM)}
    node = None
    try:
        node = make_node()
        stopper.node = node
        # Everything imported and compiled so far (numba, numpy, rclpy: a large heap) is moved out of the
        # garbage collector's reach, so that a full collection never pauses a callback for tens of ms.
        gc.collect()
        gc.freeze()
        if stopper.count == 0:
            node.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        try:
            if node is not None:
                try:
                    node.close()
                except (UserError, KeyboardInterrupt):
                    raise
                except Exception as exc:  # e.g. the stats file cannot be written: one line, not a traceback
                    raise UserError(f"while stopping: {exc}") from None
                finally:
                    node.destroy_node()
        finally:
            rclpy.try_shutdown()
            for sig, handler in old.items():
                signal.signal(sig, handler)
    return 0


def warn_unknown_parameters(node, known):
    """Parameters given for this node that it does not declare are ignored with one warning line (the
    ROS convention: a shared ``/**:`` params file, ``qos_overrides.*`` keys, another node's settings)."""
    overrides = getattr(node, "_parameter_overrides", {}) or {}
    unknown = sorted(set(overrides) - set(known) - {"use_sim_time", "start_type_description_service"})
    if unknown:
        shown = ", ".join(unknown[:12]) + (f" and {len(unknown) - 12} more" if len(unknown) > 12 else "")
        node.get_logger().warn(f"ignoring {len(unknown)} parameter(s) this node does not declare: {shown}")
    return unknown
