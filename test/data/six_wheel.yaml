# A second, different vehicle: six wheels, joint 1 ahead of the middle axle and raised,
# middle axle line on the front link. Used to check the kinematics is not hard-coded to 7.
vehicle:
  name: six_wheel_test
  wheel_radius_m: 0.08
  wheel_width_m: 0.04
  wheel_mass_kg: 0.5
  gear_ratio: 20.0
  motor: {torque_limit_nm: 6.0, rotor_inertia_kgm2: 5.0e-6}
  links:
    rear: {length_m: 0.35, mass_kg: 10.0, com_m: [-0.2, 0.0, 0.05]}
    front: {length_m: 0.45, mass_kg: 8.0, com_m: [0.1, 0.0, 0.05]}
  joints:
    pitch: {name: joint_1, position_m: [-0.10, 0.0, 0.03], lower_rad: -0.8, upper_rad: 0.8}
    roll: {name: joint_2, lower_rad: -0.3, upper_rad: 0.3}
  wheels:
    - {name: w_rl, link: rear,  group: rear,   position_m: [-0.45,  0.15, 0.0], drive: [1.0, 0.0], sign: 1}
    - {name: w_rr, link: rear,  group: rear,   position_m: [-0.45, -0.15, 0.0], drive: [1.0, 0.0], sign: 1}
    - {name: w_ml, link: front, group: middle, position_m: [ 0.00,  0.20, 0.0], drive: [0.0, 1.0], sign: 1}
    - {name: w_mc, link: front, group: middle, position_m: [ 0.00,  0.00, 0.0], drive: [1.0, 0.0], sign: -1}
    - {name: w_fl, link: front, group: front,  position_m: [ 0.35,  0.12, 0.0], drive: [1.0, 0.0], sign: 1}
    - {name: w_fc, link: front, group: front,  position_m: [ 0.35,  0.00, 0.0], drive: [0.0, 1.0], sign: -1}
