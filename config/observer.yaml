# Momentum observer and isolator (paper section IV, eqs. 20-31, 72-73). ROS 2 params file.
/**:
  ros__parameters:
    observer:
      gain_f: 20.0              # K_f of eq. (20a) [1/s]
      gain_m: 20.0              # K_m of eq. (72) [1/s]
      gain_tau: 20.0            # K_tau of eq. (20c) [1/s]
      # Detection thresholds, eq. (22): [m_ext_c x y z] [N m] then tau_ext_star per joint [N m].
      thresholds: [0.5, 0.5, 0.5, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3]
      clear_hold_time: 0.5      # all components below threshold this long before the alarm clears [s]
      # A longer gap in the input stream (dropped samples, a --realtime node behind) is not
      # integrated on held inputs: the residuals decay over it and restart from its end [s]
      # (1/K: the filter has forgotten most of its past by then anyway)
      max_gap: 0.05
      use_wrist_wrench: false   # subtract the measured wrist F/T wrench (planned EE contact, section VII; needs sensors.wrist_ft)
    isolator:
      # Expected noise std of each residual component [m_ext_c (3), tau_ext_star (n)]
      # [N m]; isolation weights every component by its inverse (gyro-based m_ext_c is
      # much quieter than the torque-sensor-based tau*). `spacebot calibrate` measures it.
      residual_sigma: [0.006, 0.006, 0.006, 0.045, 0.045, 0.045, 0.045, 0.045, 0.045, 0.045]
      # Episode likelihood (beyond the paper; 0 = the paper's per-sample choice): every link
      # scored by eq. (30) summed over the samples of the last episode_window seconds, one
      # kept every episode_period, the point fixed on the link and the force free per sample.
      episode_window: 1.0       # [s]
      episode_period: 0.025     # [s]
      # Model each sample's lag (beyond the paper): the force maps low-passed by the
      # observer's own filter (eq. 21, gains above), so a robot moving during the contact
      # does not bias the point. false: the current maps, as in eq. (30).
      episode_lagged_maps: true
      thrust_sigma: 0.5         # std of one thruster's force deviation from its command [N] (0: ignore)
      rank_tol: 1.0e-6          # relative singular value below which eq. (25) is rank deficient
