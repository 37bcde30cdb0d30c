"""Tests of the vehicle description loader: Table I values and clear errors on bad input."""
import copy
import math

import pytest
import yaml

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.vehicle import load_vehicle, vehicle_from_dict
from chugo_vehicle.paths import config_path


@pytest.fixture
def document():
    """Return the prototype's YAML document as a dict."""
    return yaml.safe_load(config_path('vehicle.yaml').read_text())


def test_prototype_matches_table_one(prototype):
    """Table I: wheel diameter 132 mm, parts 13.8 / 7.8 kg, lengths 400 / 195 mm, tracks."""
    assert prototype.wheel_radius_m == pytest.approx(0.066)
    assert prototype.links['rear'].mass_kg == pytest.approx(13.8)
    assert prototype.links['front'].mass_kg == pytest.approx(7.8)
    assert prototype.links['rear'].length_m == pytest.approx(0.400)
    assert prototype.links['front'].length_m == pytest.approx(0.195)
    by_name = {w.name: w for w in prototype.wheels}
    assert by_name['wheel_1'].position_m[1] - by_name['wheel_3'].position_m[1] == \
        pytest.approx(0.215)
    assert by_name['wheel_5'].position_m[1] - by_name['wheel_7'].position_m[1] == \
        pytest.approx(0.255)
    assert prototype.wheel_names == tuple(f'wheel_{i}' for i in range(1, 8))
    # the axle lines are the chain's link lengths apart
    assert prototype.group_position('middle')[0] - prototype.group_position('rear')[0] == \
        pytest.approx(prototype.links['rear'].length_m)
    assert prototype.group_position('front')[0] - prototype.pitch_joint.position_m[0] == \
        pytest.approx(prototype.links['front'].length_m)


def _mutate(document, path, value):
    doc = copy.deepcopy(document)
    node = doc
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return doc


@pytest.mark.parametrize('path, value, message', [
    (('vehicle', 'wheel_radius_m'), -0.066, 'wheel_radius_m: must be > 0'),
    (('vehicle', 'wheel_radius_m'), math.nan, 'wheel_radius_m: must be finite'),
    (('vehicle', 'gear_ratio'), 'thirty', 'gear_ratio: expected a number'),
    (('vehicle', 'links', 'front', 'mass_kg'), 0.0, 'links.front.mass_kg: must be > 0'),
    (('vehicle', 'links', 'rear', 'colour'), 'red', "links.rear: unknown key(s) ['colour']"),
    (('vehicle', 'wheels', 3, 'sign'), 2, 'wheels[wheel_4].sign: must be 1 or -1'),
    (('vehicle', 'wheels', 0, 'drive'), [1.0, 1.0], 'wheels[wheel_1].drive: must be a unit'),
    (('vehicle', 'wheels', 0, 'group'), 'side', 'wheels[wheel_1].group: must be one of'),
    (('vehicle', 'motor', 'torque_limit_nm'), KeyError, 'motor: missing key(s)'),
    (('vehicle', 'joints', 'pitch', 'lower_rad'), 1.0, 'joints.pitch: lower_rad'),
    (('vehicle', 'surprise'), 1, "vehicle: unknown key(s) ['surprise']"),
])
def test_bad_values_name_the_field(document, path, value, message):
    """Each bad value raises ChugoError whose message names the offending field."""
    with pytest.raises(ChugoError) as info:
        vehicle_from_dict(_mutate(document, path, value))
    assert message in str(info.value)


def test_missing_middle_wheel_is_rejected(document):
    """Removing the only middle wheel leaves a group without an x-driving wheel."""
    doc = copy.deepcopy(document)
    doc['vehicle']['wheels'] = [w for w in doc['vehicle']['wheels'] if w['name'] != 'wheel_4']
    with pytest.raises(ChugoError, match="group 'middle'"):
        vehicle_from_dict(doc)


def test_duplicate_wheel_names_rejected(document):
    """Two wheels with one name are rejected."""
    doc = copy.deepcopy(document)
    doc['vehicle']['wheels'][1]['name'] = 'wheel_1'
    with pytest.raises(ChugoError, match='duplicate wheel names'):
        vehicle_from_dict(doc)


def test_unreadable_and_non_yaml_files(tmp_path):
    """A missing file and a non-YAML file give one-line ChugoErrors."""
    with pytest.raises(ChugoError, match='cannot read'):
        load_vehicle(tmp_path / 'nope.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('vehicle: [unclosed')
    with pytest.raises(ChugoError, match='not valid YAML'):
        load_vehicle(bad)
