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
