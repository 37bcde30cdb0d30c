"""The Jazzy main every node executable shares."""
from __future__ import annotations

import sys

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.ros_env import apply_ros_environment


def run_node(node_factory, args=None, executor_factory=None) -> int:
    """Init rclpy, build the node, spin it, and shut down cleanly on Ctrl-C or SIGTERM.

    :param node_factory: callable returning the node (called after ``rclpy.init``).
    :param executor_factory: optional callable returning an executor; default single-threaded.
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
            rclpy.spin(node)
        else:
            executor = executor_factory()
            executor.add_node(node)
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
