"""Shared plumbing of the rclpy nodes: the Jazzy main() idiom, parameter declaration with clear
errors, time conversion and QoS profiles. No physics and no control logic here."""

from mike_ros.errors import CliParser, UserError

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
    parser = CliParser(prog=prog, description=description, epilog=ROS_ARGS_HELP)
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
    """Declare a parameter; a value of the wrong type becomes a one-line UserError naming it, whether it
    came with ``-p`` or from a ``--params-file`` (see :func:`params_file_values`).

    Float parameters also take integers (``-p knee_release_s:=1`` means 1.0 s)."""
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException, \
        ParameterUninitializedException

    is_float = isinstance(default, float)
    file_values = params_file_values(node.get_name())
    if name in file_values:
        why = type_problem(file_values[name], default)
        if why:
            raise UserError(f"parameter '{name}' {why} ({description}), got {file_values[name]!r}; fix the "
                            f"--params-file")
    descriptor = ParameterDescriptor(description=description, read_only=read_only, dynamic_typing=is_float)
    try:
        node.declare_parameter(name, default, descriptor)
        value = node.get_parameter(name).value
    except (InvalidParameterTypeException, InvalidParameterValueException):
        raise UserError(f"parameter '{name}' has the wrong type ({type(default).__name__} expected: "
                        f"{description}); fix the --params-file or -p {name}:=...") from None
    except ParameterUninitializedException:  # e.g. -p name:=[]: an empty list has no type
        raise UserError(f"parameter '{name}' was given no value ({description}); fix the --params-file or "
                        f"-p {name}:=...") from None
    if is_float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise UserError(f"parameter '{name}' must be a number ({description}), got {value!r}; "
                            f"fix the --params-file or -p {name}:=...")
        value = float(value)
    return value


def type_problem(value, default):
    """Why ``value`` cannot be a parameter declared with ``default``, or None: the rules rclpy applies to
    ``-p`` (a float parameter also takes an integer; nothing else changes type)."""
    def kind(v):
        if isinstance(v, bool):
            return "bool"
        if isinstance(v, (int, float)):
            return "number" if isinstance(v, float) else "int"
        if isinstance(v, str):
            return "str"
        if isinstance(v, (list, tuple)):
            return "list"
        return type(v).__name__

    want = kind(default)
    got = kind(value)
    if want == "number" and got in ("number", "int"):
        return None
    if want == "list" and got == "list":
        if not default:
            return None
        for item in value:
            why = type_problem(item, default[0])
            if why:
                return f"must be a list whose items each {why.removeprefix('must ')}"
        return None
    if want != got:
        words = {"number": "be a number", "int": "be an integer", "bool": "be true or false", "str": "be text",
                 "list": "be a list"}
        return "must " + words.get(want, f"be of type {want}")
    return None


# The --params-file paths the user gave (not the package defaults), set by run_node. rcl keeps the first
# type a parameter had when several files set it: a wrong-typed value in a later file (``pressure_mpa:
# high`` under the node's own name) would silently lose against the defaults. So the files are read here
# too and every value this node gets from them is type-checked like -p.
_user_params_files = []
_file_values_cache = {}


def _node_key_matches(key, node_name):
    """Does params-file key ``key`` (``/**``, ``name``, ``/ns/name``, ``/**/name``) address this node?"""
    key = str(key)
    if key in ("/**", "**", "/*", "*"):
        return True
    parts = key.strip("/").split("/")
    return parts[-1] in (node_name, "*", "**")


def _flatten(d, prefix=""):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def params_file_values(node_name):
    """{parameter: value} that the user's --params-file files give node ``node_name`` (all of them)."""
    if node_name in _file_values_cache:
        return _file_values_cache[node_name]
    import yaml

    out = {}
    for path in _user_params_files:
        try:
            with open(path, encoding="utf-8") as f:
                data = yaml.safe_load(f)
        except (OSError, UnicodeDecodeError, yaml.YAMLError):
            continue  # rcl has already refused (or accepted) the file's syntax; nothing to add here
        for key, section in (data.items() if isinstance(data, dict) else ()):
            if _node_key_matches(key, node_name) and isinstance(section, dict):
                params = section.get("ros__parameters")
                if isinstance(params, dict):
                    out.update(_flatten(params))
    _file_values_cache[node_name] = out
    return out


def _set_user_params_files(ros_argv):
    files = [ros_argv[i + 1] for i, a in enumerate(ros_argv[:-1]) if a == "--params-file"]
    _user_params_files[:] = files
    _file_values_cache.clear()


# ---------------------------------------------------------------- declarative parameter rules
# Every node has a table {parameter: rule}; check_params() applies it to the declared values, whichever
# way they came (-p, --params-file, defaults), after declare() has checked their types. A rule is data:
# the physical or practical reason for a bound is in its `why`, and goes into the one-line refusal.


class Range:
    """A finite number within [lo, hi] (``lo_open``/``hi_open``: strict); ``why`` says where the bounds come from."""

    def __init__(self, lo=None, hi=None, lo_open=False, hi_open=False, why="", integer=False):
        self.lo, self.hi, self.lo_open, self.hi_open, self.why, self.integer = lo, hi, lo_open, hi_open, why, integer

    def describe(self):
        lo = "" if self.lo is None else f"{'>' if self.lo_open else '>='} {self.lo:g}"
        hi = "" if self.hi is None else f"{'<' if self.hi_open else '<='} {self.hi:g}"
        return " and ".join(x for x in (lo, hi) if x) or "finite"

    def check(self, name, value):
        import math

        if isinstance(value, bool) or not isinstance(value, (int, float)) or (self.integer and not isinstance(value, int)):
            return f"must be {'an integer' if self.integer else 'a number'}, got {value!r}"
        if not math.isfinite(value):
            return f"must be a finite number ({self.describe()}), got {value!r}"
        bad_lo = self.lo is not None and (value <= self.lo if self.lo_open else value < self.lo)
        bad_hi = self.hi is not None and (value >= self.hi if self.hi_open else value > self.hi)
        if bad_lo or bad_hi:
            return f"must be {self.describe()}{': ' + self.why if self.why else ''}; got {value!r}"
        return None


class OneOf:
    """One of a fixed set of strings."""

    def __init__(self, *choices):
        self.choices = choices

    def check(self, name, value):
        if value not in self.choices:
            return f"must be one of {', '.join(repr(c) for c in self.choices)}, got {value!r}"
        return None


class Each:
    """A list of at least ``min_len`` items, each passing ``rule``."""

    def __init__(self, rule, min_len=1, max_len=1000):
        self.rule, self.min_len, self.max_len = rule, min_len, max_len

    def check(self, name, value):
        if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
            return f"must be a list, got {value!r}"
        if not self.min_len <= len(value) <= self.max_len:
            return f"must have {self.min_len}-{self.max_len} entries, got {len(value)}"
        for i, item in enumerate(value):
            why = self.rule.check(name, item)
            if why:
                return f"entry {i}: {why}"
        return None


class TopicName:
    """A ROS topic name (rules of rcl's validation: https://design.ros2.org/articles/topic_and_service_names.html)."""

    def check(self, name, value):
        return topic_name_problem(value)


class OutputFile:
    """A file the node writes at exit ('' = none): refused at start if it could not be written then."""

    def check(self, name, value):
        if value == "":
            return None
        from mike_ros.fsutil import output_file_problem

        why = output_file_problem(value)
        return None if why is None else f"{value!r} {why}"


def topic_name_problem(name):
    """None if ``name`` is a valid ROS topic name (relative names allowed), else why not (rclpy's own
    validation: the same rules rcl applies when a publisher is created)."""
    if not isinstance(name, str):
        return f"must be a topic name (text), got {name!r}"
    if not name:
        return "is empty; give a topic name such as 'foot_switches' or '/mike/foot_switches'"
    from rclpy.exceptions import InvalidTopicNameException
    from rclpy.expand_topic_name import expand_topic_name
    from rclpy.validate_full_topic_name import validate_full_topic_name

    try:
        validate_full_topic_name(expand_topic_name(name, "node", "/"))
    except (InvalidTopicNameException, ValueError) as exc:
        import re

        why = (str(exc).strip().splitlines() or [""])[0]
        why = re.sub(r",? at \S+:\d+\s*$", "", why.split(" is invalid: ", 1)[-1])  # rcl's source location
        return f"{name!r} is not a valid ROS topic name: {why}"
    return None


def check_topic_name(name, what):
    """Raise a one-line UserError unless ``name`` is a valid ROS topic name; returns ``name``."""
    why = topic_name_problem(name)
    if why:
        raise UserError(f"{what} {why}")
    return name


def check_params(values, rules):
    """Apply ``rules`` ({name: rule}) to the declared ``values``; the first violation is a one-line UserError.

    Used for every parameter source alike: -p, --params-file and the package defaults."""
    for name, rule in rules.items():
        if name in values:
            why = rule.check(name, values[name])
            if why:
                raise UserError(f"parameter {name} {why}; fix -p {name}:=... or the --params-file")
    return values


# Rules of the parameters every realtime node has (see REALTIME_PARAMS below).
REALTIME_RULES = {
    "realtime_priority": Range(0, 99, integer=True, why="SCHED_FIFO priorities are 1-99 (0 = off)"),
}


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


def check_ros_args(ros_argv):
    """Refuse malformed ``-p name:=value`` and missing ``--params-file`` files before rcl sees them (rcl
    would log its own multi-line complaint on stderr besides raising)."""
    import yaml

    from mike_ros.fsutil import require_regular_file

    for i, a in enumerate(ros_argv):
        nxt = ros_argv[i + 1] if i + 1 < len(ros_argv) else None
        if a in ("-p", "--param"):
            name, sep, value = (nxt or "").partition(":=")
            if nxt is None or not sep or not name:
                raise UserError(f"-p needs NAME:=VALUE, got {nxt!r}; e.g. -p time_mode:=lockstep")
            try:
                yaml.safe_load(value)
            except yaml.YAMLError:
                raise UserError(f"-p {nxt}: the value {value!r} is not valid YAML (rcl parses -p values as YAML); "
                                f"quote text, e.g. -p {name}:=\"'...'\"") from None
        elif a == "--params-file":
            if nxt is None:
                raise UserError("--params-file needs a file name")
            require_regular_file(nxt, "params file")


def _init_quietly(rclpy, args, user_argv, signal_handler_options=None):
    """``rclpy.init`` with rcl's own stderr logging of a refusal held back: the refusal becomes one line."""
    import os
    import re
    import tempfile

    with tempfile.TemporaryFile() as held:
        try:
            import sys

            sys.stderr.flush()
        except Exception:
            pass
        saved = os.dup(2)
        os.dup2(held.fileno(), 2)
        failure = None
        try:
            rclpy.init(args=args, signal_handler_options=signal_handler_options)
        except Exception as exc:  # malformed --ros-args
            failure = exc
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        if failure is None:
            held.seek(0)
            text = held.read()
            if text:  # whatever rcl said on a successful init belongs to the user
                os.write(2, text)
            return
    first = (str(failure).strip().splitlines() or [type(failure).__name__])[0]
    first = re.sub(r"(,? at /\S+:\d+)+", "", first).replace("failed to initialize rcl: ", "")
    raise UserError(f"bad ROS arguments {' '.join(user_argv)!r}: {first}") from None


def _translated(make_node):
    """``make_node()``, with rclpy's refusals of a value the user gave (a parameter of the wrong type,
    e.g. ``-p use_sim_time:=maybe``, which rclpy checks inside ``Node.__init__``; a malformed topic name)
    turned into one-line UserErrors."""
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException, \
        NameValidationException

    try:
        return make_node()
    except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise UserError(f"bad parameter value: {first}; fix -p NAME:=... or the --params-file") from None
    except NameValidationException as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise UserError(f"bad ROS name: {first}") from None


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

    _executor = None
    events_executor = False  # a node class may choose rclpy's EventsExecutor (C++ wait and dispatch)

    def spin_once(self, timeout_sec=None):
        """``rclpy.spin_once(self, ...)`` on an executor of this node's own that keeps the node:
        ``rclpy.spin_once`` adds the node to the global executor and removes it again on every call,
        which rebuilds the wait set each time (issue 13: most of a lockstep round trip's CPU)."""
        if self._executor is None:
            from rclpy.executors import SingleThreadedExecutor

            make = SingleThreadedExecutor
            if self.events_executor:
                try:  # rclpy >= Jazzy; experimental there
                    from rclpy.experimental import EventsExecutor as make
                except ImportError:
                    pass
            self._executor = make(context=self.context)
            self._executor.add_node(self)
        self._executor.spin_once(timeout_sec=timeout_sec)


class _StopOnSignal:
    """SIGINT/SIGTERM handler of :func:`run_node`. For a :class:`StoppableNode` the first signal asks it
    to stop (one that comes while the node is still being built is kept and passed on once it exists);
    for other nodes, and on a second signal, it raises KeyboardInterrupt."""

    def __init__(self, cooperative):
        self.cooperative = cooperative
        self.node = None
        self.count = 0

    def __call__(self, signum, frame):
        self.count += 1
        if self.count == 1 and self.cooperative:
            if self.node is not None:
                self.node.request_stop()
            return
        raise KeyboardInterrupt


def run_node(make_node, ros_argv, prog, default_params=(), cooperative=None):
    """The ``main()`` of every node (demo_nodes_py's idiom: init, build the node, spin, destroy it,
    ``try_shutdown``), with one difference: rclpy's own signal handlers are off. rclpy's SIGINT handler
    shuts the context down at once, wherever the node is, and a callback that publishes after that raises
    ``RCLError``, and a log line no longer reaches /rosout. Here SIGINT and SIGTERM (what ``ros2 launch``
    sends) ask the node to stop; it leaves its spin loop, closes with a live context, and only then is the
    context shut down.

    ``make_node``: a callable returning the node (a class or a factory; ``cooperative``: whether it builds
    a :class:`StoppableNode`, found from the class if not given). ``default_params``: config/
    files loaded first, so that a node started with no arguments runs with the package defaults and every
    value can still be overridden with --params-file or -p."""
    import gc
    import signal

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    user_argv = list(ros_argv)
    check_ros_args(user_argv)
    _set_user_params_files(user_argv)
    ros_argv = (default_params_args(*default_params) if default_params else []) + user_argv
    _init_quietly(rclpy, ["mike_ros"] + ros_argv, user_argv, signal_handler_options=SignalHandlerOptions.NO)
    if cooperative is None:
        cooperative = isinstance(make_node, type) and issubclass(make_node, StoppableNode)
    stopper = _StopOnSignal(cooperative)
    old = {sig: signal.signal(sig, stopper) for sig in (signal.SIGINT, signal.SIGTERM)}
    node = None
    try:
        node = _translated(make_node)
        stopper.node = node
        if stopper.count:  # a signal came while the node was being built
            node.request_stop()
        # Everything imported and compiled so far (numba, numpy, rclpy: a large heap) is moved out of the
        # garbage collector's reach, so that a full collection never pauses a callback for tens of ms.
        gc.collect()
        gc.freeze()
        if node.running() if cooperative else stopper.count == 0:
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
                except Exception as exc:  # an unexpected failure while closing: one line, not a traceback
                    raise UserError(f"while stopping: {exc}") from None
                finally:
                    node.destroy_node()
        finally:
            rclpy.try_shutdown()
            _set_user_params_files([])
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
