# VSCMG cluster state (truth from the plant, or measured by the sensors node).
std_msgs/Header header
float64[] gimbal_angle        # [rad]
float64[] gimbal_rate         # [rad/s]
float64[] wheel_speed         # wheel spin rate relative to the gimbal [rad/s]
