# Parameters of the replay regression (ROS parameter file layout).
hydroelastic_node:
  ros__parameters:
    integration_rate_hz: 1000.0
    publish_rate_hz: 100.0
    gravity_mps2: 9.80665
    modal_damping_ratio: 0.02
    max_force_n: 2000.0
    max_torque_nm: 500.0
    command_timeout_s: 0.5
    max_mode_frequency_hz: 0.0
    linear_damping: [50.0, 80.0, 80.0, 5.0, 40.0, 40.0]
    initial_position: [0.0, 0.0, -20.0]
