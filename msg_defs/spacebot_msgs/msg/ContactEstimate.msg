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
float64[9] force_covariance       # covariance of force_world, row-major, T [N^2] (the least squares of eqs. 25/59 at the isolated point, the point taken as known; NaN: none)
uint32 force_period_means         # f_ext_t PWM-period means in the isolation's evidence so far (0: the link and force rest on m_ext_c and tau* alone)
bool force_period_means_kept     # the isolator keeps f_ext_t PWM-period means (f_ext_t_rows: period_mean, f_ext_t_sigma set, episode_window > 0); false: force_period_means stays 0 for the whole episode, and the mode switcher does not wait for one
