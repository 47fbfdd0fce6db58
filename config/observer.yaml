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
      use_wrist_wrench: false   # subtract the measured wrist F/T wrench (planned EE contact, section VII; needs sensors.wrist_ft)
    isolator:
      # Expected noise std of each residual component [m_ext_c (3), tau_ext_star (n)]
      # [N m]; isolation weights every component by its inverse (gyro-based m_ext_c is
      # much quieter than the torque-sensor-based tau*). `spacebot calibrate` measures it.
      residual_sigma: [0.006, 0.006, 0.006, 0.045, 0.045, 0.045, 0.045, 0.045, 0.045, 0.045]
      refine: true              # leastsq refinement of the chosen point on the surface
      fuse: true                # fuse the point over time in the link frame (|f|^2 weights)
      track: false              # every candidate keeps a point refined each sample (Gauss-Newton) for its evidence; off: the base's big box then wins collision_handling (see README)
      delta_cap: 10.0           # cap of one sample's weighted delta in that evidence (in residual_sigma units)
      thrust_sigma: 1.0         # per-axis std of the thrusters' force deviation from command [N] (0: ignore)
      link_memory: 0.5          # time constant of the per-link delta^2 evidence for the link choice [s] (0: per sample, as the paper)
      rank_tol: 1.0e-6          # relative singular value below which eq. (25) is rank deficient
