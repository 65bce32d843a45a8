# The paper's objective (Eq. 19) with a 10 km/h speed floor: the node's behaviour before the
# comfort objective became the default (docs/paper.md: without a floor Eq. 19 advises a crawl).
speed_advisor:
  ros__parameters:
    objective:
      mode: paper
    bounds:
      speed_min_mps: 2.7777777777777777
