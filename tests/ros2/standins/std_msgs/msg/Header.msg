# Test stand-in for std_msgs/Header: when and in which frame data was taken.
builtin_interfaces/Time stamp
string frame_id
