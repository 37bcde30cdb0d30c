"""control_stack: the four control nodes in one process, spun by one executor.

``sensor_bridge``, ``body_estimator``, ``reference_generator`` and ``traction_controller``
(same node names, topics, services and parameters as the four executables) built in one
process and spun by one ``EventsExecutor`` (``CHUGO_EXECUTOR`` as for the separate nodes),
like an rclcpp component container. What it saves against four processes: three Python
interpreters and their imports, three DDS participants (discovery, and the simulator's
shared-memory deliveries: one per participant and topic), three executors waking per
sample. The callbacks of the four then take turns on one thread, so the chain does not use
a second core; the lockstep contract (every answer matched by stamp) is unchanged.

Command line: one ``--ros-args`` for all four; ``-p NODE:NAME:=VALUE`` sets a parameter of
one node (rcl's node-targeted override), ``-p NAME:=VALUE`` of every node that declares it,
e.g. ``control_stack --ros-args --params-file config/controller.yaml -p use_sim_time:=true
-p traction_controller:reference_wait_s:=0.02``.
"""
from __future__ import annotations

from chugo_vehicle.nodes._main import run_nodes

#: The nodes, in the order they are built (the order of the chain).
NODES = ('sensor_bridge', 'body_estimator', 'reference_generator', 'traction_controller')


def factories() -> list:
    """Return the four node classes (imported here: rclpy's message modules load once)."""
    from chugo_vehicle.nodes.body_estimator import BodyEstimator
    from chugo_vehicle.nodes.reference_generator import ReferenceGenerator
    from chugo_vehicle.nodes.sensor_bridge import SensorBridge
    from chugo_vehicle.nodes.traction_controller import TractionController
    return [SensorBridge, BodyEstimator, ReferenceGenerator, TractionController]


def stack_args(per_node: dict) -> list[str]:
    """Return ``-p`` items for the stack from per-node overrides (name → ['k:=v', ...]).

    What a supervisor that starts the four nodes with their own ``-p k:=v`` passes to one
    ``control_stack`` instead: ``['-p', 'node:k:=v', ...]``.
    """
    argv = []
    for node, items in per_node.items():
        if node not in NODES:
            raise ValueError(f'control_stack has no node {node!r}')
        for item in items:
            argv += ['-p', f'{node}:{item}']
    return argv


def main(args=None) -> int:
    """Run the four control nodes in this process."""
    return run_nodes(factories(), args=args)


if __name__ == '__main__':
    raise SystemExit(main())
