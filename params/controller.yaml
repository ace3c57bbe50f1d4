# controller_node parameters (ROS 2 params file) = the declared defaults; see vtt_ros/nodes/controller_node.py.
# LTV-MPC on the kinematic bicycle: 3 s horizon at 0.1 s, commands at 20 Hz.
/**:
  ros__parameters:
    rate_hz: 20.0  # control (publish) rate, Hz
    horizon_steps: 30  # MPC horizon, steps of dt_s (rebuilds the QP)
    dt_s: 0.1  # MPC step, s
    brake_decel_mps2: 3.0  # deceleration of a safety stop, m/s^2 (<= max_decel)
    fallback_max_s: 0.5  # after a solver failure reuse the previous solution this long, s
    max_path_age_s: 1.0  # brake when the newest path is older than this, s
    max_odometry_age_s: 0.5  # brake when odometry is older than this, s
    max_future_s: 0.5  # reject stamps further ahead of the clock than this, s
    map_frame: "map"  # fixed frame of path and odometry (REP 105)
    base_frame: "base_link"  # ego frame (rear axle); frame of the commands
    weights:
      lateral: 20.0  # lateral position error, 1/m^2
      longitudinal: 2.0  # longitudinal position error, 1/m^2
      yaw: 20.0  # yaw error, 1/rad^2
      speed: 2.0  # speed error, s^2/m^2
      accel: 0.5  # accel deviation from the reference, s^4/m^2
      steer: 2.0  # steering deviation from the reference, 1/rad^2
      steer_rate: 5.0  # steering rate, s^2/rad^2
      terminal_factor: 3.0  # state weights x this at the last step
    limits:
      max_accel_mps2: 2.0  # largest acceleration, m/s^2
      max_decel_mps2: 6.0  # largest deceleration (positive), m/s^2
      max_steer_rad: 0.6  # largest front-wheel angle, rad
      max_steer_rate_radps: 0.6  # largest steering rate, rad/s
    solver:
      max_iter: 400  # OSQP iteration limit
      eps: 0.0001  # OSQP eps_abs = eps_rel
      time_limit_s: 0.02  # OSQP time limit per solve, s (0 = none)
    vehicle:
      wheelbase_m: 2.8  # wheelbase, m
