"""Not implemented yet (issue #4)."""

from mike_ros.commands._pending import pending

main = pending(4, "the Mike walking simulation")
