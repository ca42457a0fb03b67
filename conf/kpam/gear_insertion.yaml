# kPAM's task spec for gear_insertion (yodo.baselines.kpam.goal): the bore's axis on the shaft's
# axis, its bottom centre down on the top of the shaft's base. Targets are the shaft's named
# points and directions in its own frame (goal.POINTS / DIRECTIONS); lengths in metres.
# Axis terms: kPAM takes the axis through `pair` (first to second), kPAM 2.0 the orientation
# predicted at `keypoint`.
task: gear_insertion
receptacle: shaft
keypoints: [bore_bottom, bore_top]
costs:
  - {type: point_to_point, keypoint: bore_bottom, target: shaft_base_centre, weight: 1.0}
  - {type: axis_alignment, keypoint: bore_bottom, pair: [bore_bottom, bore_top],
     target: shaft_axis, weight: 1.0}
constraints:
  - {type: point_to_point, keypoint: bore_bottom, target: shaft_base_centre, tolerance_m: 0.001}
  # Along the shaft within 2 degrees (1 - cos 2 deg; the check allows 10).
  - {type: axis_alignment, keypoint: bore_bottom, pair: [bore_bottom, bore_top],
     target: shaft_axis, tolerance: 0.00061}
# From the goal outwards: the pre-goal is 5 cm straight above it, clear of the tallest shaft
# (30 mm above its base).
approach:
  - offset_m: [0.0, 0.0, 0.05]
