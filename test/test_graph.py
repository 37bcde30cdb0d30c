"""The whole graph in lockstep: simulator + the four control nodes, started by ``chugo run``."""
from __future__ import annotations

import json
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from conftest import SESSION_DOMAIN_ID
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def _chugo_env(tag: str) -> dict:
    env = dict(os.environ)
    env['CHUGO_DOMAIN_ID'] = str(SESSION_DOMAIN_ID)
    env['CHUGO_TEST_GRAPH_TAG'] = tag          # inherited by every child: finds orphans
    return env


def _chugo(*args: str) -> list[str]:
    return [str(Path(sys.prefix) / 'bin' / 'chugo'), 'run', *args]


def _tagged_processes(tag: str) -> list[int]:
    """Return the pids of live processes whose environment carries ``tag``."""
    found = []
    needle = f'CHUGO_TEST_GRAPH_TAG={tag}'.encode()
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            if needle in (entry / 'environ').read_bytes().split(b'\0'):
                state = (entry / 'stat').read_text().split()[2]
                if state != 'Z':
                    found.append(int(entry.name))
        except OSError:
            continue
    return found


def test_proposed_crosses_the_step(tmp_path):
    summary = tmp_path / 'summary.json'
    tag = f'step-{os.getpid()}'
    proc = subprocess.run(_chugo('step', '--controller', 'proposed', '--profile', 'climbing',
                                 '--summary-json', str(summary), '--timeout', '170'),
                          env=_chugo_env(tag), capture_output=True, text=True, timeout=200)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(summary.read_text())
    assert result['outcome'] == 'success', result
    assert float(result['progress_m']) > 0.1          # every group beyond the step's edge
    assert proc.stdout.count('\n') == 1 and 'success' in proc.stdout
    assert 'Traceback' not in proc.stderr
    assert _tagged_processes(tag) == []


def test_traction_mode_runs_the_load_allocation(tmp_path):
    """``--controller traction``: the controller allocates from stamp-matched configurations."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    from chugo_vehicle.bag.reader import open_bag
    summary, bag = tmp_path / 'summary.json', tmp_path / 'bag'
    tag = f'traction-{os.getpid()}'
    proc = subprocess.run(_chugo('flat', '--controller', 'traction', '--record', str(bag),
                                 '--summary-json', str(summary), '--timeout', '170'),
                          env=_chugo_env(tag), capture_output=True, text=True, timeout=200)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(summary.read_text())['outcome'] == 'success'
    values = {}
    with open_bag(bag) as reader:
        for message in reader.messages(['/diagnostics']):
            for status in deserialize_message(bytes(message.data), DiagnosticArray).status:
                if 'traction_controller' in status.name:
                    values = {kv.key: kv.value for kv in status.values}
    assert values.get('allocation') == 'load', values
    published = int(values['published'])
    assert published > 100
    # Lockstep: the configuration of sample t−1 is there whenever its reference is.
    assert int(values.get('allocation_no_configuration', 0)) <= 0.02 * published, values
    assert _tagged_processes(tag) == []


class _Driver:
    """An independent rclpy process's view: publishes cmd_vel, reads sim/odom and torques."""

    def __init__(self, context):
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import Odometry
        from node_helpers import Probe
        from sensor_msgs.msg import JointState
        self.probe = Probe(context, 'independent_driver')
        self.cmd = self.probe.publisher(Twist, 'cmd_vel')
        self.odom = self.probe.collect(Odometry, 'sim/odom')
        self.torques = self.probe.collect(JointState, 'wheel_effort_commands')
        self.twist = Twist()

    def pose(self):
        """Return (x, y, yaw) of the latest true pose."""
        p = self.odom[-1].pose.pose
        o = p.orientation
        yaw = math.atan2(2 * (o.w * o.z + o.x * o.y), 1 - 2 * (o.y * o.y + o.z * o.z))
        return p.position.x, p.position.y, yaw

    def drive(self, vx, vy, wz, until, timeout=40.0) -> bool:
        """Publish the twist at 20 Hz until ``until(pose)`` holds."""
        self.twist.linear.x, self.twist.linear.y, self.twist.angular.z = vx, vy, wz
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.cmd.publish(self.twist)
            self.probe.spin(0.05)
            if self.odom and until(self.pose()):
                return True
        return False


def _start_background(args, tag):
    return subprocess.Popen(_chugo(*args), env=_chugo_env(tag), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def _interrupt(proc, timeout=30.0):
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)        # what Ctrl-C in a terminal does
    try:
        return proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail('chugo run did not stop on SIGINT')


def test_independent_cmd_vel_moves_forward_sideways_and_in_yaw(ros_context):
    tag = f'drive-{os.getpid()}'
    proc = _start_background(['flat', '--no-cmd-vel', '--heading-gain', '0'], tag)
    driver = _Driver(ros_context)
    try:
        assert driver.probe.spin_until(lambda: bool(driver.odom), 60.0), 'no sim/odom'
        x0, y0, yaw0 = driver.pose()
        assert driver.drive(0.25, 0.0, 0.0, lambda p: p[0] - x0 > 0.08), 'no forward motion'
        x1, y1, yaw1 = driver.pose()
        assert abs(y1 - y0) < 0.03 and abs(yaw1 - yaw0) < 0.1
        assert driver.drive(0.0, 0.2, 0.0, lambda p: p[1] - y1 > 0.05), 'no sideways motion'
        x2, y2, yaw2 = driver.pose()
        assert abs(x2 - x1) < 0.05
        assert driver.drive(0.0, 0.0, 0.5, lambda p: p[2] - yaw2 > 0.2), 'no yaw motion'
        assert proc.poll() is None, 'the scenario ended early'
        tau_max = 10.0
        from chugo_vehicle.core.vehicle import load_vehicle
        from chugo_vehicle.paths import config_path
        tau_max = load_vehicle(config_path('vehicle.yaml')).motor.torque_limit_nm
        assert driver.torques and all(abs(e) <= tau_max for m in driver.torques
                                      for e in m.effort)
    finally:
        driver.probe.close()
        out, err = _interrupt(proc)
    assert proc.returncode == 130, err
    assert 'Traceback' not in err and 'interrupted' in err
    time.sleep(0.5)
    assert _tagged_processes(tag) == [], 'orphan processes after Ctrl-C'


def _garbage_messages(t):
    """Return (topic, message) pairs of every kind of bad input, stamped near ``t``."""
    from geometry_msgs.msg import Twist, Vector3Stamped
    from node_helpers import stamp
    from sensor_msgs.msg import JointState
    wheels = [f'wheel_{i}' for i in range(1, 8)]
    config = ['theta_a', 'theta_b', 'alpha_rear', 'alpha_middle', 'alpha_front']
    out = []

    def js(names, position=(), velocity=(), when=t):
        msg = JointState()
        msg.header.stamp = stamp(max(when, 1e-3))
        msg.name = list(names)
        msg.position = [float(v) for v in position]
        msg.velocity = [float(v) for v in velocity]
        return msg

    nan, inf = math.nan, math.inf
    out += [('analog_inputs', js(['pot_joint_1', 'pot_joint_2', 'tilt_1', 'tilt_2'],
                                 [nan, 9.0, -3.0, inf]))]
    out += [('analog_inputs', js(['pot_joint_1'], [2.5]))]
    out += [('passive_joint_states', js(['joint_1', 'joint_2'], [nan, 0.0], [inf, 0.0]))]
    out += [('passive_joint_states', js(['joint_1', 'joint_2'], [3.0, 0.0], [0.0, 0.0],
                                        when=t + 1e4))]
    tilt = Vector3Stamped()
    tilt.header.stamp = stamp(t)
    tilt.vector.x, tilt.vector.y = nan, 5.0
    out += [('body_tilt', tilt)]
    out += [('wheel_states', js(wheels, [0.0] * 7, [nan] * 7))]
    out += [('wheel_states', js(wheels[:5] + ['bogus', 'x'], [0.0] * 7, [1e9] * 7))]
    out += [('wheel_states', js(wheels, [0.0] * 7, [0.0] * 6))]
    out += [('body_configuration', js(config, [nan, 0, 0, 0, inf]))]
    out += [('body_configuration', js(config, [0, 0, 0, 0, 1e3]))]
    out += [('sim/body_configuration', js(config, [nan] * 5))]
    out += [('wheel_references', js(wheels, velocity=[inf] * 7))]
    out += [('wheel_references', js(wheels, velocity=[1e6] * 7))]
    out += [('wheel_references', js(wheels[:3], velocity=[1.0] * 3))]
    twist = Twist()
    twist.linear.x, twist.angular.z = nan, inf
    out += [('cmd_vel', twist)]
    big = Twist()
    big.linear.x = 1e3
    out += [('cmd_vel', big)]
    return out


def test_an_outside_reader_of_the_truth_does_not_start_the_run_early(ros_context, tmp_path):
    # The driver holds sample 0 by subscribing to sim/odom last. Another reader of sim/odom
    # (a test, `ros2 topic echo`, Foxglove) used to stand in for it: the simulator started
    # before the driver listened, waited at the first command boundary for the command the
    # driver never saw the sample for, and lost 10 s (2026-12-25: 3 of 3 recorded runs).
    from nav_msgs.msg import Odometry
    from node_helpers import Probe
    from sensor_msgs.msg import JointState
    tag = f'outside-{os.getpid()}'
    summary = tmp_path / 'summary.json'
    probe = Probe(ros_context, 'outside_reader')
    odom = probe.collect(Odometry, 'sim/odom')
    probe.collect(JointState, 'sim/body_configuration')
    proc = _start_background(['flat', '--summary-json', str(summary),
                              '--record', str(tmp_path / 'bag')], tag)
    try:
        assert probe.spin_until(lambda: proc.poll() is not None, 120.0), 'the run hung'
        out, err = proc.communicate(timeout=60)
    finally:
        probe.close()
        if proc.poll() is None:
            _interrupt(proc)
    assert proc.returncode == 0, err
    result = json.loads(summary.read_text())
    assert result['outcome'] == 'success'
    assert (int(result['missed_cmd_vel']), int(result['missed_cycles'])) == (0, 0), result
    assert len(odom) > 300           # the outside reader got the run's samples too
    assert _tagged_processes(tag) == []


def test_garbage_on_every_input_leaves_torques_finite_and_bounded(ros_context, tmp_path):
    from geometry_msgs.msg import Twist, Vector3Stamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from chugo_vehicle.core.vehicle import load_vehicle
    from chugo_vehicle.paths import config_path
    tau_max = load_vehicle(config_path('vehicle.yaml')).motor.torque_limit_nm
    tag = f'garbage-{os.getpid()}'
    summary, bag = tmp_path / 'summary.json', tmp_path / 'bag'
    proc = _start_background(['flat', '--summary-json', str(summary), '--record', str(bag)],
                             tag)
    driver = _Driver(ros_context)
    clock = driver.probe.collect(Clock, 'clock')
    types = {'body_tilt': Vector3Stamped, 'cmd_vel': Twist}
    try:
        assert driver.probe.spin_until(lambda: bool(clock), 60.0), 'no clock'
        sent = 0
        while proc.poll() is None and sent < 4000:
            t = clock[-1].clock.sec + clock[-1].clock.nanosec * 1e-9
            for topic, msg in _garbage_messages(t):
                driver.probe.publisher(types.get(topic, JointState), topic).publish(msg)
                sent += 1
            driver.probe.spin(0.02)
        out, err = proc.communicate(timeout=120)
    finally:
        driver.probe.close()
        if proc.poll() is None:
            _interrupt(proc)
    assert sent > 200, 'the run ended before much garbage was sent'
    # Every torque the controller sent, from the run's bag: this test's own readers see only
    # the samples that came while it was sending (it stops spinning after 4000 messages).
    from chugo_vehicle.eval.series import read_topics
    recorded = [m for _, m in read_topics(bag, ['wheel_effort_commands'])
                ['wheel_effort_commands']]
    assert len(recorded) > 100
    efforts = [e for m in recorded + driver.torques for e in m.effort]
    assert all(math.isfinite(e) and abs(e) <= tau_max * (1 + 1e-9) for e in efforts)
    assert proc.returncode == 0, err
    result = json.loads(summary.read_text())
    assert result['outcome'] in ('success', 'failure', 'timeout')
    assert int(result['rejected_commands']) == 0       # nothing malformed reached the sim
    assert int(result['missed_cmd_vel']) == 0          # no garbage stood in for the driver
    assert _tagged_processes(tag) == []


@pytest.mark.parametrize('args,why', [
    (['moon'], 'unknown scenario'),
    (['flat', '--height', '0.1'], '--height applies'),
    (['step', '--angle', '30'], '--angle applies'),
    (['slope', '--angle', '95'], '--angle must be'),
    (['step', '--height', '-1'], '--height must be'),
    (['step', '--seed', '-3'], '--seed must be'),
    (['step', '--record-topics', 'wheel_states'], '--record-topics needs --record'),
    (['step', '--record', '/tmp/chugo_unused_bag', '--record-topics', ','], 'no topic given'),
    (['step', '--record', '/tmp/chugo_unused_bag', '--record-topics', 'wheel states'],
     'is not a topic name'),
])
def test_bad_arguments_give_one_line_and_a_nonzero_exit(args, why):
    proc = subprocess.run(_chugo(*args), env=_chugo_env('args'), capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and why in lines[0], proc.stderr
    assert 'Traceback' not in proc.stderr
