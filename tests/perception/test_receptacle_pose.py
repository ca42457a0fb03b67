"""Receptacle pose from depth by model-based fitting: a known pose comes back."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from tests.perception.scenes import cell_camera, pose, rot
from yodo.observation import Frame
from yodo.perception.cloud import PerceptionError
from yodo.perception.receptacle_pose import estimate_receptacle_pose, symmetric_errors


def _receptacle(built, category, kind, k=0):
    root, manifest = built[category]
    tests = {i["name"] for i in manifest["instances"] if i["split"] == "test"}
    r = [r for r in manifest["receptacles"] if r["kind"] == kind and r["for_instance"] in tests][k]
    return trimesh.load(root / r["mesh"], force="mesh")


@pytest.mark.parametrize("category,kind,k", [("gear", "shaft", 1), ("battery", "platform", 4),
                                             ("battery", "battery_tray", 2)])
def test_known_pose_recovered(built_assets, category, kind, k):
    mesh = _receptacle(built_assets, category, kind, k)
    truth = pose((0.04, -0.03, 0.0), rot((0, 0, 1), 2.2))
    cam = cell_camera(seed=3)
    cam.add_actor("receptacle", mesh, static=True)
    cam.set_pose("receptacle", truth)
    clutter = _receptacle(built_assets, "gear", "shaft", 5)
    cam.add_actor("clutter", clutter, static=True)
    cam.set_pose("clutter", pose((-0.06, 0.07, 0.0)))
    frame = cam.render(0.0)
    # A rough prior of where it stands (the cell layout, 1 cm off) picks the cluster.
    est = estimate_receptacle_pose(frame, mesh, kind, yaw_hint_world=truth[:3, 0],
                                   near_world=truth[:3, 3] + (0.01, -0.01, 0.0))
    te_mm, re_deg = symmetric_errors(est.world_T_receptacle, truth, kind)
    assert te_mm <= 1.0 and re_deg <= 1.0
    assert est.fitness > 0.7 and np.isfinite(est.world_T_receptacle).all()
    if kind == "battery_tray":  # the hint picks the half turn
        assert est.world_T_receptacle[:3, 0] @ truth[:3, 0] > 0.99


def test_no_depth_is_a_clear_error(built_assets):
    mesh = _receptacle(built_assets, "gear", "shaft")
    frame = cell_camera().render(0.0)
    empty = Frame(frame.gray, np.zeros_like(frame.depth), frame.segmentation, frame.intrinsics,
                  frame.world_T_camera)
    with pytest.raises(PerceptionError):
        estimate_receptacle_pose(empty, mesh, "shaft")
    with pytest.raises(PerceptionError, match="nothing stands"):
        estimate_receptacle_pose(frame, mesh, "shaft")  # a bare table
    with pytest.raises(PerceptionError, match="kind"):
        estimate_receptacle_pose(frame, mesh, "funnel")


def test_the_tray_is_turned_so_that_its_spring_is_at_minus_x():
    from yodo.perception.receptacle_pose import spring_end_first

    tray = dict(inner_length_mm=60.0, floor_thickness_mm=3.0,
                spring=dict(free_length_m=0.016, outer_diameter_m=0.01, anchor_m=[-0.03, 0.0, 0.0115]))
    world_T_tray = np.eye(4)
    world_T_tray[:3, 3] = [0.5, 0.2, 0.0]
    coil = np.c_[np.linspace(-0.029, -0.015, 40), np.zeros(40), np.full(40, 0.015)] + [0.5, 0.2, 0.0]
    assert np.array_equal(spring_end_first(coil, world_T_tray, tray), world_T_tray)
    mirrored = coil * [-1, 1, 1] + [1.0, 0, 0]  # the coil at the other end
    turned = spring_end_first(mirrored, world_T_tray, tray)
    assert np.allclose(turned[:3, :3], np.diag([-1.0, -1.0, 1.0])) and np.allclose(turned[:3, 3], world_T_tray[:3, 3])
