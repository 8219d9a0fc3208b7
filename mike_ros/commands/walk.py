"""``mike-ros walk``: simulate N steps of Mike with a given regulator pressure (no ROS).

Implementation in :mod:`mike_ros.commands.mike_commands` (shared with ``fixed-point --model mike``).
"""

from mike_ros.commands.mike_commands import walk_main


def main(argv, prog="mike-ros walk"):
    return walk_main(argv, prog)
