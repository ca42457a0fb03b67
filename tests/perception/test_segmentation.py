"""Scene segmentation: background subtraction, table plane, robot self-filter, DBSCAN."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from tests.perception.scenes import HALF, cell_camera, pose, rot
from yodo.observation import Frame
from yodo.perception.cloud import PerceptionError
from yodo.perception.segmentation import SegmentationConfig, segment_object, segment_scene, \
    validate
from yodo.errors import ConfigError
from yodo.robot.kinematics import RobotModel


def _mesh(built, category, k=0):
    root, manifest = built[category]
    inst = [i for i in manifest["instances"] if i["split"] == "test"][k]
    return trimesh.load(root / inst["mesh"], force="mesh")


def _iou(a, b):
    return (a & b).sum() / max((a | b).sum(), 1)


def test_object_isolated_in_cluttered_cell(built_assets):
    cam = cell_camera(seed=1, **HALF)
    cam.add_actor("clutter_a", _mesh(built_assets, "battery", 1), static=True)
    cam.set_pose("clutter_a", pose((-0.1, 0.08, 0.007), rot((1, 0, 0), np.pi / 2)))
    cam.add_actor("clutter_b", _mesh(built_assets, "gear", 3), static=True)
    cam.set_pose("clutter_b", pose((0.1, 0.06, 0.0)))
    background = cam.render(0.0).depth
    oid = cam.add_actor("object", _mesh(built_assets, "gear", 0))
    obj_pose = pose((0.0, -0.03, 0.0), rot((0, 0, 1), 0.4))
    cam.set_pose("object", obj_pose)
    frame = cam.render(0.1)
    truth = frame.segmentation == oid
    seg = segment_object(frame, background_depth=background)
    assert _iou(seg.mask, truth) > 0.85
    # Without a background image, plane removal and DBSCAN still split the objects apart.
    scene = segment_scene(frame)
    assert len(scene.segments) >= 3
    near = segment_object(frame, near_world=obj_pose[:3, 3])
    assert _iou(near.mask, truth) > 0.85
    assert abs(scene.plane[2] - 1.0) < 1e-3 and abs(scene.plane[3]) < 1e-3  # table z = 0
    assert np.isfinite(near.points_world).all()
    assert np.allclose(near.points_world.mean(0)[:2], obj_pose[:2, 3], atol=0.012)


def test_robot_points_removed_with_the_arm_in_view(built_assets):
    base = np.eye(4)
    base[:3, 3] = (-0.45, 0.0, 0.0)
    robot = RobotModel(world_T_base=base)
    q = np.array([0.0, 1.0, 0.0, -1.3, 0.0, 0.8, 0.0])
    cam = cell_camera(seed=2, **HALF)
    ids = []
    for lm, T in zip(robot.links, robot.mesh_poses(q)):
        ids.append(cam.add_actor(lm.name, lm.mesh, albedo=0.8))
        cam.set_pose(lm.name, T)
    oid = cam.add_actor("object", _mesh(built_assets, "gear", 1))
    cam.set_pose("object", pose((0.05, 0.02, 0.0)))
    frame = cam.render(0.0)
    robot_px = np.isin(frame.segmentation, ids)
    assert robot_px.sum() > 2000  # the arm is well in view
    truth = frame.segmentation == oid
    without = segment_scene(frame)
    assert any((s.mask & robot_px).sum() > 1000 for s in without.segments)
    scene = segment_scene(frame, robot=robot, q=q)
    left = sum((s.mask & robot_px).sum() for s in scene.segments)
    assert left < 0.01 * robot_px.sum()
    assert scene.removed["robot"] > 0.5 * robot_px.sum()
    assert _iou(scene.segments[0].mask, truth) > 0.85
    with pytest.raises(PerceptionError):
        segment_scene(frame, robot=robot)  # no joint positions


def test_bad_inputs_are_clear_errors():
    cam = cell_camera(**HALF)
    frame = cam.render(0.0)
    empty = Frame(frame.gray, np.zeros_like(frame.depth), frame.segmentation, frame.intrinsics,
                  frame.world_T_camera)
    with pytest.raises(PerceptionError):
        segment_scene(empty)
    with pytest.raises(PerceptionError):
        segment_object(frame, background_depth=frame.depth)  # nothing but background
    nan = Frame(frame.gray, np.full_like(frame.depth, np.nan), frame.segmentation,
                frame.intrinsics, frame.world_T_camera)
    with pytest.raises(PerceptionError):
        segment_scene(nan)
    with pytest.raises(ConfigError, match="dbscan_eps_m"):
        validate(SegmentationConfig(dbscan_eps_m=0.001))


def test_points_that_form_no_cluster_are_all_noise():
    from yodo.perception.segmentation import SegmentationConfig, cluster

    far_apart = np.arange(5)[:, None] * np.array([[0.1, 0.0, 0.0]])  # 5 lone points
    assert np.array_equal(cluster(far_apart, SegmentationConfig()), -np.ones(5, int))
