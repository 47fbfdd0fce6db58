# Isolated contact (paper eqs. 25-30), 200 Hz while an alarm is active.
std_msgs/Header header
bool valid
string link                      # URDF link name of the isolated contact, "" if none
geometry_msgs/Point point_link   # contact point in that link's frame [m]
geometry_msgs/Point point_world  # contact point in T [m]
geometry_msgs/Vector3 force_world  # estimated contact force in T [N]
float64 residual_norm            # delta of eq. (30) for the chosen candidate
string[] candidate_links
float64[] candidate_residuals
float64 point_sigma              # 1-sigma RMS uncertainty of the point along the link surface [m], from the episode likelihood (NaN: no episode point, per-sample isolation; inf: the data do not fix the point)
