# Eight omni wheels on a ring of radius 0.25 m, each driving along the ring's tangent (the
# layout ros2_controllers' omni_wheel_drive_controller handles in closed form).
vehicle:
  name: ring8_test
  wheel_radius_m: 0.05
  wheel_width_m: 0.03
  wheel_mass_kg: 0.3
  gear_ratio: 10.0
  motor: {torque_limit_nm: 2.0, rotor_inertia_kgm2: 1.0e-6}
  links:
    rear: {length_m: 0.25, mass_kg: 6.0, com_m: [-0.1, 0.0, 0.0]}
    front: {length_m: 0.25, mass_kg: 6.0, com_m: [0.1, 0.0, 0.0]}
  joints:
    pitch: {name: joint_1, position_m: [0.0, 0.0, 0.0], lower_rad: -0.5, upper_rad: 0.5}
    roll: {name: joint_2, lower_rad: -0.3, upper_rad: 0.3}
  wheels:
    - {name: r0, link: front, group: front,  position_m: [ 0.25,        0.0,        0.0], drive: [ 0.0,         1.0],        sign: 1}
    - {name: r1, link: front, group: front,  position_m: [ 0.1767767,   0.1767767,  0.0], drive: [-0.70710678,  0.70710678], sign: 1}
    - {name: r2, link: rear,  group: middle, position_m: [ 0.0,         0.25,       0.0], drive: [-1.0,         0.0],        sign: 1}
    - {name: r3, link: rear,  group: rear,   position_m: [-0.1767767,   0.1767767,  0.0], drive: [-0.70710678, -0.70710678], sign: 1}
    - {name: r4, link: rear,  group: rear,   position_m: [-0.25,        0.0,        0.0], drive: [ 0.0,        -1.0],        sign: 1}
    - {name: r5, link: rear,  group: rear,   position_m: [-0.1767767,  -0.1767767,  0.0], drive: [ 0.70710678, -0.70710678], sign: 1}
    - {name: r6, link: rear,  group: middle, position_m: [ 0.0,        -0.25,       0.0], drive: [ 1.0,         0.0],        sign: 1}
    - {name: r7, link: front, group: front,  position_m: [ 0.1767767,  -0.1767767,  0.0], drive: [ 0.70710678,  0.70710678], sign: 1}
