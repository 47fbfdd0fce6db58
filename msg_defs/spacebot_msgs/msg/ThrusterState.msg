# Truth: force magnitude actually produced by each thruster at header.stamp [N].
std_msgs/Header header
float64[] force
