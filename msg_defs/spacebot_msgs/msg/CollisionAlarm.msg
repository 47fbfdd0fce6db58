# Collision alarm (paper eq. 22); reliable + transient local, on change and at 10 Hz.
std_msgs/Header header
bool active
builtin_interfaces/Time detection_time
string[] triggering_components   # e.g. "m_ext_c.x", "tau_ext_star.3" (joints 1-based)
