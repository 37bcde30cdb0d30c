"""The Jazzy main every node executable shares.

Executor of the four control nodes: ``CHUGO_EXECUTOR=events`` (default) spins them with
``rclpy.experimental.EventsExecutor`` (rclpy >= 7.1.4), ``CHUGO_EXECUTOR=single`` with rclpy's
``SingleThreadedExecutor``. Every other node (simulator, bag nodes) keeps the single-threaded
one. See ``docs/performance.md``.
"""
from __future__ import annotations

import os
import sys

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.ros_env import apply_ros_environment

#: The nodes (by node name) whose executor ``CHUGO_EXECUTOR`` chooses (default: events).
CONTROL_NODES = ('sensor_bridge', 'body_estimator', 'reference_generator',
                 'traction_controller')


def run_node(node_factory, args=None, executor_factory=None) -> int:
    """Init rclpy, build the node, spin it, and shut down cleanly on Ctrl-C or SIGTERM.

    :param node_factory: callable returning the node (called after ``rclpy.init``).
    :param executor_factory: optional callable returning an executor; default from
        ``CHUGO_EXECUTOR`` (:func:`default_executor`).
    :returns: the process exit code (0 on a clean stop, 1 on a configuration error).
    """
    apply_ros_environment()
    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = node_factory()
        if executor_factory is None:
            executor = default_executor(node.get_name() in CONTROL_NODES)
        else:
            executor = executor_factory()
        executor.add_node(node)
        if executor_factory is None and type(executor).__name__ == 'EventsExecutor':
            # The installed rclpy's EventsExecutor.spin() busy-loops at 100 % CPU (measured,
            # even for a bare node with one timer); spin_once does not.
            while rclpy.ok(context=node.context):
                executor.spin_once(timeout_sec=0.1)
        else:
            executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ChugoError as exc:
        print(f'error: {exc}', file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def default_executor(control_node: bool = True):
    """Return the executor of a node: ``CHUGO_EXECUTOR`` for a control node, else single."""
    kind = 'single'
    if control_node:
        kind = os.environ.get('CHUGO_EXECUTOR', 'events').strip().lower() or 'events'
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    if kind != 'single':
        raise ChugoError(f'CHUGO_EXECUTOR must be single or events, got {kind!r}')
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor()
