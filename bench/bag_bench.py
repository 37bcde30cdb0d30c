"""Measure the message and byte rates bag_recorder sustains without dropping anything.

Usage: ``.venv/bin/python bench/bag_bench.py [--seconds 3] [--out bench/results]``

For each payload (a 7-wheel JointState as on the control path, a 16 KiB random hex String) and each
target rate, a publisher in this process sends for ``--seconds`` (reliable, keep-last 1000)
to a bag_recorder subprocess; the bag is then read back and compared with what was sent.
The report gives, per payload, the highest achieved rate with zero drops, in messages/s and
MB/s, plus the recorder's CPU time.
"""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import platform
import resource
import signal
import subprocess
import sys
import tempfile
import time

from chugo_vehicle.bag.reader import open_bag
from chugo_vehicle.ros_env import apply_ros_environment

RATES_HZ = (200, 1000, 2000, 3000, 4000, 5000, 10000)


def _payloads():
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    joints = JointState(name=[f'wheel_{i}' for i in range(1, 8)], position=[0.5] * 7,
                        velocity=[1.5] * 7, effort=[0.25] * 7)
    return [('wheel_states', JointState, joints),
            ('big_string', String, String(data=os.urandom(8192).hex()))]  # ~incompressible


def _run_one(node, executor, topic, msg_type, msg, rate_hz, seconds, workdir, index):
    from rclpy.qos import QoSProfile
    from rclpy.serialization import serialize_message
    output = Path(workdir) / f'bag_{index}'
    recorder = subprocess.Popen(
        [str(Path(sys.prefix) / 'bin' / 'bag_recorder'), '--ros-args',
         '-p', f'output:={output}', '-p', f'topics:=[{topic}]',
         '-p', 'discovery_period_s:=0.1'],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
    publisher = node.create_publisher(msg_type, topic, QoSProfile(depth=1000))
    try:
        deadline = time.monotonic() + 20
        while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        if publisher.get_subscription_count() == 0:
            raise RuntimeError('recorder did not subscribe')
        size = len(serialize_message(msg))
        sent = 0
        start = time.monotonic()
        period = 1.0 / rate_hz
        while True:
            now = time.monotonic()
            if now - start >= seconds:
                break
            due = int((now - start) / period) + 1
            while sent < due:
                publisher.publish(msg)
                sent += 1
            time.sleep(min(period, 0.001))
        elapsed = time.monotonic() - start
        time.sleep(1.0)  # let reliable deliveries complete
    finally:
        recorder.send_signal(signal.SIGINT)
        try:
            recorder.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            recorder.kill()
            recorder.communicate()
        node.destroy_publisher(publisher)
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    reader = open_bag(output)
    recorded = reader.topics[f'/{topic}'].message_count if f'/{topic}' in reader.topics else 0
    return {
        'topic': topic, 'payload_bytes': size, 'target_hz': rate_hz,
        'sent': sent, 'recorded': recorded, 'dropped': sent - recorded,
        'achieved_msgs_per_s': round(sent / elapsed, 1),
        'achieved_MB_per_s': round(sent * size / elapsed / 1e6, 3),
        'bag_bytes': sum(f.stat().st_size for f in reader.files),
        'children_cpu_s_cumulative': round(usage.ru_utime + usage.ru_stime, 2),
    }


def main(argv=None) -> int:
    """Run the benchmark and write bench/results/bag_bench.{json,md}."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=3.0)
    parser.add_argument('--out', default=str(Path(__file__).parent / 'results'))
    parser.add_argument('--domain', type=int, default=int(os.environ.get('ROS_DOMAIN_ID', 53)))
    args = parser.parse_args(argv)
    load_before = os.getloadavg()[0]
    apply_ros_environment(args.domain)
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    rclpy.init()
    node = rclpy.create_node('bag_bench_publisher')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    results = []
    try:
        with tempfile.TemporaryDirectory() as workdir:
            index = 0
            for topic, msg_type, msg in _payloads():
                for rate in RATES_HZ:
                    row = _run_one(node, executor, topic, msg_type, msg, rate, args.seconds,
                                   workdir, index)
                    index += 1
                    results.append(row)
                    print(json.dumps(row), flush=True)
                    if row['dropped'] > 0 or row['achieved_msgs_per_s'] < 0.9 * rate:
                        break  # past what the recorder (or this publisher) sustains
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    best = {}
    for row in results:
        if row['dropped'] == 0:
            if row['achieved_msgs_per_s'] > best.get(row['topic'], {}).get(
                    'achieved_msgs_per_s', 0):
                best[row['topic']] = row
    report = {'machine': platform.platform(), 'cpus': os.cpu_count(),
              'load_average_1min_before': round(load_before, 2),
              'seconds_per_run': args.seconds, 'runs': results,
              'sustained_without_drops': best}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'bag_bench.json').write_text(json.dumps(report, indent=2) + '\n')
    lines = ['# bag_recorder throughput', '',
             f'{platform.platform()}, {os.cpu_count()} CPUs (1-min load average '
             f'{load_before:.1f} before the run: other jobs share the cores), '
             f'{args.seconds} s per run, publisher in the benchmark process (Python), '
             'reliable keep-last 1000; recorder subscriptions reliable keep-all.', '',
             '| payload | bytes | target Hz | sent | recorded | dropped | msg/s | MB/s |',
             '|---|---|---|---|---|---|---|---|']
    for row in results:
        lines.append(f"| {row['topic']} | {row['payload_bytes']} | {row['target_hz']} | "
                     f"{row['sent']} | {row['recorded']} | {row['dropped']} | "
                     f"{row['achieved_msgs_per_s']} | {row['achieved_MB_per_s']} |")
    lines += ['', 'Sustained without drops (highest achieved rate with zero drops):', '']
    for topic, row in best.items():
        lines.append(f"- {topic}: {row['achieved_msgs_per_s']} msg/s, "
                     f"{row['achieved_MB_per_s']} MB/s")
    (out / 'bag_bench.md').write_text('\n'.join(lines) + '\n')
    print('\n'.join(lines))
    return 0


if __name__ == '__main__':
    sys.exit(main())
