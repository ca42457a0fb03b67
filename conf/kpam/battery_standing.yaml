# kPAM's task spec for battery_standing (yodo.baselines.kpam.goal): stand the cell on its
# negative end, upright, on the centre of the platform's top. Targets are the platform's named
# points and directions in its own frame (goal.POINTS / DIRECTIONS); lengths in metres.
# Axis terms: kPAM takes the axis through `pair` (first to second), kPAM 2.0 the orientation
# predicted at `keypoint`.
task: battery_standing
receptacle: platform
keypoints: [negative_end, positive_end]
costs:
  - {type: point_to_point, keypoint: negative_end, target: platform_top_centre, weight: 1.0}
  - {type: axis_alignment, keypoint: negative_end, pair: [negative_end, positive_end],
     target: up, weight: 1.0}
constraints:
  # The check wants the cell's middle over the top disc and its lowest point within 2 mm of it.
  - {type: point_to_point, keypoint: negative_end, target: platform_top_centre, tolerance_m: 0.001}
  # Upright within 3 degrees (1 - cos 3 deg; the check allows 10).
  - {type: axis_alignment, keypoint: negative_end, pair: [negative_end, positive_end],
     target: up, tolerance: 0.00137}
# From the goal outwards: the pre-goal is 4 cm straight above it.
approach:
  - offset_m: [0.0, 0.0, 0.04]
