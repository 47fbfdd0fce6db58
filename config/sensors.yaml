# Sensor models (paper section VI.B, Table 3). ROS 2 params file.
# Continuous-time densities are marked "density"; the models discretise them for the
# sample time (white: sigma / sqrt(dt); random walk: sigma * sqrt(dt)).
/**:
  ros__parameters:
    sensors:
      imu:
        position_b: [0.0, 0.0, 0.0]     # IMU location in B [m]
        gyro_arw: 3.16e-7               # sigma_omega, angle random walk density [rad/s^(1/2)] (0.316 urad/s^1/2)
        gyro_bias_rw: 3.162e-10         # sigma_b_omega, bias random walk density [rad/s^(3/2)] (3.162e-4 urad/s^3/2)
        gyro_bias_0: 4.722e-7           # b_omega_0 [rad/s] (0.0017 rad/h); per axis, random sign
        accel_vrw: 9.81e-5              # sigma_a, velocity random walk density [m/s^(3/2)]
        accel_bias_rw: 6.0e-5           # sigma_b_a, bias random walk density [m/s^(5/2)]
        accel_bias_0: 0.003             # b_a_0 [m/s^2]; per axis, random sign
      encoders:
        sigma_q: 5.0e-5                 # white, per sample [rad]
        sigma_qdot: 1.0e-4              # white, per sample [rad/s]
      torque_sensors:
        sigma_tau: 0.2                  # standard deviation of the uniform noise [N m] (half-width 0.2*sqrt(3))
      camera:
        sigma: 0.005                    # stationary sigma of p_bt noise, eq. (77) [m]
        correlation_time: 1.0           # T of eq. (77) [s] (the paper gives none)
      star_tracker:
        sigma: 1.04e-4                  # stationary sigma of each attitude-error angle, eq. (77) [rad]
        correlation_time: 1.0           # [s]
      vscmg:                            # ours: small white noise per sample
        sigma_gimbal_angle: 2.0e-5      # [rad]
        sigma_gimbal_rate: 1.0e-4       # [rad/s]
        sigma_wheel_speed: 1.0e-3       # [rad/s]
      wrist_ft:                         # optional wrist force/torque sensor at the EE link origin (section VII)
        enabled: false
        sigma_force: 0.05               # white, per sample [N]
        sigma_torque: 0.005             # white, per sample [N m]
