"""The command lines of one graph's nodes for the arguments of a ``chugo run`` (no ROS).

``args`` is the namespace of ``chugo run`` (:mod:`chugo_vehicle.cli.run`) or of one of its
episodes. The core engine builds its simulator from :func:`sim_argv` too
(:mod:`chugo_vehicle.eval.pipeline`), so both engines start the same one.
"""
from __future__ import annotations

from pathlib import Path

from chugo_vehicle.core.params import LOCKSTEP_TIMEOUT_S, run_overrides
from chugo_vehicle.graph.driver import CMD_VEL_SIM_PERIOD_NS
from chugo_vehicle.paths import config_path

#: The effort-array topic of the ros2_control interface.
ROS2_CONTROL_COMMANDS = 'effort_controller/commands'


def default_profile() -> str:
    """Return the profile vehicle_sim runs without a ``profile`` parameter."""
    from chugo_vehicle.sim.node_params import DEFAULTS
    return DEFAULTS['profile']


def param_text(value) -> str:
    """Return a parameter value as a ``--ros-args -p`` text (YAML: true, 0.5, name)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    return repr(value) if isinstance(value, float) else str(value)


def traction_mu(args) -> float | None:
    """Return the traction mode's μ̂: ``--traction-mu``, else the simulated floor's μs.

    The operator of a real robot sets it for the floor; in simulation the floor is the
    profile (with ``--mu-static``), without the seed's perturbation. ``None`` for the
    other modes (controller.yaml's value stands).
    """
    if args.controller != 'traction':
        return None
    if args.traction_mu is not None:
        return args.traction_mu
    from chugo_vehicle.sim.config import load_sim_config
    return load_sim_config(profile=args.profile or default_profile(),
                           mu_static=args.mu_static,
                           mu_kinetic=args.mu_kinetic).wheel_mu_static


def node_argv(params_file: Path, *overrides: str) -> list[str]:
    """Return ``--ros-args --params-file FILE -p OVERRIDE ...``."""
    argv = ['--ros-args', '--params-file', str(params_file)]
    for item in overrides:
        argv += ['-p', item]
    return argv


def control_argv(args, name: str) -> list[str]:
    """Return the command line of the control node ``name`` for ``args``."""
    overrides = ['use_sim_time:=true'] + [
        f'{key}:={param_text(value)}' for key, value in run_overrides(
            name, args.controller, stamped_cmd_vel=not args.no_cmd_vel,
            realtime=args.realtime, traction_mu=traction_mu(args)).items()]
    if args.interface == 'ros2_control' and name == 'sensor_bridge':
        overrides.append('interface:=ros2_control')
    if args.interface == 'ros2_control' and name == 'traction_controller':
        overrides.append(f'effort_array_topic:={ROS2_CONTROL_COMMANDS}')
    return node_argv(config_path('controller.yaml'), *overrides)


def stack_argv(args) -> list[str]:
    """Return the command line of one ``control_stack`` process running the control nodes.

    The same parameter file and the same per-node overrides as :func:`control_argv`, each
    override addressed to its node (``-p NODE:key:=value``).
    """
    from chugo_vehicle.nodes.control_stack import NODES, stack_args
    per_node = {}
    for name in NODES:
        argv = control_argv(args, name)
        per_node[name] = [item for flag, item in zip(argv, argv[1:]) if flag == '-p']
    return node_argv(config_path('controller.yaml')) + stack_args(per_node)


def sim_argv(args, live: bool = False) -> list[str]:
    """Return vehicle_sim's command line for ``args`` (``live``: the first of many episodes)."""
    overrides = [f'scenario:={args.scenario}', f'seed:={args.seed}',
                 f'mode:={"realtime" if args.realtime else "lockstep"}',
                 f'exit_on_end:={"false" if live else "true"}']
    if not args.realtime:   # a lost sample's repair must not count as a missed cycle
        overrides.append(f'lockstep_timeout_s:={LOCKSTEP_TIMEOUT_S!r}')
        if args.interface != 'ros2_control':
            # the control nodes never answer sample 0 (stamp 0 reads as unstamped, their
            # stamp policy rejects it): waiting for that answer cost every episode 50 ms
            overrides.append('first_sample_wait_s:=0.0')
    if args.profile:
        overrides.append(f'profile:={args.profile}')
    if args.height is not None:
        key = 'slope_height_m' if args.scenario == 'slope' else 'step_height_m'
        overrides.append(f'{key}:={args.height!r}')
    if args.angle is not None:
        overrides.append(f'slope_angle_deg:={args.angle!r}')
    if args.mu_static is not None:
        overrides.append(f'wheel_mu_static:={args.mu_static!r}')
    if args.mu_kinetic is not None:
        overrides.append(f'wheel_mu_kinetic:={args.mu_kinetic!r}')
    if args.interface == 'ros2_control':
        overrides += ['interface:=ros2_control', f'command_topic:={ROS2_CONTROL_COMMANDS}']
    if not args.no_cmd_vel:  # lockstep waits for our driver's stamped commands too
        overrides.append(f'lockstep_cmd_period_s:={CMD_VEL_SIM_PERIOD_NS / 1e9!r}')
    # config/sim.yaml also holds the non-ROS `simulator:` section rcl cannot parse; the node
    # reads that file itself, so only overrides go on its command line.
    argv = ['--ros-args']
    for item in overrides:
        argv += ['-p', item]
    return argv
