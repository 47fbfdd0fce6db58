# Internal: allocator -> plant, one per 200 Hz tick (lock-step: the plant advances the
# tick only once this command, stamped with the tick time, has arrived).
std_msgs/Header header
float64[] joint_torque        # arm joint torque commands [N m], one per arm joint
float64[] thruster_on_time    # valve-open time per thruster for the PWM period starting at header.stamp [s]; empty = no new period
float64[] gimbal_rate         # VSCMG gimbal-rate commands [rad/s], one per VSCMG
float64[] wheel_accel         # VSCMG wheel-acceleration commands [rad/s^2], one per VSCMG
float64[3] base_force_b       # base force the allocation intends, B frame [N] (observer input)
float64[3] base_torque_b      # base torque about B the allocation intends, B frame [N m]
