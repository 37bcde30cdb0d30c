"""Fault injection, processes in a running graph: each control node killed and restarted.

One lockstep graph (simulator + the four control nodes + the recorder), driven with plain
cmd_vel by the test. Every control node in turn is SIGKILLed mid-run and started again:
the graph must come back to non-zero torques answering new samples (the stamp policy lets
the restarted node and its neighbours resynchronise). Then the recorder is SIGKILLed: the
bag, repaired by ``chugo bag reindex``, must lose at most 3 s of wall time (the unflushed chunk
and the backlog of a recorder behind the graph).
"""
from __future__ import annotations

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

pytestmark = [pytest.mark.ros, pytest.mark.slow]

CONTROL = ('sensor_bridge', 'body_estimator', 'reference_generator', 'traction_controller')


def _scenarios_file(tmp_path, repo_root) -> Path:
    """Return a copy of scenarios.yaml whose flat run never ends within the test."""
    doc = yaml.safe_load((repo_root / 'config' / 'scenarios.yaml').read_text())
    doc['scenarios']['flat']['end'] = {'timeout_s': 500.0, 'goal_distance_m': 100.0,
                                       'stall_time_s': 400.0, 'max_yaw_error_rad': 3.0}
    path = tmp_path / 'scenarios.yaml'
    path.write_text(yaml.safe_dump(doc))
    return path


def _stamp_s(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def test_control_nodes_and_recorder_killed_mid_run(ros_context, node_process, repo_root,
                                                   tmp_path):
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from node_helpers import controller_args, Probe
    from sensor_msgs.msg import JointState
    node_args = {name: controller_args('use_sim_time:=true') for name in CONTROL}
    procs = {name: node_process(name, *argv) for name, argv in node_args.items()}
    bag = tmp_path / 'bag'
    recorder = node_process('bag_recorder', '--ros-args', '-p', f'output:={bag}',
                            '-p', 'use_sim_time:=true')
    probe = Probe(ros_context, 'fault_driver')
    cmd = probe.publisher(Twist, 'cmd_vel')
    torques = probe.collect(JointState, 'wheel_effort_commands')
    wheels = probe.collect(JointState, 'wheel_states')
    odom = probe.collect(Odometry, 'sim/odom')
    twist = Twist()
    twist.linear.x = 0.1
    try:
        assert probe.spin_until(lambda: probe.node.count_subscribers('wheel_states') >= 3
                                and probe.node.count_subscribers('analog_inputs') >= 2
                                and probe.node.count_subscribers('cmd_vel') >= 1, 30.0)
        node_process('vehicle_sim', '--ros-args', '-p', 'scenario:=flat',
                     '-p', f'scenarios_file:={_scenarios_file(tmp_path, repo_root)}',
                     '-p', 'mode:=lockstep', '-p', 'min_subscribers:=3',
                     '-p', 'min_analog_subscribers:=2', '-p', 'min_truth_subscribers:=1',
                     '-p', 'exit_on_end:=false')

        def driving(after_s: float, n: int = 20, timeout: float = 30.0) -> bool:
            """Drive until n answers stamped after ``after_s`` carry a non-zero torque."""
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                cmd.publish(twist)
                probe.spin(0.05)
                good = [m for m in torques[-200:] if _stamp_s(m) > after_s
                        and np.any(np.array(m.effort) != 0.0)]
                if len(good) >= n:
                    return True
            return False

        assert driving(0.0, timeout=60.0), 'the graph never drove'
        assert probe.spin_until(lambda: len(odom) > 0, 30.0), 'no sim/odom'
        for name in CONTROL:
            procs[name].proc.send_signal(signal.SIGKILL)
            procs[name].proc.wait(timeout=10)
            odom_at_kill = odom[-1]
            x0 = odom_at_kill.pose.pose.position.x
            for _ in range(10 if name != 'reference_generator' else 80):
                cmd.publish(twist)                # 0.5 s without the node (generator: 4 s)
                probe.spin(0.05)
            if name == 'reference_generator':
                # Stale references, fresh wheel feedback: the wheels are braked to rest.
                moved = odom[-1].pose.pose.position.x - x0
                # braked, not coasting (it coasted 0.8 m before): the vehicle never gets
                # 0.1 m from where the generator died. Its speed rings around 0 under the
                # PID (ki 30; -0.022 m/s seen in one sample), so one sample's speed is not
                # the property.
                t_kill = _stamp_s(odom_at_kill)
                excursion = max(abs(m.pose.pose.position.x - x0) for m in odom
                                if _stamp_s(m) >= t_kill)
                print(f'without references the vehicle moved {moved:.3f} m, at most '
                      f'{excursion:.3f} m from the kill point')
                assert moved < 0.1 and excursion < 0.1
            killed_at = _stamp_s(wheels[-1])
            procs[name] = node_process(name, *node_args[name])
            started = time.monotonic()
            assert driving(killed_at), f'no torques after {name} was restarted'
            print(f'{name}: torques again {time.monotonic() - started:.1f} s (wall) after '
                  'the restart')

        # The recorder: SIGKILL mid-run, then repair and count what was lost.
        t_wall0, s0 = time.monotonic(), _stamp_s(wheels[-1])
        for _ in range(20):
            cmd.publish(twist)
            probe.spin(0.05)
        rate = (_stamp_s(wheels[-1]) - s0) / (time.monotonic() - t_wall0)   # sim s per s
        killed_stamp = _stamp_s(wheels[-1])
        recorder.proc.send_signal(signal.SIGKILL)
        recorder.proc.wait(timeout=10)
    finally:
        probe.close()
    chugo = str(Path(sys.prefix) / 'bin' / 'chugo')
    repaired = subprocess.run([chugo, 'bag', 'reindex', str(bag)], capture_output=True,
                              text=True, timeout=120, env=dict(os.environ))
    assert repaired.returncode == 0, repaired.stderr
    from chugo_vehicle.bag.cdr import header_stamp_ns
    from chugo_vehicle.bag.reader import open_verified
    reader = open_verified(bag)
    names = [n for n in reader.topics if n.lstrip('/') == 'wheel_states']
    last = max(header_stamp_ns(m.data) for m in reader.messages(names)) * 1e-9
    lost_wall_s = max(killed_stamp - last, 0.0) / max(rate, 1e-3)
    print(f'recorder: {killed_stamp - last:.2f} s of sample time lost = {lost_wall_s:.2f} s '
          f'wall (sim rate {rate:.2f})')
    # A SIGKILL loses the unflushed chunk (flush_period_s 0.5 s + the 0.1 s timer) and what
    # the recorder had not yet taken: behind a lockstep graph running at ~2x real time on a
    # loaded 2-core machine, that backlog can be as large again (docs/bags.md "Nothing lost")
    assert lost_wall_s <= 3.0, f'{lost_wall_s:.2f} s lost (sim rate {rate:.2f})'
