"""CPU cost of one body_estimator update, before and after, on recorded closed-loop inputs.

The inputs (t, θa, θb, ω per sample) are recorded from ``proposed`` episodes of the in-process
``core`` engine (the node pipeline; calibrated profile, seed 0, slope and step). Each variant
replays them through what the node runs per sample — ``ConfigurationEstimator.update``, the
singularity check ``Kinematics.inverse`` and ``ConfigurationOdometry.update`` — and reports
CPU µs per update (``time.process_time``, the best of ``--repeats`` alternating rounds; the
machine is shared, so CPU time and the minimum, not wall time). ``before`` is the estimator
module of the git revision ``--before`` (read with ``git show``), ``after`` the working tree;
both use the working tree's kinematics. ``after_old_settings`` is the working tree with the
accuracy changes switched off (``OLD_SETTINGS``): the cost work alone, whose largest |Δq|
against ``before`` shows that it left the estimate unchanged; ``previous`` has today's
defaults but the rear-link anchor of the front axle's record (``PREVIOUS_SETTINGS``), i.e.
the estimator of 2026-12-16; ``after`` has today's defaults (position averaging, corner
rule, rear-link anchor: a different estimate, and a little more work).
``--node`` also times the body_estimator node's three input callbacks per sample
(publishers stubbed; needs rclpy).

    .venv/bin/python bench/estimator_cost.py [--before REV] [--repeats N] [--node]
    # writes bench/results/estimator_cost.json
"""
from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
import platform
import subprocess
import sys
import time
import types

import numpy as np

from chugo_vehicle.core import estimator as estimator_module
from chugo_vehicle.core.estimator import ConfigurationEstimator
from chugo_vehicle.core.odometry import ConfigurationOdometry
from chugo_vehicle.core.params import estimator_settings, estimator_specs
from chugo_vehicle.core.vehicle import load_vehicle
from chugo_vehicle.eval.episode import EpisodeSpec, run_episode
from chugo_vehicle.eval.pipeline import read_controller_yaml
from chugo_vehicle.paths import config_path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / 'bench' / 'results' / 'estimator_cost.json'
#: main before the estimator's split and cost work.
BEFORE_REV = 'e2a5467'
#: EstimatorSettings that switch the accuracy changes after BEFORE_REV off.
OLD_SETTINGS = {'front_average': 1, 'corner_rad': 0.0, 'front_live': False,
                'front_alpha_average': 0, 'rear_anchor': 0.0}
#: ... and the one that switches off only the rear-link anchor (2026-12-19): "previous".
PREVIOUS_SETTINGS = {'rear_anchor': 0.0}


def record(scenario: str, seed: int = 0) -> list:
    """Return the estimator inputs of one core-engine ``proposed`` episode."""
    log = []
    original = ConfigurationEstimator.update

    def update(self, t, theta_a, theta_b, omega):
        log.append((t, theta_a, theta_b, np.array(omega, dtype=float)))
        return original(self, t, theta_a, theta_b, omega)
    ConfigurationEstimator.update = update
    try:
        run_episode(EpisodeSpec(scenario, 'proposed', 'calibrated', seed), engine='core')
    finally:
        ConfigurationEstimator.update = original
    return log


def load_before(rev: str):
    """Return (estimator class, odometry class) of the estimator module at git ``rev``."""
    text = subprocess.run(['git', 'show', f'{rev}:chugo_vehicle/core/estimator.py'],
                          cwd=ROOT, check=True, capture_output=True, text=True).stdout
    module = types.ModuleType('estimator_before')
    sys.modules[module.__name__] = module          # dataclasses look their module up
    exec(compile(text, f'{rev}:core/estimator.py', 'exec'), module.__dict__)  # noqa: S102
    odometry = getattr(module, 'ConfigurationOdometry', ConfigurationOdometry)
    return module.ConfigurationEstimator, odometry


def replay(estimator_cls, odometry_cls, vehicle, settings, runs) -> tuple[float, list]:
    """Return (CPU s, q per sample) of every run replayed through fresh objects."""
    estimates = []
    start = time.process_time()
    for inputs in runs:
        estimator = estimator_cls(vehicle, settings)
        odometry = odometry_cls(vehicle)
        kinematics = odometry.kinematics
        for t, theta_a, theta_b, omega in inputs:
            q = estimator.update(t, theta_a, theta_b, omega).q
            kinematics.inverse(q)
            odometry.update(t, omega, q)
            estimates.append(q.as_array())
    return time.process_time() - start, estimates


def node_cost(runs, repeats: int) -> float:
    """Return the body_estimator node's CPU µs per sample (three callbacks, stubbed output)."""
    import rclpy
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import Vector3Stamped
    from sensor_msgs.msg import JointState

    from chugo_vehicle.nodes.body_estimator import BodyEstimator

    rclpy.init(args=['--ros-args', '--params-file', str(config_path('controller.yaml')),
                     '--log-level', 'error'])
    try:
        node = BodyEstimator()

        class Stub:
            def publish(self, msg):
                pass
        node._config_pub = node._odom_pub = Stub()
        samples = []
        for inputs in runs:
            for t, theta_a, theta_b, omega in inputs:
                stamp = Time(sec=int(t), nanosec=int(round((t - int(t)) * 1e9)))
                joints = JointState(name=['joint_1', 'joint_2'], position=[theta_a, 0.0],
                                    velocity=[0.0, 0.0])
                joints.header.stamp = stamp
                tilt = Vector3Stamped()
                tilt.header.stamp = stamp
                tilt.vector.y = -theta_b
                wheels = JointState(name=list(node.wheel_names), position=[0.0] * len(omega),
                                    velocity=[float(w) for w in omega])
                wheels.header.stamp = stamp
                samples.append((joints, tilt, wheels))
            samples.append(None)          # an episode boundary
        best = float('inf')
        for _ in range(repeats):
            node.reset_episode()
            start = time.thread_time()
            for sample in samples:
                if sample is None:
                    node.reset_episode()
                    continue
                node._on_joints(sample[0])
                node._on_tilt(sample[1])
                node._on_wheels(sample[2])
            best = min(best, time.thread_time() - start)
        node.destroy_node()
    finally:
        rclpy.shutdown()
    return best / sum(len(r) for r in runs) * 1e6


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--before', default=BEFORE_REV, help='git revision of "before"')
    parser.add_argument('--repeats', type=int, default=5)
    parser.add_argument('--node', action='store_true', help='also time the node callbacks')
    args = parser.parse_args(argv)
    vehicle = load_vehicle(config_path('vehicle.yaml'))
    document = read_controller_yaml()
    params = document['body_estimator']['ros__parameters']
    values = {spec.name: params.get(spec.name, spec.default) for spec in estimator_specs()}
    settings = estimator_settings(values).estimator
    runs = [record('slope'), record('step')]
    updates = sum(len(r) for r in runs)
    try:
        before = load_before(args.before)
    except (OSError, subprocess.CalledProcessError) as exc:
        print(f'estimator_cost: cannot read revision {args.before}: {exc}', file=sys.stderr)
        return 1
    after = (estimator_module.ConfigurationEstimator, ConfigurationOdometry)
    old_settings = dataclasses.replace(settings, **OLD_SETTINGS)
    previous = dataclasses.replace(settings, **PREVIOUS_SETTINGS)
    variants = (('before', before, old_settings), ('after_old_settings', after, old_settings),
                ('previous', after, previous), ('after', after, settings))
    cpu = {name: float('inf') for name, _, _ in variants}
    outputs = {}
    for _ in range(args.repeats):
        for name, (est_cls, odo_cls), used in variants:
            seconds, outputs[name] = replay(est_cls, odo_cls, vehicle, used, runs)
            cpu[name] = min(cpu[name], seconds)
    reference = np.array(outputs['before'])
    diff = {name: float(np.max(np.abs(np.array(outputs[name]) - reference)))
            for name in ('after_old_settings', 'previous', 'after')}
    result = {'machine': f'{platform.machine()} {platform.processor() or platform.node()}',
              'before_rev': args.before, 'updates': updates, 'repeats': args.repeats,
              'us_per_update': {k: round(v / updates * 1e6, 1) for k, v in cpu.items()},
              'max_abs_q_difference_from_before': diff}
    us = result['us_per_update']
    print(f'estimator + singularity check + odometry, CPU µs per update: before '
          f'{us["before"]}, after with the old settings {us["after_old_settings"]} '
          f'(max |Δq| {diff["after_old_settings"]:.3g}), previous {us["previous"]}, '
          f'after {us["after"]} '
          f'({updates} updates, best of {args.repeats})')
    if args.node:
        result['node_us_per_sample_after'] = round(node_cost(runs, args.repeats), 1)
        print(f'body_estimator callbacks, CPU µs per sample: '
              f'{result["node_us_per_sample_after"]}')
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=1) + '\n', encoding='utf-8')
    print(f'wrote {OUT}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
