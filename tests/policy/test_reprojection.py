import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from yodo.policy.reprojection import DemoTrajectory, transfer_anchors, virtual_trajectory


def _shape(built_assets, category, name, n=3000, seed=0):
    """(points in the box frame, NUNOCS coordinates, extents) of an instance's surface."""
    root, manifest = built_assets[category]
    entry = next(e for e in manifest["instances"] if e["name"] == name)
    mesh = trimesh.load(root / entry["mesh"], force="mesh")
    lo, hi = np.asarray(entry["bounds_m"])
    pts = np.asarray(trimesh.sample.sample_surface(mesh, n, seed=seed)[0])
    return pts - (lo + hi) / 2, (pts - lo) / (hi - lo), hi - lo, entry


def _demo(u, ext, anchor_rows, seed=0):
    rng = np.random.default_rng(seed)
    k = len(anchor_rows)
    sub = np.repeat(np.eye(4)[None], k, axis=0)
    sub[:, :3, :3] = Rotation.random(k, random_state=seed).as_matrix()
    sub[:, :3, 3] = rng.uniform(-0.05, 0.05, (k, 3))
    return DemoTrajectory(meta=dict(task="gear_insertion"), subgoals=sub,
                          anchors_nunocs=u[anchor_rows], extents=ext, shape_nunocs=u, keypose=0)


def test_the_demo_object_itself_gets_back_the_demo_sub_goals(built_assets):
    box, u, ext, _ = _shape(built_assets, "gear", "gear_train01")
    demo = _demo(u, ext, [5, 50, 500, 1500])
    # The same instance seen at a new placement: its points, observed in the world and put
    # back in its box frame through its (here exact) pose.
    world_T_box = np.eye(4)
    world_T_box[:3, :3] = Rotation.from_euler("xyz", [0.3, -0.2, 1.1]).as_matrix()
    world_T_box[:3, 3] = (0.5, -0.2, 0.01)
    seen = box @ world_T_box[:3, :3].T + world_T_box[:3, 3]
    back = (seen - world_T_box[:3, 3]) @ world_T_box[:3, :3]
    for transfer in ("nearest", "box"):
        targets, _ = virtual_trajectory(demo, back, u, transfer=transfer, test_extents=ext)
        assert np.allclose(targets, demo.subgoals, atol=1e-12)


def test_an_anchor_on_one_gears_bore_lands_on_anothers(built_assets):
    box_a, u_a, ext_a, gear_a = _shape(built_assets, "gear", "gear_train01")
    box_b, u_b, ext_b, gear_b = _shape(built_assets, "gear", "gear3", seed=1)
    assert not np.allclose(ext_a, ext_b)  # two gears of different size
    r_a = np.linalg.norm(box_a[:, :2], axis=1)
    bore_a = gear_a["params"]["bore_diameter_mm"] / 2e3
    mid = np.abs(u_a[:, 2] - 0.5) < 0.3
    rows = np.flatnonzero((np.abs(r_a - bore_a) < 2e-4) & mid)[:20]
    assert len(rows) >= 5
    idx = transfer_anchors(u_a[rows], u_b)
    r_b = np.linalg.norm(box_b[idx, :2], axis=1)
    bore_b = gear_b["params"]["bore_diameter_mm"] / 2e3
    assert np.all(np.abs(r_b - bore_b) < 0.5e-3), (r_b, bore_b)


def test_a_parsed_demo_of_another_task_is_refused(tmp_path):
    from yodo.errors import YodoError
    from yodo.io import write_npz

    write_npz(tmp_path / "parsed.npz", meta=np.array(repr(dict(task="battery_standing"))),
              subgoals=np.eye(4)[None], anchors_nunocs=np.zeros((1, 3)), extents=np.ones(3),
              shape_nunocs=np.zeros((1, 3)), keypose_frame=np.array(0), trajectory=np.eye(4)[None],
              obj_T_box=np.eye(4))
    with pytest.raises(YodoError, match="is of battery_standing, not gear_insertion"):
        DemoTrajectory.load(tmp_path / "parsed.npz", task="gear_insertion")
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(YodoError, match="corrupt parsed demo .*rule 'parse_demo'"):
        DemoTrajectory.load(tmp_path / "bad.npz")
    with pytest.raises(YodoError, match="missing parsed demo .*rule 'parse_demo'"):
        DemoTrajectory.load(tmp_path / "none.npz")


def test_an_anchor_on_one_gears_axis_stays_on_anothers_through_the_box(built_assets):
    """The contact centroid of a gear on its base (the centre of its lower face) carried to a
    gear of another size lands on that gear's axis, on its lower face: no observed point needed."""
    _, u_a, ext_a, _ = _shape(built_assets, "gear", "gear_train01")
    box_b, u_b, ext_b, _ = _shape(built_assets, "gear", "gear3", seed=1)
    demo = _demo(u_a, ext_a, [0])
    demo.anchors_nunocs = np.array([[0.5, 0.5, 0.0]])
    visible = u_b[:, 2] > 0.5  # the camera sees the upper half only
    targets, anchor = virtual_trajectory(demo, box_b[visible], u_b[visible], transfer="box",
                                         test_extents=ext_b)
    assert np.allclose(anchor[0], [0, 0, -ext_b[2] / 2])
    a_demo = demo.subgoals[0][:3, :3] @ demo.anchors_box[0] + demo.subgoals[0][:3, 3]
    assert np.allclose(targets[0][:3, :3] @ anchor[0] + targets[0][:3, 3], a_demo)
    with pytest.raises(Exception, match="needs the test object's box"):
        virtual_trajectory(demo, box_b, u_b, transfer="box")
