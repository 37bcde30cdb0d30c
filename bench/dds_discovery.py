"""How long a new process waits to be matched on loopback DDS, with and without our profile.

One subscriber process runs; then, one after another, ``--trials`` short-lived publisher
processes each create a node and a publisher on its topic and time how long it takes until
``get_subscription_count()`` sees the subscriber (the wait every graph process has at
start-up). Two arms, one after the other, each with a listener of its own and every trial
in a fresh process:

- ``project``: ``FASTRTPS_DEFAULT_PROFILES_FILE`` = ``config/fastdds_discovery.xml`` (what
  :func:`chugo_vehicle.ros_env.ros_environment` sets);
- ``fast_dds_defaults``: the same file with Fast DDS's default announcement period, 3 s.

Both with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a ROS domain of their own.
Results: ``bench/results/dds_discovery.json``. Run:
``.venv/bin/python bench/dds_discovery.py [--trials 10]``.
"""
import argparse
import json
import os
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import time

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from chugo_vehicle.ros_env import (DDS_PROFILES_ENV, release_domain_id,  # noqa: E402
                                   reserve_domain_id, ros_environment)

SUBSCRIBER = """
import sys, time, rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node('discovery_listener')
node.create_subscription(String, 'discovery_probe', lambda msg: None, 10)
print('up', flush=True)
end = time.monotonic() + float(sys.argv[1])
while time.monotonic() < end and rclpy.ok():
    rclpy.spin_once(node, timeout_sec=0.05)
"""

PUBLISHER = """
import time, rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node('discovery_talker')
pub = node.create_publisher(String, 'discovery_probe', 10)
start = time.monotonic()
while pub.get_subscription_count() < 1 and time.monotonic() - start < 10.0:
    time.sleep(0.005)
print(f'{time.monotonic() - start:.4f}')
"""


def main() -> int:
    """Measure both arms and write the results file."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--trials', type=int, default=10, help='publisher processes per arm')
    parser.add_argument('--output', type=Path,
                        default=REPO / 'bench' / 'results' / 'dds_discovery.json')
    args = parser.parse_args()
    domain = reserve_domain_id()
    results = {'project': [], 'fast_dds_defaults': []}
    with tempfile.TemporaryDirectory(prefix='dds_discovery_') as tmp:
        project_env = ros_environment(domain, {k: v for k, v in os.environ.items()
                                               if 'PROFILES_FILE' not in k})
        ours = Path(project_env[DDS_PROFILES_ENV])
        default = Path(tmp) / 'default_period.xml'
        default.write_text(ours.read_text().replace('<sec>0</sec>', '<sec>3</sec>')
                           .replace('<nanosec>250000000</nanosec>', '<nanosec>0</nanosec>'))
        envs = {'project': project_env,
                'fast_dds_defaults': {**project_env, DDS_PROFILES_ENV: str(default)}}
        for arm in envs:
            listener = subprocess.Popen(
                [sys.executable, '-c', SUBSCRIBER, str(30 + 12 * args.trials)],
                env=envs[arm], stdout=subprocess.PIPE, text=True)
            try:
                listener.stdout.readline()
                time.sleep(1.0)      # the listener is discovered and idle, as a running graph
                for _ in range(args.trials):
                    out = subprocess.run([sys.executable, '-c', PUBLISHER], env=envs[arm],
                                         capture_output=True, text=True, timeout=60)
                    results[arm].append(float(out.stdout.strip().splitlines()[-1]))
            finally:
                listener.terminate()
                listener.wait(timeout=10)
    release_domain_id(domain)
    doc = {'command': f'.venv/bin/python bench/dds_discovery.py --trials {args.trials}',
           'what': 'wall seconds from a new publisher to its first matched subscriber '
                   '(one running listener process, LOCALHOST discovery)',
           'load_average': round(os.getloadavg()[0], 2)}
    for arm, values in results.items():
        doc[arm] = {'match_s': values, 'median_s': round(statistics.median(values), 3),
                    'max_s': round(max(values), 3),
                    'over_1_s': sum(v > 1.0 for v in values)}
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(doc, indent=2) + '\n')
    print(json.dumps(doc, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
