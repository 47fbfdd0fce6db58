# Contact-free free floating: no control, thrusters off, arm and VSCMG moved by an
# open-loop sinusoidal excitation. Linear and angular momentum are conserved, so the
# system CoM must not move (the plant acceptance check reads it back from the bag).
name: free_floating
duration: 20.0
seed: 1
noise: true
actuator_nonidealities: true
controller: none
excitation:
  frequency: 0.25                                          # [Hz]
  joint_torque: [0.3, 0.3, 0.15, 0.15, 0.01, 0.01, 0.002]  # [N m]
  gimbal_rate: [0.02, 0.02, 0.02, 0.02]                    # [rad/s]
  wheel_accel: [1.0, 1.0, 1.0, 1.0]                        # [rad/s^2]
contacts: []
