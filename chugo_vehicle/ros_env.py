"""Environment every ROS process of the project runs with (DDS on loopback only)."""
from __future__ import annotations

import fcntl
import os
from pathlib import Path
import sys
import tempfile

#: Fast DDS reads its participant defaults from this file (config/fastdds_discovery.xml).
DDS_PROFILES_ENV = 'FASTRTPS_DEFAULT_PROFILES_FILE'
#: Either name, set by the caller, keeps the caller's profiles file.
DDS_PROFILES_NAMES = (DDS_PROFILES_ENV, 'FASTDDS_DEFAULT_PROFILES_FILE')
#: The project's profiles file: faster participant discovery on loopback.
DDS_PROFILES_FILE = 'fastdds_discovery.xml'

#: Domain ids handed out by :func:`reserve_domain_id`: test sessions and graph runs.
SESSION_DOMAINS = range(10, 110)
RUN_DOMAINS = range(110, 230)

_held = {}  # domain id -> open lock file, kept for the life of this process


def ros_environment(domain_id: int | None = None, base: dict | None = None) -> dict:
    """Return a copy of the environment with DDS confined to loopback.

    ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` keeps Fast DDS off the LAN; the domain id is
    kept from ``base`` unless ``domain_id`` is given. ``AMENT_PREFIX_PATH`` gets the running
    interpreter's prefix so message packages installed from PyPI are found. Unless ``base``
    names a Fast DDS profiles file of its own, ``FASTRTPS_DEFAULT_PROFILES_FILE`` is the
    package's ``config/fastdds_discovery.xml`` (announcements every 0.25 s, not 3 s: a
    process started next to running ones is matched in well under a second).
    """
    env = dict(os.environ if base is None else base)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    if not any(env.get(name) for name in DDS_PROFILES_NAMES):
        profiles = _profiles_file()
        if profiles is not None:
            env[DDS_PROFILES_ENV] = profiles
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(int(domain_id))
    prefix = sys.prefix
    paths = [p for p in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    if prefix not in paths:
        paths.append(prefix)
    env['AMENT_PREFIX_PATH'] = os.pathsep.join(paths)
    return env


def _profiles_file() -> str | None:
    """Return the path of the package's Fast DDS profiles file (None if it is missing)."""
    from chugo_vehicle.core.errors import ChugoError
    from chugo_vehicle.paths import config_path
    try:
        return str(config_path(DDS_PROFILES_FILE))
    except ChugoError:      # an install without it discovers at Fast DDS's own pace
        return None


def apply_ros_environment(domain_id: int | None = None) -> None:
    """Apply :func:`ros_environment` to this process (call before ``rclpy.init``)."""
    os.environ.update(ros_environment(domain_id))


def reserve_domain_id(domains: range = RUN_DOMAINS, lock_dir: Path | None = None) -> int:
    """Return a ROS domain id no other process of this machine holds, and hold it.

    Each id is a lock file (``fcntl.flock``) in a shared temporary directory; this process
    keeps it locked until it exits (the kernel frees it even after ``kill -9``), so parallel
    test sessions, ``chugo run`` graphs and replay checks never share a domain. The search
    starts at a pid-salted place; when every id is held the salted one is returned unlocked.
    """
    directory = Path(lock_dir or Path(tempfile.gettempdir()) / 'chugo_ros_domains')
    ids = list(domains)
    start = os.getpid() % len(ids)
    try:
        directory.mkdir(mode=0o777, parents=True, exist_ok=True)
    except OSError:
        return ids[start]
    for offset in range(len(ids)):
        domain = ids[(start + offset) % len(ids)]
        if domain in _held:
            continue
        try:
            handle = open(directory / f'{domain}.lock', 'a')
        except OSError:
            continue
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _held[domain] = handle
        return domain
    return ids[start]


def release_domain_id(domain: int) -> None:
    """Give back an id from :func:`reserve_domain_id` before this process exits."""
    handle = _held.pop(domain, None)
    if handle is not None:
        handle.close()
