"""Shared fixtures: every test session gets loopback-only DDS and a domain of its own."""
from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys
import time

import pytest

from chugo_vehicle.ros_env import ros_environment

# Set before anything imports rclpy: DDS on loopback only, one domain per test session.
if os.environ.get('CHUGO_TEST_DOMAIN_ID'):
    SESSION_DOMAIN_ID = int(os.environ['CHUGO_TEST_DOMAIN_ID'])
else:  # held (lock file) until the session ends, so parallel sessions never share it
    from chugo_vehicle.ros_env import reserve_domain_id, SESSION_DOMAINS
    SESSION_DOMAIN_ID = reserve_domain_id(SESSION_DOMAINS)
# (LOCALHOST discovery, AMENT_PREFIX_PATH, the Fast DDS profiles file: ros_environment)
os.environ.update(ros_environment(SESSION_DOMAIN_ID))

REPO = Path(__file__).resolve().parent.parent
CONFIG = REPO / 'config'


@pytest.fixture
def repo_root() -> Path:
    """Return the repository root."""
    return REPO


@pytest.fixture
def prototype():
    """Return the prototype's validated vehicle description."""
    from chugo_vehicle.core.vehicle import load_vehicle
    return load_vehicle(CONFIG / 'vehicle.yaml')


@pytest.fixture
def ros_context():
    """Yield an initialised rclpy context of its own (isolated from other tests)."""
    import rclpy
    from rclpy.context import Context
    context = Context()
    rclpy.init(context=context, domain_id=SESSION_DOMAIN_ID)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


def executable(name: str) -> str:
    """Return the path of a console script of this package in the running environment."""
    path = Path(sys.prefix) / 'bin' / name
    if not path.exists():
        pytest.fail(f'{name} is not installed in {sys.prefix}: run `make test`')
    return str(path)


class NodeProcess:
    """A node executable in a subprocess that is always stopped (SIGINT, then SIGKILL)."""

    def __init__(self, name: str, *args: str, env: dict | None = None):
        from chugo_vehicle.nodes._main import PARENT_PID_ENV
        run_env = dict(os.environ, **{PARENT_PID_ENV: str(os.getpid())})  # dies with pytest
        run_env.update(env or {})
        self.name = name
        self.proc = subprocess.Popen([executable(name), *args], env=run_env,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True, start_new_session=True)

    def stop(self, timeout: float = 30.0):
        """Stop the process (SIGINT, SIGKILL after ``timeout``); return (code, out, err)."""
        from chugo_vehicle.graph.supervisor import stop_processes
        stopped = stop_processes([self.proc], timeout)[0]
        return stopped.returncode, stopped.stdout, stopped.stderr


@pytest.fixture
def node_process():
    """Start node executables; every one is stopped at teardown."""
    started = []

    def start(name: str, *args: str, env: dict | None = None) -> NodeProcess:
        proc = NodeProcess(name, *args, env=env)
        started.append(proc)
        return proc

    yield start
    for proc in started:
        proc.stop()


def wait_for(predicate, timeout: float = 10.0, spin=None, period: float = 0.02) -> bool:
    """Call ``spin()`` until ``predicate()`` holds or the timeout passes; return the result."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        if spin is not None:
            spin()
        else:
            time.sleep(period)
    return bool(predicate())
