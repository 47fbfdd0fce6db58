# Contact-free motion for threshold calibration and the false-alarm sweep (issue 4):
# the nominal coordinated controller moves the end effector 0.30 m along +y (base
# free floating in nominal mode, VSCMG active), and a sinusoidal excitation keeps the arm
# and the VSCMG moving for the whole run. Noise on. No contact: every alarm is false.
name: contact_free_motion
duration: 60.0
seed: 1
noise: true
actuator_nonidealities: true
controller: nominal
nominal_task:
  type: ee_trapezoid
  axis: [0, 1, 0]
  distance: 0.30
  max_speed: 0.05
  start: 0.5
excitation:
  frequency: 0.2                                           # [Hz]
  joint_torque: [0.3, 0.3, 0.15, 0.15, 0.02, 0.02, 0.005]  # [N m]
  gimbal_rate: [0.02, 0.02, 0.02, 0.02]                    # [rad/s]
  wheel_accel: [1.0, 1.0, 1.0, 1.0]                        # [rad/s^2]
contacts: []
