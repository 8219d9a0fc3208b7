"""Not implemented yet (issue #5)."""

from mike_ros.commands._pending import pending

main = pending(5, "the simulator node")
