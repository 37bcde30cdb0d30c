# Scenarios of the paper's section 4 (Fig. 10) for vehicle_sim. World frame: x forward along
# the run, the vehicle's base_link (middle axle) starts at `start`; obstacles begin at
# terrain.start_x_m. command = the body twist the run asks for (Table I: 0.25 m/s).
defaults:
  end:
    timeout_s: 30.0
    success_margin_m: 0.10      # every axle group this far beyond the obstacle's top edge
    goal_distance_m: 1.0        # flat: distance travelled by the middle axle
    stall_speed_mps: 0.02       # slower than this (plus 0.3 m x yaw rate) ...
    stall_time_s: 4.0           # ... for this long = failure: stalled
    grace_s: 1.0
    tip_angle_rad: 1.0          # |roll| or |pitch| of the rear body = failure: tipped over
    no_contact_time_s: 1.5      # a wheel group without ground contact = failure
    max_yaw_error_rad: 0.6      # heading error (runs without a yaw command) = failure
    chassis_force_n: 20.0       # a chassis box carrying more than this [N] ...
    chassis_time_s: 0.2         # ... for this long = failure: the wheels did not climb
    no_progress_time_s: 10.0    # the rearmost group not 10 mm further than ever in this long
    max_lateral_error_m: 0.3    # sideways off the start line (runs without a ẏ command)
scenarios:
  flat:
    description: flat floor, straight run of 1 m
    terrain: {type: flat}
    start: {x_m: 0.0, y_m: 0.0, yaw_rad: 0.0}
    command: {vx_mps: 0.25, vy_mps: 0.0, wz_radps: 0.0}
    end: {timeout_s: 15.0}
  slope:
    description: simulation (1), a 45 deg slope 0.09 m high, then a 1 m plateau
    terrain: {type: slope, start_x_m: 0.6, angle_deg: 45.0, height_m: 0.09, plateau_m: 1.0}
    start: {x_m: 0.0, y_m: 0.0, yaw_rad: 0.0}
    command: {vx_mps: 0.25, vy_mps: 0.0, wz_radps: 0.0}
  step:
    description: simulation (2), a 0.09 m step 1 m long
    terrain: {type: step, start_x_m: 0.6, height_m: 0.09, length_m: 1.0}
    start: {x_m: 0.0, y_m: 0.0, yaw_rad: 0.0}
    command: {vx_mps: 0.25, vy_mps: 0.0, wz_radps: 0.0}
