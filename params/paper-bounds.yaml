# The paper's search box: speed in (0, 60] km/h, closed at 1 km/h (the default floor is 10 km/h).
speed_advisor:
  ros__parameters:
    bounds:
      speed_min_mps: 0.2777777777777778
