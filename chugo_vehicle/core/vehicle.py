"""Vehicle description: the geometry and masses of a two-link omni-wheel vehicle.

Loaded from ``config/vehicle.yaml`` and validated into frozen dataclasses. The description is
general: any number of wheels, each on the rear or the front link of a two-link passive chain
and in one of three axle groups (rear, middle, front). Positions are in ``base_link`` at the
flat configuration (origin at the reference axle, x forward, y left, z up; REP-103).
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path
from typing import Any, Mapping

import yaml

from chugo_vehicle import yamlio
from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.validation import mapping, number

LINKS = ('rear', 'front')
GROUPS = ('rear', 'middle', 'front')


def _fail(field: str, why: str) -> ChugoError:
    return ChugoError(f'vehicle description: {field}: {why}')


def _mapping(value: Any, field: str, required: set[str], optional: set[str] = frozenset()):
    return mapping(value, f'vehicle description: {field}', optional, required)


def _number(value: Any, field: str, *, positive: bool = False,
            nonnegative: bool = False) -> float:
    return number(value, f'vehicle description: {field}', positive=positive,
                  nonnegative=nonnegative)


def _vector(value: Any, field: str, length: int) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise _fail(field, f'expected a list of {length} numbers, got {value!r}')
    return tuple(_number(v, f'{field}[{i}]') for i, v in enumerate(value))


@dataclass(frozen=True)
class Wheel:
    """One driven omni wheel."""

    name: str
    link: str                          # 'rear' or 'front'
    group: str                         # 'rear', 'middle' or 'front' axle line
    position_m: tuple[float, float, float]   # axle centre in base_link, flat configuration
    drive: tuple[float, float]         # unit push direction in base_link x-y
    sign: int                          # +1, or -1 for a mirrored mounting

    @property
    def drives_x(self) -> bool:
        """Return True if the wheel pushes mostly along x (it then feels the body shape)."""
        return abs(self.drive[0]) >= abs(self.drive[1])


@dataclass(frozen=True)
class Link:
    """One rigid part of the body (its wheels' masses included)."""

    length_m: float
    mass_kg: float
    com_m: tuple[float, float, float]   # centre of mass in base_link, flat configuration


@dataclass(frozen=True)
class PassiveJoint:
    """A passive joint of the linkage."""

    name: str
    lower_rad: float
    upper_rad: float
    position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Motor:
    """The DC motor and gearbox behind each wheel."""

    torque_limit_nm: float        # at the wheel shaft
    rotor_inertia_kgm2: float     # on the motor side


@dataclass(frozen=True)
class ChassisBox:
    """The collision box of one link's body (not in the paper; see docs/vehicle_model.md)."""

    x_m: tuple[float, float]      # rear and front end in base_link, flat configuration
    width_m: float                # along y, centred on the vehicle's x axis
    z_m: tuple[float, float]      # bottom and top in base_link (0 = axle height)


@dataclass(frozen=True)
class VehicleDescription:
    """The whole vehicle, validated."""

    name: str
    wheel_radius_m: float
    wheel_width_m: float
    wheel_mass_kg: float
    gear_ratio: float
    motor: Motor
    links: Mapping[str, Link]
    pitch_joint: PassiveJoint
    roll_joint: PassiveJoint
    wheels: tuple[Wheel, ...]
    chassis: Mapping[str, ChassisBox] | None = None   # optional per-link collision boxes

    @property
    def wheel_names(self) -> tuple[str, ...]:
        """Return the wheel names in description order (the order of every wheel vector)."""
        return tuple(w.name for w in self.wheels)

    @property
    def total_mass_kg(self) -> float:
        """Return the sum of the parts' masses."""
        return sum(link.mass_kg for link in self.links.values())

    @property
    def reflected_inertia_kgm2(self) -> float:
        """Return the rotor inertia seen at the wheel shaft (gear_ratio² · J_rotor)."""
        return self.gear_ratio ** 2 * self.motor.rotor_inertia_kgm2

    def group_position(self, group: str) -> tuple[float, float]:
        """Return the (x, z) of a group's axle line in base_link at the flat configuration."""
        members = [w for w in self.wheels if w.group == group]
        if not members:
            raise ChugoError(f'vehicle description: no wheel in group {group!r}')
        x = sum(w.position_m[0] for w in members) / len(members)
        z = sum(w.position_m[2] for w in members) / len(members)
        return x, z

    def group_link(self, group: str) -> str:
        """Return the link a group's wheels sit on."""
        return next(w.link for w in self.wheels if w.group == group)


def _wheel(raw: Any, index: int) -> Wheel:
    field = f'wheels[{index}]'
    raw = _mapping(raw, field, {'name', 'link', 'group', 'position_m', 'drive', 'sign'})
    name = raw['name']
    if not isinstance(name, str) or not name:
        raise _fail(f'{field}.name', f'expected a non-empty string, got {name!r}')
    field = f'wheels[{name}]'
    if raw['link'] not in LINKS:
        raise _fail(f'{field}.link', f'must be one of {LINKS}, got {raw["link"]!r}')
    if raw['group'] not in GROUPS:
        raise _fail(f'{field}.group', f'must be one of {GROUPS}, got {raw["group"]!r}')
    drive = _vector(raw['drive'], f'{field}.drive', 2)
    norm = math.hypot(*drive)
    if abs(norm - 1.0) > 1e-6:
        raise _fail(f'{field}.drive', f'must be a unit vector, has length {norm:.6g}')
    if raw['sign'] not in (1, -1) or isinstance(raw['sign'], bool):
        raise _fail(f'{field}.sign', f'must be 1 or -1, got {raw["sign"]!r}')
    return Wheel(name=name, link=raw['link'], group=raw['group'],
                 position_m=_vector(raw['position_m'], f'{field}.position_m', 3),
                 drive=drive, sign=int(raw['sign']))


def _joint(raw: Any, field: str, with_position: bool) -> PassiveJoint:
    keys = {'name', 'lower_rad', 'upper_rad'} | ({'position_m'} if with_position else set())
    raw = _mapping(raw, field, keys)
    lower = _number(raw['lower_rad'], f'{field}.lower_rad')
    upper = _number(raw['upper_rad'], f'{field}.upper_rad')
    if not lower < upper:
        raise _fail(field, f'lower_rad ({lower}) must be below upper_rad ({upper})')
    if not isinstance(raw['name'], str) or not raw['name']:
        raise _fail(f'{field}.name', 'expected a non-empty string')
    position = _vector(raw['position_m'], f'{field}.position_m', 3) if with_position \
        else (0.0, 0.0, 0.0)
    return PassiveJoint(raw['name'], lower, upper, position)


def _chassis(raw: Any) -> dict:
    boxes = {}
    raw = _mapping(raw, 'chassis', set(LINKS))
    for name in LINKS:
        field = f'chassis.{name}'
        box = _mapping(raw[name], field, {'x_m', 'width_m', 'z_m'})
        x_m = _vector(box['x_m'], f'{field}.x_m', 2)
        z_m = _vector(box['z_m'], f'{field}.z_m', 2)
        if not x_m[0] < x_m[1]:
            raise _fail(f'{field}.x_m', f'rear end must be below front end, got {list(x_m)}')
        if not z_m[0] < z_m[1]:
            raise _fail(f'{field}.z_m', f'bottom must be below top, got {list(z_m)}')
        boxes[name] = ChassisBox(x_m=x_m, z_m=z_m,
                                 width_m=_number(box['width_m'], f'{field}.width_m',
                                                 positive=True))
    return boxes


def vehicle_from_dict(document: Any) -> VehicleDescription:
    """Validate a parsed YAML document (top key ``vehicle``) into a description.

    :raises ChugoError: naming the first offending field.
    """
    top = _mapping(document, '<top>', {'vehicle'})
    raw = _mapping(top['vehicle'], 'vehicle',
                   {'name', 'wheel_radius_m', 'wheel_width_m', 'wheel_mass_kg',
                    'gear_ratio', 'motor', 'links', 'joints', 'wheels'}, {'chassis'})
    motor_raw = _mapping(raw['motor'], 'motor', {'torque_limit_nm', 'rotor_inertia_kgm2'})
    motor = Motor(
        torque_limit_nm=_number(motor_raw['torque_limit_nm'], 'motor.torque_limit_nm',
                                positive=True),
        rotor_inertia_kgm2=_number(motor_raw['rotor_inertia_kgm2'],
                                   'motor.rotor_inertia_kgm2', nonnegative=True))
    links_raw = _mapping(raw['links'], 'links', set(LINKS))
    links = {}
    for name in LINKS:
        link = _mapping(links_raw[name], f'links.{name}', {'length_m', 'mass_kg', 'com_m'})
        links[name] = Link(
            length_m=_number(link['length_m'], f'links.{name}.length_m', positive=True),
            mass_kg=_number(link['mass_kg'], f'links.{name}.mass_kg', positive=True),
            com_m=_vector(link['com_m'], f'links.{name}.com_m', 3))
    joints = _mapping(raw['joints'], 'joints', {'pitch', 'roll'})
    if not isinstance(raw['wheels'], list) or not raw['wheels']:
        raise _fail('wheels', 'expected a non-empty list')
    wheels = tuple(_wheel(w, i) for i, w in enumerate(raw['wheels']))
    names = [w.name for w in wheels]
    if len(set(names)) != len(names):
        raise _fail('wheels', f'duplicate wheel names in {names}')
    for group in GROUPS:
        members = [w for w in wheels if w.group == group]
        if not any(w.drives_x for w in members):
            raise _fail('wheels', f'group {group!r} needs at least one x-driving wheel')
        if len({w.link for w in members}) != 1:
            raise _fail('wheels', f'group {group!r} has wheels on both links')
    if any(w.link != 'rear' for w in wheels if w.group == 'rear') or \
            any(w.link != 'front' for w in wheels if w.group == 'front'):
        raise _fail('wheels', 'the rear group must sit on the rear link, the front on the front')
    if not isinstance(raw['name'], str) or not raw['name']:
        raise _fail('name', 'expected a non-empty string')
    description = VehicleDescription(
        name=raw['name'],
        wheel_radius_m=_number(raw['wheel_radius_m'], 'wheel_radius_m', positive=True),
        wheel_width_m=_number(raw['wheel_width_m'], 'wheel_width_m', positive=True),
        wheel_mass_kg=_number(raw['wheel_mass_kg'], 'wheel_mass_kg', positive=True),
        gear_ratio=_number(raw['gear_ratio'], 'gear_ratio', positive=True),
        motor=motor,
        links=links,
        pitch_joint=_joint(joints['pitch'], 'joints.pitch', with_position=True),
        roll_joint=_joint(joints['roll'], 'joints.roll', with_position=False),
        wheels=wheels,
        chassis=_chassis(raw['chassis']) if 'chassis' in raw else None)
    rear_x = description.group_position('rear')[0]
    middle_x = description.group_position('middle')[0]
    front_x = description.group_position('front')[0]
    if not rear_x < middle_x < front_x:
        raise _fail('wheels', 'axle groups must be ordered rear < middle < front along x '
                    f'(got {rear_x}, {middle_x}, {front_x})')
    joint_x = description.pitch_joint.position_m[0]
    if not rear_x < joint_x < front_x:
        raise _fail('joints.pitch.position_m', 'joint 1 must lie between the rear and the '
                    f'front axle lines (x={joint_x})')
    return description


def load_vehicle(path: str | Path) -> VehicleDescription:
    """Load and validate a vehicle description YAML file.

    :raises ChugoError: if the file is missing, not YAML, or invalid.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as exc:
        raise ChugoError(f'vehicle description: cannot read {path}: {exc.strerror}') from None
    try:
        document = yamlio.safe_load(text)
    except yaml.YAMLError as exc:
        raise ChugoError(f'vehicle description: {path} is not valid YAML: {exc}') from None
    return vehicle_from_dict(document)
