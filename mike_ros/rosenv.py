"""ROS isolation for processes this package starts (tests, demo, benchmarks); no rclpy import.

Each caller takes a ROS_DOMAIN_ID that no other running caller on this machine holds: an exclusive
flock on ``/tmp/mike_ros_domain_<id>.lock``, held as long as the returned file stays open.
"""

import fcntl
import os
import random

from mike_ros.errors import UserError

LOCK_PATTERN = "/tmp/mike_ros_domain_{}.lock"


def claim_domain(ids=range(1, 101)):
    """(domain id, open lock file) of a free ROS domain among ``ids`` (tried in a per-process order)."""
    order = list(ids)
    random.Random(os.getpid()).shuffle(order)
    for d in order:
        f = open(LOCK_PATTERN.format(d), "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        return d, f
    raise UserError(f"no free ROS_DOMAIN_ID in {order[0]}..{order[-1]} on this machine; set ROS_DOMAIN_ID yourself")


def isolate(env, ids=range(1, 101)):
    """Put a claimed ROS_DOMAIN_ID and localhost-only discovery into ``env``; returns the lock file."""
    d, lock = claim_domain(ids)
    env["ROS_DOMAIN_ID"] = str(d)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)
    return lock
