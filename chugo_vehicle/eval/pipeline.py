"""The ``core`` engine: the lockstep node graph's closed loop in one process (ROS-free).

One sample at stamp t goes through the same classes, in the same order and with the same
timing rules as in ``chugo run`` (lockstep):

1. ``vehicle_sim``: :meth:`VehicleSimulator.sample` → wheel states, analog volts, truth;
2. the driver of ``chugo run`` (its ``sim/odom`` callback): on the samples that cross a
   multiple of 50 ms it stamps a command with t, the heading hold clamped to ±1 rad/s;
3. ``sensor_bridge``: :class:`ChannelCalibration` and :class:`AngleFilter` per channel;
4. ``body_estimator``: :class:`ConfigurationEstimator`, the singularity check and
   :class:`ConfigurationOdometry` (an exception in any drops the sample, as in the node);
5. ``reference_generator``: the stamped command in effect at t (stamped before t; the
   first sample also takes one stamped at t; unstamped ones at once), its timeout,
   :func:`limit_twist`, then K(q)·Ẋ from the estimate (``proposed``, ``traction``), FLAT
   (``fixed``) or the simulator's truth (``oracle``);
6. ``traction_controller``: the reference stamped strictly before t (in lockstep: the one
   computed from sample t−1), its timeout, dt from the previous answer, :class:`WheelPid`
   with the common saturation c; in ``traction`` (``allocation: load``) the raw torques
   redistributed inside μ̂·N̂ from the configuration stamped strictly before t, then c;
7. ``vehicle_sim``: :meth:`apply_torques`, :meth:`step` → sample t + period.

Every stage checks its inputs as its node does and drops what the node drops; the graph then
answers with the newest older reference after ``reference_wait_s`` of wall time, which is
what stage 6 does at once. Settings come from ``config/controller.yaml`` with the overrides
``chugo run`` gives each node (:func:`node_overrides`); the simulator from the same
parameters ``chugo run`` gives ``vehicle_sim`` (its parser and ``_sim_args``). The recorded
streams are the messages the graph's bag would hold (as float64, which CDR keeps exactly),
turned into a :class:`RecordedRun` by the bag reader's own :func:`run_from_topics`.
"""
from __future__ import annotations

import argparse
import contextlib
from dataclasses import dataclass, field
import io
from pathlib import Path
import time
from types import SimpleNamespace

import numpy as np
import yaml

from chugo_vehicle import yamlio
from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.kinematics import BodyConfiguration
from chugo_vehicle.core.params import (bridge_settings, bridge_specs,
                                       controller_settings, controller_specs,
                                       estimator_settings, estimator_specs,
                                       reference_settings, reference_specs, run_overrides)
from chugo_vehicle.core.vehicle import load_vehicle, VehicleDescription
from chugo_vehicle.eval.stages import (BridgeStage, ControllerStage, Driver, EstimatorStage,
                                       ReferenceStage, stamp_s)
from chugo_vehicle.paths import config_path

#: The controller modes whose node logic the stages (:mod:`.stages`) mirror. A mode that
#: changes what a node does (e.g. a torque allocation in the traction_controller) is added here, in
#: :func:`node_overrides` and in the stage it changes, and to test/test_episode_engines.py;
#: until then the core engine refuses it rather than run something else.
CONTROLLERS = ('proposed', 'fixed', 'oracle', 'traction')
#: Node sections of config/controller.yaml, in the order of the chain.
NODES = ('sensor_bridge', 'body_estimator', 'reference_generator', 'traction_controller')


def node_overrides(node: str, controller: str, traction_mu: float | None = None) -> dict:
    """Return the parameter overrides ``chugo run`` (lockstep, its own driver) gives ``node``.

    This is the one place a controller name reaches the pipeline's nodes
    (:func:`chugo_vehicle.core.params.run_overrides`, which ``chugo run`` uses too).
    """
    return run_overrides(node, controller, traction_mu=traction_mu)


def _flatten(section: dict, prefix: str = '') -> dict:
    out = {}
    for key, value in (section or {}).items():
        if isinstance(value, dict):
            out.update(_flatten(value, f'{prefix}{key}.'))
        else:
            out[f'{prefix}{key}'] = value
    return out


def read_controller_yaml(path: str | Path | None = None) -> dict:
    """Return config/controller.yaml (or ``path``) as a dict."""
    path = Path(path) if path is not None else config_path('controller.yaml')
    try:
        document = yamlio.safe_load(path.read_text(encoding='utf-8')) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ChugoError(f'cannot read {path}: {exc}') from None
    if not isinstance(document, dict):
        raise ChugoError(f'{path}: expected one section per node')
    return document


def node_parameters(node: str, specs, overrides: dict | None = None,
                    document: dict | None = None) -> dict:
    """Return a node's parameter values: declared defaults < controller.yaml < overrides."""
    document = read_controller_yaml() if document is None else document
    section = (document.get(node) or {}).get('ros__parameters') or {}
    if not isinstance(section, dict):
        raise ChugoError(f'controller.yaml: {node}.ros__parameters must be a mapping')
    values = {s.name: s.default for s in specs}
    values.update(_flatten(section))
    values.update(overrides or {})
    return values


@dataclass(frozen=True)
class PipelineSettings:
    """The four nodes' validated settings."""

    bridge: object
    estimator: object
    reference: object
    controller: object

    @classmethod
    def load(cls, vehicle: VehicleDescription, controller: str,
             path: str | Path | None = None,
             traction_mu: float | None = None) -> 'PipelineSettings':
        """Read config/controller.yaml (or ``path``) with ``chugo run``'s overrides."""
        limit = vehicle.motor.torque_limit_nm
        document = read_controller_yaml(path)

        def values(node, specs):
            return node_parameters(node, specs, node_overrides(node, controller, traction_mu),
                                   document)

        return cls(
            bridge=bridge_settings(values('sensor_bridge', bridge_specs())),
            estimator=estimator_settings(values('body_estimator', estimator_specs())),
            reference=reference_settings(values('reference_generator', reference_specs())),
            controller=controller_settings(
                values('traction_controller', controller_specs(limit)), limit))


@dataclass
class PipelineRun:
    """What one in-process run gave: the final status, the streams, the counters."""

    outcome: str
    reason: str
    t_end_s: float
    steps: int
    topics: dict                               # {topic: [(stamp_ns, message), ...]}
    counters: dict = field(default_factory=dict)


def _js(names, **fields):
    return SimpleNamespace(name=names, **{k: list(map(float, v)) for k, v in fields.items()})


def run_args(argv: list[str]) -> argparse.Namespace:
    """Parse ``chugo run`` arguments with its own parser and checks (no process started)."""
    from chugo_vehicle.cli import run as run_cli
    parser = argparse.ArgumentParser(prog='chugo')
    run_cli.add_parser(parser.add_subparsers(dest='command'))
    errors = io.StringIO()
    try:
        with contextlib.redirect_stderr(errors):
            args = parser.parse_args(['run', *argv])
    except SystemExit:
        lines = errors.getvalue().strip().splitlines() or ['invalid arguments']
        raise ChugoError(f'chugo run {" ".join(argv)}: {lines[-1]}') from None
    run_cli._validate(args, run_cli._scenarios())
    return args


def build_simulator(args: argparse.Namespace):
    """Return the simulator ``chugo run`` would start for ``args`` (same node parameters)."""
    from chugo_vehicle.graph.commands import sim_argv
    from chugo_vehicle.sim import node_params as vehicle_sim   # ROS-free
    raw = dict(vehicle_sim.DEFAULTS)
    argv = sim_argv(args)
    for flag, item in zip(argv[1::2], argv[2::2]):
        if flag != '-p' or ':=' not in item:
            continue
        name, text = item.split(':=', 1)
        if name not in raw:
            raise ChugoError(f'vehicle_sim has no parameter {name!r}')
        raw[name] = yamlio.safe_load(text)
    return vehicle_sim.build_simulator(vehicle_sim.validate(raw))


def run_pipeline(argv: list[str], *, controller_yaml: str | Path | None = None,
                 max_steps: int | None = None, timeout_s: float | None = None) -> PipelineRun:
    """Run ``chugo run ARGV`` (lockstep) in this process; return the streams it records.

    :param max_steps: stop (outcome ``running``) after this many control periods.
    :param timeout_s: wall-time limit [s]; beyond it :class:`ChugoError` is raised.
    """
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    from chugo_vehicle.cli.run import _scenarios
    from chugo_vehicle.graph.commands import traction_mu
    from chugo_vehicle.graph.driver import CMD_VEL_SIM_PERIOD_NS
    args = run_args(argv)
    if args.realtime or args.no_cmd_vel or getattr(args, 'interface', 'native') != 'native' \
            or getattr(args, 'video', None):
        raise ChugoError('the core engine runs lockstep with its own driver and the native '
                         'interface only (no --video)')
    if args.controller not in CONTROLLERS:
        raise ChugoError(f'the core engine does not model controller {args.controller!r} '
                         f'(it models {", ".join(CONTROLLERS)}): use the graph engine')
    vehicle = load_vehicle(config_path('vehicle.yaml'))     # what the nodes load
    settings = PipelineSettings.load(vehicle, args.controller, controller_yaml,
                                     traction_mu(args))
    names = list(vehicle.wheel_names)
    bridge = BridgeStage(settings.bridge)
    estimator = EstimatorStage(vehicle, settings.estimator)
    reference = ReferenceStage(vehicle, settings.reference)
    controller = ControllerStage(vehicle, settings.controller)
    driver = Driver(_scenarios()[args.scenario], args.heading_gain, CMD_VEL_SIM_PERIOD_NS)
    topics = {k: [] for k in ('wheel_states', 'wheel_references', 'wheel_effort_commands',
                              'sim/wheel_ground_truth', 'sim/odom', 'body_configuration',
                              'sim/body_configuration')}
    cfg_names = list(BodyConfiguration.NAMES)
    # Before sample 0 the driver sends its twist unstamped (received at node time 0).
    reference.command(0.0, 0.0, driver.linear, driver.angular)
    sim = build_simulator(args)
    try:
        sample = sim.sample()
        while True:
            ns = sample.stamp_ns
            t = stamp_s(ns)
            truth = sample.truth
            omega = np.asarray(sample.wheel_velocity_radps, dtype=float)
            topics['wheel_states'].append((ns, _js(
                names, position=sample.wheel_position_rad, velocity=omega,
                effort=sample.wheel_effort_nm)))
            topics['sim/wheel_ground_truth'].append((ns, _js(
                names, position=truth.contact_angle_rad, velocity=truth.axle_speed_mps,
                effort=truth.normal_force_n)))
            position = truth.base_position_m
            topics['sim/odom'].append((ns, SimpleNamespace(pose=SimpleNamespace(
                pose=SimpleNamespace(position=SimpleNamespace(
                    x=float(position[0]), y=float(position[1]), z=float(position[2])))))))
            true_q = truth.configuration.as_array()
            topics['sim/body_configuration'].append((ns, _js(cfg_names, position=true_q)))
            sends = driver.on_odom(ns, [float(v) for v in truth.base_orientation_xyzw])
            values = estimator.update(t, bridge.update(t, [float(v) for v in sample.analog_v]),
                                      omega)
            if values is not None:
                topics['body_configuration'].append((ns, _js(cfg_names, position=values)))
            omega_ref = reference.update(t, true_q if reference.oracle else values, t)
            if omega_ref is not None:
                topics['wheel_references'].append((ns, _js(names, velocity=omega_ref)))
            torque = controller.answer(t, omega)
            controller.configuration(t, values)
            controller.reference(t, omega_ref)
            if torque is not None:
                topics['wheel_effort_commands'].append((ns, _js(names, effort=torque)))
            if sends:
                reference.command(t, t, driver.linear, driver.angular)
            status = sim.status
            if status.ended or (max_steps is not None and sample.step >= max_steps):
                break
            if deadline is not None and time.monotonic() > deadline:
                raise ChugoError(f'no end after {timeout_s:.0f} s wall (t = {t:.2f} s sim)')
            if torque is not None:           # a dropped sample: the simulator holds
                sim.apply_torques(torque)
            sample = sim.step()
    finally:
        sim.close()
    text = status.text if status.ended else 'running'
    head, _, reason = text.partition(':')
    counters = {'bridge_dropped': bridge.dropped, 'estimator_dropped': estimator.dropped,
                'reference_dropped': reference.dropped,
                'cmd_vel_timeouts': reference.timeouts,
                'reference_timeouts': controller.reference_timeouts,
                'saturated_cycles': controller.saturated_cycles, **controller.fallbacks}
    return PipelineRun(outcome=head.strip(), reason=reason.strip(),
                       t_end_s=float(f'{sample.t_s:.3f}'), steps=sample.step, topics=topics,
                       counters=counters)


def alpha_error_summary(configuration: np.ndarray, truth: np.ndarray) -> dict | None:
    """Return mean / p95 / max |α̂ − α| per group [deg], as ``chugo run`` summarises it."""
    err = np.abs(configuration[:, 2:5] - truth[:, 2:5])
    err = err[np.isfinite(err).all(axis=1)]
    if err.size == 0:
        return None
    err = np.degrees(err)
    return {'samples': int(err.shape[0]),
            **{f'{stat}_deg': dict(zip(('rear', 'middle', 'front'),
                                       (round(float(v), 2) for v in values)))
               for stat, values in (('mean', err.mean(axis=0)),
                                    ('p95', np.percentile(err, 95, axis=0)),
                                    ('max', err.max(axis=0)))}}
