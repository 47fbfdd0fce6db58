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
      # Force detection (beyond the paper; null: off): the alarm also activates when the
      # mean of f_ext_t over a whole thruster PWM period (camera periods left out) reaches
      # this norm [N]. It catches pushes on the base whose line passes near the CoM,
      # which eq. (22) can miss (README, Known issues). Contact-free runs stay within
      # 1.27 N (`spacebot sweep false-alarms`, 20 x 60 s; observer/residuals.py).
      force_threshold: 3.0
      # A longer gap in the input stream (dropped samples, a --realtime node behind) is not
      # integrated on held inputs: the residuals decay over it and restart from its end [s]
      # (1/K: the filter has forgotten most of its past by then anyway)
      max_gap: 0.05
      use_wrist_wrench: false   # subtract the measured wrist F/T wrench (planned EE contact, section VII; needs sensors.wrist_ft)
    isolator:
      # Expected noise std of each residual component [m_ext_c (3), tau_ext_star (n)]
      # [N m]; isolation weights every component by its inverse (gyro-based m_ext_c is
      # quieter than the torque-sensor-based tau*). Measured by `make calibrate` (its
      # "residual_sigma": the std over four contact-free 30 s bags, hold and motion, noise
      # and thrusters on). m_ext_c is 0.008-0.013 N m without the thrusters; their
      # deviation from command adds ~0.03 N m about x and y while they hold station.
      residual_sigma: [0.016, 0.018, 0.014, 0.044, 0.046, 0.045, 0.045, 0.045, 0.045, 0.045]
      # Episode likelihood (beyond the paper; 0 = the paper's per-sample choice): every link
      # scored by eq. (30) summed over the samples of the last episode_window seconds, one
      # kept every episode_period, the point fixed on the link and the force free per sample.
      episode_window: 1.0       # [s]
      episode_period: 0.025     # [s]
      # Model each sample's lag (beyond the paper): the force maps low-passed by the
      # observer's own filter (eq. 21, gains above), so a robot moving during the contact
      # does not bias the point. false: the current maps, as in eq. (30).
      episode_lagged_maps: true
      # Std of one thruster's force deviation from its command [N] (0: ignore), whitened out
      # of the residual along the thrusters' columns (Isolator._whitening). Chosen by the
      # isolation sweep (4 seeds x 50 contacts, right link; the first three with the
      # former m_ext_c sigma of 0.006; each +-1 contact, counted before a tie between two
      # equally frequent links was broken deterministically): 0: 90 %, 0.2: 92.5 %,
      # 1.0: 94 %, 0.5: 95 % with either sigma. 0.5 N is ~10x the m_ext_c deviation the
      # thrusters cause (0.36 N m modelled about x against 0.03 measured): the deviation
      # is correlated over a PWM period and the episode takes its samples as independent,
      # so a smaller value over-trusts m_ext_c and picks a wrong link more often (mostly
      # link1 contacts taken for link2), although it places points on link3-link6 closer
      # (0.06 N, m_ext_c sigma 0.010-0.013: 92 % right link; median max error per link
      # 3-9 mm against 3-17 mm).
      thrust_sigma: 0.5
      # Fit f_ext_t too in the episode likelihood (beyond the paper, which leaves the
      # translational residual out as noisy): its noise per axis [N] (T), or null (m_ext_c
      # and tau* only). What its rows hold, f_ext_t_rows:
      #   period_mean: the mean external force over each whole thruster PWM period that
      #     holds no camera update, recovered exactly from the residual stream
      #     (isolation._PeriodMeans), less the bias (f_ext_t_bias_window), times the
      #     residual's rise since the onset. Over a period the thrusters' PWM deviation
      #     cancels (0.01-0.2 N, sensor noise off); between camera updates the velocity
      #     filter dead-reckons on the accelerometer: the mean is 0.15-0.8 N off the true
      #     force (RMS per axis over 8 sweep contacts), mostly a bias (the accelerometer's,
      #     not yet estimated: 0.3-0.5 N per axis), 0.16-0.5 N without it, against 1.3-3.6
      #     N for one filtered sample. f_ext_t_sigma is then that mean's noise. Needs
      #     episode_period <= actuators.thrusters.pwm_period. Isolation sweep, seeds 0-3
      #     x 50 contacts, right link / median max error per seed (pooled over the 200):
      #     with the bias taken off, 0.2 N: 100 100 100 96 % / 5.7 8.0 7.9 6.6 mm;
      #     0.3 N: 100 100 100 96 % / 5.3 6.5 7.4 6.0 mm (99.0 %, 6.1 mm); 0.5 N:
      #     100 98 100 96 % / 5.4 6.5 7.2 5.6 (98.5 %, 6.2); 0.75 N: 100 98 100 96 % /
      #     5.9 6.5 7.5 5.9 (98.5 %, 6.2). Held-out seeds 4 / 5 with 0.3 N: 96 % 6.7 mm /
      #     98 % 7.1 mm. With the bias kept (f_ext_t_bias_window: null), 0.75 N: 98 98 100
      #     94 % / 9.7 7.1 9.8 6.2 mm (97.5 %, 7.5 mm).
      #   filtered: each filtered residual sample, lagged like the others (session 10;
      #     3 N then: seeds 0-3 95.0 % pooled, median 13.0 7.9 11.9 8.7 mm). A lower value
      #     over-trusts f_ext_t there (link1 contacts taken for the base or link2).
      f_ext_t_sigma: [0.3, 0.3, 0.3]
      f_ext_t_rows: period_mean
      # period_mean: f_ext_t's bias, the mean of its period means over this window before
      # the alarm [start, end] [s] (no contact acts then; the end keeps a slow
      # detection's onset out), taken off the episode's; null: kept
      f_ext_t_bias_window: [0.6, 0.1]
      # The reported force (/isolator/contact force, the escape direction f_hat_t of eq.
      # 59, tau_hat_ext of eq. 61), a pure force at the isolated point fitted to:
      #   sample: this sample's m_ext_c and tau* rows (eq. 25 with the point known, the
      #     paper's);
      #   sample_and_period_mean: those and the episode's newest f_ext_t period mean
      #     (bias off, times the residual's rise) as three rows of noise f_ext_t_sigma
      #     (until the episode's first period mean, and with f_ext_t_rows: filtered or
      #     f_ext_t_sigma: null, which give none, as sample; the newest mean is of a
      #     period that ended up to 50 ms ago, more when camera periods are skipped).
      #     The moment rows alone pin a force on a short lever arm poorly (the base,
      #     link1, link2); f_ext_t measures it directly. `spacebot sweep reaction`
      #     (session 33, 100 ms latch; fixed seeds 0-2, drifting and free 0-1; the same
      #     contacts, links and points either way), escape direction error median / p90
      #     against sample: fixed 8.3 / 22 deg against 13.8 / 51 (link2 9.5 against
      #     41), impulse max 0.45 against 4.2 N s; drifting 3.2 / 12.5 against 6.6 / 50
      #     (link1 5.7 against 49, link2 5.1 against 33), impulse p90 8.4 against 11.2 N
      #     s, mean 3.0 against 4.2, reactions more than doubling the impulse 1 against
      #     4; free 6.9 / 42 against 11.8 / 66 deg. observer_validation force error RMS
      #     0.260 against 0.289 N.
      force_estimate: sample_and_period_mean
      rank_tol: 1.0e-6          # relative singular value below which eq. (25) is rank deficient
