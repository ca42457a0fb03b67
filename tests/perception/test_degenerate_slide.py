"""A cell pushed end-on: a slide along a cylinder's axis that point-to-plane ICP cannot see.

The cell lies across the view, so its end faces are nearly edge-on and the side surface leaves
the slide unconstrained; a finger-like pusher covers the end it pushes. The tracker must follow
the slide or say it lost the cell, never report a confident pose far from the truth.
"""

from __future__ import annotations

import numpy as np
import trimesh

from tests.perception.scenes import cell_camera, pose, rot
from yodo.bench.tracker import pose_errors
from yodo.perception.tracker import Tracker

RADIUS, LENGTH = 0.00525, 0.0445  # an AAA-like cell
SLIDE_PER_FRAME = 0.02  # 2 cm at 10 Hz: an abrupt push, as in the bench's "push"


def _cell() -> trimesh.Trimesh:
    mesh = trimesh.creation.cylinder(radius=RADIUS, height=LENGTH, sections=48)
    mesh.apply_translation((0.0, 0.0, LENGTH / 2))  # origin on the bottom face, z the axis
    return mesh


def _sequence():
    cam = cell_camera(seed=3)
    background = cam.render(0.0).depth
    oid = cam.add_actor("cell", _cell(), albedo=0.62)
    cam.add_actor("pusher", trimesh.creation.box(extents=(0.012, 0.016, 0.02)), albedo=0.35)
    axis = np.array([1.0, 0.0, 0.0])  # along the table, across the camera's view
    R = rot((0, 1, 0), np.pi / 2)  # the cell's z axis along world x
    start = np.array([-0.03, 0.0, RADIUS])
    # At rest, pushed for four frames (8 cm in all), at rest again.
    travel = SLIDE_PER_FRAME * np.concatenate([np.zeros(6), np.arange(1, 5), np.full(8, 4)])
    frames, truth = [], []
    for k, s in enumerate(travel):
        T = pose(start + s * axis, R)
        cam.set_pose("cell", T)
        cam.set_pose("pusher", pose(start + (s - 0.0065) * axis + (0, 0, 0.004)))
        frames.append(cam.render(0.1 * k))
        truth.append(T)
    return frames, truth, background, oid


def test_end_on_push_is_followed_or_flagged_lost():
    frames, truth, background, oid = _sequence()
    bounds = (np.array([-RADIUS, -RADIUS, 0.0]), np.array([RADIUS, RADIUS, LENGTH]))
    tracker = Tracker(background_depth=background)
    tracker.start(frames[0], frames[0].segmentation == oid, truth[0], bounds=bounds)
    errors, lost = [], []
    for frame, T in zip(frames[1:], truth[1:]):
        res = tracker.step(frame)
        assert np.isfinite(res.pose).all() and np.isfinite(res.confidence)
        errors.append(pose_errors(res.pose, T)[0])
        lost.append(res.lost)
    errors, lost = np.array(errors), np.array(lost)
    # Every frame either follows the slide (a few mm while it moves) or is flagged lost.
    assert np.all(lost | (errors < 5.0)), np.round(errors, 1)
    if not lost[-1]:
        assert errors[-4:].max() < 2.0
