"""Generate the URDF from the :class:`VehicleDescription` (the one source of numbers).

Frames (REP-103, ``docs/interfaces.md``): ``base_link`` is the rear body, origin at the middle
axle centre. ``joint_1`` (axis ``0 -1 0``, so its position is θa, nose-up positive) carries
``pitch_link``; ``joint_2`` (axis ``1 0 0``, roll) carries ``front_link``. Each wheel joint
turns about the wheel link's local y axis, which points along ``sign · (ẑ × drive)``: a
positive wheel velocity then rolls the vehicle along ``sign · drive``.

Masses: each Table I part mass includes its wheels, so a body's own mass is the part mass
minus its wheels (and, for the front, the small ``pitch_link``). The body's centre of mass is
placed so that body and wheels together sit at the part's ``com_m``. Each wheel's inertia
about its axle includes the motor rotor reflected through the gearbox (gear_ratio² · J_rotor).
The rim (transverse) inertia is raised to half the axle inertia where the triangle
inequality needs it. Inertial frames keep ``rpy = 0``: Bullet applies anisotropic friction
in them.
"""
from __future__ import annotations

import math
from typing import Iterable, Sequence

from chugo_vehicle.core.errors import ChugoError
from chugo_vehicle.core.vehicle import ChassisBox, VehicleDescription

#: Collision shapes of the wheels: ``sphere`` (x-driving wheels spheres, lateral wheels thin
#: cylinders, which otherwise stick out along x and wedge against a step), ``cylinder`` (all
#: cylinders), or ``rounded`` (x-driving wheels spheres; each lateral wheel a ring of
#: ``LATERAL_ROLLERS`` spheres of the roller radius — its rounded barrel rollers — plus a
#: frictionless face guard).
WHEEL_MODELS = ('sphere', 'cylinder', 'rounded')
LATERAL_ROLLERS = 12           # Chugo's special wheel has 12 free rollers (section 2.1)

PITCH_LINK_MASS_KG = 0.05      # the small yoke between joint 1 and joint 2
PITCH_LINK_INERTIA_KGM2 = 1.0e-5
GUARD_MASS_KG = 0.01           # a lateral wheel's frictionless face guard (see below)
GUARD_INSET_M = 0.003          # guard radius = roller ring radius − inset: off a flat floor
GUARD_PROTRUSION_M = 0.002     # beyond each face of the wheel


def wheel_yaw_rad(drive: Sequence[float], sign: int) -> float:
    """Return the yaw of a wheel frame whose local y axis is ``sign · (ẑ × drive)``."""
    axle_x, axle_y = -sign * drive[1], sign * drive[0]     # ẑ × (dx, dy, 0) = (−dy, dx, 0)
    return math.atan2(-axle_x, axle_y)


def default_chassis(vehicle: VehicleDescription) -> dict:
    """Return collision boxes spanning each link's axle lines when the file gives none."""
    r = vehicle.wheel_radius_m
    rear_x = vehicle.group_position('rear')[0]
    front_x = vehicle.group_position('front')[0]
    joint_x = vehicle.pitch_joint.position_m[0]
    return {'rear': ChassisBox(x_m=(rear_x, joint_x - 0.02), width_m=0.3, z_m=(0.5 * r, 3 * r)),
            'front': ChassisBox(x_m=(joint_x + 0.02, front_x), width_m=0.2, z_m=(0.5 * r, 2 * r))}


def _f(value: float) -> str:
    return f'{value:.9g}'


def _xyz(values: Iterable[float]) -> str:
    return ' '.join(_f(v) for v in values)


def _box_inertia(mass: float, size: Sequence[float]) -> tuple[float, float, float]:
    sx, sy, sz = size
    return (mass * (sy * sy + sz * sz) / 12.0, mass * (sx * sx + sz * sz) / 12.0,
            mass * (sx * sx + sy * sy) / 12.0)


def _inertial(mass: float, com: Sequence[float], diag: Sequence[float]) -> str:
    ixx, iyy, izz = diag
    return (f'    <inertial>\n      <origin xyz="{_xyz(com)}" rpy="0 0 0"/>\n'
            f'      <mass value="{_f(mass)}"/>\n'
            f'      <inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" '
            f'izz="{_f(izz)}"/>\n    </inertial>\n')


def _box_link(name: str, mass: float, com: Sequence[float], box: ChassisBox,
              origin: Sequence[float]) -> str:
    size = (box.x_m[1] - box.x_m[0], box.width_m, box.z_m[1] - box.z_m[0])
    centre = (0.5 * (box.x_m[0] + box.x_m[1]) - origin[0], -origin[1],
              0.5 * (box.z_m[0] + box.z_m[1]) - origin[2])
    geometry = (f'      <origin xyz="{_xyz(centre)}" rpy="0 0 0"/>\n'
                f'      <geometry><box size="{_xyz(size)}"/></geometry>\n')
    return (f'  <link name="{name}">\n' + _inertial(mass, com, _box_inertia(mass, size))
            + f'    <visual>\n{geometry}      <material name="body"/>\n    </visual>\n'
            + f'    <collision>\n{geometry}    </collision>\n  </link>\n')


def _body_com(vehicle: VehicleDescription, link: str, extras) -> tuple[float, tuple]:
    """Return (mass, com in base_link) of a link's body without its wheels and extras.

    :param extras: (mass, position) pairs of the other small links the part's mass includes.
    """
    part = vehicle.links[link]
    wheels = [w for w in vehicle.wheels if w.link == link]
    mass = part.mass_kg - len(wheels) * vehicle.wheel_mass_kg - sum(m for m, _ in extras)
    if mass <= 0.0:
        raise ChugoError(f'vehicle description: links.{link}.mass_kg ({part.mass_kg}) must '
                         f"exceed its {len(wheels)} wheels' mass")
    moment = [part.mass_kg * c for c in part.com_m]
    for wheel in wheels:
        for axis in range(3):
            moment[axis] -= vehicle.wheel_mass_kg * wheel.position_m[axis]
    for extra_mass, extra_position in extras:
        for axis in range(3):
            moment[axis] -= extra_mass * extra_position[axis]
    return mass, tuple(m / mass for m in moment)


def _guarded(vehicle: VehicleDescription, wheel_model: str) -> list:
    return [w for w in vehicle.wheels if not w.drives_x] if wheel_model == 'rounded' else []


def vehicle_urdf(vehicle: VehicleDescription, wheel_model: str = 'sphere') -> str:
    """Return the URDF text of the vehicle.

    :param wheel_model: one of :data:`WHEEL_MODELS` (collision shape of the wheels). With
        ``rounded`` each lateral wheel also gets a ``<name>_guard`` link, fixed to the wheel's
        parent: a disc a little smaller than the roller ring and a little wider, which the
        simulator makes frictionless. It stands for the free rollers on the wheel's faces,
        which let a lateral wheel slide up a step face instead of scraping it.
    :raises ChugoError: for an unknown wheel model or a part lighter than its wheels.
    """
    if wheel_model not in WHEEL_MODELS:
        raise ChugoError(f'unknown wheel model {wheel_model!r} (expected one of '
                         f'{", ".join(WHEEL_MODELS)})')
    chassis = vehicle.chassis or default_chassis(vehicle)
    joint = vehicle.pitch_joint.position_m
    r, width, m_w = vehicle.wheel_radius_m, vehicle.wheel_width_m, vehicle.wheel_mass_kg
    guarded = _guarded(vehicle, wheel_model)
    roller_r = 0.5 * width
    rear_mass, rear_com = _body_com(vehicle, 'rear', [(GUARD_MASS_KG, w.position_m)
                                                      for w in guarded if w.link == 'rear'])
    front_mass, front_com = _body_com(vehicle, 'front', [(PITCH_LINK_MASS_KG, joint)] + [
        (GUARD_MASS_KG, w.position_m) for w in guarded if w.link == 'front'])
    front_com_local = tuple(c - j for c, j in zip(front_com, joint))
    out = [f'<?xml version="1.0"?>\n<!-- Generated from the vehicle description '
           f'"{vehicle.name}" by chugo_vehicle.sim.urdf; do not edit. -->\n'
           f'<robot name="{vehicle.name}">\n'
           '  <material name="body"><color rgba="0.55 0.6 0.7 1"/></material>\n'
           '  <material name="wheel"><color rgba="0.15 0.15 0.15 1"/></material>\n']
    out.append(_box_link('base_link', rear_mass, rear_com, chassis['rear'], (0.0, 0.0, 0.0)))
    pitch = vehicle.pitch_joint
    roll = vehicle.roll_joint
    out.append(f'  <joint name="{pitch.name}" type="revolute">\n'
               f'    <parent link="base_link"/>\n    <child link="pitch_link"/>\n'
               f'    <origin xyz="{_xyz(joint)}" rpy="0 0 0"/>\n    <axis xyz="0 -1 0"/>\n'
               f'    <limit lower="{_f(pitch.lower_rad)}" upper="{_f(pitch.upper_rad)}" '
               'effort="0" velocity="100"/>\n    <dynamics damping="0" friction="0"/>\n'
               '  </joint>\n')
    inertia = (PITCH_LINK_INERTIA_KGM2,) * 3
    out.append('  <link name="pitch_link">\n'
               + _inertial(PITCH_LINK_MASS_KG, (0.0, 0.0, 0.0), inertia) + '  </link>\n')
    out.append(f'  <joint name="{roll.name}" type="revolute">\n'
               '    <parent link="pitch_link"/>\n    <child link="front_link"/>\n'
               '    <origin xyz="0 0 0" rpy="0 0 0"/>\n    <axis xyz="1 0 0"/>\n'
               f'    <limit lower="{_f(roll.lower_rad)}" upper="{_f(roll.upper_rad)}" '
               'effort="0" velocity="100"/>\n    <dynamics damping="0" friction="0"/>\n'
               '  </joint>\n')
    out.append(_box_link('front_link', front_mass, front_com_local, chassis['front'], joint))
    reflected = vehicle.reflected_inertia_kgm2
    i_axle = 0.5 * m_w * r * r + reflected
    # Bullet rejects tensors breaking the triangle inequality (2·I_rim ≥ I_axle): the reflected
    # rotor inertia only acts about the axle, but the rim value is raised to stay physical.
    i_rim = max(m_w * (3.0 * r * r + width * width) / 12.0, 0.5 * i_axle * 1.001)
    for wheel in vehicle.wheels:
        parent = 'base_link' if wheel.link == 'rear' else 'front_link'
        origin = wheel.position_m if wheel.link == 'rear' else \
            tuple(p - j for p, j in zip(wheel.position_m, joint))
        yaw = wheel_yaw_rad(wheel.drive, wheel.sign)
        cylinder = (f'      <origin xyz="0 0 0" rpy="{_f(math.pi / 2)} 0 0"/>\n'
                    f'      <geometry><cylinder radius="{_f(r)}" length="{_f(width)}"/>'
                    '</geometry>\n')
        if wheel_model in ('sphere', 'rounded') and wheel.drives_x:
            shapes = [('      <origin xyz="0 0 0" rpy="0 0 0"/>\n'
                       f'      <geometry><sphere radius="{_f(r)}"/></geometry>\n')]
        elif wheel_model == 'rounded':
            ring = r - roller_r
            shapes = [(f'      <origin xyz="{_xyz((ring * math.cos(a), 0.0, ring * math.sin(a)))}"'
                       ' rpy="0 0 0"/>\n'
                       f'      <geometry><sphere radius="{_f(roller_r)}"/></geometry>\n')
                      for a in (-0.5 * math.pi + 2 * math.pi * k / LATERAL_ROLLERS
                                for k in range(LATERAL_ROLLERS))]     # one roller at the bottom
        else:
            shapes = [cylinder]
        collisions = ''.join(f'    <collision>\n{shape}    </collision>\n' for shape in shapes)
        out.append(f'  <joint name="{wheel.name}" type="continuous">\n'
                   f'    <parent link="{parent}"/>\n    <child link="{wheel.name}_link"/>\n'
                   f'    <origin xyz="{_xyz(origin)}" rpy="0 0 {_f(yaw)}"/>\n'
                   '    <axis xyz="0 1 0"/>\n'
                   f'    <limit effort="{_f(vehicle.motor.torque_limit_nm)}" '
                   'velocity="1000"/>\n    <dynamics damping="0" friction="0"/>\n'
                   '  </joint>\n')
        out.append(f'  <link name="{wheel.name}_link">\n'
                   + _inertial(m_w, (0.0, 0.0, 0.0), (i_rim, i_axle, i_rim))
                   + f'    <visual>\n{cylinder}      <material name="wheel"/>\n    </visual>\n'
                   + collisions + '  </link>\n')
        if wheel in guarded:
            out.append(f'  <joint name="{wheel.name}_guard_joint" type="fixed">\n'
                       f'    <parent link="{parent}"/>\n    <child link="{wheel.name}_guard"/>\n'
                       f'    <origin xyz="{_xyz(origin)}" rpy="0 0 {_f(yaw)}"/>\n  </joint>\n')
            guard = (f'      <origin xyz="0 0 0" rpy="{_f(math.pi / 2)} 0 0"/>\n'
                     f'      <geometry><cylinder radius="{_f(r - roller_r - GUARD_INSET_M)}" '
                     f'length="{_f(width + 2 * GUARD_PROTRUSION_M)}"/></geometry>\n')
            out.append(f'  <link name="{wheel.name}_guard">\n'
                       + _inertial(GUARD_MASS_KG, (0.0, 0.0, 0.0), (1e-6, 1e-6, 1e-6))
                       + f'    <collision>\n{guard}    </collision>\n  </link>\n')
    out.append('</robot>\n')
    return ''.join(out)
