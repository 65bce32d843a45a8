# Advice for crossing one detected speed-bump field: speed and damper settings.
# All values in SI units; the rms metrics carry their unit in their name.

uint8 STATUS_OPTIMAL=0
uint8 STATUS_PROVISIONAL=1
uint8 STATUS_FALLBACK=2
uint8 STATUS_REJECTED=3

# objective_mode: which objective the optimiser minimised.
uint8 OBJECTIVE_COMFORT=0
uint8 OBJECTIVE_PAPER=1

# limited_by: what stops a faster crossing at the advised point.
uint8 LIMITED_BY_NOT_COMPUTED=0
uint8 LIMITED_BY_SPEED_LIMIT=1
uint8 LIMITED_BY_COMFORT=2
uint8 LIMITED_BY_TYRE_LOAD=3
uint8 LIMITED_BY_DEFLECTION=4
uint8 LIMITED_BY_INFEASIBLE=5
uint8 LIMITED_BY_PAPER_OBJECTIVE=6

# stamp: when the node issued the advice; frame_id: the detection's.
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
# OBJECTIVE_COMFORT (default: the fastest crossing within the comfort and safety limits) or
# OBJECTIVE_PAPER (the paper's Eq. 19).
uint8 objective_mode
# The objective in force at the advice, lower is better: in comfort mode J = v_hi/v +
# 0.01 * MTVV/limit when feasible (>= 1; 1 = at v_hi), else v_hi/v_lo + 1.01 + violation; in
# paper mode F. 0 when metrics_computed is false.
float64 objective
# The paper's F (Eq. 19) at the advice, in both modes (1 = the reference point: 40 km/h,
# 500/500 N s/m on the same road; lower is better). 0 when metrics_computed is false.
float64 paper_objective
# 1 - paper_objective: the paper's improvement over the reference point (may be negative).
float64 improvement
float64 rms_body_displacement_m
float64 rms_deflection_front_m
float64 rms_deflection_rear_m
float64 rms_tyre_load_front_n
float64 rms_tyre_load_rear_n
float64 rms_body_acceleration_mps2
# Whether a tyre leaves the road at the advice.
bool wheel_lift
# Whether the objective, metric, comfort and safety fields below and above were computed
# (simulated at the advised point): false for FALLBACK and REJECTED advice, whose figures are 0.
bool metrics_computed
# ISO 2631-1 at the worst seat: the maximum transient vibration value (largest 1 s running rms
# of the Wk/We-weighted acceleration, m/s^2) and the vibration dose value (m/s^1.75).
float64 worst_mtvv_mps2
float64 worst_vdv_mps1_75
# Least tyre load over static load, either axle (0 while a wheel is off the road).
float64 min_tyre_load_ratio
# Largest |suspension deflection|, either axle (m).
float64 max_deflection_m
# Whether the advice meets every comfort and safety limit (comfort.mtvv_limit_mps2,
# safety.min_tyre_load_ratio, safety.max_deflection_m), in both modes.
bool feasible
# One of LIMITED_BY_*: SPEED_LIMIT (the advice is at the speed cap, or within 2 % below it
# and the crossing at the cap meets the limits too), COMFORT, TYRE_LOAD or
# DEFLECTION (the limit closest to binding 2 % faster), INFEASIBLE (comfort mode: no point meets
# the limits, the least-violating one is advised, at the speed cap too), PAPER_OBJECTIVE (paper
# mode: F's optimum), NOT_COMPUTED.
uint8 limited_by
# Distance from the front axle to the first bump when the advice was made (m), dead-reckoned
# at ego_speed from the last detection's stamp (or its arrival, if the stamp is unusable).
float64 distance_to_bump
# Constant deceleration needed to reach speed before the bump from ego_speed (m/s^2;
# 0 when no braking is needed, +inf when braking is needed and no distance is left).
float64 required_deceleration
# Optimiser generations and objective evaluations behind this advice.
uint32 generations
uint32 evaluations
# Wall time spent computing it (s).
float64 compute_time
# Whether the optimisation started from earlier solutions.
bool warm_started
# Why rejected or fallback, or why refinement stopped (a final PROVISIONAL); empty otherwise.
string reason
