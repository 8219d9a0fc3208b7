"""QoS profiles as plain data, and rosbag2's ``offered_qos_profiles`` YAML (bag format version 9).

rosbag2 Jazzy (``rosbag2_storage/qos.cpp``) stores a YAML sequence with one map per offering publisher,
keys in this order: history, depth, reliability, durability, deadline {sec, nsec}, lifespan, liveliness,
liveliness_lease_duration, avoid_ros_namespace_conventions; policies as rmw strings (``keep_last``,
``reliable``, ``transient_local``, ...). Older bags (version <= 8) used the rmw enum integers; both
are read. Nodes translate an ``rclpy.qos.QoSProfile`` with :meth:`QosProfile.from_profile`, which only
duck-types its attributes (this module never imports rclpy).
"""

from dataclasses import asdict, dataclass

import yaml

from mike_ros.errors import UserError

# rmw_time_t {sec, nsec} of RMW_DURATION_INFINITE, as nanoseconds.
DURATION_INFINITE_NS = 9223372036 * 10**9 + 854775807
DURATION_UNSPECIFIED_NS = 0

HISTORY = ("system_default", "keep_last", "keep_all", "unknown")
RELIABILITY = ("system_default", "reliable", "best_effort", "unknown", "best_available")
DURABILITY = ("system_default", "transient_local", "volatile", "unknown", "best_available")
LIVELINESS = ("system_default", "automatic", "manual_by_node", "manual_by_topic", "unknown",
              "best_available")
_POLICIES = {"history": HISTORY, "reliability": RELIABILITY, "durability": DURABILITY,
             "liveliness": LIVELINESS}
# Foxy-era "infinite" values that rosbag2 maps to RMW_DURATION_INFINITE when reading.
_FOXY_INFINITE = {(0x7FFFFFFFFFFFFFFF // 10**9, 0x7FFFFFFFFFFFFFFF % 10**9),
                  (0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF)}


def _policy(kind, value):
    names = _POLICIES[kind]
    if isinstance(value, bool):
        raise UserError(f"bad QoS {kind} {value!r}")
    if isinstance(value, int):  # rmw enum value (old bags, or rclpy IntEnum)
        if 0 <= value < len(names):
            return names[value]
        raise UserError(f"bad QoS {kind} {value!r}")
    name = getattr(value, "name", value)  # rclpy enum member -> its name
    s = str(name).strip().lower()
    for p in ("rmw_qos_policy_", kind + "_"):
        if s.startswith(p):
            s = s[len(p):]
    if s not in names:
        raise UserError(f"bad QoS {kind} {value!r}: expected one of {', '.join(names)}")
    return s


def _duration_ns(value):
    if value is None:
        return 0
    if isinstance(value, dict):
        sec, nsec = int(value.get("sec", 0)), int(value.get("nsec", 0))
        if (sec, nsec) in _FOXY_INFINITE:
            return DURATION_INFINITE_NS
        return sec * 10**9 + nsec
    if hasattr(value, "nanoseconds"):  # rclpy.duration.Duration
        return int(value.nanoseconds)
    return int(value)


@dataclass(frozen=True)
class QosProfile:
    """One offered QoS profile; durations in nanoseconds (0 = unspecified)."""

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = DURATION_UNSPECIFIED_NS
    lifespan_ns: int = DURATION_UNSPECIFIED_NS
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = DURATION_UNSPECIFIED_NS
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self):
        for kind in _POLICIES:
            object.__setattr__(self, kind, _policy(kind, getattr(self, kind)))
        for f in ("deadline_ns", "lifespan_ns", "liveliness_lease_duration_ns"):
            object.__setattr__(self, f, _duration_ns(getattr(self, f)))
        object.__setattr__(self, "depth", int(self.depth))
        object.__setattr__(self, "avoid_ros_namespace_conventions",
                           bool(self.avoid_ros_namespace_conventions))

    @classmethod
    def from_profile(cls, p):
        """From anything shaped like ``rclpy.qos.QoSProfile`` (enum ``.name``s, Durations)."""
        return cls(history=p.history, depth=p.depth, reliability=p.reliability,
                   durability=p.durability, deadline_ns=p.deadline, lifespan_ns=p.lifespan,
                   liveliness=p.liveliness,
                   liveliness_lease_duration_ns=p.liveliness_lease_duration,
                   avoid_ros_namespace_conventions=p.avoid_ros_namespace_conventions)

    @classmethod
    def from_yaml_map(cls, m):
        """From one map of rosbag2's YAML (string or integer policies)."""
        if not isinstance(m, dict):
            raise UserError(f"bad QoS profile {m!r}")
        return cls(history=m.get("history", "keep_last"), depth=m.get("depth", 10) or 0,
                   reliability=m.get("reliability", "reliable"),
                   durability=m.get("durability", "volatile"),
                   deadline_ns=m.get("deadline"), lifespan_ns=m.get("lifespan"),
                   liveliness=m.get("liveliness", "automatic"),
                   liveliness_lease_duration_ns=m.get("liveliness_lease_duration"),
                   avoid_ros_namespace_conventions=m.get("avoid_ros_namespace_conventions", False))

    def to_dict(self):
        return asdict(self)

    def to_yaml_lines(self):
        def dur(key, ns):
            return [f"{key}:", f"  sec: {ns // 10**9}", f"  nsec: {ns % 10**9}"]

        return ([f"history: {self.history}", f"depth: {self.depth}",
                 f"reliability: {self.reliability}", f"durability: {self.durability}"]
                + dur("deadline", self.deadline_ns) + dur("lifespan", self.lifespan_ns)
                + [f"liveliness: {self.liveliness}"]
                + dur("liveliness_lease_duration", self.liveliness_lease_duration_ns)
                + [f"avoid_ros_namespace_conventions: "
                   f"{'true' if self.avoid_ros_namespace_conventions else 'false'}"])


def as_profiles(qos):
    """None -> [default profile]; a profile, dict or rclpy-like profile, or a list of them."""
    if qos is None:
        return [QosProfile()]
    if isinstance(qos, (list, tuple)):
        return [p for q in qos for p in as_profiles(q)]
    if isinstance(qos, QosProfile):
        return [qos]
    if isinstance(qos, dict):
        return [QosProfile.from_yaml_map(qos) if "deadline" in qos or "lifespan" in qos
                else QosProfile(**qos)]
    if hasattr(qos, "reliability") and hasattr(qos, "history"):
        return [QosProfile.from_profile(qos)]
    raise UserError(f"bad QoS {qos!r}: expected a QosProfile, a dict or a list of them")


def dump_offered_qos_profiles(profiles):
    """rosbag2's YAML text (yaml-cpp ``Dump`` layout, no trailing newline) for a list of profiles."""
    profiles = as_profiles(profiles)
    if not profiles:
        return "[]"
    lines = []
    for p in profiles:
        body = p.to_yaml_lines()
        lines.append("- " + body[0])
        lines.extend("  " + line for line in body[1:])
    return "\n".join(lines)


def parse_offered_qos_profiles(text):
    """Profiles from the YAML text; UserError if it is not a list of QoS maps."""
    if not text or not text.strip():
        return []
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise UserError(f"bad offered_qos_profiles YAML: {str(e).splitlines()[0]}") from None
    if data is None:
        return []
    if not isinstance(data, list):
        raise UserError("bad offered_qos_profiles YAML: not a list")
    return [QosProfile.from_yaml_map(m) for m in data]
