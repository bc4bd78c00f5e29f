# ROS parameters of sim_node (ros2 run rotor_sim sim_node --ros-args --params-file sim_node.yaml).
# Units: seconds for timeouts; the rotor itself is configured by config_file (sharcs.yaml: degrees there).
sim_node:
  ros__parameters:
    config_file: ""            # empty: the packaged SHARCS-like rotor (config/sharcs.yaml)
    overrides: ""              # YAML mapping, e.g. "{operating.advance_ratio: 0.224}"
    mode: lockstep             # lockstep | realtime | fast
    command_timeout: 1.0       # [s] lockstep: wait this long for the next step's command
    await_ack: false           # lockstep: also wait for each step's ack on /rotor/lockstep_ack (ident_node lockstep_ack)
    ack_timeout: 120.0         # [s] with await_ack: wait this long for an ack (a due hot swap holds it)
    timeout_action: hold       # hold | zero
    revolutions: 0             # 0: run until stopped
    trim: true                 # trim at start (ignored when state_file is given)
    state_file: ""             # trimmed state (.npz) from `rotor-sim trim --save-state`
    startup_timeout: 30.0      # [s] lockstep: wait for a controller
    min_subscribers: 1         # lockstep: load subscribers to wait for (2 with a recorder)
    record_bag: ""             # write what was published to this rosbag2 directory at the end
