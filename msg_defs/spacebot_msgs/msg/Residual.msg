# Momentum-observer residuals (paper eqs. 20a, 72, 20c), published at 200 Hz by the observer.
std_msgs/Header header
float64[3] m_ext_c        # angular-momentum residual about the system CoM, C frame [N m]
float64[] tau_ext_star    # joint-momentum residual tau*_ext, one per arm joint [N m]
float64[3] f_ext_t        # translational-momentum residual, T frame [N] (noisy, not used to detect)
float64[] thresholds      # detection thresholds for [m_ext_c (3), tau_ext_star (n)]
bool[] exceeded           # |component| >= threshold, same order
# Extensions (after the contract's fields): the alarm state at this sample, so that the
# lock-step chain (isolator, mode switcher) gets it every tick.
bool alarm_active
bool alarm_changed
builtin_interfaces/Time detection_time   # zero when no alarm is active
