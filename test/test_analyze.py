"""``chugo analyze`` on a real MCAP bag written with known slip and disturbance."""
import json
from pathlib import Path
import subprocess
import sys

from builtin_interfaces.msg import Time
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from chugo_vehicle.bag.writer import BagWriter
from chugo_vehicle.core.vehicle import load_vehicle
from chugo_vehicle.eval.series import load_run

CONFIG = Path(__file__).resolve().parent.parent / 'config'

SIGNS = np.array([1, -1, -1, 1, 1, 1, -1])
NAMES = [f'wheel_{i}' for i in range(1, 8)]


def _joint_state(t_ns, field, values):
    msg = JointState(name=NAMES)
    msg.header.stamp = Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)
    setattr(msg, field, [float(v) for v in values])
    return msg


def _write_bag(path, n=200):
    """Write a 2 s run: wheels 4 % fast against a 0.25 m/s middle axle, references 2 % above ω.

    For a quarter of the samples the torques are at the motor limit (c < 1).
    """
    limit = load_vehicle(CONFIG / 'vehicle.yaml').motor.torque_limit_nm
    omega_push = np.array([3.94, 0.0, 3.94, 3.94, 3.94, 0.0, 3.94])   # rω = 0.260 m/s
    with BagWriter(path) as writer:
        for topic in ('wheel_states', 'wheel_references', 'wheel_effort_commands',
                      'sim/wheel_ground_truth'):
            writer.add_topic(topic, 'sensor_msgs/msg/JointState')
        for k in range(n):
            t = 1_000_000_000 + k * 10_000_000
            states = _joint_state(t, 'velocity', omega_push * SIGNS)
            states.position = [0.0] * 7
            states.effort = [0.0] * 7
            writer.write('wheel_states', serialize_message(states), t)
            writer.write('wheel_references',
                         serialize_message(_joint_state(t, 'velocity',
                                                        1.02 * omega_push * SIGNS)), t + 1)
            torque = np.full(7, limit if 50 <= k < 100 else 0.1 * limit)
            writer.write('wheel_effort_commands',
                         serialize_message(_joint_state(t, 'effort', torque)), t + 2)
            truth = _joint_state(t, 'velocity', np.full(7, 0.25))
            truth.position = [0.0] * 7
            truth.effort = [30.0] * 7
            writer.write('sim/wheel_ground_truth', serialize_message(truth), t + 3)


def test_load_run_joins_on_stamps(tmp_path):
    """Every wheel_states sample finds its reference, torque and ground truth by stamp."""
    bag = tmp_path / 'run'
    _write_bag(bag)
    run = load_run(bag, load_vehicle(CONFIG / 'vehicle.yaml'))
    assert run.series.omega.shape == (200, 7)
    assert run.series.t[-1] == pytest.approx(1.99)
    np.testing.assert_allclose(run.series.reference_speed, 0.25)


def test_chugo_analyze_markdown_and_json(tmp_path):
    """The tables show slip = (0.26004 − 0.25)/0.26004 and disturbance 2 % for every group."""
    bag = tmp_path / 'run'
    _write_bag(bag)
    out = tmp_path / 'figures.json'
    chugo = str(Path(sys.prefix) / 'bin' / 'chugo')
    result = subprocess.run([chugo, 'analyze', str(bag), '--json', str(out), '--t-start', '0'],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    slip = 100 * (3.94 * 0.066 - 0.25) / (3.94 * 0.066)
    assert f'| slip | run | {slip:.1f} | {slip:.1f} | {slip:.1f} | {slip:.1f} |' in result.stdout
    assert '| disturbance | run | 2.0 | 2.0 | 2.0 | 2.0 |' in result.stdout
    figures = json.loads(out.read_text())[str(bag)]
    assert figures['saturated_fraction'] == pytest.approx(0.25)
    assert figures['kept_contact'] is True


@pytest.mark.parametrize('content, message', [
    (None, 'no such bag'),
    (b'not an mcap at all', 'not an MCAP file'),
])
def test_bad_bags_one_line_error(tmp_path, content, message):
    """A missing or foreign file gives one error line and exit 1, no traceback."""
    path = tmp_path / 'x.mcap'
    if content is not None:
        path.write_bytes(content)
    chugo = str(Path(sys.prefix) / 'bin' / 'chugo')
    result = subprocess.run([chugo, 'analyze', str(path)], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 1
    assert message in result.stderr and 'Traceback' not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
