# Contact-free station keeping for threshold calibration and the false-alarm sweep
# (issue 4): the hold controller (reaction law, zero bounce) stops an initial drift and
# tumble and keeps CoM, attitude and joints, so the thrusters fire with their delay,
# dead zone and lag (which the observer cannot know, Fig. 8) and the VSCMG steer, while a
# sinusoidal excitation moves the arm and the VSCMG. Noise on. Every alarm is false.
name: contact_free_hold
duration: 60.0
seed: 1
noise: true
actuator_nonidealities: true
controller: hold
initial:
  base_linear_velocity: [0.01, -0.005, 0.005]      # [m/s], B
  base_angular_velocity: [0.002, -0.001, 0.001]    # [rad/s], B
excitation:
  frequency: 0.2                                           # [Hz]
  joint_torque: [0.3, 0.3, 0.15, 0.15, 0.02, 0.02, 0.005]  # [N m]
  gimbal_rate: [0.02, 0.02, 0.02, 0.02]                    # [rad/s]
  wheel_accel: [1.0, 1.0, 1.0, 1.0]                        # [rad/s^2]
contacts: []
