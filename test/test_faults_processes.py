"""Fault injection, processes: `chugo run` children die with it; bad run options fail early."""
from __future__ import annotations

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.ros

CHILDREN = ('sensor_bridge', 'body_estimator', 'reference_generator', 'traction_controller',
            'vehicle_sim')


def _children_of(pid: int) -> list[int]:
    """Return the pids whose parent is ``pid`` (from /proc)."""
    out = []
    for entry in Path('/proc').iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / 'stat').read_text()
            except OSError:
                continue
            if int(stat.rsplit(')', 1)[1].split()[1]) == pid:
                out.append(int(entry.name))
    return out


def _alive(pid: int) -> bool:
    try:
        stat = Path(f'/proc/{pid}/stat').read_text()
    except OSError:
        return False
    return stat.rsplit(')', 1)[1].split()[0] != 'Z'


def _chugo() -> str:
    return str(Path(sys.prefix) / 'bin' / 'chugo')


def test_sigkill_of_chugo_run_takes_its_children_along(tmp_path):
    proc = subprocess.Popen([_chugo(), 'run', 'flat', '--timeout', '120'],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    children = []
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:
            children = _children_of(proc.pid)
            if len(children) >= len(CHILDREN):
                break
            time.sleep(0.2)
        assert len(children) >= len(CHILDREN), 'chugo run did not start its nodes'
        time.sleep(1.0)                            # the nodes are up and running
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and any(_alive(p) for p in children):
            time.sleep(0.1)
        assert not [p for p in children if _alive(p)], 'orphans left running'
    finally:
        if proc.poll() is None:
            proc.kill()
        for pid in set(children) | set(_children_of(proc.pid)):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


@pytest.mark.parametrize('extra, word', [
    (['--profile', 'bogus'], 'bogus'),
    (['--record', '/proc/chugo-cannot-write-here'], 'cannot create'),
])
def test_bad_run_options_fail_before_any_process(extra, word):
    start = time.monotonic()
    result = subprocess.run([_chugo(), 'run', 'flat', *extra], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode != 0 and 'Traceback' not in result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and word in lines[0], result.stderr
    assert time.monotonic() - start < 5.0          # validated before starting the graph
