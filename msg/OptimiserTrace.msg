# One generation of the immune optimiser working on one bump field.

std_msgs/Header header
uint32 bump_id
uint32 generation
# Best affinity 1/F so far and its antibody.
float64 best_affinity
float64 best_speed
float64 best_damping_front
float64 best_damping_rear
# Mean affinity of the population this generation.
float64 mean_affinity
# Objective evaluations so far.
uint32 evaluations
