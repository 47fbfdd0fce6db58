# Simulation ground truth of the external contact (sum over active contacts).
std_msgs/Header header
bool active
string link
geometry_msgs/Point point_link
geometry_msgs/Point point_world
geometry_msgs/Vector3 force_world
