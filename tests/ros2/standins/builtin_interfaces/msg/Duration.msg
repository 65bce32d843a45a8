# Test stand-in for builtin_interfaces/Duration: a signed span of time.
# Seconds part of the span.
int32 sec
# Nanoseconds part, in [0, 1e9).
uint32 nanosec
