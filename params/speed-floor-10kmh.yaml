speed_advisor:
  ros__parameters:
    bounds:
      speed_min_mps: 2.7777777777777777
