# Internal: mode_switcher -> controller. What the reaction setpoints (eqs. 59-61) are
# built from, latched at the detection.
std_msgs/Header header
uint8 mode                        # ControlMode.mode at this tick
bool latched                      # a reaction latch exists (REACTION since detection_time)
bool valid                        # a contact estimate was available
builtin_interfaces/Time detection_time
geometry_msgs/Point p_tc          # system CoM at detection, T [m]
float64[] q                       # joint positions at detection [rad]
geometry_msgs/Vector3 f_hat_t     # estimated contact force, T [N] (eq. 59 direction)
float64[] tau_hat_star            # joint residual at the estimate [N m] (eq. 61 input)
