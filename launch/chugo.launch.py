"""Start the simulator and the four control nodes (mirrors ``chugo run``; full ROS installs).

``ros2 launch chugo_vehicle chugo.launch.py scenario:=step controller:=proposed``. It cannot
run in the project's venv (no ``launch`` package there); ``chugo run`` starts the same graph,
drives ``cmd_vel`` and stops at the scenario's end. This file only starts the processes.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node

from chugo_vehicle.nodes._main import CONTROL_NODES


def generate_launch_description():
    """Return the graph: four control nodes (controller.yaml) and vehicle_sim."""
    share = get_package_share_directory('chugo_vehicle')
    controller_yaml = os.path.join(share, 'config', 'controller.yaml')
    scenario = LaunchConfiguration('scenario')
    controller = LaunchConfiguration('controller')
    seed = LaunchConfiguration('seed')
    profile = LaunchConfiguration('profile')
    nodes = []
    for name in CONTROL_NODES:
        params = [controller_yaml, {'use_sim_time': True}]
        if name == 'reference_generator':
            params.append({'model': controller})
        if name == 'traction_controller':     # the traction mode = load-aware allocation
            params.append({'allocation': PythonExpression(
                ["'load' if '", controller, "' == 'traction' else 'none'"])})
        nodes.append(Node(package='chugo_vehicle', executable=name, name=name,
                          parameters=params, output='screen'))
    nodes.append(Node(package='chugo_vehicle', executable='vehicle_sim', name='vehicle_sim',
                      parameters=[{'scenario': scenario, 'seed': seed, 'profile': profile,
                                   'mode': 'lockstep', 'exit_on_end': True}],
                      output='screen'))
    return LaunchDescription([
        DeclareLaunchArgument('scenario', default_value='step',
                              description='flat | slope | step'),
        DeclareLaunchArgument('controller', default_value='proposed',
                              description='proposed | fixed | oracle | traction'),
        DeclareLaunchArgument('seed', default_value='0'),
        DeclareLaunchArgument('profile', default_value='calibrated',
                              description='physics profile of config/sim.yaml'),
        *nodes,
    ])
