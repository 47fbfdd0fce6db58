# Actuators (paper Table 2 and section V.E). ROS 2 params file.
/**:
  ros__parameters:
    actuators:
      joints:
        torque_limit: [20.0, 20.0, 20.0, 20.0, 10.0, 10.0, 5.0]   # saturation per arm joint [N m]
      thrusters:
        f_max: 4.0                # force of one open thruster [N]
        pwm_period: 0.05          # [s]
        valve_delay: 8.0e-3       # opening and closing delay of the valve [s]
        min_on_time: 2.0e-3       # dead zone: on-times below this open nothing [s]
        tau_rise: 1.5e-3          # first-order time constant, rising [s]
        tau_fall: 3.0e-3          # first-order time constant, falling [s]
        # 12 thrusters, two per direction, placed symmetrically about B so each pair
        # gives a pure force along +-x, +-y, +-z of B. position_b [m], direction_b: unit
        # vector of the force on the spacecraft, B frame.
        units:
          t01: {position_b: [-0.6, 0.0, 0.3], direction_b: [1.0, 0.0, 0.0]}
          t02: {position_b: [-0.6, 0.0, -0.3], direction_b: [1.0, 0.0, 0.0]}
          t03: {position_b: [0.6, 0.0, 0.3], direction_b: [-1.0, 0.0, 0.0]}
          t04: {position_b: [0.6, 0.0, -0.3], direction_b: [-1.0, 0.0, 0.0]}
          t05: {position_b: [0.3, -0.6, 0.0], direction_b: [0.0, 1.0, 0.0]}
          t06: {position_b: [-0.3, -0.6, 0.0], direction_b: [0.0, 1.0, 0.0]}
          t07: {position_b: [0.3, 0.6, 0.0], direction_b: [0.0, -1.0, 0.0]}
          t08: {position_b: [-0.3, 0.6, 0.0], direction_b: [0.0, -1.0, 0.0]}
          t09: {position_b: [0.0, 0.3, -0.6], direction_b: [0.0, 0.0, 1.0]}
          t10: {position_b: [0.0, -0.3, -0.6], direction_b: [0.0, 0.0, 1.0]}
          t11: {position_b: [0.4, 0.4, 0.6], direction_b: [0.0, 0.0, -1.0]}
          t12: {position_b: [-0.4, -0.4, 0.6], direction_b: [0.0, 0.0, -1.0]}
      vscmg:
        count: 4
        skew_angle: 0.9553166181245093   # pyramid skew beta = acos(1/sqrt(3)) [rad] (54.74 deg)
        position_b: [0.0, 0.0, -0.3]     # cluster centre in B [m] (rotor CoMs; masses are in the base, paper eq. 65)
        # Table 2. Wheel alone (w*) and the gimbal-wheel structure (g*) about the spin (s),
        # transverse (t) and gimbal (g) axes [kg m^2]; the gimbal frame alone carries g* - w*.
        wheel_inertia_stg: [0.042, 0.024, 0.024]
        gimbal_wheel_inertia_stg: [0.093, 0.054, 0.054]
        # Sized for the task (the paper gives no VSCMG momentum): a 12 N contact on the arm
        # makes ~14 N m about C; at 500 rad/s (h = 21 N m s) and 2 rad/s the pyramid gives
        # ~48 N m about x or y, ~85 N m about z.
        nominal_wheel_speed: 500.0       # [rad/s] (about 4800 rpm; h = 21 N m s per wheel)
        # Inner servo loops (ours; the paper gives none): gimbal-rate loop, proportional
        # with this bandwidth; wheel torque = I_ws * commanded acceleration (feed-forward).
        gimbal_rate_bandwidth: 100.0     # [rad/s]
        gimbal_torque_limit: 5.0         # [N m]
        wheel_torque_limit: 0.5          # [N m]
        gimbal_rate_limit: 2.0           # [rad/s]
        wheel_speed_limits: [200.0, 800.0]  # [rad/s]
