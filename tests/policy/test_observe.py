import numpy as np
import pytest

from yodo.perception.cloud import PerceptionError
from yodo.perception.robot_mask import RobotMasker
from yodo.perception.segmentation import object_on_table
from yodo.policy.observe import ObserveConfig, robot_free


@pytest.mark.parametrize("task,instance", [("gear_insertion", "gear4"), ("battery_standing", "battery3")])
def test_the_first_look_finds_the_test_object_alone(assets_dir, task, instance):
    from yodo.sim.oracle_stage import make_env

    env = make_env(task, assets_dir=str(assets_dir))
    try:
        env.reset(seed=3, options=dict(instance=instance))
        obs = env.observe()
        truth = obs.frame.segmentation == env._camera[0].actor_ids()["object"]
        background = env.background_depth()
        cfg = ObserveConfig()
        frame = robot_free(obs, RobotMasker(None))
        seg = object_on_table(frame, background_depth=background, cfg=cfg.segmentation,
                              max_size_m=cfg.max_object_m, max_height_m=cfg.max_object_height_m)
        # All of it is the object, and the object keeps most of its pixels (a 6 mm gear too):
        # the plane takes its lowest 2 mm, nothing else.
        assert (seg.mask & truth).sum() == seg.size and seg.size >= 0.5 * truth.sum()
        empty = robot_free(obs, RobotMasker(None))
        empty.depth = background.copy()
        with pytest.raises(PerceptionError, match="no object on the table"):
            object_on_table(empty, background_depth=background, cfg=cfg.segmentation,
                            max_size_m=cfg.max_object_m, max_height_m=cfg.max_object_height_m)
    finally:
        env.close()


@pytest.mark.parametrize("radius, length", [(0.007, 0.05), (0.017, 0.0615)])
def test_a_cell_on_its_side_is_put_on_its_axis_level(radius, length):
    import numpy as np
    from scipy.spatial.transform import Rotation

    from yodo.policy.observe import on_its_side

    # The upper half of a cell lying on its side along x, its axis a radius above the table,
    # with a little noise; a short fat one (L/d 1.8) as well as a thin one.
    rng = np.random.default_rng(0)
    s = rng.uniform(-length / 2, length / 2, 4000)
    a = rng.uniform(0.0, np.pi, 4000)
    axis_at = np.array([0.5, 0.1, radius])
    pts = axis_at + np.c_[s, radius * np.cos(a), radius * np.sin(a)] + rng.normal(0, 2e-4, (4000, 3))
    guess = np.eye(4)
    # z along the cell (the world x), NUNOCS millimetres off towards the top and 8 degrees off
    guess[:3, :3] = Rotation.from_euler("yz", [5.0, 6.0], degrees=True).as_matrix() @ np.array(
        [[0, 0, 1.0], [0, 1.0, 0], [-1.0, 0, 0]])
    guess[:3, 3] = axis_at + [0.002, 0.0025, 0.002]
    T = on_its_side(pts, guess, [2 * radius, 2 * radius, length])
    assert np.linalg.norm(T[:3, 3] - axis_at) < 2e-4
    assert np.degrees(np.arccos(T[:3, 2] @ [1.0, 0, 0])) < 0.2  # level, along the cell, the polarity kept
    np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)
    upright = np.eye(4)  # a gear on its face is left as it is
    assert np.array_equal(on_its_side(pts, upright), upright)


def test_points_that_are_no_cylinder_of_the_boxs_size_leave_nunocss_box():
    import numpy as np

    from yodo.policy.observe import on_its_side

    # A flat patch 50 x 60 mm: no cylinder of the box's 7 mm radius (at most 14) explains it.
    rng = np.random.default_rng(0)
    pts = np.c_[rng.uniform(0.475, 0.525, 3000), rng.uniform(0.07, 0.13, 3000), np.full(3000, 0.014)]
    guess = np.eye(4)
    guess[:3, :3] = [[0, 0, 1.0], [0, 1.0, 0], [-1.0, 0, 0]]
    guess[:3, 3] = [0.5, 0.1, 0.007]
    assert np.array_equal(on_its_side(pts, guess, [0.014, 0.014, 0.05]), guess)


def test_a_fit_tilted_off_a_face_is_set_upright_and_on_its_top_face():
    from scipy.spatial.transform import Rotation

    from yodo.policy.observe import upright_on_face

    # A gear on its face: its top face an annulus (r 6-20 mm) 8 mm above the table, its wall.
    rng = np.random.default_rng(0)
    centre = np.array([0.45, -0.1, 0.004])
    r, a = np.sqrt(rng.uniform(0.006 ** 2, 0.02 ** 2, 3000)), rng.uniform(0, 2 * np.pi, 3000)
    top = centre + np.c_[r * np.cos(a), r * np.sin(a), np.full(3000, 0.004)]
    h, a = rng.uniform(-0.004, 0.004, 1000), rng.uniform(-np.pi / 2, np.pi / 2, 1000)
    wall = centre + np.c_[0.02 * np.cos(a), 0.02 * np.sin(a), h]  # the side facing the camera
    camera = np.array([0.9, -0.1, 0.7])
    # As a camera samples a surface: its pixels fall denser where it is nearer (1 / d^2).
    d2 = ((top - camera) ** 2).sum(axis=1)
    top = top[rng.uniform(size=len(top)) < d2.min() / d2]
    pts = np.r_[top, wall]
    pts[:, 2] += rng.normal(0.0, 2e-4, len(pts))  # the sensor's depth noise, about
    tilted = np.eye(4)
    tilted[:3, :3] = Rotation.from_euler("x", 10, degrees=True).as_matrix()
    tilted[:3, 3] = centre + [0.0015, -0.001, 0.0]  # NUNOCS: tilted, and off across the axis
    T = upright_on_face(tilted, 45.0, pts, camera)
    np.testing.assert_allclose(T[:3, 2], [0.0, 0.0, 1.0], atol=1e-12)
    # On the top face's centroid: a fraction of NUNOCS's 1.8 mm (the wall's top rim pulls it).
    assert np.linalg.norm(T[:2, 3] - centre[:2]) < 4e-4
    assert T[2, 3] == tilted[2, 3]
    # Upside down it stays upside down; nearly level it is only turned level.
    flipped = tilted @ np.diag([1.0, -1.0, -1.0, 1.0])
    assert upright_on_face(flipped, 45.0, pts, camera)[2, 2] == pytest.approx(-1.0)
    level = np.eye(4)
    level[:3, :3] = Rotation.from_euler("y", 2, degrees=True).as_matrix()
    level[:3, 3] = centre + [0.0002, 0.0, 0.0]
    np.testing.assert_allclose(upright_on_face(level, 45.0, pts, camera)[:3, 3], level[:3, 3])
    # A lying cell's axis is nowhere near the vertical: as it was.
    lying = np.eye(4)
    lying[:3, :3] = [[0, 0, 1.0], [0, 1.0, 0], [-1.0, 0, 0]]
    np.testing.assert_array_equal(upright_on_face(lying, 45.0, pts, camera), lying)
