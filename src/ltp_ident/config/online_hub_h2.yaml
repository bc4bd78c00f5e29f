# ident_node online mode (ltp_ident.online_session): recursive identification of the rotor in
# closed loop and adaptive re-design of the hub 4/rev H2 controller. Angles in DEGREES, harmonics
# in n/rev (Nb: the blade-passage harmonic), everything else SI.
online:                        # ltp_ident.online.OnlineSettings
  components: [Fz, Mx, My]     # blade loads modelled (every blade, all sub-step samples)
  output_lags: 2
  input_lags: 6
  coefficient_harmonics: 3
  forgetting: 0.9              # per revolution: memory 10 revolutions
  revolution_differences: 2    # fit the law to second differences over revolutions: a baseline drifting with
                               # the flight condition (and the controller's answer to it) drops out of the fit
  prior_revolutions: 10        # weight of the online prior (ident_node online_prior) in revolutions of its
                               # recording; a revolution informs as its flap excitation squared (0.01 deg of
                               # dither against 1.4 deg recorded: 5e-5 recorded revolutions)
  min_excitation_deg: 0.005    # the controller node's dither must keep the flaps' aperiodic RMS above this
adaptive:                      # ltp_control.rotor.adaptive.AdaptiveSettings
  every_revolutions: 5
  min_margin: 0.02
  flap_limit_deg: 5.0
  max_model_error: 0.25
  fallback_after: 2            # back to the initial controller after 2 re-designs in a row on an unsettled
                               # model at a steady advance ratio (in a ramp the model lags the baseline: the
                               # initial design is no better there than the last checked re-design)
  min_improvement: 0.1
design:                        # ltp_control.rotor.design.DesignSpec: the campaign's hub_Nbrev_h2
  method: h2
  outputs: [FZ, MX, MY]
  output_weights: {MX: 0.4, MY: 0.35}
  harmonics: [Nb]
  actuator_penalty: 0.7
  plant_order: 60
