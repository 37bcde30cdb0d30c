# Parameters of the four control nodes (Chugo et al. 2009), one section per node.
# Every value here is also the node's declared default unless noted; ranges and meanings are
# in each parameter's descriptor (`ros2 param describe`) and in docs/nodes.md.
sensor_bridge:
  ros__parameters:
    filter_time_constant_s: 0.02     # first-order low-pass: angle lag 0.02 s, rate lag ~0.04 s
    max_gap_s: 0.5                   # a longer gap between samples restarts the filter [s]
    input_min_v: 0.0                 # the I/O card's valid input range [V]
    input_max_v: 5.0
    # Nominal transfer of the prototype's I/O card: volts = 2.5 + 2.0 * angle [rad].
    pot_joint_1: {offset_v: 2.5, gain_rad_per_v: 0.5, sign: 1, min_rad: -1.2, max_rad: 1.2}
    pot_joint_2: {offset_v: 2.5, gain_rad_per_v: 0.5, sign: 1, min_rad: -1.2, max_rad: 1.2}
    tilt_1: {offset_v: 2.5, gain_rad_per_v: 0.5, sign: 1, min_rad: -1.2, max_rad: 1.2}
    tilt_2: {offset_v: 2.5, gain_rad_per_v: 0.5, sign: 1, min_rad: -1.2, max_rad: 1.2}

body_estimator:
  ros__parameters:
    sync_tolerance_s: 0.002          # joint / tilt / wheel samples within this are one sample
    geometry_sigma_m: 0.004          # trust in "the rear axle lies on the front axle's trail"
    odometry_sigma_m: 0.02           # trust in the odometric middle-axle position
    search_window_m: 0.03            # ± window of the rear-link position check
    speed_rule: slowest              # middle-axle speed: slower rear-link group | median
    front_chord_m: 0.02              # chord of the front axle's direction of travel [m]
    input_lag_s: 0.01                # undo this much of the bridge filter's lag [s]
    max_wheel_speed_radps: 200.0     # faster wheel speeds are garbage
    odom_frame_id: odom
    base_frame_id: base_link

reference_generator:
  ros__parameters:
    model: proposed                  # proposed | fixed | oracle | traction
    use_stamped_cmd_vel: false
    cmd_vel_timeout_s: 0.5           # older cmd_vel -> zero references
    lockstep_cmd_period_s: 0.0       # lockstep driver's command period (chugo run: 0.05), 0 = off
    cmd_wait_s: 0.5                  # longest wall wait for that command (chugo run: 8.0)
    cmd_linear_max_mps: 2.0          # faster commands are rejected as garbage
    cmd_angular_max_radps: 6.0
    max_linear_velocity_mps: 0.0     # optional limits, 0 = off
    max_angular_velocity_radps: 0.0
    max_linear_accel_mps2: 0.0
    max_angular_accel_radps2: 0.0
    min_cos: 0.2                     # K(q) ratio clamp (kinematics core default)
    alpha_max_rad: 1.5707963267948966  # proposed/traction: |alpha| limit of the references;
                                     # pi/2 = none, the paper's K(q) (docs/kinematics.md 6b)

traction_controller:
  ros__parameters:
    kp: 0.3                          # eq. (17) [N·m/(rad/s)]; kp, ki: bench/tune_controller.py
    ki: 30.0                         # [N·m/rad] (docs/tuning.md)
    kd: 0.0                          # on the filtered measurement [N·m·s/(rad/s)]
    derivative_filter_s: 0.02
    # torque_max_nm: tau_max of eq. (18); not set here so it defaults to (and is capped by)
    # motor.torque_limit_nm in config/vehicle.yaml.
    reference_timeout_s: 0.05        # reference older than this vs. the wheel sample -> zero torque
    sensor_timeout_s: 0.25           # no wheel_states for this long (node time) -> zero torque
    reference_wait_s: 0.2            # max wait (wall) for the previous sample's reference:
                                     # lockstep stays deterministic; chugo run sets 8.0
                                     # in lockstep, 0.02 with --realtime
    control_period_s: 0.01
    max_wheel_speed_radps: 200.0
    stop_decel_radps2: 15.0          # stale references, fresh wheels: ramp to rest (~1 m/s^2)
    allocation: none                 # none | load (the traction mode: docs/traction.md)
    traction_mu: 0.4                 # mu_hat of the load allocation (Table I static friction)
    integral_sharing: 0.2            # allocation load: share of each tangent set's integrals moved
                                     # to their load split per step (docs/traction.md §7)
    configuration_timeout_s: 0.05    # allocation load: older body_configuration -> eq. (19) only
