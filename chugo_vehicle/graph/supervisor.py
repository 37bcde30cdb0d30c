"""Start and stop node executables, each in its own process group, on one ROS domain.

Every child of a :class:`Supervisor` runs with DDS on loopback
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) in the supervisor's ``ROS_DOMAIN_ID``, and with
``PARENT_PID_ENV`` set, so that it dies with this process however this process dies
(``nodes/_main.py``, ``PR_SET_PDEATHSIG``). :func:`stop_processes` is the one routine that
stops children: ``chugo run``, the replay check, the benchmarks and the test fixtures use it.
"""
from __future__ import annotations

from dataclasses import dataclass
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time
from typing import Iterable

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.nodes._main import PARENT_PID_ENV
from chugo_vehicle.ros_env import reserve_domain_id, ros_environment

#: The environment variable that fixes the domain of a ``chugo run`` graph.
DOMAIN_ENV = 'CHUGO_DOMAIN_ID'


def executable(name: str) -> str | None:
    """Return the path of a console script of the running environment, or None."""
    path = Path(sys.prefix) / 'bin' / name
    return str(path) if path.exists() else None


def graph_domain_id() -> int:
    """Return ``CHUGO_DOMAIN_ID`` if set (checked), else a reserved free domain id.

    The reserved id is held until this process exits (:func:`reserve_domain_id`), away from
    the small ids people pick by hand.
    """
    text = os.environ.get(DOMAIN_ENV)
    if text:
        try:
            value = int(text)
        except ValueError:
            raise ChugoError(f'{DOMAIN_ENV} must be an integer, got {text!r}') from None
        if not 0 <= value <= 232:
            raise ChugoError(f'{DOMAIN_ENV} must be in 0..232, got {value}')
        return value
    return reserve_domain_id()


@dataclass
class Stopped:
    """How a child ended: its exit code and what it wrote (None when not captured)."""

    returncode: int
    stdout: str | None = None
    stderr: str | None = None


def _signal_group(proc: subprocess.Popen, sig: int) -> None:
    try:
        os.killpg(proc.pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def stop_processes(procs: Iterable[subprocess.Popen], timeout_s: float = 15.0) -> list:
    """Stop children that lead process groups of their own; return a :class:`Stopped` each.

    SIGINT goes to every group first (the nodes stop cleanly in parallel), then each is
    waited for until one shared deadline; a process still running then gets SIGKILL. Its
    group gets SIGKILL in any case once it has exited, so no grandchild outlives it. Piped
    output is collected while waiting (a full pipe never blocks the stop).
    """
    procs = list(procs)
    for proc in procs:
        if proc.poll() is None:
            _signal_group(proc, signal.SIGINT)
    deadline = time.monotonic() + timeout_s
    stopped = []
    for proc in procs:
        piped = proc.stdout is not None or proc.stderr is not None
        try:
            out, err = _wait(proc, piped, max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            _signal_group(proc, signal.SIGKILL)
            out, err = _wait(proc, piped, None)
        _signal_group(proc, signal.SIGKILL)
        stopped.append(Stopped(proc.returncode, out, err))
    return stopped


def _wait(proc: subprocess.Popen, piped: bool, timeout: float | None):
    if piped:
        return proc.communicate(timeout=timeout)
    proc.wait(timeout=timeout)
    return None, None


def stop_group(proc: subprocess.Popen, timeout_s: float = 15.0) -> int:
    """Stop one child (:func:`stop_processes`); return its exit code."""
    return stop_processes([proc], timeout_s)[0].returncode


class Supervisor:
    """The node processes of one graph: one ROS domain, each child in its own group.

    ``output``: ``None`` keeps each child's output in a temporary file (its tail is returned
    by :meth:`stop`); ``'inherit'`` lets it through to this process's terminal; a file object
    or ``subprocess.DEVNULL`` receives it.
    """

    def __init__(self, domain_id: int, output=None, base_env: dict | None = None):
        self.domain_id = domain_id
        self.env = ros_environment(domain_id, base_env)
        self.env[PARENT_PID_ENV] = str(os.getpid())
        self.output = output
        self.procs: dict[str, subprocess.Popen] = {}
        self._logs = {}

    def start(self, name: str, argv: list[str]) -> subprocess.Popen:
        """Start the node executable ``name`` with ``argv``; return its process."""
        exe = executable(name)
        if exe is None:
            raise ChugoError(f'{name} is not installed in {sys.prefix}')
        if name in self.procs:
            raise ChugoError(f'{name} is already running in this graph')
        if self.output is None:   # a file, not a pipe: a chatty node never blocks on it
            sink = self._logs[name] = tempfile.TemporaryFile(mode='w+')
        else:
            sink = None if self.output == 'inherit' else self.output
        self.procs[name] = subprocess.Popen(
            [exe, *argv], env=self.env, stdout=sink,
            stderr=None if sink is None else subprocess.STDOUT, stdin=subprocess.DEVNULL,
            text=True, start_new_session=True)
        return self.procs[name]

    def exited(self) -> dict:
        """Return name → returncode of every child that has exited."""
        return {n: p.returncode for n, p in self.procs.items() if p.poll() is not None}

    def stop(self, timeout_s: float = 8.0, names=None) -> dict:
        """Stop every child (or those ``names``) with :func:`stop_processes`.

        Returns name → (returncode, the last three lines of its output, when kept);
        stopped children are forgotten.
        """
        chosen = [n for n in self.procs if names is None or n in names]
        ended = stop_processes([self.procs.pop(n) for n in chosen], timeout_s)
        out = {}
        for name, stopped in zip(chosen, ended):
            tail = []
            log = self._logs.pop(name, None)
            if log is not None:
                log.seek(0)
                tail = log.read().strip().splitlines()[-3:]
                log.close()
            out[name] = (stopped.returncode, tail)
        return out
