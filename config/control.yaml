# Controllers, mode switcher and allocation (paper sections V, VI.A). ROS 2 params file.
/**:
  ros__parameters:
    control:
      # Reaction / hold law, eqs. (35a)-(37), section VI.A gains.
      k_c: 100.0                # CoM stiffness [N/m]
      d_c: 250.0                # CoM damping [N s/m]
      k_att: 750.0              # attitude stiffness K_eps [N m/rad]
      d_att: 300.0              # attitude damping D_omega [N m s/rad]
      k_q: [70.0, 70.0, 70.0, 70.0, 1.0, 1.0, 0.2]     # joint stiffness [N m/rad]
      d_q: [10.5, 10.5, 10.5, 10.5, 0.7, 0.7, 0.04]    # joint damping [N m s/rad]
      bounce_com: 0.60          # Delta_p_tc of eq. (59) [m]
      bounce_joints: 0.26       # Delta_q of eq. (60) [rad]
      # Until the escape estimate is latched (mode_switcher.escape_settle_time), the joints
      # go back along the motion they had at the switch: q_d = q_td - retreat_time qdot [s]
      # (0: hold the detection pose; never longer than bounce_joints). Beyond the paper.
      # `spacebot sweep reaction`, seeds 0-2, 100 ms latch: 0 / 0.1 / 0.2 s give a median
      # impulse of 0.275 / 0.220 / 0.176 N s, a mean of 0.344 / 0.291 / 0.296, and 2 / 3 /
      # 4 of 120 escapes into the obstacle (a contact that ends sooner leaves the isolator
      # fewer samples).
      retreat_time: 0.1
      # Speed limit of the CoM's approach to its setpoint in (35a) [m/s] (beyond the
      # paper; null: (35a) as written): f_t = d_c (v_ref - v_c), v_ref = k_c (p_tc_d -
      # p_tc) / d_c clipped to this in norm, i.e. (35a) itself while the setpoint is
      # within d_c v / k_c (0.25 m at 0.1 m/s). The paper's 0.6 m escape otherwise
      # peaks at 0.147 m/s on collision_handling (24 N s carried into whatever is in
      # the way). Off: on the reaction sweeps it gains nothing (README, Known issues).
      com_speed_limit: null
      # Nominal coordinated controller (ee_trapezoid task, section V.D / ref. [29]).
      ik_gain: 5.0              # end-effector position/orientation error feedback [1/s]
      ik_damping: 1.0e-3        # damped least squares on the circumcentroidal Jacobian [-]
      nominal_k_q: [300.0, 300.0, 200.0, 200.0, 10.0, 10.0, 2.0]   # joint tracking stiffness [N m/rad]
      # Joint tracking damping chosen for a delay margin of two ticks: the smallest
      # worst-case spectral radius of the sampled joint PD loop over 0, 1 and 2 ticks of
      # time.actuation_delay_ticks, on the free-floating arm inertia along the
      # contact_free_motion path (control/margin.py; the model is checked against the
      # simulation in test/test_control.py): <= 0.981 per tick up to two ticks, unstable
      # at three. Robustness in the model: at one tick stable for arm inertia 0.6-1.2x
      # and any one gain +-10%; at two ticks only nominally (unstable at 0.9x inertia).
      # Joint-by-joint damping ratios mislead here (joints 3-6 couple): at the
      # initial configuration they are 1.07, 0.67, 0.34, 0.39, 0.38, 0.40, 1.94. Earlier
      # values: 30, 30, 20, 20, 1, 1, 0.2 (25 Hz oscillation at one tick of delay), then
      # 15, 30, 10, 10, 1, 1, 0.2 (one tick, unstable there at 0.8x inertia; oscillation
      # at two).
      nominal_d_q: [17.0, 28.0, 5.7, 7.6, 0.44, 0.3, 0.3]          # joint tracking damping [N m s/rad]
      # Bumpless switching: the commanded joint torque and base wrench change by at most
      # this rate [N m/s, N/s]; a mode switch therefore never jumps.
      joint_torque_rate_limit: 200.0
      base_force_rate_limit: 400.0
      base_torque_rate_limit: 400.0
      # Non-finite estimate or setpoint: hold the last command this many ticks, then
      # command zero base force and hold the attitude.
      bad_input_hold_ticks: 1
    mode_switcher:
      # Latch the escape force estimate (eqs. 59-61) this long after detection [s] (0: the
      # first sample, as the paper). Until then the reaction holds the detection pose
      # (less control.retreat_time).
      # 0.1 from `spacebot sweep reaction` (seeds 0 and 1, 40 obstacle contacts each;
      # session 30): at 20 ms 12 of 80 escapes were more than 90 deg off the contact
      # force, into the obstacle (impulse up to 28.5 N s, more than without reaction; 7
      # still pressed against it 3 s later); at 100 ms 1 of 80 and none pressed, the
      # impulse's mean 2.42 -> 0.35 N s, its largest 28.5 -> 4.0, its median 0.14 -> 0.27.
      escape_settle_time: 0.1
      # Beyond the paper: an estimate that holds no f_ext_t PWM-period mean yet
      # (ContactEstimate.force_period_means 0: link and force from m_ext_c and tau* alone,
      # which take a push on link1, a short lever arm, for one on link3-4 with another
      # force) is passed over for at most this much longer than escape_settle_time [s]
      # (0: latch it as it is). `spacebot sweep reaction` (session 34; fixed seeds 0-2,
      # drifting and free seeds 0-1; 12 / 14 / 13 of 120 / 80 / 76 latches waited, each
      # under 50 ms): drifting escapes over 45 deg off 5 -> 0, angle p90 12.5 -> 5.8 deg,
      # impulse max 27.6 -> 12.7 N s, mean 3.04 -> 2.74, re-contacts 2 -> 0; free p90
      # 41.6 -> 31.7 deg; the fixed obstacles' impulses unchanged. 0.1 gave the same
      # rows: one PWM period (actuators.thrusters.pwm_period) is enough. An isolator that
      # keeps no period means (isolator.f_ext_t_rows: filtered, no f_ext_t_sigma, or
      # episode_window 0) is not waited for: its estimates say so
      # (ContactEstimate.force_period_means_kept false).
      escape_period_mean_wait: 0.05
      # A new alarm while the reaction runs (the last one cleared: another contact) starts
      # a new reaction from its own detection, CoM, joints and estimate (beyond the paper,
      # whose reaction is one-shot: its CoM setpoint pushes on into the new obstacle).
      # `spacebot sweep reaction --obstacle drifting` (seed 0, 40 contacts; session 31):
      # robots still pressed at the end 4 -> 2, impulse p90 15.7 -> 11.2 N s; free debris:
      # 4 -> 2; the fixed-obstacle sweep (seed 0): every row the same.
      react_to_new_alarm: true
    allocation:
      thruster_torque_weight: 1.0   # weight of the zero-torque-about-B rows in the thruster LSQ [1/m]
      sr_lambda0: 0.01              # singularity-robust inverse: lambda = l0 exp(-mu det(G G^T))
      sr_mu: 10.0
      wheel_speed_gain: 0.5         # null motion pulling wheel speeds to nominal [1/s]
      gimbal_null_gain: 0.05        # null motion climbing the CMG manipulability [rad/s]
