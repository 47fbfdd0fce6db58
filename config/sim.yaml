# Time scheme and plant (ROS 2 params file). See README "How time works".
/**:
  ros__parameters:
    time:
      plant_rate: 1000          # plant integration steps per second [Hz] (RK4)
      control_rate: 200         # control tick: fast sensors, filters, observer, controller [Hz]
      slow_rate: 3              # star tracker and camera [Hz]
      alarm_rate: 10            # re-publication of /observer/alarm and /control/mode [Hz]
      diagnostics_rate: 1       # [Hz]
      # output latency of the flight computer [ticks]: the command computed from the
      # samples of t_k is applied from t_{k+D} (0: at once, the paper's loop). The loop
      # tolerates 1 (and then lock-step launch pipelines two ticks), not 2 (README "How
      # time works").
      actuation_delay_ticks: 0
      # ticks from the mode switcher's output (/control/escape: mode, reaction latch) to
      # the controller that uses it [ticks]: 1 runs fault detection (observer, isolator,
      # mode switcher) beside the control chain, and the reaction starts one tick (5 ms)
      # after the mode switch; 0: the controller waits for this tick's mode (the paper's
      # loop, one serial chain) (README "How time works")
      escape_delay_ticks: 1
    plant:
      # --realtime only: on a deadline miss the actuators hold the last command that came
      # in time (no new thruster pulse) for at most this long after its tick, then go safe
      # (zero joint torques and wheel accelerations, gimbals held, thrusters off) [s]
      realtime_command_timeout: 0.05
      initial:                  # defaults; a scenario's `initial` overrides
        joint_positions: [0.0, 0.6, 0.0, -1.2, 0.0, 0.6, 0.0]   # [rad]
        attitude: [0.0, 0.0, 0.0, 1.0]                        # x y z w, R_tb
        joint_velocities: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0] # [rad/s]
        base_angular_velocity: [0.0, 0.0, 0.0]                # omega_b [rad/s]
        base_linear_velocity: [0.0, 0.0, 0.0]                 # v_b [m/s]
        base_position: [0.0, 0.0, 0.0]                        # p_tb in T [m]
        gimbal_angles: [0.0, 0.0, 0.0, 0.0]                   # [rad]
