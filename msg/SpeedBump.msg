# A detected speed-bump field ahead of the vehicle, as perception reports it.
# All sizes in metres, speeds in m/s.

uint8 SHAPE_TRAPEZOID=0
uint8 SHAPE_HALF_SINE=1
uint8 SHAPE_RECTANGULAR=2

# stamp: when the distance was measured (ROS time), so that the node can make up the
# perception latency (node.max_detection_latency_s); frame_id is copied into the advice.
std_msgs/Header header
# Perception's track id: the same bump field keeps it across detections.
uint32 id
# One of the SHAPE_* constants.
uint8 shape
# Bump height h (m).
float64 height
# Bump width w along the road (m).
float64 width
# Flat gap d between two bumps (m).
float64 spacing
# Trapezoid ramp length r (m); 0 = width/3.
float64 ramp
# Number of bumps; 0 = an unbounded field.
uint32 count
# Distance from the front axle to the first bump (m).
float64 distance
# Vehicle speed at the stamp (m/s).
float64 ego_speed
# Detection confidence in [0, 1].
float32 confidence
