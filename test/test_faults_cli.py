"""Fault injection, command lines: a bad argument or parameter file is one line, no traceback."""
from __future__ import annotations

import os
import subprocess

import pytest

NODES = ('sensor_bridge', 'body_estimator', 'reference_generator', 'traction_controller',
         'vehicle_sim', 'bag_recorder', 'bag_player')


def _run(argv, timeout=60):
    from conftest import executable
    return subprocess.run([executable(argv[0]), *argv[1:]], capture_output=True, text=True,
                          timeout=timeout, env=dict(os.environ), stdin=subprocess.DEVNULL)


def _one_error_line(result):
    assert result.returncode != 0, result.stderr
    assert 'Traceback' not in result.stderr + result.stdout, result.stderr
    errors = [line for line in result.stderr.splitlines()
              if line.strip() and not line.startswith('pybullet build time')]
    assert len(errors) == 1, result.stderr
    return errors[0]


@pytest.mark.parametrize('node', NODES)
def test_missing_params_file(node, tmp_path):
    line = _one_error_line(_run([node, '--ros-args', '--params-file',
                                 str(tmp_path / 'missing.yaml')]))
    assert 'missing.yaml' in line


@pytest.mark.parametrize('node', ['sensor_bridge', 'traction_controller', 'vehicle_sim'])
def test_malformed_params_file(node, tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('traction_controller: [ros__parameters: {kp: 1\n')
    line = _one_error_line(_run([node, '--ros-args', '--params-file', str(bad)]))
    assert 'bad.yaml' in line


@pytest.mark.parametrize('argv, word', [
    (['vehicle_sim', '--ros-args', '-p', 'seed:=-3'], 'seed'),
    (['traction_controller', '--ros-args', '-p', 'kp:=abc'], 'kp'),
    (['body_estimator', '--ros-args', '-r', '::=x'], 'remap'),
])
def test_bad_parameter_or_argument(argv, word):
    assert word in _one_error_line(_run(argv))
