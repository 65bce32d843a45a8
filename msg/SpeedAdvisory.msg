# Advice for crossing one detected speed-bump field: speed and damper settings.
# All values in SI units; the rms metrics carry their unit in their name.

uint8 STATUS_OPTIMAL=0
uint8 STATUS_PROVISIONAL=1
uint8 STATUS_FALLBACK=2
uint8 STATUS_REJECTED=3

std_msgs/Header header
# The SpeedBump id this advice is for.
uint32 bump_id
# One of the STATUS_* constants: OPTIMAL (converged), PROVISIONAL (best so far, refinement
# continues), FALLBACK (no optimisation result in time: conservative advice), REJECTED
# (invalid input: no advice, see reason).
uint8 status
# Advised speed (m/s).
float64 speed
# Advised front damper coefficient in rebound (N s/m).
float64 damping_front
# Advised rear damper coefficient in rebound (N s/m).
float64 damping_rear
# Objective F at the advice (1 = the reference point, lower is better).
float64 objective
# 1 - F.
float64 improvement
float64 rms_body_displacement_m
float64 rms_deflection_front_m
float64 rms_deflection_rear_m
float64 rms_tyre_load_front_n
float64 rms_tyre_load_rear_n
float64 rms_body_acceleration_mps2
# Whether a tyre leaves the road at the advice.
bool wheel_lift
# Distance from the front axle to the first bump when the advice was made (m).
float64 distance_to_bump
# Constant deceleration needed to reach speed before the bump from ego_speed (m/s^2;
# 0 when no braking is needed).
float64 required_deceleration
# Optimiser generations and objective evaluations behind this advice.
uint32 generations
uint32 evaluations
# Wall time spent computing it (s).
float64 compute_time
# Whether the optimisation started from earlier solutions.
bool warm_started
# Why rejected or fallback; empty otherwise.
string reason
