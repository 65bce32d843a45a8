# params/paper-bounds.yaml (the paper's objective and search box) with the opt-in steady-state
# shortcut of the unbounded field at its recommended tolerance: an approximation (F within the
# error measured in BENCHMARKS.md, "Issue 12: the steady-state shortcut"), not the exact path.
speed_advisor:
  ros__parameters:
    objective:
      mode: paper
    bounds:
      speed_min_mps: 0.2777777777777778
    simulation:
      steady_state_tolerance: 0.0001
