"""`ros2 run mike_ros replay BAG` / `mike-ros replay BAG`: play an MCAP bag back onto the ROS graph.

Usage::

    mike-ros replay BAG [--rate R] [--loop] [--topics T [T ...]] [--start-offset S]
                        [--remap OLD:=NEW ...] [--clock [HZ]] [--read-ahead N]
                        [--wait-for-subscribers S] [--quiet] [--ros-args ...]

``BAG``: a ``.mcap`` file (ours or one from ``ros2 bag record -s mcap``), a directory of them, or the base
name of a split bag (``run.mcap`` for ``run_0.mcap``, ``run_1.mcap``, ...).

- Payloads are published raw (``publisher.publish(bytes)``): byte-identical to the recorded ones, in
  log-time order, each at ``first + (log_time - first_log_time) / rate`` of wall time (late messages are
  sent at once, never dropped).
- Each topic's publisher uses the recorded QoS (``offered_qos_profiles``): reliable only if every
  recorded publisher was reliable, transient_local only if every one was; keep-last with the recorded
  depth, at least 100 when the recording says 0 (as discovered profiles do) or less.
- ``--topics``: play only these (names missing from the bag: one warning line; none left: exit 2).
  ``--remap OLD:=NEW``: publish topic OLD under NEW. ``--start-offset S``: skip the first S seconds of
  log time. ``--loop``: start over at the end. ``--clock [HZ]``: publish ``/clock``
  (rosgraph_msgs/Clock, best effort) with the playback time derived from log time, HZ times a second
  (default 40), never ahead of the next message and, when playback catches up after a stall, sent
  with the message that is more than one tick past the last value; the first value goes out 50 ms
  before the first message. ``--read-ahead N``: messages decoded ahead of the player in a reader thread (default
  1000). ``--wait-for-subscribers S``: before playing, wait up to S seconds until every played topic
  has a subscriber (default 0: do not wait; DDS discovery takes a moment, so a subscriber started just
  before may miss the first messages without it).
- Bad input: a file that is not MCAP -> one error line, exit 2. A truncated or damaged bag -> one warning
  line per loss, then whatever is readable is played. A topic whose type has no Python module here ->
  one warning line, the rest is played (nothing left: exit 2).
- SIGINT / SIGTERM stop playback; one summary line (messages played per topic) goes to stderr.
"""

import math
import queue
import signal
import sys
import threading
import time

from mike_ros.errors import UserError
from mike_ros.nodes._common import check_topic_name, parse_cli, run_node, warn_unknown_parameters
from mike_ros.nodes.record import resolve_type

MIN_DEPTH = 100
ACK_TIMEOUT_S = 3.0
PROGRESS_PERIOD_S = 5.0
CLOCK_LEAD_S = 0.05
_END = object()


def _topic(name):
    name = name.strip()
    return name if name.startswith("/") else "/" + name


def _add_arguments(p):
    p.add_argument("bag", metavar="BAG", help=".mcap file, directory of .mcap files, or split-bag base name")
    p.add_argument("-r", "--rate", type=float, default=1.0, help="playback speed factor (default 1.0)")
    p.add_argument("-l", "--loop", action="store_true", help="play again from the start at the end")
    p.add_argument("--topics", nargs="+", metavar="T", default=None, help="play only these topics")
    p.add_argument("--start-offset", type=float, default=0.0, metavar="S",
                   help="start S seconds after the bag's first message")
    p.add_argument("-m", "--remap", nargs="+", action="extend", metavar="OLD:=NEW", default=[],
                   help="publish topic OLD as NEW")
    p.add_argument("--clock", nargs="?", type=float, const=40.0, default=None, metavar="HZ",
                   help="publish /clock from the bag's log time, HZ per second (default 40)")
    p.add_argument("--read-ahead", type=int, default=1000, metavar="N",
                   help="messages read ahead of the player (default 1000)")
    p.add_argument("--wait-for-subscribers", type=float, default=0.0, metavar="S",
                   help="wait up to S s for every played topic to have a subscriber (default 0)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines")


# Options are refused before the bag is opened; limits with their reasons.
MAX_RATE = 1000.0  # playback faster than 1000x real time only measures the publisher, not the bag
MAX_CLOCK_HZ = 10000.0  # /clock ticks; above 10 kHz they flood DDS and say nothing more
MAX_WAIT_S = 3600.0


def check_args(args):
    """One line for every option outside its range (finite numbers only: NaN compares false with everything)."""
    def finite_in(name, value, lo, hi, lo_open=False, unit=""):
        ok = math.isfinite(value) and (value > lo if lo_open else value >= lo) and value <= hi
        if not ok:
            raise UserError(f"--{name} {value:g} must be a finite number {'>' if lo_open else '>='} {lo:g} and "
                            f"<= {hi:g}{unit}")

    finite_in("rate", args.rate, 0.0, MAX_RATE, lo_open=True)
    if args.clock is not None:
        finite_in("clock", args.clock, 0.0, MAX_CLOCK_HZ, lo_open=True, unit=" Hz")
    finite_in("start-offset", args.start_offset, 0.0, 1e9, unit=" s")
    if not 1 <= args.read_ahead <= 10**6:
        raise UserError(f"--read-ahead {args.read_ahead} must be between 1 and 1000000 messages")
    finite_in("wait-for-subscribers", args.wait_for_subscribers, 0.0, MAX_WAIT_S, unit=" s")
    for t in args.topics or ():
        check_topic_name(_topic(t), "--topics:")


class Plan:
    """What to play, worked out from the bag before any ROS is started."""

    def __init__(self, args, say):
        from mike_ros.bag import BagReader

        self.say = say
        check_args(args)
        from mike_ros.bag.reader import resolve_paths
        from mike_ros.fsutil import require_regular_file

        for path in resolve_paths(args.bag):
            require_regular_file(path, "bag")  # a FIFO named x.mcap would block open() for ever
        self.reader = BagReader(args.bag, warn=False)
        self.reported = 0
        self.report_warnings()
        bag_topics = self.reader.topics
        names = sorted(bag_topics)
        if args.topics:
            wanted = list(dict.fromkeys(_topic(t) for t in args.topics))
            missing = [t for t in wanted if t not in bag_topics]
            names = [t for t in wanted if t in bag_topics]
            if not names:
                raise UserError(f"nothing to play: {', '.join(wanted)} not in bag {args.bag} "
                                f"(it has: {', '.join(sorted(bag_topics)) or 'no topics'})")
            if missing:
                say(f"warning: topic(s) {', '.join(missing)} not in bag {args.bag}; it has: "
                    f"{', '.join(sorted(bag_topics))}")
        self.types = {}
        skipped = []
        for name in names:
            info = bag_topics[name]
            try:
                if info.message_encoding != "cdr":
                    raise UserError(f"message encoding {info.message_encoding!r} is not cdr")
                self.types[name] = resolve_type(info.type)
            except UserError as e:
                skipped.append(f"topic {name}: {e}")
        if not self.types:
            raise UserError(f"nothing to play in bag {args.bag}: " + "; ".join(skipped))
        for text in skipped:
            say(f"warning: skipping {text}")
        self.topics = [t for t in names if t in self.types]
        self.remap = {}
        for rule in args.remap:
            old, sep, new = rule.partition(":=")
            if not sep or not old.strip() or not new.strip():
                raise UserError(f"bad --remap {rule!r}: use OLD:=NEW, e.g. /joint_states:=/replay/joint_states")
            check_topic_name(_topic(new), f"--remap {rule!r}: new name")
            old = _topic(old)
            if old not in self.types:
                say(f"warning: --remap {rule}: topic {old} is not played")
            self.remap[old] = _topic(new)
        self.qos = {t: bag_topics[t].qos for t in self.topics}
        self.counts = {t: bag_topics[t].count for t in self.topics}
        if self.reader.start_ns is None or not any(self.counts.values()):
            raise UserError(f"nothing to play: bag {args.bag} has no readable messages on "
                            f"{', '.join(self.topics)}")
        self.start_ns = self.reader.start_ns + int(round(args.start_offset * 1e9))
        if self.start_ns > self.reader.end_ns:
            raise UserError(f"--start-offset {args.start_offset:g} s is past the end of the bag "
                            f"({self.reader.duration_ns / 1e9:.3f} s long)")

    def report_warnings(self):
        for w in self.reader.warnings[self.reported:]:
            self.say(f"warning: {w}")
        self.reported = len(self.reader.warnings)

    def messages(self):
        return self.reader.messages(topics=self.topics, start_ns=self.start_ns)


def rclpy_qos(profiles):
    """rclpy QoSProfile for republishing a topic recorded with these offered profiles."""
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from mike_ros.bag import DURATION_INFINITE_NS

    reliable = all(p.reliability != "best_effort" for p in profiles)
    latched = bool(profiles) and all(p.durability == "transient_local" for p in profiles)
    depth = max([p.depth for p in profiles if p.history == "keep_last"] or [0])
    kw = dict(history=HistoryPolicy.KEEP_LAST, depth=max(depth, MIN_DEPTH),
              reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
              durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
    if len(profiles) == 1:
        p = profiles[0]
        for key, ns in (("deadline", p.deadline_ns), ("lifespan", p.lifespan_ns)):
            if 0 < ns < DURATION_INFINITE_NS:
                kw[key] = Duration(nanoseconds=ns)
    return QoSProfile(**kw)


def make_node(args, plan, prog, say):
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    class ReplayNode(Node):
        def __init__(self):
            super().__init__("mike_replay")
            warn_unknown_parameters(self, {})
            self.pubs = {}
            self.reliable = []
            for t in plan.topics:
                qos = rclpy_qos(plan.qos[t])
                out = plan.remap.get(t, t)
                self.pubs[t] = self.create_publisher(plan.types[t], out, qos)
                if qos.reliability == ReliabilityPolicy.RELIABLE:
                    self.reliable.append(self.pubs[t])
            self.clock_pub = None
            if args.clock is not None:
                from rosgraph_msgs.msg import Clock

                self.Clock = Clock
                self.clock_pub = self.create_publisher(
                    Clock, "/clock", QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
            self.played = {t: 0 for t in plan.topics}
            self.stop = threading.Event()
            self.context.on_shutdown(self.stop.set)
            self.closed = False
            self.t_start = time.monotonic()
            self.loops = 0

        # -- helpers ----------------------------------------------------------------------------
        def sleep(self, dt):
            if dt > 0:
                self.stop.wait(dt)
            return not self.stop.is_set()

        def publish_clock(self, bag_ns):
            from builtin_interfaces.msg import Time

            self.clock_ns = bag_ns
            self.clock_pub.publish(self.Clock(clock=Time(sec=bag_ns // 10**9, nanosec=bag_ns % 10**9)))

        def wait_for_subscribers(self):
            deadline = time.monotonic() + args.wait_for_subscribers
            while self.sleep(0.02):
                lonely = [t for t, p in self.pubs.items()
                          if plan.counts[t] and p.get_subscription_count() == 0]
                if not lonely:
                    return
                if time.monotonic() >= deadline:
                    say(f"warning: no subscriber after {args.wait_for_subscribers:g} s on "
                        f"{', '.join(plan.remap.get(t, t) for t in lonely)}; playing anyway")
                    return

        def reader_thread(self, q):
            try:
                for m in plan.messages():
                    while not self.stop.is_set():
                        try:
                            q.put((m.topic, m.data, m.log_time_ns), timeout=0.1)
                            break
                        except queue.Full:
                            continue
                    if self.stop.is_set():
                        return
                q.put(_END)
            except BaseException as e:  # pass UserErrors etc. to the player thread
                q.put(e)

        # -- playback ---------------------------------------------------------------------------
        def play_once(self):
            q = queue.Queue(maxsize=args.read_ahead)
            th = threading.Thread(target=self.reader_thread, args=(q,), daemon=True)
            th.start()
            bag0 = plan.start_ns
            if self.clock_pub is not None:  # /clock first, so that sim-time subscribers have a time
                self.publish_clock(bag0)
                if not self.sleep(CLOCK_LEAD_S):
                    return False
            wall0 = time.monotonic()
            rate = args.rate
            clock_period = None if self.clock_pub is None else 1.0 / args.clock
            clock_step_ns = None if self.clock_pub is None else int(rate * 1e9 / args.clock)
            next_clock = wall0
            next_progress = wall0 + PROGRESS_PERIOD_S
            last_log = bag0
            try:
                while not self.stop.is_set():
                    try:
                        item = q.get(timeout=0.1)
                    except queue.Empty:
                        continue  # the reader is busy (a large chunk): check for a stop request
                    if item is _END:
                        return True
                    if isinstance(item, BaseException):
                        raise item
                    topic, data, log_ns = item
                    target = wall0 + (log_ns - bag0) / 1e9 / rate
                    while True:
                        now = time.monotonic()
                        if clock_period is not None and now >= next_clock:
                            self.publish_clock(bag0 + int(min((now - wall0) * rate * 1e9, log_ns - bag0)))
                            next_clock += clock_period
                            if next_clock < now:
                                next_clock = now + clock_period
                        if now >= target:
                            break
                        wake = target if clock_period is None else min(target, next_clock)
                        if not self.sleep(min(wake - now, 0.1)):
                            return False
                    if clock_period is not None and log_ns - self.clock_ns >= clock_step_ns:
                        self.publish_clock(log_ns)  # catching up after a stall: keep /clock with the data
                    self.pubs[topic].publish(data)
                    self.played[topic] += 1
                    last_log = log_ns
                    if len(plan.reader.warnings) > plan.reported:
                        plan.report_warnings()
                    if not args.quiet and now >= next_progress:
                        next_progress = now + PROGRESS_PERIOD_S
                        say(f"playing: {(last_log - plan.reader.start_ns) / 1e9:.1f} / "
                            f"{plan.reader.duration_ns / 1e9:.1f} s of bag time, "
                            f"{sum(self.played.values())} messages")
                return False
            finally:
                if self.stop.is_set():
                    th.join(timeout=1.0)
                else:
                    th.join()
                plan.report_warnings()

        def spin(self):
            if args.wait_for_subscribers > 0:
                self.wait_for_subscribers()
            while not self.stop.is_set():
                before = sum(self.played.values())
                done = self.play_once()
                self.loops += 1
                if not (done and args.loop) or sum(self.played.values()) == before:
                    break
            if self.clock_pub is not None and not self.stop.is_set():
                self.publish_clock(plan.reader.end_ns)

        def summary(self):
            parts = [f"{t}{' as ' + plan.remap[t] if t in plan.remap else ''} {n}"
                     for t, n in self.played.items()]
            loops = f", {self.loops} loops" if args.loop else ""
            return (f"played {sum(self.played.values())} messages in {time.monotonic() - self.t_start:.1f} s "
                    f"(rate {args.rate:g}{loops}): {', '.join(parts)}")

        def close(self):
            if self.closed:
                return
            self.closed = True
            if not self.stop.is_set():  # let reliable subscribers get the last messages
                deadline = time.monotonic() + ACK_TIMEOUT_S
                from rclpy.duration import Duration

                for p in self.reliable:
                    left = deadline - time.monotonic()
                    if left <= 0:
                        break
                    p.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
            say(self.summary())

    return ReplayNode()


def main(argv, prog="mike-ros replay"):
    args, ros_argv = parse_cli(argv, prog, "Play a rosbag2 MCAP bag: raw payloads in log-time order, recorded "
                                           "QoS, rate, loop, topic filter, start offset, remapping, /clock.",
                               _add_arguments)

    def say(text):
        print(f"{prog}: {text}", file=sys.stderr, flush=True)

    plan = Plan(args, say)
    try:
        def build():
            node = make_node(args, plan, prog, say)
            # SIGINT and SIGTERM stop playback at the next message or sleep (no KeyboardInterrupt mid-publish)
            for sig in (signal.SIGINT, signal.SIGTERM):
                signal.signal(sig, lambda *_: node.stop.set())
            return node

        return run_node(build, ros_argv, prog)
    finally:
        plan.reader.close()
