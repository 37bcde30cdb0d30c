"""PyBullet stand-in for the vehicle hardware (ROS-free simulation core).

Public API: :class:`VehicleSimulator` (with :class:`SimSample`, :class:`GroundTruth`,
:class:`ScenarioStatus`, :class:`RunState`), the loaders :func:`load_sim_config`,
:func:`load_scenario`, and :func:`vehicle_urdf`.
"""
from chugo_vehicle.sim.config import load_scenario, load_scenarios, load_sim_config
from chugo_vehicle.sim.simulator import (GroundTruth, RunState, ScenarioStatus, SimSample,
                                         VehicleSimulator)
from chugo_vehicle.sim.urdf import vehicle_urdf

__all__ = ['GroundTruth', 'RunState', 'ScenarioStatus', 'SimSample', 'VehicleSimulator',
           'load_scenario', 'load_scenarios', 'load_sim_config', 'vehicle_urdf']
