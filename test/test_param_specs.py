"""config/*.yaml node parameter blocks agree with the ParamSpec lists the nodes declare."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from chugo_vehicle.bag.config import player_specs, recorder_specs
from chugo_vehicle.core.params import (bridge_interface_specs, bridge_specs, command_joints_spec,
                                       command_specs, controller_specs, estimator_specs,
                                       reference_specs)
from chugo_vehicle.core.vehicle import load_vehicle
from chugo_vehicle.nodes._common import vehicle_spec
from chugo_vehicle.sim import node_params
from chugo_vehicle.sim.urdf import WHEEL_MODELS

REPO = Path(__file__).resolve().parent.parent
CONFIG = REPO / 'config'
VEHICLE = load_vehicle(CONFIG / 'vehicle.yaml')
#: Keys of a node block that are no node parameter: sim.yaml's simulator section is read by
#: sim/config.py (nested there so that rcl can still parse the file as a params file).
NOT_PARAMETERS = {'vehicle_sim': ('simulator',)}


def _specs():
    """Return node name → {parameter name: ParamSpec}, as the nodes declare them."""
    wheels = VEHICLE.wheel_names
    nodes = {
        'sensor_bridge': bridge_specs() + bridge_interface_specs(),
        'body_estimator': [vehicle_spec()] + estimator_specs(),
        'reference_generator': [vehicle_spec()] + reference_specs(),
        'traction_controller': [vehicle_spec()] + controller_specs(VEHICLE.motor.torque_limit_nm)
        + command_specs(wheels) + [command_joints_spec(wheels)],
        'vehicle_sim': node_params.param_specs(),
        'bag_recorder': recorder_specs(),
        'bag_player': player_specs(),
    }
    return {node: {s.name: s for s in specs} for node, specs in nodes.items()}


def _flatten(block: dict, prefix: str = '') -> dict:
    """Return a nested parameter block as rcl names it: ``a: {b: 1}`` is ``a.b``."""
    out = {}
    for key, value in block.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            out.update(_flatten(value, f'{name}.'))
        else:
            out[name] = value
    return out


def _yaml_blocks():
    for path in sorted(CONFIG.glob('*.yaml')):
        document = yaml.safe_load(path.read_text(encoding='utf-8')) or {}
        for node, section in document.items():
            if isinstance(section, dict) and 'ros__parameters' in section:
                block = {k: v for k, v in section['ros__parameters'].items()
                         if k not in NOT_PARAMETERS.get(node, ())}
                yield path.name, node, _flatten(block)


def _kind(value) -> str:
    """Return the rcl parameter type a value gets (bool before int: bool is an int)."""
    if isinstance(value, bool):
        return 'bool'
    if isinstance(value, int):
        return 'integer'
    if isinstance(value, float):
        return 'double'
    if isinstance(value, (list, tuple)):
        return 'string_array'
    return 'string'


BLOCKS = list(_yaml_blocks())


def test_every_control_node_and_the_simulator_have_a_block():
    """The four control nodes (controller.yaml) and vehicle_sim (sim.yaml) are configured."""
    configured = {node for _, node, _ in BLOCKS}
    assert configured == {'sensor_bridge', 'body_estimator', 'reference_generator',
                          'traction_controller', 'vehicle_sim'}


@pytest.mark.parametrize('file, node, block', BLOCKS, ids=[f'{f}:{n}' for f, n, _ in BLOCKS])
def test_yaml_block_is_declared_with_the_same_types_and_defaults(file, node, block):
    """Every key is a declared parameter; its rcl type and its value are the spec's default."""
    specs = _specs()[node]
    for name, value in block.items():
        assert name in specs, f'{file}: {node}.{name} is not declared'
        spec = specs[name]
        assert _kind(value) == _kind(spec.default), \
            f'{file}: {node}.{name} is a {_kind(value)}, declared {_kind(spec.default)}'
        default = list(spec.default) if isinstance(spec.default, tuple) else spec.default
        assert value == default, f'{file}: {node}.{name} is {value!r}, default {default!r}'
        if spec.low is not None and spec.high is not None:
            assert spec.low <= value <= spec.high, f'{file}: {node}.{name} out of range'


@pytest.mark.parametrize('node', sorted(_specs()))
def test_spec_defaults_pass_their_own_ranges_and_choices(node):
    """A node started without overrides accepts its own defaults."""
    for spec in _specs()[node].values():
        if spec.choices:
            assert spec.default in spec.choices, f'{node}.{spec.name}'
        if spec.low is not None and spec.high is not None:
            assert spec.low <= spec.default <= spec.high, f'{node}.{spec.name}'


def test_wheel_model_description_names_every_model():
    """vehicle_sim's wheel_model override names each model sim.yaml's profiles may use."""
    description = _specs()['vehicle_sim']['wheel_model'].description
    assert all(model in description for model in WHEEL_MODELS)
    document = yaml.safe_load((CONFIG / 'sim.yaml').read_text(encoding='utf-8'))
    assert document['vehicle_sim']['ros__parameters']['simulator']['physics'][
        'wheel_model'] in WHEEL_MODELS


def test_nodes_declare_parameters_through_specs_only():
    """Only nodes/_common.declare_all calls declare_parameter: one mechanism for every node."""
    nodes = REPO / 'chugo_vehicle' / 'nodes'
    inline = [p.name for p in sorted(nodes.glob('*.py'))
              if p.name != '_common.py' and 'declare_parameter(' in p.read_text()]
    assert inline == []
