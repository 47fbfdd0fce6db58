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
