# One generation of the immune optimiser working on one bump field.

# stamp: when the node published the generation; frame_id: the detection's.
std_msgs/Header header
uint32 bump_id
uint32 generation
# Best affinity so far (1/objective: 1/J in comfort mode, 1/F in paper mode) and its antibody.
float64 best_affinity
float64 best_speed
float64 best_damping_front
float64 best_damping_rear
# Mean affinity of the population this generation.
float64 mean_affinity
# Objective evaluations so far.
uint32 evaluations
