"""Small rendered scenes for the perception tests (test code: it may use yodo.sim)."""

from __future__ import annotations

import trimesh

from yodo.bench.tracker import camera_pose, pose, rot
from yodo.sim.camera import CameraConfig, make_camera

# Half resolution, same field of view: 4x fewer rays, the objects still ~25 px wide.
HALF = dict(width=320, height=240, fx=350.0, fy=350.0, cx=159.5, cy=119.5)


def cell_camera(seed: int = 0, **kw):
    cam = make_camera(CameraConfig(seed=seed, **kw))
    cam.set_camera_pose(camera_pose())
    cam.add_actor("table", trimesh.creation.box(extents=(1.2, 0.8, 0.05)), albedo=0.45,
                  static=True)
    cam.set_pose("table", pose((0.0, 0.0, -0.025)))
    return cam


__all__ = ["HALF", "cell_camera", "pose", "rot"]
