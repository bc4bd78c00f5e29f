# ROS parameters of controller_node (a lifecycle node). Angles in DEGREES here, radians on the wire.
# `controller_node --help` lists every parameter with its unit and range.
controller_node:
  ros__parameters:
    controller_file: ""        # rotor_controller .npz (ltp-control design), or a YAML schedule by advance ratio
    num_blades: 0              # 0: from the controller file; otherwise it must match the file
    steps_per_rev: 0           # 0: from the controller file
    samples_per_step: 0        # 0: from the controller file
    max_deflection_deg: 5.0    # saturation
    max_rate_deg_per_step: 5.0 # rate limit per control step
    watchdog_timeout: 0.5      # [s] no loads for this long: fade to zero and report
    rearm_steps: 24            # good consecutive steps before closing the loop again after a fault
    autostart: false           # true: configure + activate at start
    executor: single           # single | events (rclpy EventsExecutor, Jazzy rclpy >= 7.1.4)
    dither_deg: 0.0            # RMS of a white dither on the closed-loop commands (online identification)
    dither_seed: 0
    swap_min_margin: 0.02      # closed-loop margin a hot-swapped controller's check record must show
    swap_match_revolutions: 4  # [rev] free response a swapped-in controller's starting state matches
