# Controller mode; reliable + transient local, on change and at 10 Hz.
uint8 NOMINAL=0
uint8 REACTION=1
uint8 HOLD=2
std_msgs/Header header
uint8 mode
builtin_interfaces/Time since
string reason
