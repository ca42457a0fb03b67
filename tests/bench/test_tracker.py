"""`yodo bench tracker` end to end on a short sequence."""

from __future__ import annotations

from yodo.bench.tracker import run


def test_per_sequence_rows_say_where_it_went_wrong(assets_dir):
    # 12 frames for a 200-frame motion: fast enough to lose the gear.
    out = run(["sequences=1", "frames=12", f"assets={assets_dir}"])
    (row,) = out["per_sequence"]
    assert out["lost_tracks"] == int(row["lost"])
    assert 1 <= row["rot_err_deg_max_at"] <= 11
    if row["lost"]:
        assert 1 <= row["lost_at"] <= 11 and row["lost_reason"]
    else:
        assert row["lost_at"] is None and row["lost_reason"] == ""


def test_the_pushing_hand_is_never_inside_the_object():
    import math

    import numpy as np
    import open3d as o3d
    import trimesh

    from yodo.bench import tracker as tb

    # A cell lying along the push reaches far beyond its radius towards the hand.
    cell = trimesh.creation.cylinder(radius=0.009, height=0.065)
    cell.apply_translation([0, 0, 0.0325])  # origin on the negative end face, as the assets have it
    spec = tb.ObjectSpec("cell", "battery", cell, cell.bounds, 0.009, 0.065, cell, 0.0)
    closest = np.inf
    for yaw in (0.0, math.pi / 2, 2.5):
        params = {"yaw0": yaw, "offset": np.zeros(3), "push_dir": 0.3}
        for s in np.linspace(0, 1, 41):
            T = tb.object_path(spec, "push", s, params)
            obj = cell.copy().apply_transform(T)
            scene = o3d.t.geometry.RaycastingScene()
            scene.add_triangles(o3d.core.Tensor(obj.vertices.astype(np.float32)),
                                o3d.core.Tensor(obj.faces.astype(np.uint32)))
            for mesh, To in zip(tb.hand_meshes(), tb.occluder_poses(spec, "push", s, T, params)):
                pts = mesh.copy().apply_transform(To).sample(400, seed=0).astype(np.float32)
                closest = min(closest, float(scene.compute_signed_distance(o3d.core.Tensor(pts)).numpy().min()))
    assert 0.0015 < closest < 0.003  # the palm stops 2 mm short of the surface at the shove
