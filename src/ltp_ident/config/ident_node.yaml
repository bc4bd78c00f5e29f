# ROS parameters of ident_node (identify during `ros2 bag play` of an ensemble);
# `ident_node --help` lists them with units and ranges.
ident_node:
  ros__parameters:
    inputs: [flap.1]
    outputs: [Fz.1, My.1]      # lifted over the L sub-step samples; Fz.* = every blade; FZ = hub
    order: 12
    horizon: 4
    method: po-moesp           # po-moesp (any output noise) | moesp (equal white noise per scaled channel)
    output_scaling: rms        # rms: every output channel scaled to unit RMS first | none
    past_horizon: 0            # PO-MOESP past horizon [steps] (0: the horizon)
    model_period: 0            # [steps] 0: steps per revolution of the data; 1: LTI
    remove_mean: true          # subtract the data's own periodic mean
    output_file: model.npz
    idle_timeout: 0.0          # [s] identify when no data came for this long (0: only on ~/identify)
    mode: batch                # batch | online (recursive identification and adaptive re-design in the loop)
    online_config: ""          # online: YAML with online / adaptive / design sections (ltp_ident.online_session)
    online_prior: ""           # online: prior of recorded open-loop runs (ltp-ident online-prior); "": the YAML's
    initial_controller: ""     # online: the controller the loop starts with (its design weights are kept)
    output_dir: online         # online: re-designed controller files and online_history.json
    swap_service: /controller_node/swap_controller
    lockstep_ack: false        # online, with sim_node await_ack: ack every step, hold the loop for a due hot swap
    swap_latency: 1            # [rev] online with lockstep_ack: from the revolution a swap is due to its first step
