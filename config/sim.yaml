# vehicle_sim: the PyBullet stand-in for the prototype (docs/vehicle_model.md).
# Node parameters live under vehicle_sim/ros__parameters; the physics, the named friction /
# geometry profiles and the I/O card's sensor model under its `simulator` key (read by
# chugo_vehicle.sim.config; the node does not declare them, so a --params-file run ignores
# them as parameters). Nested here so that rcl can parse this file as a params file.
vehicle_sim:
  ros__parameters:
    scenario: step              # flat | slope | step (config/scenarios.yaml)
    profile: paper              # a profile below; the evaluation states which it used
    mode: lockstep              # lockstep | realtime
    seed: 0
    control_rate_hz: 100.0
    physics_rate_hz: 300.0      # an integer multiple of control_rate_hz
    lockstep_timeout_s: 2.0     # wall time before a missing command counts as missed (> the controller's reference_wait_s; chugo run: 10)
    step_height_m: -1.0         # < 0: the scenario's own value
    slope_angle_deg: -1.0
    slope_height_m: -1.0
    gui: false
    exit_on_end: true
    simulator:
      physics:
        physics_rate_hz: 300.0
        control_rate_hz: 100.0
        solver_iterations: 50
        wheel_model: rounded            # rounded | sphere | cylinder (docs/vehicle_model.md)
        wheel_mu_static: 0.4            # Table I; Bullet: wheel mu * ground_mu, the wheel's
        wheel_mu_kinetic: 0.3           #   value switched per contact (stick: static, slide: kinetic)
        ground_mu: 1.0
        body_mu: 0.5                    # chassis boxes against terrain
        roller_resistance: 0.0          # axial force / load of a wheel rolling on its free rollers; 0 = ideal (docs/vehicle_model.md 2b)
        contact_stiffness_n_per_m: 100000.0   # soft contacts make 3-in-a-row loads determinate
        contact_damping_n_s_per_m: 1100.0     # ~ 2 sqrt(k m), m ~ 3 kg per wheel
        gravity_mps2: 9.81
        settle_s: 0.3                   # physics time to settle at the start pose before t = 0
      # What a seed draws besides sensor noise (its own random stream): uniform in +-value.
      # All zero = unperturbed runs. docs/vehicle_model.md "Perturbed repeats".
      perturbation:
        start_x_m: 0.010                # start position along x
        start_yaw_deg: 0.5              # start heading
        friction_rel: 0.03              # one factor (1 +- 0.03) on both mu_static and mu_kinetic
        obstacle_x_m: 0.005             # where the step / slope begins (terrain start_x_m)
      profiles:                         # every profile gives both friction coefficients
        paper:
          description: Table I friction, static 0.4 / kinetic 0.3
          wheel_mu_static: 0.4
          wheel_mu_kinetic: 0.3
        calibrated:
          # chugo experiment --calibrate --engine core --runs 8 --profile calibrated
          #   --mu-grid 1.15,1.2,1.25,1.3,1.4 --heights 0.06,...,0.13 (2026-12-19, with the rollers'
          #   resistance below; bench/results/calibration_rollers/): fixed's limit jumps from 67 mm
          #   to 123 mm between mu_s 1.15 and 1.2, so again the fallback: the smallest mu_s at
          #   which fixed climbs 0.09 m in half the runs (0 % at 1.15, 62 % at 1.2: 1.19).
          #   With ideal rollers the same rule gave 1.1167 (2026-12-16, bench/results/calibration/).
          description: smallest friction at which fixed references climb 0.09 m in half the runs (docs/evaluation.md, Calibration; rollers resisting, docs/vehicle_model.md 2b)
          wheel_mu_static: 1.19
          wheel_mu_kinetic: 0.8925
          # Rollers on pins: bearing friction + small-roller rolling resistance, 1-9 % of the load
          #   measured on omni wheels (docs/vehicle_model.md 2b); 0.03 chosen from that, not fitted.
          roller_resistance: 0.03
        climbing:
          description: friction well above the step-climbing threshold, for functional tests and examples
          wheel_mu_static: 1.2
          wheel_mu_kinetic: 0.9
        slope_mu04:
          description: bench/tune_controller.py's plant - Table I static 0.4 as a single coefficient (mu_k = mu_s) and the rear centre of mass 70 mm further back (passes the 45 deg slope)
          wheel_mu_static: 0.4
          wheel_mu_kinetic: 0.4
          link_com_m:
            rear: [-0.270, 0.0, 0.020]
      profile_aliases:                  # former names
        paper_mu04: paper
      sensors:
        # I/O card, nominal transfer (sensor_bridge inverts exactly this; change it only together):
        # pot_joint_1 = 2.5 + 2.0 theta_a, pot_joint_2 = 2.5 + 2.0 roll_joint_2,
        # tilt_1 = 2.5 + 2.0 pitch_rep103 (= -theta_b), tilt_2 = 2.5 + 2.0 roll_rep103.
        v_min: 0.0
        v_max: 5.0
        bits: 12                        # quantised to 4095 steps over [v_min, v_max]
        channels:
          pot_joint_1: {offset_v: 2.5, gain_v_per_rad: 2.0, bias_v: 0.0, noise_std_v: 0.002}
          pot_joint_2: {offset_v: 2.5, gain_v_per_rad: 2.0, bias_v: 0.0, noise_std_v: 0.002}
          tilt_1: {offset_v: 2.5, gain_v_per_rad: 2.0, bias_v: 0.0, noise_std_v: 0.004}
          tilt_2: {offset_v: 2.5, gain_v_per_rad: 2.0, bias_v: 0.0, noise_std_v: 0.004}
