"""`ros2 run mike_ros record` / `mike-ros record`: record topics into a rosbag2-compatible MCAP bag.

Usage::

    mike-ros record [-o OUT.mcap] (--topics T [T ...] | --all [--include-hidden])
                    [--compression zstd|lz4|none] [--max-bag-size BYTES] [--max-bag-duration S]
                    [--queue-depth N] [--quiet] [--ros-args ...]

What is recorded (the layout is :mod:`mike_ros.bag.writer`'s, see ``ROS_NOTES.md``):

- Raw subscriptions: the CDR bytes exactly as they arrived, never deserialized (that is the publisher's
  serialized message, which DDS pads on the wire with up to 3 zero bytes to a multiple of 4; rosbag2
  records the same bytes, and every CDR reader ignores the padding).
- ``log_time`` = receive time (the middleware's ``received_timestamp``; with ``use_sim_time`` the value
  of the last ``/clock`` received before the message, by receive timestamps, so a recorder that falls
  behind shifts nothing; 0 before the first ``/clock``), ``publish_time`` = the publisher's
  ``source_timestamp`` (wall time).
- One schema per type with the full ``ros2msg`` text (:func:`mike_ros.bag.message_definition`), one channel
  per topic with the publishers' offered QoS profiles as ``offered_qos_profiles``.
- The subscription adopts the publishers' QoS as rosbag2 does: reliable only if every publisher is
  reliable, transient_local only if every publisher is transient_local; keep-last, depth
  ``--queue-depth`` (1000: at 8000 messages/s that is 125 ms of buffering while the recorder is busy).

Topics: ``--topics`` names them (relative names resolve against the node namespace); ``--all`` takes
every topic with a publisher, except hidden ones (a name part starting with ``_``) unless
``--include-hidden``. The graph is polled every 0.5 s, so topics that appear later are picked up.
A topic whose type has no Python module or no installed ``.msg`` is skipped with one warning line;
the rest is recorded. With ``--topics``, when every named topic has been skipped there is nothing to
record: one error line, exit 2.

Output: default ``runs/bags/<YYYYmmdd-HHMMSS>.mcap`` (local time, relative to the working directory).
An existing file is never overwritten (one error line). ``--max-bag-size`` / ``--max-bag-duration``
split into rosbag2's directory layout, ``<base>/<base>_0.mcap``, ``<base>_1.mcap``, ... with
``<base>/metadata.yaml`` (``ros2 bag info <base>``); each file is complete in itself. Default
compression zstd (chunks; ``ros2 bag play`` and Foxglove read it).

Stopping: SIGINT or SIGTERM finalises the file (last chunk, indexes, summary) and prints one summary
line with received/written counts per topic to stderr. A chunk is closed every second at the latest
(a 1 s timer calls ``BagWriter.maybe_flush``), so after SIGKILL everything but the last second (the
open chunk) is readable. A write error (disk full, ...) stops the recorder with one line saying how much
stays readable; exit 2. A progress line goes to stderr every 5 s unless ``--quiet``.
"""

import bisect
import importlib
import os
import signal
import sys
import time

from mike_ros.errors import UserError
from mike_ros.nodes._common import parse_cli, run_node, warn_unknown_parameters

DISCOVERY_PERIOD_S = 0.5
FLUSH_PERIOD_S = 1.0
PROGRESS_PERIOD_S = 5.0
QUEUE_DEPTH = 1000
DRAIN_S = 1.0
TAKE_BATCH = 200
MAX_BAG_DURATION_S = 7 * 24 * 3600.0


def resolve_type(type_name):
    """``'pkg/msg/Type'`` -> the generated Python class; UserError (one line) if there is none."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise UserError(f"malformed message type {type_name!r}: expected 'package/msg/Type'")
    pkg, ns, name = parts
    try:
        module = importlib.import_module(f"{pkg}.{ns}")
    except Exception:
        raise UserError(f"unknown message type {type_name}: no Python module {pkg}.{ns}; install "
                        f"the package {pkg} or source its setup file") from None
    cls = getattr(module, name, None)
    if cls is None or not hasattr(cls, "_TYPE_SUPPORT"):
        raise UserError(f"unknown message type {type_name}: {pkg}.{ns} has no message {name}; "
                        f"install a matching version of {pkg}")
    return cls


def is_hidden(topic):
    return any(part.startswith("_") for part in topic.split("/") if part)


def default_output():
    return os.path.join("runs", "bags", time.strftime("%Y%m%d-%H%M%S") + ".mcap")


def _fmt_bytes(n):
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024


def _add_arguments(p):
    p.add_argument("-o", "--output", metavar="OUT.mcap", default=None,
                   help="bag file to write (default runs/bags/<YYYYmmdd-HHMMSS>.mcap); never overwritten")
    p.add_argument("--topics", nargs="+", metavar="T", default=None, help="topics to record")
    p.add_argument("-a", "--all", action="store_true", help="record every topic that has a publisher")
    p.add_argument("--include-hidden", action="store_true",
                   help="with --all, also record hidden topics (a name part starting with '_')")
    p.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd",
                   help="chunk compression (default zstd)")
    p.add_argument("--max-bag-size", type=int, metavar="BYTES", default=None,
                   help="split into <base>/<base>_N.mcap files of about this size (rosbag2 layout, with metadata.yaml)")
    p.add_argument("--max-bag-duration", type=float, metavar="S", default=None,
                   help="split into <base>/<base>_N.mcap files spanning about this much log time (rosbag2 layout)")
    p.add_argument("--queue-depth", type=int, default=QUEUE_DEPTH, metavar="N",
                   help=f"subscription queue per topic (keep-last, default {QUEUE_DEPTH}): how many messages "
                        f"the middleware holds while the recorder is busy; raise it for high-rate small "
                        f"messages on a loaded machine")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress or subscription lines")


def check_args(args):
    if args.all and args.topics:
        raise UserError("give either --topics T ... or --all, not both")
    if not args.all and not args.topics:
        raise UserError("nothing to record: name topics with --topics T ... or record everything with --all")
    if args.queue_depth < 1:
        raise UserError(f"--queue-depth {args.queue_depth} must be at least 1")
    if args.max_bag_size is not None and args.max_bag_size < 1024:
        raise UserError(f"--max-bag-size {args.max_bag_size} is too small: use at least 1024 bytes")
    if args.max_bag_duration is not None and not 0 < args.max_bag_duration <= MAX_BAG_DURATION_S:
        raise UserError(f"--max-bag-duration {args.max_bag_duration} must be a positive number of seconds, at most "
                        f"{MAX_BAG_DURATION_S:g} (a week; leave it out for no split by time)")
    from mike_ros.nodes._common import check_topic_name

    for t in args.topics or ():
        check_topic_name(t, "--topics:")
    if args.output is not None and os.path.lexists(args.output):
        # an existing -o is never written to (nor is OUT.mcap beside it): /dev/null is not a directory for bags
        from mike_ros.fsutil import output_file_problem

        why = output_file_problem(args.output)
        raise UserError(f"-o {args.output}: " + (why if why else "already exists; recordings are never "
                                                                  "overwritten: choose another -o OUT.mcap"))
    out = args.output or default_output()
    if not out.endswith(".mcap"):
        out += ".mcap"
    split = args.max_bag_size is not None or args.max_bag_duration is not None
    from mike_ros.bag.writer import existing_output

    taken = existing_output(out, split)  # a split bag is a rosbag2 directory: OUT/OUT_N.mcap + metadata.yaml
    if taken:
        raise UserError(f"bag {taken} already exists; choose another -o OUT.mcap (recordings are never "
                        f"overwritten)")
    parent = os.path.dirname(os.path.abspath(out))
    if os.path.exists(parent) and not os.path.isdir(parent):
        raise UserError(f"cannot write bag {out}: {parent} is not a directory")
    return out


def make_node(args, output, prog):
    from rclpy.clock import Clock, ClockType
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from mike_ros.bag import BagWriter, QosProfile as BagQos, message_definition

    def say(text):
        print(f"{prog}: {text}", file=sys.stderr, flush=True)

    class RecorderNode(Node):
        def __init__(self):
            super().__init__("mike_recorder")
            warn_unknown_parameters(self, {})
            self.use_sim_time = bool(self.get_parameter("use_sim_time").value)
            if self.use_sim_time:
                self.watch_clock()
            self.wanted = None
            if args.topics:
                self.wanted = list(dict.fromkeys(self.resolve_topic_name(t) for t in args.topics))
            self.writer = BagWriter(output, compression=args.compression,
                                    split_size_bytes=args.max_bag_size,
                                    split_duration_s=args.max_bag_duration)
            self.subs = {}
            self.received = {}
            self.skipped = {}
            self.close_error = None
            self.closed = False
            self.stop_requested = False
            self.fatal = False
            self.t_start = time.monotonic()
            self.last_progress = (self.t_start, 0)
            # housekeeping runs on the steady clock: with use_sim_time a stalled /clock must not stop
            # discovery or chunk flushing
            steady = Clock(clock_type=ClockType.STEADY_TIME)
            self.create_timer(DISCOVERY_PERIOD_S, self.discover, clock=steady)
            self.create_timer(FLUSH_PERIOD_S, self.writer.maybe_flush, clock=steady)
            if not args.quiet:
                self.create_timer(PROGRESS_PERIOD_S, self.progress, clock=steady)
            what = ("all topics" + (" (hidden included)" if args.include_hidden else "")
                    if self.wanted is None else " ".join(self.wanted))
            if not args.quiet:
                say(f"recording {what} to {output} (Ctrl-C to stop)")

        # -- sim time ---------------------------------------------------------------------------
        def watch_clock(self):
            """With use_sim_time a message's log time is the /clock value that was current when the
            message was *received* (receive timestamps of both), not when its callback ran: a recorder
            that falls behind, or a lockstep simulator far faster than real time, must not shift them."""
            from rclpy.qos import QoSProfile, ReliabilityPolicy
            from rosgraph_msgs.msg import Clock

            self.clock_wall = []  # receive times of /clock messages (wall ns)
            self.clock_sim = []  # their values (ns)
            qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)

            def on_clock(msg, info):
                self.add_clock(info.get("received_timestamp") or time.time_ns(),
                               msg.clock.sec * 10**9 + msg.clock.nanosec)

            self.clock_sub = self.create_subscription(Clock, "/clock", on_clock, qos)

        def add_clock(self, recv, value):
            if self.clock_wall and recv < self.clock_wall[-1]:
                i = bisect.bisect_right(self.clock_wall, recv)
                self.clock_wall.insert(i, recv)
                self.clock_sim.insert(i, value)
            else:
                self.clock_wall.append(recv)
                self.clock_sim.append(value)
            if len(self.clock_wall) > 20000:
                del self.clock_wall[:10000], self.clock_sim[:10000]

        def sim_time(self, recv):
            handle = self.clock_sub.handle
            try:  # /clock messages already received but not yet taken come first
                for _ in range(TAKE_BATCH):
                    with handle:
                        got = handle.take_message(self.clock_sub.msg_type, False)
                    if got is None:
                        break
                    msg, info = got
                    self.add_clock(info.get("received_timestamp") or time.time_ns(),
                                   msg.clock.sec * 10**9 + msg.clock.nanosec)
            except (AttributeError, TypeError):
                pass
            i = bisect.bisect_right(self.clock_wall, recv) - 1
            return self.clock_sim[i] if i >= 0 else 0

        # -- discovery --------------------------------------------------------------------------
        def skip(self, topic, reason):
            if topic not in self.skipped:
                self.skipped[topic] = reason
                say(f"warning: skipping topic {topic}: {reason}")

        def discover(self):
            for topic, types in self.get_topic_names_and_types():
                if topic in self.subs or topic in self.skipped:
                    continue
                if self.wanted is not None:
                    if topic not in self.wanted:
                        continue
                elif is_hidden(topic) and not args.include_hidden:
                    continue
                infos = self.get_publishers_info_by_topic(topic)
                if not infos:
                    continue  # only subscribers so far: wait for a publisher (its type and QoS)
                type_name = infos[0].topic_type
                if len(set(types)) > 1:
                    say(f"warning: topic {topic} has several types ({', '.join(types)}); recording "
                        f"{type_name}")
                try:
                    cls = resolve_type(type_name)
                    definition = message_definition(type_name)
                except UserError as e:
                    self.skip(topic, str(e))
                    continue
                offered = [BagQos.from_profile(i.qos_profile) for i in infos if i.topic_type == type_name]
                self.subscribe(topic, type_name, cls, definition, offered)
            if self.wanted is not None and all(t in self.skipped for t in self.wanted):
                self.fatal = True
                raise UserError(f"nothing to record: every requested topic was skipped "
                                f"({', '.join(self.wanted)}); see the warnings above")

        def subscribe(self, topic, type_name, cls, definition, offered):
            reliable = bool(offered) and all(q.reliability == "reliable" for q in offered)
            latched = bool(offered) and all(q.durability == "transient_local" for q in offered)
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST, depth=args.queue_depth,
                reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
            self.writer.add_topic(topic, type_name, qos=offered, definition=definition)
            self.received[topic] = 0
            write = self.writer.write
            received = self.received
            sim_time = self.sim_time if self.use_sim_time else None

            holder = []

            def store(data, info):
                received[topic] += 1
                recv = info.get("received_timestamp") or time.time_ns()
                log = recv if sim_time is None else sim_time(recv)
                write(topic, data, log, info.get("source_timestamp") or log)

            def on_message(data, info):
                store(data, info)
                # Take what else is waiting on this subscription right here: the executor's per-message
                # cost (wait set, task) is several times that of taking and writing a message.
                if not holder:
                    return
                handle = holder[0].handle
                try:
                    for _ in range(TAKE_BATCH):
                        with handle:
                            got = handle.take_message(cls, True)
                        if got is None:
                            break
                        store(*got)
                except (AttributeError, TypeError):  # rclpy internals differ: one message per callback
                    holder.clear()

            self.subs[topic] = self.create_subscription(cls, topic, on_message, qos, raw=True)
            holder.append(self.subs[topic])
            if not args.quiet:
                say(f"subscribed {topic} [{type_name}] ({'reliable' if reliable else 'best_effort'}, "
                    f"{'transient_local' if latched else 'volatile'}, {len(offered)} publisher(s))")

        # -- reporting --------------------------------------------------------------------------
        def progress(self):
            now = time.monotonic()
            n = self.writer.message_count
            t0, n0 = self.last_progress
            self.last_progress = (now, n)
            rate = (n - n0) / max(now - t0, 1e-9)
            say(f"recording: {n} messages on {len(self.subs)} topic(s) ({rate:.0f}/s), "
                f"{_fmt_bytes(self.writer.bytes_written)} -> {self.writer.paths[-1]}")

        def summary(self):
            written = self.writer.counts
            parts = [f"{t} {self.received.get(t, 0)}/{written.get(t, 0)}" for t in sorted(self.received)]
            paths = self.writer.paths
            where = paths[0] if len(paths) == 1 else f"{paths[0]} .. {paths[-1]} ({len(paths)} files)"
            size = sum(os.path.getsize(p) for p in paths if os.path.exists(p))
            text = (f"wrote {self.writer.message_count} messages to {where} ({_fmt_bytes(size)}, "
                    f"{time.monotonic() - self.t_start:.1f} s); received/written: "
                    f"{', '.join(parts) if parts else 'no topics'}")
            if self.skipped:
                text += f"; skipped: {', '.join(sorted(self.skipped))}"
            unseen = [t for t in self.wanted or () if t not in self.subs and t not in self.skipped]
            if unseen:
                text += f"; no publisher seen on: {', '.join(unseen)}"
            return text

        def spin(self):
            from rclpy.executors import SingleThreadedExecutor

            executor = SingleThreadedExecutor(context=self.context)
            executor.add_node(self)
            self.discover()
            while not self.stop_requested and self.context.ok():
                executor.spin_once(timeout_sec=0.25)
            # take what the middleware already holds for us (bounded: a busy topic never ends)
            deadline = time.monotonic() + DRAIN_S
            while self.context.ok() and time.monotonic() < deadline:
                before = sum(self.received.values())
                executor.spin_once(timeout_sec=0.05)
                if sum(self.received.values()) == before:
                    break

        def close(self):
            if self.closed:
                return
            self.closed = True
            for sub in self.subs.values():
                self.destroy_subscription(sub)
            try:
                self.writer.close()
            except UserError as e:
                self.close_error = str(e)
            if not (self.fatal and self.writer.message_count == 0):
                say(self.summary())

    return RecorderNode()


def main(argv, prog="mike-ros record"):
    args, ros_argv = parse_cli(argv, prog, "Record topics into a rosbag2-compatible MCAP bag (raw CDR, full "
                                           "schemas, QoS metadata, receive and send times).", _add_arguments)
    output = check_args(args)
    holder = []

    def build():
        node = make_node(args, output, prog)
        holder.append(node)

        # SIGINT and SIGTERM end the spin loop (within 0.25 s) instead of raising KeyboardInterrupt at an
        # arbitrary point, e.g. in the middle of a write; then run_node calls close().
        def stop(*_):
            node.stop_requested = True

        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, stop)
        return node

    try:
        run_node(build, ros_argv, prog)
        if holder and holder[0].close_error:
            raise UserError(holder[0].close_error)
    except UserError:
        if holder and holder[0].writer.message_count == 0:  # nothing recorded: leave no empty bag behind
            holder[0].writer.remove_files()
        raise
    return 0
