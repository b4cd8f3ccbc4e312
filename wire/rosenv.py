"""The ROS 2 environment every process of the project runs in.

Discovery stays on the loopback interface (``ROS_AUTOMATIC_DISCOVERY_RANGE =
LOCALHOST``) and each run has a domain of its own, so parallel runs and tests
never hear each other and nothing leaves the machine.
"""

from __future__ import annotations

import os

from interarea.core.errors import UserError

#: Domain ids usable with Fast DDS's default port mapping.
VALID_DOMAINS = set(range(0, 102)) | set(range(215, 233))
#: How long a bridge listens in the domain, from the creation of its topics, before a run may start,
#: wall s (default of ``interarea run --discovery-guard``). Discovery is asynchronous: another run's
#: bridge, or its nodes' answers, can become visible after this run's own nodes have answered the
#: ping (a node answers within milliseconds), so the checks of
#: :meth:`interarea.bridge.rosio.RosLink._refuse_if_shared` need a window of their own. Fast DDS
#: announces a new participant five times at 0.1 s, but when those announcements do not lead to a
#: match, two participants find each other only at the next periodic announcement, every 3 s: a
#: window shorter than that period misses such a peer even on a quiet machine, so the guard is one
#: period with a margin. ``interarea run`` makes the topics before it starts its nodes, so their
#: start-up (seconds) counts towards it too.
DISCOVERY_GUARD = 3.5


def choose_domain_id(explicit: int | None = None) -> int:
    """The domain id to use: ``explicit``, else $ROS_DOMAIN_ID, else one derived from the pid (1..100)."""
    if explicit is None:
        env = os.environ.get("ROS_DOMAIN_ID", "").strip()
        if env:
            try:
                explicit = int(env)
            except ValueError:
                raise UserError(f"ROS_DOMAIN_ID={env!r} is not an integer") from None
        else:
            explicit = 1 + os.getpid() % 100
    if explicit not in VALID_DOMAINS:
        raise UserError(f"ROS domain id {explicit} is outside 0-101 and 215-232")
    return explicit


def ros_env(domain_id: int, base: dict | None = None) -> dict:
    """A copy of the environment with loopback discovery and ``domain_id``."""
    env = dict(os.environ if base is None else base)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


def apply_to_this_process(domain_id: int) -> None:
    """Set this process's environment before ``rclpy.init``."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = str(domain_id)
