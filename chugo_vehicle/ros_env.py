"""Environment every ROS process of the project runs with (DDS on loopback only)."""
from __future__ import annotations

import os
import sys


def ros_environment(domain_id: int | None = None, base: dict | None = None) -> dict:
    """Return a copy of the environment with DDS confined to loopback.

    ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` keeps Fast DDS off the LAN; the domain id is
    kept from ``base`` unless ``domain_id`` is given. ``AMENT_PREFIX_PATH`` gets the running
    interpreter's prefix so message packages installed from PyPI are found.
    """
    env = dict(os.environ if base is None else base)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(int(domain_id))
    prefix = sys.prefix
    paths = [p for p in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    if prefix not in paths:
        paths.append(prefix)
    env['AMENT_PREFIX_PATH'] = os.pathsep.join(paths)
    return env


def apply_ros_environment(domain_id: int | None = None) -> None:
    """Apply :func:`ros_environment` to this process (call before ``rclpy.init``)."""
    os.environ.update(ros_environment(domain_id))
