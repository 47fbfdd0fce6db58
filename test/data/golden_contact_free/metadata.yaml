rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    spacebot.commit: 0fb44f7ebd88cb90da748559a02227bf0461580f+changes
    spacebot.config.actuators.yaml: "# Actuators (paper Table 2 and section V.E).
      ROS 2 params file.\n/**:\n  ros__parameters:\n    actuators:\n      joints:\n\
      \        torque_limit: [20.0, 20.0, 20.0, 20.0, 10.0, 10.0, 5.0]   # saturation
      per arm joint [N m]\n      thrusters:\n        f_max: 4.0                # force
      of one open thruster [N]\n        pwm_period: 0.05          # [s]\n        valve_delay:
      8.0e-3       # opening and closing delay of the valve [s]\n        min_on_time:
      2.0e-3       # dead zone: on-times below this open nothing [s]\n        tau_rise:
      1.5e-3          # first-order time constant, rising [s]\n        tau_fall: 3.0e-3\
      \          # first-order time constant, falling [s]\n        # 12 thrusters,
      two per direction, placed symmetrically about B so each pair\n        # gives
      a pure force along +-x, +-y, +-z of B. position_b [m], direction_b: unit\n \
      \       # vector of the force on the spacecraft, B frame.\n        units:\n\
      \          t01: {position_b: [-0.6, 0.0, 0.3], direction_b: [1.0, 0.0, 0.0]}\n\
      \          t02: {position_b: [-0.6, 0.0, -0.3], direction_b: [1.0, 0.0, 0.0]}\n\
      \          t03: {position_b: [0.6, 0.0, 0.3], direction_b: [-1.0, 0.0, 0.0]}\n\
      \          t04: {position_b: [0.6, 0.0, -0.3], direction_b: [-1.0, 0.0, 0.0]}\n\
      \          t05: {position_b: [0.3, -0.6, 0.0], direction_b: [0.0, 1.0, 0.0]}\n\
      \          t06: {position_b: [-0.3, -0.6, 0.0], direction_b: [0.0, 1.0, 0.0]}\n\
      \          t07: {position_b: [0.3, 0.6, 0.0], direction_b: [0.0, -1.0, 0.0]}\n\
      \          t08: {position_b: [-0.3, 0.6, 0.0], direction_b: [0.0, -1.0, 0.0]}\n\
      \          t09: {position_b: [0.0, 0.3, -0.6], direction_b: [0.0, 0.0, 1.0]}\n\
      \          t10: {position_b: [0.0, -0.3, -0.6], direction_b: [0.0, 0.0, 1.0]}\n\
      \          t11: {position_b: [0.4, 0.4, 0.6], direction_b: [0.0, 0.0, -1.0]}\n\
      \          t12: {position_b: [-0.4, -0.4, 0.6], direction_b: [0.0, 0.0, -1.0]}\n\
      \      vscmg:\n        count: 4\n        skew_angle: 0.9553166181245093   #
      pyramid skew beta = acos(1/sqrt(3)) [rad] (54.74 deg)\n        position_b: [0.0,
      0.0, -0.3]     # cluster centre in B [m] (rotor CoMs; masses are in the base,
      paper eq. 65)\n        # Table 2. Wheel alone (w*) and the gimbal-wheel structure
      (g*) about the spin (s),\n        # transverse (t) and gimbal (g) axes [kg m^2];
      the gimbal frame alone carries g* - w*.\n        wheel_inertia_stg: [0.042,
      0.024, 0.024]\n        gimbal_wheel_inertia_stg: [0.093, 0.054, 0.054]\n   \
      \     # Sized for the task (the paper gives no VSCMG momentum): a 12 N contact
      on the arm\n        # makes ~14 N m about C; at 500 rad/s (h = 21 N m s) and
      2 rad/s the pyramid gives\n        # ~48 N m about x or y, ~85 N m about z.\n\
      \        nominal_wheel_speed: 500.0       # [rad/s] (about 4800 rpm; h = 21
      N m s per wheel)\n        # Inner servo loops (ours; the paper gives none):
      gimbal-rate loop, proportional\n        # with this bandwidth; wheel torque
      = I_ws * commanded acceleration (feed-forward).\n        gimbal_rate_bandwidth:
      100.0     # [rad/s]\n        gimbal_torque_limit: 5.0         # [N m]\n    \
      \    wheel_torque_limit: 0.5          # [N m]\n        gimbal_rate_limit: 2.0\
      \           # [rad/s]\n        wheel_speed_limits: [200.0, 800.0]  # [rad/s]\n"
    spacebot.config.control.yaml: "# Controllers, mode switcher and allocation (paper
      sections V, VI.A). ROS 2 params file.\n/**:\n  ros__parameters:\n    control:\n\
      \      # Reaction / hold law, eqs. (35a)-(37), section VI.A gains.\n      k_c:
      100.0                # CoM stiffness [N/m]\n      d_c: 250.0               \
      \ # CoM damping [N s/m]\n      k_att: 750.0              # attitude stiffness
      K_eps [N m/rad]\n      d_att: 300.0              # attitude damping D_omega
      [N m s/rad]\n      k_q: [70.0, 70.0, 70.0, 70.0, 1.0, 1.0, 0.2]     # joint
      stiffness [N m/rad]\n      d_q: [10.5, 10.5, 10.5, 10.5, 0.7, 0.7, 0.04]   \
      \ # joint damping [N m s/rad]\n      bounce_com: 0.60          # Delta_p_tc
      of eq. (59) [m]\n      bounce_joints: 0.26       # Delta_q of eq. (60) [rad]\n\
      \      # Until the escape estimate is latched (mode_switcher.escape_settle_time),
      the joints\n      # go back along the motion they had at the switch: q_d = q_td
      - retreat_time qdot [s]\n      # (0: hold the detection pose; never longer than
      bounce_joints). Beyond the paper.\n      # `spacebot sweep reaction`, seeds
      0-2, 100 ms latch: 0 / 0.1 / 0.2 s give a median\n      # impulse of 0.275 /
      0.220 / 0.176 N s, a mean of 0.344 / 0.291 / 0.296, and 2 / 3 /\n      # 4 of
      120 escapes into the obstacle (a contact that ends sooner leaves the isolator\n\
      \      # fewer samples).\n      retreat_time: 0.1\n      # Speed limit of the
      CoM's approach to its setpoint in (35a) [m/s] (beyond the\n      # paper; null:
      (35a) as written): f_t = d_c (v_ref - v_c), v_ref = k_c (p_tc_d -\n      # p_tc)
      / d_c clipped to this in norm, i.e. (35a) itself while the setpoint is\n   \
      \   # within d_c v / k_c (0.25 m at 0.1 m/s). The paper's 0.6 m escape otherwise\n\
      \      # peaks at 0.147 m/s on collision_handling (24 N s carried into whatever
      is in\n      # the way). Off: on the reaction sweeps it gains nothing (README,
      Known issues).\n      com_speed_limit: null\n      # Nominal coordinated controller
      (ee_trapezoid task, section V.D / ref. [29]).\n      ik_gain: 5.0          \
      \    # end-effector position/orientation error feedback [1/s]\n      ik_damping:
      1.0e-3        # damped least squares on the circumcentroidal Jacobian [-]\n\
      \      nominal_k_q: [300.0, 300.0, 200.0, 200.0, 10.0, 10.0, 2.0]   # joint
      tracking stiffness [N m/rad]\n      # Joint tracking damping chosen for a delay
      margin of two ticks: the smallest\n      # worst-case spectral radius of the
      sampled joint PD loop over 0, 1 and 2 ticks of\n      # time.actuation_delay_ticks,
      on the free-floating arm inertia along the\n      # contact_free_motion path
      (control/margin.py; the model is checked against the\n      # simulation in
      test/test_control.py): <= 0.981 per tick up to two ticks, unstable\n      #
      at three. Robustness in the model: at one tick stable for arm inertia 0.6-1.2x\n\
      \      # and any one gain +-10%; at two ticks only nominally (unstable at 0.9x
      inertia).\n      # Joint-by-joint damping ratios mislead here (joints 3-6 couple):
      at the\n      # initial configuration they are 1.07, 0.67, 0.34, 0.39, 0.38,
      0.40, 1.94. Earlier\n      # values: 30, 30, 20, 20, 1, 1, 0.2 (25 Hz oscillation
      at one tick of delay), then\n      # 15, 30, 10, 10, 1, 1, 0.2 (one tick, unstable
      there at 0.8x inertia; oscillation\n      # at two).\n      nominal_d_q: [17.0,
      28.0, 5.7, 7.6, 0.44, 0.3, 0.3]          # joint tracking damping [N m s/rad]\n\
      \      # Bumpless switching: the commanded joint torque and base wrench change
      by at most\n      # this rate [N m/s, N/s]; a mode switch therefore never jumps.\n\
      \      joint_torque_rate_limit: 200.0\n      base_force_rate_limit: 400.0\n\
      \      base_torque_rate_limit: 400.0\n      # Non-finite estimate or setpoint:
      hold the last command this many ticks, then\n      # command zero base force
      and hold the attitude.\n      bad_input_hold_ticks: 1\n    mode_switcher:\n\
      \      # Latch the escape force estimate (eqs. 59-61) this long after detection
      [s] (0: the\n      # first sample, as the paper). Until then the reaction holds
      the detection pose\n      # (less control.retreat_time).\n      # 0.1 from `spacebot
      sweep reaction` (seeds 0 and 1, 40 obstacle contacts each;\n      # session
      30): at 20 ms 12 of 80 escapes were more than 90 deg off the contact\n     \
      \ # force, into the obstacle (impulse up to 28.5 N s, more than without reaction;
      7\n      # still pressed against it 3 s later); at 100 ms 1 of 80 and none pressed,
      the\n      # impulse's mean 2.42 -> 0.35 N s, its largest 28.5 -> 4.0, its median
      0.14 -> 0.27.\n      escape_settle_time: 0.1\n      # Beyond the paper: an estimate
      that holds no f_ext_t PWM-period mean yet\n      # (ContactEstimate.force_period_means
      0: link and force from m_ext_c and tau* alone,\n      # which take a push on
      link1, a short lever arm, for one on link3-4 with another\n      # force) is
      passed over for at most this much longer than escape_settle_time [s]\n     \
      \ # (0: latch it as it is). `spacebot sweep reaction` (session 34; fixed seeds
      0-2,\n      # drifting and free seeds 0-1; 12 / 14 / 13 of 120 / 80 / 76 latches
      waited, each\n      # under 50 ms): drifting escapes over 45 deg off 5 -> 0,
      angle p90 12.5 -> 5.8 deg,\n      # impulse max 27.6 -> 12.7 N s, mean 3.04
      -> 2.74, re-contacts 2 -> 0; free p90\n      # 41.6 -> 31.7 deg; the fixed obstacles'
      impulses unchanged. 0.1 gave the same\n      # rows: one PWM period (actuators.thrusters.pwm_period)
      is enough. An isolator that\n      # keeps no period means (isolator.f_ext_t_rows:
      filtered, no f_ext_t_sigma, or\n      # episode_window 0) is not waited for:
      its estimates say so\n      # (ContactEstimate.force_period_means_kept false).\n\
      \      escape_period_mean_wait: 0.05\n      # A new alarm while the reaction
      runs (the last one cleared: another contact) starts\n      # a new reaction
      from its own detection, CoM, joints and estimate (beyond the paper,\n      #
      whose reaction is one-shot: its CoM setpoint pushes on into the new obstacle).\n\
      \      # `spacebot sweep reaction --obstacle drifting` (seed 0, 40 contacts;
      session 31):\n      # robots still pressed at the end 4 -> 2, impulse p90 15.7
      -> 11.2 N s; free debris:\n      # 4 -> 2; the fixed-obstacle sweep (seed 0):
      every row the same.\n      react_to_new_alarm: true\n    allocation:\n     \
      \ thruster_torque_weight: 1.0   # weight of the zero-torque-about-B rows in
      the thruster LSQ [1/m]\n      sr_lambda0: 0.01              # singularity-robust
      inverse: lambda = l0 exp(-mu det(G G^T))\n      sr_mu: 10.0\n      wheel_speed_gain:
      0.5         # null motion pulling wheel speeds to nominal [1/s]\n      gimbal_null_gain:
      0.05        # null motion climbing the CMG manipulability [rad/s]\n"
    spacebot.config.observer.yaml: "# Momentum observer and isolator (paper section
      IV, eqs. 20-31, 72-73). ROS 2 params file.\n/**:\n  ros__parameters:\n    observer:\n\
      \      gain_f: 20.0              # K_f of eq. (20a) [1/s]\n      gain_m: 20.0\
      \              # K_m of eq. (72) [1/s]\n      gain_tau: 20.0            # K_tau
      of eq. (20c) [1/s]\n      # Detection thresholds, eq. (22): [m_ext_c x y z]
      [N m] then tau_ext_star per joint [N m].\n      thresholds: [0.5, 0.5, 0.5,
      0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3]\n      clear_hold_time: 0.5      # all components
      below threshold this long before the alarm clears [s]\n      # Force detection
      (beyond the paper; null: off): the alarm also activates when the\n      # mean
      of f_ext_t over a whole thruster PWM period (camera periods left out) reaches\n\
      \      # this norm [N]. It catches pushes on the base whose line passes near
      the CoM,\n      # which eq. (22) can miss (README, Known issues). Contact-free
      runs stay within\n      # 1.27 N (`spacebot sweep false-alarms`, 20 x 60 s;
      observer/residuals.py).\n      force_threshold: 3.0\n      # A longer gap in
      the input stream (dropped samples, a --realtime node behind) is not\n      #
      integrated on held inputs: the residuals decay over it and restart from its
      end [s]\n      # (1/K: the filter has forgotten most of its past by then anyway)\n\
      \      max_gap: 0.05\n      use_wrist_wrench: false   # subtract the measured
      wrist F/T wrench (planned EE contact, section VII; needs sensors.wrist_ft)\n\
      \    isolator:\n      # Expected noise std of each residual component [m_ext_c
      (3), tau_ext_star (n)]\n      # [N m]; isolation weights every component by
      its inverse (gyro-based m_ext_c is\n      # quieter than the torque-sensor-based
      tau*). Measured by `make calibrate` (its\n      # \"residual_sigma\": the std
      over four contact-free 30 s bags, hold and motion, noise\n      # and thrusters
      on). m_ext_c is 0.008-0.013 N m without the thrusters; their\n      # deviation
      from command adds ~0.03 N m about x and y while they hold station.\n      residual_sigma:
      [0.016, 0.018, 0.014, 0.044, 0.046, 0.045, 0.045, 0.045, 0.045, 0.045]\n   \
      \   # Episode likelihood (beyond the paper; 0 = the paper's per-sample choice):
      every link\n      # scored by eq. (30) summed over the samples of the last episode_window
      seconds, one\n      # kept every episode_period, the point fixed on the link
      and the force free per sample.\n      episode_window: 1.0       # [s]\n    \
      \  episode_period: 0.025     # [s]\n      # Model each sample's lag (beyond
      the paper): the force maps low-passed by the\n      # observer's own filter
      (eq. 21, gains above), so a robot moving during the contact\n      # does not
      bias the point. false: the current maps, as in eq. (30).\n      episode_lagged_maps:
      true\n      # Std of one thruster's force deviation from its command [N] (0:
      ignore), whitened out\n      # of the residual along the thrusters' columns
      (Isolator._whitening). Chosen by the\n      # isolation sweep (4 seeds x 50
      contacts, right link; the first three with the\n      # former m_ext_c sigma
      of 0.006; each +-1 contact, counted before a tie between two\n      # equally
      frequent links was broken deterministically): 0: 90 %, 0.2: 92.5 %,\n      #
      1.0: 94 %, 0.5: 95 % with either sigma. 0.5 N is ~10x the m_ext_c deviation
      the\n      # thrusters cause (0.36 N m modelled about x against 0.03 measured):
      the deviation\n      # is correlated over a PWM period and the episode takes
      its samples as independent,\n      # so a smaller value over-trusts m_ext_c
      and picks a wrong link more often (mostly\n      # link1 contacts taken for
      link2), although it places points on link3-link6 closer\n      # (0.06 N, m_ext_c
      sigma 0.010-0.013: 92 % right link; median max error per link\n      # 3-9 mm
      against 3-17 mm).\n      thrust_sigma: 0.5\n      # Fit f_ext_t too in the episode
      likelihood (beyond the paper, which leaves the\n      # translational residual
      out as noisy): its noise per axis [N] (T), or null (m_ext_c\n      # and tau*
      only). What its rows hold, f_ext_t_rows:\n      #   period_mean: the mean external
      force over each whole thruster PWM period that\n      #     holds no camera
      update, recovered exactly from the residual stream\n      #     (isolation._PeriodMeans),
      less the bias (f_ext_t_bias_window), times the\n      #     residual's rise
      since the onset. Over a period the thrusters' PWM deviation\n      #     cancels
      (0.01-0.2 N, sensor noise off); between camera updates the velocity\n      #\
      \     filter dead-reckons on the accelerometer: the mean is 0.15-0.8 N off the
      true\n      #     force (RMS per axis over 8 sweep contacts), mostly a bias
      (the accelerometer's,\n      #     not yet estimated: 0.3-0.5 N per axis), 0.16-0.5
      N without it, against 1.3-3.6\n      #     N for one filtered sample. f_ext_t_sigma
      is then that mean's noise. Needs\n      #     episode_period <= actuators.thrusters.pwm_period.
      Isolation sweep, seeds 0-3\n      #     x 50 contacts, right link / median max
      error per seed (pooled over the 200):\n      #     with the bias taken off,
      0.2 N: 100 100 100 96 % / 5.7 8.0 7.9 6.6 mm;\n      #     0.3 N: 100 100 100
      96 % / 5.3 6.5 7.4 6.0 mm (99.0 %, 6.1 mm); 0.5 N:\n      #     100 98 100 96
      % / 5.4 6.5 7.2 5.6 (98.5 %, 6.2); 0.75 N: 100 98 100 96 % /\n      #     5.9
      6.5 7.5 5.9 (98.5 %, 6.2). Held-out seeds 4 / 5 with 0.3 N: 96 % 6.7 mm /\n\
      \      #     98 % 7.1 mm. With the bias kept (f_ext_t_bias_window: null), 0.75
      N: 98 98 100\n      #     94 % / 9.7 7.1 9.8 6.2 mm (97.5 %, 7.5 mm).\n    \
      \  #   filtered: each filtered residual sample, lagged like the others (session
      10;\n      #     3 N then: seeds 0-3 95.0 % pooled, median 13.0 7.9 11.9 8.7
      mm). A lower value\n      #     over-trusts f_ext_t there (link1 contacts taken
      for the base or link2).\n      f_ext_t_sigma: [0.3, 0.3, 0.3]\n      f_ext_t_rows:
      period_mean\n      # period_mean: f_ext_t's bias, the mean of its period means
      over this window before\n      # the alarm [start, end] [s] (no contact acts
      then; the end keeps a slow\n      # detection's onset out), taken off the episode's;
      null: kept\n      f_ext_t_bias_window: [0.6, 0.1]\n      # The reported force
      (/isolator/contact force, the escape direction f_hat_t of eq.\n      # 59, tau_hat_ext
      of eq. 61), a pure force at the isolated point fitted to:\n      #   sample:
      this sample's m_ext_c and tau* rows (eq. 25 with the point known, the\n    \
      \  #     paper's);\n      #   sample_and_period_mean: those and the episode's
      newest f_ext_t period mean\n      #     (bias off, times the residual's rise)
      as three rows of noise f_ext_t_sigma\n      #     (until the episode's first
      period mean, and with f_ext_t_rows: filtered or\n      #     f_ext_t_sigma:
      null, which give none, as sample; the newest mean is of a\n      #     period
      that ended up to 50 ms ago, more when camera periods are skipped).\n      #\
      \     The moment rows alone pin a force on a short lever arm poorly (the base,\n\
      \      #     link1, link2); f_ext_t measures it directly. `spacebot sweep reaction`\n\
      \      #     (session 33, 100 ms latch; fixed seeds 0-2, drifting and free 0-1;
      the same\n      #     contacts, links and points either way), escape direction
      error median / p90\n      #     against sample: fixed 8.3 / 22 deg against 13.8
      / 51 (link2 9.5 against\n      #     41), impulse max 0.45 against 4.2 N s;
      drifting 3.2 / 12.5 against 6.6 / 50\n      #     (link1 5.7 against 49, link2
      5.1 against 33), impulse p90 8.4 against 11.2 N\n      #     s, mean 3.0 against
      4.2, reactions more than doubling the impulse 1 against\n      #     4; free
      6.9 / 42 against 11.8 / 66 deg. observer_validation force error RMS\n      #\
      \     0.260 against 0.289 N.\n      force_estimate: sample_and_period_mean\n\
      \      rank_tol: 1.0e-6          # relative singular value below which eq. (25)
      is rank deficient\n"
    spacebot.config.robot.yaml: "# Robot model used by every node (ROS 2 params file;
      the cores read the same file).\n/**:\n  ros__parameters:\n    robot:\n     \
      \ urdf: robot.urdf              # relative to this file's directory\n      base_link:
      base_link\n      arm_joints: [joint1, joint2, joint3, joint4, joint5, joint6,
      joint7]\n      contact_links: [base_link, link1, link2, link3, link4, link5,
      link6, link7]\n      ee_link: link7\n      ee_offset: [0.0, 0.0, 0.02]   # end-effector
      point in ee_link (flange face) [m]\n"
    spacebot.config.robot_description.yaml: "# Input of the URDF generator (python
      -m spacebot.model.urdf_gen): the paper's Table 1.\n# config/robot.urdf is generated
      from this file and committed; a test checks they agree.\n# Units: lengths [m],
      masses [kg], inertias [kg m^2] about the link CoM in the link frame.\nbase:\n\
      \  name: base_link\n  size: [1.2, 1.2, 1.2]        # cube centred on its frame
      (frame B at the base CoM)\n  mass: 150.0\n  inertia: [15.0, 21.8, 18.8]  # Ix
      Iy Iz\nmount:                          # joint1 frame in base_link: the arm
      sits on the +z face\n  xyz: [0.0, 0.0, 0.6]\n  rpy: [0.0, 0.0, 0.0]\nlink_radius:
      0.04               # collision cylinder radius of every arm link [m]\nflange_length:
      0.02             # length of link7's collision cylinder (Table 1 gives l7 =
      0)\njoint_limit: 3.1                # |q| limit written in the URDF [rad] (not
      enforced by the plant)\njoint_effort: 20.0              # URDF effort limit
      [N m] (the allocator's saturation lives in actuators.yaml)\njoint_velocity:
      2.0             # URDF velocity limit [rad/s]\n# Joint axes alternate roll (z)
      / pitch (y), as in a 7-DoF light-weight arm.\nlinks:\n  - {name: link1, joint:
      joint1, axis: z, length: 0.20, mass: 2.71, inertia: [0.023, 0.023, 0.005]}\n\
      \  - {name: link2, joint: joint2, axis: y, length: 0.20, mass: 2.71, inertia:
      [0.026, 0.026, 0.052]}\n  - {name: link3, joint: joint3, axis: z, length: 0.20,
      mass: 2.54, inertia: [0.014, 0.014, 0.005]}\n  - {name: link4, joint: joint4,
      axis: y, length: 0.20, mass: 2.50, inertia: [0.028, 0.028, 0.005]}\n  - {name:
      link5, joint: joint5, axis: z, length: 0.19, mass: 1.30, inertia: [0.026, 0.026,
      0.026]}\n  - {name: link6, joint: joint6, axis: y, length: 0.12, mass: 1.57,
      inertia: [0.003, 0.003, 0.003]}\n  - {name: link7, joint: joint7, axis: z, length:
      0.00, mass: 0.20, inertia: [0.003, 0.003, 0.003]}\n# Deviation from Table 1:
      link 2's Iz is 0.053 there, which breaks the triangle inequality\n# (Ix + Iy
      = 0.052 < Iz) -- no rigid body has that inertia, and MuJoCo rejects it. We use\n\
      # the closest physical value, 0.052. Each link's CoM sits at mid-length on its
      +z axis\n# (link7: mid-flange, 0.01 m).\n"
    spacebot.config.sensors.yaml: "# Sensor models (paper section VI.B, Table 3).
      ROS 2 params file.\n# Continuous-time densities are marked \"density\"; the
      models discretise them for the\n# sample time (white: sigma / sqrt(dt); random
      walk: sigma * sqrt(dt)).\n/**:\n  ros__parameters:\n    sensors:\n      imu:\n\
      \        position_b: [0.0, 0.0, 0.0]     # IMU location in B [m]\n        gyro_arw:
      3.16e-7               # sigma_omega, angle random walk density [rad/s^(1/2)]
      (0.316 urad/s^1/2)\n        gyro_bias_rw: 3.162e-10         # sigma_b_omega,
      bias random walk density [rad/s^(3/2)] (3.162e-4 urad/s^3/2)\n        gyro_bias_0:
      4.722e-7           # b_omega_0 [rad/s] (0.0017 rad/h); per axis, random sign\n\
      \        accel_vrw: 9.81e-5              # sigma_a, velocity random walk density
      [m/s^(3/2)]\n        accel_bias_rw: 6.0e-5           # sigma_b_a, bias random
      walk density [m/s^(5/2)]\n        accel_bias_0: 0.003             # b_a_0 [m/s^2];
      per axis, random sign\n      encoders:\n        sigma_q: 5.0e-5            \
      \     # white, per sample [rad]\n        sigma_qdot: 1.0e-4              # white,
      per sample [rad/s]\n      torque_sensors:\n        sigma_tau: 0.2          \
      \        # standard deviation of the uniform noise [N m] (half-width 0.2*sqrt(3))\n\
      \      camera:\n        sigma: 0.005                    # stationary sigma of
      p_bt noise, eq. (77) [m]\n        correlation_time: 1.0           # T of eq.
      (77) [s] (the paper gives none)\n      star_tracker:\n        sigma: 1.04e-4\
      \                  # stationary sigma of each attitude-error angle, eq. (77)
      [rad]\n        correlation_time: 1.0           # [s]\n      vscmg:         \
      \                   # ours: small white noise per sample\n        sigma_gimbal_angle:
      2.0e-5      # [rad]\n        sigma_gimbal_rate: 1.0e-4       # [rad/s]\n   \
      \     sigma_wheel_speed: 1.0e-3       # [rad/s]\n      wrist_ft:           \
      \              # optional wrist force/torque sensor at the EE link origin (section
      VII)\n        enabled: false\n        sigma_force: 0.05               # white,
      per sample [N]\n        sigma_torque: 0.005             # white, per sample
      [N m]\n"
    spacebot.config.sim.yaml: "# Time scheme and plant (ROS 2 params file). See README
      \"How time works\".\n/**:\n  ros__parameters:\n    time:\n      plant_rate:
      1000          # plant integration steps per second [Hz] (RK4)\n      control_rate:
      200         # control tick: fast sensors, filters, observer, controller [Hz]\n\
      \      slow_rate: 3              # star tracker and camera [Hz]\n      alarm_rate:
      10            # re-publication of /observer/alarm and /control/mode [Hz]\n \
      \     diagnostics_rate: 1       # [Hz]\n      # output latency of the flight
      computer [ticks]: the command computed from the\n      # samples of t_k is applied
      from t_{k+D} (0: at once, the paper's loop). The loop\n      # tolerates 1 (and
      then lock-step launch pipelines two ticks), not 2 (README \"How\n      # time
      works\").\n      actuation_delay_ticks: 0\n      # ticks from the mode switcher's
      output (/control/escape: mode, reaction latch) to\n      # the controller that
      uses it [ticks]: 1 runs fault detection (observer, isolator,\n      # mode switcher)
      beside the control chain, and the reaction starts one tick (5 ms)\n      # after
      the mode switch; 0: the controller waits for this tick's mode (the paper's\n\
      \      # loop, one serial chain) (README \"How time works\")\n      escape_delay_ticks:
      1\n    plant:\n      # --realtime only: on a deadline miss the actuators hold
      the last command that came\n      # in time (no new thruster pulse) for at most
      this long after its tick, then go safe\n      # (zero joint torques and wheel
      accelerations, gimbals held, thrusters off) [s]\n      realtime_command_timeout:
      0.05\n      initial:                  # defaults; a scenario's `initial` overrides\n\
      \        joint_positions: [0.0, 0.6, 0.0, -1.2, 0.0, 0.6, 0.0]   # [rad]\n \
      \       attitude: [0.0, 0.0, 0.0, 1.0]                        # x y z w, R_tb\n\
      \        joint_velocities: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0] # [rad/s]\n \
      \       base_angular_velocity: [0.0, 0.0, 0.0]                # omega_b [rad/s]\n\
      \        base_linear_velocity: [0.0, 0.0, 0.0]                 # v_b [m/s]\n\
      \        base_position: [0.0, 0.0, 0.0]                        # p_tb in T [m]\n\
      \        gimbal_angles: [0.0, 0.0, 0.0, 0.0]                   # [rad]\n"
    spacebot.duration_s: '4.0'
    spacebot.runner: sim
    spacebot.scenario: config/scenarios/free_floating.yaml
    spacebot.scenario_text: "# Contact-free free floating: no control, thrusters off,
      arm and VSCMG moved by an\n# open-loop sinusoidal excitation. Linear and angular
      momentum are conserved, so the\n# system CoM must not move (the plant acceptance
      check reads it back from the bag).\nname: free_floating\nduration: 20.0\nseed:
      1\nnoise: true\nactuator_nonidealities: true\ncontroller: none\nexcitation:\n\
      \  frequency: 0.25                                          # [Hz]\n  joint_torque:
      [0.3, 0.3, 0.15, 0.15, 0.01, 0.01, 0.002]  # [N m]\n  gimbal_rate: [0.02, 0.02,
      0.02, 0.02]                    # [rad/s]\n  wheel_accel: [1.0, 1.0, 1.0, 1.0]\
      \                        # [rad/s^2]\ncontacts: []\n"
    spacebot.seed: '1'
  duration:
    nanoseconds: 4000000000
  files:
  - duration:
      nanoseconds: 4000000000
    message_count: 17729
    path: golden_contact_free.mcap
    starting_time:
      nanoseconds_since_epoch: 0
  message_count: 17729
  relative_file_paths:
  - golden_contact_free.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 0
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 801
    topic_metadata:
      name: /clock
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 100
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: rosgraph_msgs/msg/Clock
      type_description_hash: 
        RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564
  - message_count: 801
    topic_metadata:
      name: /plant/base_odometry
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: nav_msgs/msg/Odometry
      type_description_hash: 
        RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0
  - message_count: 801
    topic_metadata:
      name: /plant/joint_states
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  - message_count: 801
    topic_metadata:
      name: /plant/com
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: geometry_msgs/msg/PointStamped
      type_description_hash: 
        RIHS01_4c0296af86e01e562e9e0405d138a01537247580076c58ea38d7923ac1045897
  - message_count: 801
    topic_metadata:
      name: /plant/contact_truth
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: spacebot_msgs/msg/ContactTruth
      type_description_hash: 
        RIHS01_ba1d6f5786de6bbc6f1f59fe13ca9dcdec48f34046b7e99b2d417f21b8635c19
  - message_count: 801
    topic_metadata:
      name: /plant/vscmg_state
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: spacebot_msgs/msg/VscmgState
      type_description_hash: 
        RIHS01_17b733d69deeecb6be51de62e9a2a1fc4d832e77c6069df42c2f8fcca32d4d72
  - message_count: 801
    topic_metadata:
      name: /plant/thruster_state
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: spacebot_msgs/msg/ThrusterState
      type_description_hash: 
        RIHS01_42632628ad09430e76ba6f5e87aeca3377af3e2755026d7fd029cb318a9a783a
  - message_count: 801
    topic_metadata:
      name: /plant/accel
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: geometry_msgs/msg/AccelStamped
      type_description_hash: 
        RIHS01_ef1df9eabae0a708cc049a061ebcddc4e2a5f745730100ba680e086a9698b165
  - message_count: 801
    topic_metadata:
      name: /plant/wrist_wrench
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: geometry_msgs/msg/WrenchStamped
      type_description_hash: 
        RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77
  - message_count: 801
    topic_metadata:
      name: /sensors/imu
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: sensor_msgs/msg/Imu
      type_description_hash: 
        RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b
  - message_count: 0
    topic_metadata:
      name: /sensors/wrist_wrench
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: geometry_msgs/msg/WrenchStamped
      type_description_hash: 
        RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77
  - message_count: 13
    topic_metadata:
      name: /sensors/star_tracker
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: geometry_msgs/msg/QuaternionStamped
      type_description_hash: 
        RIHS01_381add86c6c3160644d228ca342182c7fd6c7fab11c7a85ad817a9cc22dbac6e
  - message_count: 13
    topic_metadata:
      name: /sensors/camera/target_position
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: geometry_msgs/msg/PointStamped
      type_description_hash: 
        RIHS01_4c0296af86e01e562e9e0405d138a01537247580076c58ea38d7923ac1045897
  - message_count: 801
    topic_metadata:
      name: /sensors/joint_states
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  - message_count: 801
    topic_metadata:
      name: /sensors/vscmg
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: spacebot_msgs/msg/VscmgState
      type_description_hash: 
        RIHS01_17b733d69deeecb6be51de62e9a2a1fc4d832e77c6069df42c2f8fcca32d4d72
  - message_count: 801
    topic_metadata:
      name: /estimation/attitude
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: geometry_msgs/msg/QuaternionStamped
      type_description_hash: 
        RIHS01_381add86c6c3160644d228ca342182c7fd6c7fab11c7a85ad817a9cc22dbac6e
  - message_count: 801
    topic_metadata:
      name: /estimation/gyro_bias
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: geometry_msgs/msg/Vector3Stamped
      type_description_hash: 
        RIHS01_d4829622288cbb443886e7ea94ea5671a3b1be6bab4ad04224432a65f7d7887a
  - message_count: 801
    topic_metadata:
      name: /estimation/velocity
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: geometry_msgs/msg/TwistStamped
      type_description_hash: 
        RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64
  - message_count: 801
    topic_metadata:
      name: /estimation/target_position
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: geometry_msgs/msg/PointStamped
      type_description_hash: 
        RIHS01_4c0296af86e01e562e9e0405d138a01537247580076c58ea38d7923ac1045897
  - message_count: 801
    topic_metadata:
      name: /observer/residual
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: spacebot_msgs/msg/Residual
      type_description_hash: 
        RIHS01_6f9bd77fa3139791c912b5722caf3e4416661a43f3c04d49c1a73e46d3caacc9
  - message_count: 41
    topic_metadata:
      name: /observer/alarm
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 1
        durability: transient_local
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: spacebot_msgs/msg/CollisionAlarm
      type_description_hash: 
        RIHS01_303ecce89933ba3e145138ce8929af7e2522c22d5e2a88fe1ea55727393c3137
  - message_count: 801
    topic_metadata:
      name: /isolator/contact
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: spacebot_msgs/msg/ContactEstimate
      type_description_hash: 
        RIHS01_b0c6215f250f21e571b73c0ceda8100e49f395cba3ab823db6b4199a660d7c3d
  - message_count: 41
    topic_metadata:
      name: /control/mode
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 1
        durability: transient_local
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: spacebot_msgs/msg/ControlMode
      type_description_hash: 
        RIHS01_48ad38668d5014df350e29a528e8a5243ea14bc1aaba4235ec219abbb7a3a8f2
  - message_count: 801
    topic_metadata:
      name: /control/escape
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: spacebot_msgs/msg/EscapeDirections
      type_description_hash: 
        RIHS01_85092d679503f2646a44734170bd453773f3b4cc418f728169a713264a48f445
  - message_count: 801
    topic_metadata:
      name: /control/wrench
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: spacebot_msgs/msg/ControlWrench
      type_description_hash: 
        RIHS01_2b93eb4b58ef952ea60d46fcdf6e6ef472d46f8ebf6ff6da7025facbbeaf051f
  - message_count: 801
    topic_metadata:
      name: /actuators/command
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 100
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: spacebot_msgs/msg/ActuatorCommand
      type_description_hash: 
        RIHS01_e9b15fbb76bca924c891b9bdae734700fa666217d3f4dec99b80cbca80bf1a67
  - message_count: 800
    topic_metadata:
      name: /actuators/applied
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 100
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: spacebot_msgs/msg/ActuatorCommand
      type_description_hash: 
        RIHS01_e9b15fbb76bca924c891b9bdae734700fa666217d3f4dec99b80cbca80bf1a67
  version: 9
