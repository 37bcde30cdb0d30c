"""Running the node graph as processes: the supervisor, the driver and its episodes.

:mod:`~chugo_vehicle.graph.supervisor` starts and stops the node executables;
:mod:`~chugo_vehicle.graph.driver` is the run's own rclpy node (``cmd_vel``, scenario status,
service calls); :mod:`~chugo_vehicle.graph.alpha_error` compares the estimate with the
ground truth; :mod:`~chugo_vehicle.graph.episodes` brings a graph up and runs its episodes.
"""
