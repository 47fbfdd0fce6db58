# Internal: controller -> allocator, one per tick.
std_msgs/Header header
float64[3] force_b                # base force, B [N]
float64[3] torque_b               # base torque about B, B [N m]
float64[] joint_torque            # [N m]
geometry_msgs/Quaternion attitude_desired   # R_tbd
string fault                      # non-empty when an input was rejected this tick
