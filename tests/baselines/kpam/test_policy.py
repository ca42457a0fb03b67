import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from yodo.baselines.kpam.detect import Detection
from yodo.baselines.kpam.policy import keypoint_frame, keypoint_trajectory
from yodo.policy.reprojection import DemoTrajectory


def _demo(extents, k=5, seed=0):
    rng = np.random.default_rng(seed)
    sub = np.repeat(np.eye(4)[None], k, axis=0)
    sub[:, :3, :3] = Rotation.random(k, random_state=seed).as_matrix()
    sub[:, :3, 3] = rng.uniform(-0.05, 0.05, (k, 3))
    anchors = rng.uniform(0, 1, (k, 3))
    return DemoTrajectory(meta=dict(task="battery_standing"), subgoals=sub, anchors_nunocs=anchors,
                          extents=np.asarray(extents, float), shape_nunocs=anchors, keypose=0)


def test_the_demo_object_itself_gets_back_the_demo_sub_goals():
    demo = _demo([0.014, 0.014, 0.05])
    targets, _ = keypoint_trajectory(demo, test_length=0.05)
    assert np.allclose(targets, demo.subgoals, atol=1e-12)


def test_an_anchor_on_the_end_stays_on_the_end_of_a_longer_object():
    demo = _demo([0.014, 0.014, 0.05])
    demo.anchors_nunocs[:] = [0.5, 0.5, 0.0]  # the negative end's centre
    targets, anchors = keypoint_trajectory(demo, test_length=0.07)
    assert np.allclose(anchors, [[0.0, 0.0, -0.035]] * 5)
    # the test object's end lands where the demo's was
    demo_end = np.einsum("kij,j->ki", demo.subgoals[:, :3, :3], [0, 0, -0.025]) + demo.subgoals[:, :3, 3]
    test_end = np.einsum("kij,j->ki", targets[:, :3, :3], [0, 0, -0.035]) + targets[:, :3, 3]
    assert np.allclose(demo_end, test_end)


def _detection(p0, p1, axes=None):
    pts = np.array([p0, p1], float)
    return Detection(("negative_end", "positive_end"), pts, axes, pts, np.zeros((2, 2)), np.zeros(3))


def test_the_keypoint_frame_spans_the_keypoints_and_takes_the_radius_from_the_points():
    rng = np.random.default_rng(1)
    s = rng.uniform(-0.025, 0.025, 500)
    a = rng.uniform(0, np.pi, 500)  # the upper half of a lying cylinder of radius 7 mm along x
    cloud = np.c_[0.5 + s, 0.007 * np.cos(a), 0.007 + 0.007 * np.sin(a)]
    T, ext = keypoint_frame(_detection([0.475, 0, 0.007], [0.525, 0, 0.007]), cloud, "kpam")
    assert T[:3, 2] == pytest.approx([1, 0, 0])
    assert T[:3, 3] == pytest.approx([0.5, 0, 0.007])
    assert ext == pytest.approx([0.014, 0.014, 0.05], abs=5e-4)
    assert np.allclose(T[:3, :3].T @ T[:3, :3], np.eye(3))


def test_kpam2_takes_its_axis_from_the_predicted_orientations():
    axes = np.array([[0.0, 0.1, 1.0], [0.0, -0.1, 1.0]])
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    det = _detection([0.5, 0, 0.0], [0.5, 0.003, 0.01], axes)
    cloud = np.array([[0.5, 0.01, 0.005], [0.5, -0.01, 0.005]])
    T2, _ = keypoint_frame(det, cloud, "kpam2")
    T1, _ = keypoint_frame(det, cloud, "kpam")
    assert T2[:3, 2] == pytest.approx([0, 0, 1])
    assert T1[:3, 2] @ [0, 0, 1] < 0.99
