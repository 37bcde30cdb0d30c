"""Measure bag_recorder's CPU per recorded message, a reference version against this tree.

Usage: ``.venv/bin/python bench/recorder_cpu.py [--seconds 10] [--rate 200] [--repeats 2]
[--ref main] [--out bench/results/recorder_cpu.json]``

A real ``bag_recorder`` process (``use_sim_time:=true``, the contract's default topic set, as
``chugo run`` starts it) records a real publisher process that plays a lockstep run: the
URDF once on ``robot_description`` (latched), then ``--rate`` steps per second, each a
``/clock`` tick followed by one message on every other contract topic stamped with it (15
messages a step, realistic sizes: 7 wheels, 2 passive joints). 200 steps/s is a 100 Hz
simulation at 2x real time. The recorder's CPU (user + system, from ``/proc`` and its final
``wait4`` rusage) is split into start-up (until every topic is matched), idle (2 s with
nothing published) and recording (the publishing window, the tail it takes afterwards and
the close); the last is divided by the messages in the bag (received and synthesised /tf).

The reference version (``--ref``, a git revision) runs from ``git archive`` of its
``chugo_vehicle`` package; this tree's runs from the working tree. Runs alternate (ref,
tree, ref, tree, ...) so a change of machine load hits both. Each bag is checked: every
published message is in it, and the recorded payloads and the synthesised /tf and
/tf_static payloads are byte for byte those of the reference's bag.
"""
from __future__ import annotations

import argparse
import collections
import json
import os
from pathlib import Path
import platform
import signal
import subprocess
import sys
import tempfile
import time

REPO = Path(__file__).resolve().parents[1]
CLK_TCK = os.sysconf('SC_CLK_TCK')
IDLE_S = 2.0


def _cpu_s(pid: int) -> float:
    """Return user + system CPU seconds of a live process (from /proc/PID/stat)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


# ------------------------------------------------------------------ publisher process
def publish(rate: float, seconds: float, ready_file: str, go_file: str) -> int:
    """Play the lockstep run (see module doc); write the number of steps to stdout."""
    from chugo_vehicle.ros_env import apply_ros_environment
    apply_ros_environment()
    import rclpy
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import Twist, Vector3Stamped
    from nav_msgs.msg import Odometry
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from chugo_vehicle.bag.topics import CONTRACT_TYPES
    from chugo_vehicle.core.vehicle import load_vehicle
    from chugo_vehicle.sim.urdf import vehicle_urdf

    vehicle = load_vehicle(REPO / 'config' / 'vehicle.yaml')
    wheels = [w.name for w in vehicle.wheels]
    passive = [vehicle.pitch_joint.name, vehicle.roll_joint.name]
    rclpy.init()
    node = rclpy.create_node('recorder_cpu_publisher')
    reliable = QoSProfile(depth=300, reliability=ReliabilityPolicy.RELIABLE)
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    description = node.create_publisher(String, 'robot_description', latched)
    description.publish(String(data=vehicle_urdf(vehicle)))

    def joints(names):
        return JointState(name=names, position=[0.0] * len(names),
                          velocity=[0.0] * len(names), effort=[0.0] * len(names))

    status = DiagnosticStatus(name='scenario', message='running',
                              values=[KeyValue(key='x_m', value='0.0')])
    messages = {
        'analog_inputs': joints(['pot_1', 'tilt_x', 'tilt_y']),
        'passive_joint_states': joints(passive), 'wheel_states': joints(wheels),
        'body_configuration': joints(['theta_a', 'theta_b', 'alpha_rear', 'alpha_middle',
                                      'alpha_front']),
        'wheel_references': joints(wheels), 'wheel_effort_commands': joints(wheels),
        'sim/body_configuration': joints(['theta_a', 'theta_b', 'alpha_rear',
                                          'alpha_middle', 'alpha_front']),
        'sim/wheel_ground_truth': joints(wheels),
        'body_tilt': Vector3Stamped(), 'odom': Odometry(), 'sim/odom': Odometry(),
        'diagnostics': DiagnosticArray(status=[status]), 'sim/scenario_status': status,
        'cmd_vel': Twist(),
    }
    messages['odom'].header.frame_id = 'odom'
    messages['sim/odom'].header.frame_id = 'world'
    messages['sim/odom'].child_frame_id = 'base_link'
    publishers = {}
    for topic, msg in messages.items():
        assert CONTRACT_TYPES[topic].rsplit('/', 1)[1] == type(msg).__name__, topic
        publishers[topic] = node.create_publisher(type(msg), topic, reliable)
    clock = node.create_publisher(Clock, 'clock', reliable)
    everyone = list(publishers.values()) + [clock, description]
    while not all(p.get_subscription_count() > 0 for p in everyone):
        rclpy.spin_once(node, timeout_sec=0.05)
    Path(ready_file).touch()
    while not Path(go_file).exists():
        time.sleep(0.01)
    steps = int(rate * seconds)
    start = time.monotonic()
    for k in range(steps):
        delay = start + k / rate - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        ns = k * 5_000_000                      # a 200 Hz simulation clock [ns]
        stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        clock.publish(Clock(clock=stamp))
        angle = 0.01 * k
        for topic, msg in messages.items():
            if isinstance(msg, JointState):
                msg.header.stamp = stamp
                msg.position = [angle + 0.1 * i for i in range(len(msg.name))]
            elif isinstance(msg, Odometry):
                msg.header.stamp = stamp
                msg.pose.pose.position.x = 0.001 * k
                msg.pose.pose.orientation.z = 0.001 * k
                msg.pose.pose.orientation.w = 1.0
            elif isinstance(msg, Vector3Stamped):
                msg.header.stamp = stamp
            publishers[topic].publish(msg)
    elapsed = time.monotonic() - start
    for p in everyone:                      # every sample acknowledged before we leave
        p.wait_for_all_acked(Duration(seconds=30))
    print(json.dumps({'steps': steps, 'elapsed_s': round(elapsed, 3),
                      'messages': steps * (len(messages) + 1) + 1}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


# ------------------------------------------------------------------ one measured run
def run_once(label: str, pythonpath: Path, rate: float, seconds: float, workdir: Path,
             index: int) -> tuple[dict, Path]:
    """Record one publisher run with the recorder found on ``pythonpath``."""
    from chugo_vehicle.ros_env import ros_environment
    env = ros_environment()
    env['PYTHONPATH'] = str(pythonpath)
    output = workdir / f'bag_{index}_{label}'
    ready, go = workdir / f'ready_{index}', workdir / f'go_{index}'
    recorder = subprocess.Popen(
        [sys.executable, '-m', 'chugo_vehicle.nodes.bag_recorder', '--ros-args',
         '-p', f'output:={output}', '-p', 'use_sim_time:=true'],
        env=env, cwd=workdir, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        start_new_session=True)     # cwd: ``-m`` puts it first on sys.path, before PYTHONPATH
    publisher = subprocess.Popen(
        [sys.executable, __file__, '--publish', '--rate', str(rate), '--seconds', str(seconds),
         '--ready-file', str(ready), '--go-file', str(go)],
        env=ros_environment(), stdout=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not ready.exists():
            if time.monotonic() > deadline or publisher.poll() is not None:
                raise RuntimeError('the recorder did not subscribe to every topic')
            time.sleep(0.05)
        time.sleep(0.5)                          # the latched description is taken
        cpu_start = _cpu_s(recorder.pid)
        time.sleep(IDLE_S)
        cpu_idle = _cpu_s(recorder.pid) - cpu_start
        go.touch()
        published = json.loads(publisher.communicate(timeout=seconds + 120)[0])
        time.sleep(0.5)
    finally:
        recorder.send_signal(signal.SIGINT)
        _, status, usage = os.wait4(recorder.pid, 0)
        recorder.returncode = os.waitstatus_to_exitcode(status)
        err = recorder.stderr.read()
        if publisher.poll() is None:
            publisher.kill()
    if recorder.returncode != 0:
        raise RuntimeError(f'{label} recorder failed: {err}')
    cpu_total = usage.ru_utime + usage.ru_stime
    cpu_recording = cpu_total - cpu_start - cpu_idle
    from chugo_vehicle.bag.reader import open_bag
    bag = open_bag(output)
    counts = {name: t.message_count for name, t in bag.topics.items()}
    in_bag = sum(counts.values())
    received = in_bag - counts.get('/tf', 0) - counts.get('/tf_static', 0)
    row = {'version': label, 'steps_per_s': rate, 'published': published['messages'],
           'publish_elapsed_s': published['elapsed_s'], 'received': received,
           'lost': published['messages'] - received, 'in_bag': in_bag,
           'cpu_startup_s': round(cpu_start, 3),
           'cpu_idle_s_per_s': round(cpu_idle / IDLE_S, 4),
           'cpu_recording_s': round(cpu_recording, 3),
           'cpu_s_per_1000_in_bag': round(1000 * cpu_recording / in_bag, 4),
           'cpu_s_per_1000_received': round(1000 * cpu_recording / received, 4),
           'recorder_cpu_share_while_publishing': round(
               cpu_recording / published['elapsed_s'], 3)}
    return row, output


def _payloads(bag_dir: Path) -> dict:
    """Return topic -> its payloads: in order, or sorted for /tf (several sources interleave)."""
    from chugo_vehicle.bag.reader import open_bag
    out = collections.defaultdict(list)
    for m in open_bag(bag_dir).messages():
        out[m.topic].append(bytes(m.data))
    out['/tf'].sort()
    return out


def _same_content(reference: Path, bag: Path) -> dict:
    """Compare two bags of the same publisher run topic by topic (payload bytes)."""
    a, b = _payloads(reference), _payloads(bag)
    differ = sorted(t for t in set(a) | set(b) if a.get(t) != b.get(t))
    return {'topics': len(set(a) | set(b)), 'topics_differing': differ}


def main(argv=None) -> int:
    """Run the comparison and write the JSON report."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=10.0)
    parser.add_argument('--rate', type=float, default=200.0, help='lockstep steps per second')
    parser.add_argument('--repeats', type=int, default=2)
    parser.add_argument('--ref', default='main', help='git revision of the reference version')
    parser.add_argument('--out', default=str(REPO / 'bench' / 'results' / 'recorder_cpu.json'))
    parser.add_argument('--publish', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--ready-file', help=argparse.SUPPRESS)
    parser.add_argument('--go-file', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.publish:
        return publish(args.rate, args.seconds, args.ready_file, args.go_file)
    load_before = os.getloadavg()[0]
    commit = subprocess.run(['git', 'rev-parse', '--short', args.ref], cwd=REPO,
                            capture_output=True, text=True, check=True).stdout.strip()
    head = subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], cwd=REPO,
                          capture_output=True, text=True, check=True).stdout.strip()
    dirty = bool(subprocess.run(['git', 'status', '--porcelain', 'chugo_vehicle'], cwd=REPO,
                                capture_output=True, text=True).stdout.strip())
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        ref_tree = tmp / 'ref'
        ref_tree.mkdir()
        archive = subprocess.run(['git', 'archive', args.ref, 'chugo_vehicle'], cwd=REPO,
                                 capture_output=True, check=True).stdout
        subprocess.run(['tar', '-x', '-C', str(ref_tree)], input=archive, check=True)
        reference_bag = None
        for repeat in range(args.repeats):
            for label, tree in (('before', ref_tree), ('after', REPO)):
                row, bag = run_once(label, tree, args.rate, args.seconds, tmp,
                                    2 * repeat + (label == 'after'))
                if reference_bag is None:
                    reference_bag = bag
                else:
                    row['content_vs_first_before'] = _same_content(reference_bag, bag)
                rows.append(row)
                print(json.dumps(row), flush=True)
    summary = {}
    for label in ('before', 'after'):
        mine = [r for r in rows if r['version'] == label]
        summary[label] = {
            'cpu_s_per_1000_in_bag': round(sum(r['cpu_s_per_1000_in_bag'] for r in mine)
                                           / len(mine), 4),
            'cpu_s_per_1000_received': round(sum(r['cpu_s_per_1000_received'] for r in mine)
                                             / len(mine), 4),
            'cpu_idle_s_per_s': round(sum(r['cpu_idle_s_per_s'] for r in mine) / len(mine), 4),
            'lost': sum(r['lost'] for r in mine)}
    summary['after_over_before'] = round(summary['after']['cpu_s_per_1000_in_bag']
                                         / summary['before']['cpu_s_per_1000_in_bag'], 3)
    report = {'command': 'bench/recorder_cpu.py ' + ' '.join(argv or sys.argv[1:]),
              'machine': platform.platform(), 'cpus': os.cpu_count(),
              'load_average_1min_before': round(load_before, 2),
              'before': f'{args.ref} ({commit})',
              'after': f'working tree at {head}' + (' with changes' if dirty else ''),
              'seconds': args.seconds, 'steps_per_s': args.rate,
              'summary': summary, 'runs': rows}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2) + '\n')
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
