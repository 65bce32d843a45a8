# The paper's experiment as the paper set it up: its objective (Eq. 19) and its search box,
# speed in (0, 60] km/h, closed at 1 km/h (the default floor is 5 km/h). On the corrected model
# this box's optimum is a crawl (docs/paper.md); params/paper.yaml keeps a 10 km/h floor.
speed_advisor:
  ros__parameters:
    objective:
      mode: paper
    bounds:
      speed_min_mps: 0.2777777777777778
