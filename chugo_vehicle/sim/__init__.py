"""PyBullet stand-in for the vehicle hardware (ROS-free simulation core)."""
