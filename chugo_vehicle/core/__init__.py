"""ROS-free core: vehicle description, kinematics, estimation, control and metrics.

Nothing under this package imports rclpy or any ROS message package.
"""
from chugo_vehicle.core.errors import ChugoError

__all__ = ['ChugoError']
