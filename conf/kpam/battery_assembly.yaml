# kPAM's task spec for battery_assembly (yodo.baselines.kpam.goal): the cell lying in the tray
# along its axis (+x, from the spring's end), its negative end on the spring's plate with the
# spring compressed past half its free length, its nub inside the far wall, its axis a radius
# above the floor (the radius: the policy's measure, object_radius_m). Targets are the tray's
# named points, directions and boxes in its own frame (goal.POINTS / DIRECTIONS / BOXES);
# lengths in metres. Axis terms: kPAM takes the axis through `pair` (first to second), kPAM
# 2.0 the orientation predicted at `keypoint`.
task: battery_assembly
receptacle: battery_tray
keypoints: [negative_end, positive_end]
parameters:
  # spring_plate_compressed: the plate with the spring compressed by this much of its free
  # length (16 mm: 9.6 mm, 1.6 mm more than half; the cell then ends 1.1 mm inside the far wall).
  compression_fraction: 0.6
costs:
  - {type: point_to_point, keypoint: negative_end, target: spring_plate_compressed, weight: 1.0}
  - {type: axis_alignment, keypoint: negative_end, pair: [negative_end, positive_end],
     target: tray_axis, weight: 1.0}
constraints:
  # Along the tray within 3 degrees (1 - cos 3 deg; the check allows 10), nub away from the spring.
  - {type: axis_alignment, keypoint: negative_end, pair: [negative_end, positive_end],
     target: tray_axis, tolerance: 0.00137}
  # The spring compressed to half its free length or more.
  - {type: half_space, keypoint: negative_end, point: spring_plate_half, normal: towards_spring,
     margin_m: 0.0}
  # The flat end's centre where a cell resting on the floor has its axis.
  - {type: point_in_box, keypoint: negative_end, box: tray_seat}
  # The nub inside the tray, 0.5 mm in from the far end wall: the cell's length is the
  # keypoints'. (Not in the seat: kPAM 2.0's axis is the predicted orientation, which may run
  # a few degrees off the line through the keypoints.)
  - {type: point_in_box, keypoint: positive_end, box: tray_inner, margin_m: [0.0005, 0.0, 0.0]}
# From the goal outwards (the policy goes through them in reverse): the nub end tilted up about
# the negative end until its underside clears the far wall by 2 mm (plus 2 degrees); then 18 mm
# back along the tray, the flat end ahead of the uncompressed spring; then 4 cm up. So: down in
# front of the spring, push it in, level the cell.
approach:
  - tilt: {axis: [0.0, -1.0, 0.0], pivot: negative_end, deg: 2.0,
           clear: {keypoint: positive_end, above: tray_rim, margin_m: 0.002}}
  - offset_m: [0.018, 0.0, 0.0]
  - offset_m: [0.0, 0.0, 0.04]
