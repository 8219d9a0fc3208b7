"""Not implemented yet (issue #6)."""

from mike_ros.commands._pending import pending

main = pending(6, "bag replay")
