speed_advisor:
  ros__parameters:
    vehicle:
      cg_to_front_axle_m: 1.123
      cg_to_rear_axle_m: 1.377
      body_mass_kg: 1180.0
      body_pitch_inertia_kg_m2: 633.615
      front_unsprung_mass_kg: 50.0
      rear_unsprung_mass_kg: 45.0
      front_tyre_stiffness_n_per_m: 140000.0
      rear_tyre_stiffness_n_per_m: 140000.0
      front_tyre_exponent: 1.25
      rear_tyre_exponent: 1.25
      front_spring_stiffness_n_per_m: 36952.0
      rear_spring_stiffness_n_per_m: 30130.0
      front_spring_exponent: 1.5
      rear_spring_exponent: 1.5
      front_tyre_damping_ns_per_m: 10.0
      rear_tyre_damping_ns_per_m: 10.0
      compression_ratio: 0.7193999999999999
      gravity_mps2: 9.81
    simulation:
      dt_s: 0.001
      horizon_s: 120.0
      settle_s: 2.0
      steady_state_tolerance: 0.0
      kernel: "auto"
    objective:
      mode: "comfort"
      weights: [0.2, 0.15, 0.15, 0.25, 0.25]
      reference_speed_mps: 11.11111111111111  # 40 km/h
      reference_damping_front_ns_per_m: 500.0
      reference_damping_rear_ns_per_m: 500.0
    comfort:
      seat_positions_m: [0.1, -0.8]
      mtvv_limit_mps2: 3.0
    safety:
      min_tyre_load_ratio: 0.1
      max_deflection_m: 0.08
    bounds:
      speed_min_mps: 1.3888888888888888  # 5 km/h
      speed_max_mps: 16.666666666666668  # 60 km/h
      damping_front_min_ns_per_m: 100.0
      damping_front_max_ns_per_m: 2000.0
      damping_rear_min_ns_per_m: 100.0
      damping_rear_max_ns_per_m: 2000.0
    optimiser:
      population: 30
      generations: 200
      clones: 10
      clone_fraction: 0.5
      mutation_probability: 0.7
      similarity_threshold: 0.2
      alpha: 1.0
      beta: 1.0
      seed: 1
      convergence_generations: 0
      counted_convergence_generations: 10
      abandon_losing_mutants: true
    node:
      input_topic: "speed_bump"
      output_topic: "speed_advisory"
      diagnostics_topic: "/diagnostics"
      road_speed_limit_mps: 13.88888888888889  # 50 km/h
      first_advice_budget_s: 0.5
      optimisation_budget_s: 20.0
      provisional_period_s: 0.5
      warm_start_cache_size: 64
      warm_start_seeds: 10
      retarget_tolerance: 0.05
      comfortable_deceleration_mps2: 2.0
      fallback_speed_mps: 2.7777777777777777  # 10 km/h
      fallback_damping_ns_per_m: 1000.0
      unevenness_amplitude_m: 0.001
      unevenness_wavelength_m: 2.0
      max_height_m: 0.3
      max_length_m: 50.0
      max_count: 100
      max_field_length_m: 200.0
      max_distance_m: 2000.0
      track_expiry_s: 60.0
      max_detection_latency_s: 1.0
      max_tracks: 64
      diagnostics_period_s: 1.0
      refinement_nice: 10
      log_directory: "$ROS_HOME/speed_advisor"
      log_max_file_size_bytes: 67108864
      log_max_file_duration_s: 600.0
      log_retention_bytes: 1073741824
      velocity_limit_topic: ""
      velocity_limit_clear_topic: "/planning/scenario_planning/clear_velocity_limit"
      velocity_limit_margin_m: 5.0
      velocity_limit_use_constraints: false
      velocity_limit_min_acceleration_mps2: -1.0
      velocity_limit_max_acceleration_mps2: 1.0
      velocity_limit_min_jerk_mps3: -1.0
      velocity_limit_max_jerk_mps3: 1.0
