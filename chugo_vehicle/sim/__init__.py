"""PyBullet stand-in for the vehicle hardware (ROS-free simulation core).

Public API: :class:`VehicleSimulator` (with :class:`SimSample`, :class:`GroundTruth`,
:class:`ScenarioStatus`, :class:`RunState`), the loaders :func:`load_sim_config`,
:func:`load_scenario`, and :func:`vehicle_urdf`. Imported on first use, so that reading the
configuration (``sim.config``) does not load PyBullet.
"""
import importlib

_HOMES = {'GroundTruth': 'simulator', 'RunState': 'simulator', 'ScenarioStatus': 'simulator',
          'SimSample': 'simulator', 'VehicleSimulator': 'simulator',
          'load_scenario': 'config', 'load_scenarios': 'config', 'load_sim_config': 'config',
          'vehicle_urdf': 'urdf'}

__all__ = sorted(_HOMES)


def __getattr__(name):
    """Import a public name from its module on first use (PEP 562)."""
    if name not in _HOMES:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    return getattr(importlib.import_module(f'{__name__}.{_HOMES[name]}'), name)
