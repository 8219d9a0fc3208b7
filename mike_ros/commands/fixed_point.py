"""Not implemented yet (issue #3)."""

from mike_ros.commands._pending import pending

main = pending(3, "fixed points")
