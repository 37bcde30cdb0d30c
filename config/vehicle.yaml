# The prototype of Chugo et al. (2009), Table I and Fig. 8, in REP-103 axes.
# base_link: origin at the middle wheel's (wheel_4) axle centre, x forward, y left, z up.
# Every wheel position is given in base_link at the flat configuration (all angles zero);
# the kinematics and the simulator's URDF are both generated from this one file.
vehicle:
  name: chugo_prototype_2009
  wheel_radius_m: 0.066          # Table I: wheel diameter 132 mm
  wheel_width_m: 0.030           # not in the paper: a slim omni wheel
  wheel_mass_kg: 0.30            # not in the paper; counted inside each part's mass below
  gear_ratio: 30.0               # not in the paper; motor turns per wheel turn
  motor:
    torque_limit_nm: 10.0        # at the wheel shaft (tau_max of eq. 18); not in the paper, see docs/vehicle_model.md
    rotor_inertia_kgm2: 3.0e-6   # motor side; reflected to the wheel as gear_ratio**2 * J
  links:
    rear:
      length_m: 0.400            # Table I: rear 400 mm (rear axle to middle axle)
      mass_kg: 13.8              # Table I: rear body 13.8 kg, its wheels included
      com_m: [-0.200, 0.0, 0.020]
    front:
      length_m: 0.195            # Table I: front 195 mm (joint 1 to front axle)
      mass_kg: 7.8               # Table I: front body 7.8 kg, its wheels included
      com_m: [0.100, 0.0, 0.020]
  joints:
    pitch:                       # passive joint 1, at axle height (Fig. 3)
      name: joint_1
      position_m: [0.0, 0.0, 0.0]
      lower_rad: -0.70
      upper_rad: 0.70
    roll:                        # passive joint 2
      name: joint_2
      lower_rad: -0.35
      upper_rad: 0.35
  # Collision boxes of the two bodies (not in the paper; docs/vehicle_model.md): the bellies
  # sit 30 mm above the axle line so that a 0.09 m step edge meets only wheels.
  chassis:
    rear:  {x_m: [-0.460, -0.020], width_m: 0.300, z_m: [0.030, 0.300]}
    front: {x_m: [ 0.020,  0.195], width_m: 0.200, z_m: [0.030, 0.150]}
  # group: which axle line of the two-link chain the wheel belongs to (rear / middle / front).
  # drive: unit vector of the direction the wheel pushes in base_link's x-y plane.
  # sign: +1 if a positive wheel velocity pushes along +drive, -1 for a mirrored mounting.
  wheels:
    - {name: wheel_1, link: rear,  group: rear,   position_m: [-0.400,  0.1075, 0.0], drive: [1.0, 0.0], sign: 1}
    - {name: wheel_2, link: rear,  group: rear,   position_m: [-0.400,  0.0,    0.0], drive: [0.0, 1.0], sign: -1}
    - {name: wheel_3, link: rear,  group: rear,   position_m: [-0.400, -0.1075, 0.0], drive: [1.0, 0.0], sign: -1}
    - {name: wheel_4, link: rear,  group: middle, position_m: [ 0.000,  0.0,    0.0], drive: [1.0, 0.0], sign: 1}
    - {name: wheel_5, link: front, group: front,  position_m: [ 0.195,  0.1275, 0.0], drive: [1.0, 0.0], sign: 1}
    - {name: wheel_6, link: front, group: front,  position_m: [ 0.195,  0.0,    0.0], drive: [0.0, 1.0], sign: 1}
    - {name: wheel_7, link: front, group: front,  position_m: [ 0.195, -0.1275, 0.0], drive: [1.0, 0.0], sign: -1}
