"""Pure core: never imports rclpy.

rosbag2-compatible MCAP bags: :class:`BagWriter` (schemas from installed ``.msg`` files, QoS metadata,
chunked, compressed, split by size or duration, crash-safe up to the last chunk) and :class:`BagReader`
(log-time ordered, topic/time filters, tolerant of truncated or damaged files).
"""

from mike_ros.bag.copy import copy_bag  # noqa: F401
from mike_ros.bag.qos import (  # noqa: F401
    DURATION_INFINITE_NS,
    QosProfile,
    as_profiles,
    dump_offered_qos_profiles,
    parse_offered_qos_profiles,
)
from mike_ros.bag.reader import BagMessage, BagReader, BagWarning, TopicInfo, resolve_paths  # noqa: F401
from mike_ros.bag.schema import (  # noqa: F401
    DefinitionLibrary,
    message_definition,
    normalize_type_name,
)
from mike_ros.bag.writer import LIBRARY, BagWriter, split_path  # noqa: F401

__all__ = [
    "BagMessage", "BagReader", "copy_bag", "BagWarning", "BagWriter", "DefinitionLibrary",
    "DURATION_INFINITE_NS", "LIBRARY", "QosProfile", "TopicInfo", "as_profiles",
    "dump_offered_qos_profiles", "message_definition", "normalize_type_name",
    "parse_offered_qos_profiles", "resolve_paths", "split_path",
]
