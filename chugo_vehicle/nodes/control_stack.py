"""control_stack: the four control nodes in one process, spun by one executor.

``sensor_bridge``, ``body_estimator``, ``reference_generator`` and ``traction_controller``
(same node names, topics, services and parameters as the four executables) built in one
process and spun by one ``EventsExecutor`` (``CHUGO_EXECUTOR`` as for the separate nodes),
like an rclcpp component container. What it saves against four processes: three Python
interpreters and their imports, three DDS participants (discovery, and the simulator's
shared-memory deliveries: one per participant and topic), three executors waking per
sample. The callbacks of the four then take turns on one thread, so the chain does not use
a second core; the lockstep contract (every answer matched by stamp) is unchanged.

In-process delivery (``CHUGO_IN_PROCESS``, default ``1``; ``0`` keeps every topic on DDS):
what one of the four publishes to another is handed over by a direct call and written to
DDS only while a reader outside the process is matched, and a topic several of them read
from outside (``/clock``, ``wheel_states``) is taken once (:mod:`chugo_vehicle.nodes._intra`).
Same messages per topic, same recorded streams.

Command line: one ``--ros-args`` for all four; ``-p NODE:NAME:=VALUE`` sets a parameter of
one node (rcl's node-targeted override), ``-p NAME:=VALUE`` of every node that declares it,
e.g. ``control_stack --ros-args --params-file config/controller.yaml -p use_sim_time:=true
-p traction_controller:reference_wait_s:=0.02``.
"""
from __future__ import annotations

import os
import sys

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.nodes._main import run_nodes

#: Environment switch of the in-process delivery: 1 (default) on, 0 off.
IN_PROCESS_ENV = 'CHUGO_IN_PROCESS'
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


def in_process() -> bool:
    """Return whether ``CHUGO_IN_PROCESS`` asks for in-process delivery (ChugoError if bad)."""
    text = os.environ.get(IN_PROCESS_ENV, '1').strip() or '1'
    if text not in ('0', '1'):
        raise ChugoError(f'{IN_PROCESS_ENV} must be 0 or 1, got {text!r}')
    return text == '1'


def main(args=None) -> int:
    """Run the four control nodes in this process."""
    try:
        connect = in_process()
    except ChugoError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 1
    from chugo_vehicle.nodes._intra import connect_in_process
    return run_nodes(factories(), args=args, connect=connect_in_process if connect else None)


if __name__ == '__main__':
    raise SystemExit(main())
