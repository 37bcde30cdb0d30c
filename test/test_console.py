"""The console entry points: one per executable of setup.py, exit codes kept."""
import ast
from pathlib import Path
import subprocess
import sys

from chugo_vehicle import console

REPO = Path(__file__).resolve().parent.parent


def _setup_nodes() -> list:
    tree = ast.parse((REPO / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and getattr(node.targets[0], 'id', '') == 'NODES':
            return ast.literal_eval(node.value)
    raise AssertionError('no NODES list in setup.py')


def test_every_executable_has_its_entry_point():
    for name in _setup_nodes():
        entry = getattr(console, name)
        assert callable(entry) and entry.__name__ == name


def test_a_fast_exit_keeps_the_exit_code_and_flushes_the_output():
    code = ('import sys; from chugo_vehicle.console import exit_now; '
            "sys.stdout.write('kept'); sys.stderr.write('also kept'); exit_now(3)")
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=60)
    assert (done.returncode, done.stdout, done.stderr) == (3, 'kept', 'also kept')


def test_a_node_executable_with_a_bad_parameter_exits_1_with_one_line(tmp_path):
    exe = Path(sys.prefix) / 'bin' / 'sensor_bridge'
    done = subprocess.run([str(exe), '--ros-args', '-p', 'filter_time_constant_s:=-5.0'],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 1, done.stderr
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith('error:'), done.stderr
