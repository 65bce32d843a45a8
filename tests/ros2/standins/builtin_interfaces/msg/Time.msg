# Test stand-in for builtin_interfaces/Time: a point in time (ROS time or system time).
# Seconds part of the time.
int32 sec
# Nanoseconds part, in [0, 1e9).
uint32 nanosec
