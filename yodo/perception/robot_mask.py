"""The robot's own pixels in a camera frame, from its kinematics (the self-filter, per pixel).

The policy knows its joints and its robot's geometry, so it can say which pixels show the arm
and the gripper: the links posed by forward kinematics (compliance device at rest, fingers at the
measured opening) are ray-cast from the calibrated camera. A pixel is the robot's where its
measured surface is not clearly in front of the posed robot, or where its point lies within a
margin of a link: the passive compliance device deflects the real hand a few millimetres from
where the kinematics put it, which shifts its silhouette. An object held in front of the fingers
stays out of the mask; its points within the margin of a pad are lost to it, a sliver (a wider
margin cut enough of a gear's rim beside the pads to bias its fit towards the other side).

`yodo.perception.segmentation.RobotFilter` does the same by distance alone, for whole clouds.
"""

from __future__ import annotations

import numpy as np
import open3d as o3d

from yodo.observation import Frame
from yodo.perception.cloud import backproject, invert, project, transform

NTHREADS = 1


def _rays(uu: np.ndarray, vv: np.ndarray, K) -> o3d.core.Tensor:
    """Open3D rays from the camera's centre through pixels (uu, vv), with unit z: the distance
    to a hit along one is its z-depth."""
    rays = np.zeros((uu.size, 6), np.float32)
    rays[:, 3] = (uu - K.cx) / K.fx
    rays[:, 4] = (vv - K.cy) / K.fy
    rays[:, 5] = 1.0
    return o3d.core.Tensor(rays)


class RobotMasker:
    """mask(frame, arm_q, opening_m, roi) -> (H, W) bool of the robot's pixels."""

    def __init__(self, spec=None, *, front_tol_m: float = 0.001, margin_m: float = 0.001):
        from yodo.robot.cell_urdf import GripperSpec, cell_robot_urdf
        from yodo.robot.kinematics import RobotModel

        self.spec = spec or GripperSpec()
        self.model = RobotModel(cell_robot_urdf(self.spec), geometry="collision")
        self.front_tol_m, self.margin_m = float(front_tol_m), float(margin_m)
        self._meshes = [(np.asarray(lm.mesh.vertices, np.float64), np.asarray(lm.mesh.faces,
                                                                             np.uint32))
                        for lm in self.model.links]

    def full_q(self, arm_q, opening_m: float) -> np.ndarray:
        """The URDF's joints for arm joints and a pad gap: device at rest, each finger at half."""
        half = float(np.clip(opening_m, 0.0, self.spec.stroke_m)) / 2
        return np.concatenate([np.asarray(arm_q, np.float64).reshape(7), np.zeros(4),
                               [half, half]])

    def mask(self, frame: Frame, arm_q, opening_m: float, roi=None) -> np.ndarray:
        """The robot's pixels (only within roi = (u0, v0, u1, v1), inclusive, when given)."""
        K = frame.intrinsics
        H, W = K.height, K.width
        u0, v0, u1, v1 = roi if roi is not None else (0, 0, W - 1, H - 1)
        out = np.zeros((H, W), bool)
        if u1 < u0 or v1 < v0:
            return out
        cam_T_world = invert(np.asarray(frame.world_T_camera, np.float64))
        # Only the links whose image reaches into the region, and rays only where they may
        # hit: the region is the object's neighbourhood, most of the arm is far from it.
        grid = np.zeros((v1 - v0 + 1, u1 - u0 + 1), bool)
        scene, boxes = o3d.t.geometry.RaycastingScene(nthreads=NTHREADS), []
        pad = 2  # pixels, for the margin and rounding
        for (V, F), T in zip(self._meshes, self.model.mesh_poses(self.full_q(arm_q, opening_m))):
            Vc = transform(cam_T_world @ T, V)
            if Vc[:, 2].min() > 0.05:
                uv = project(Vc, K)
                a0, b0 = np.floor(uv.min(0)).astype(int) - pad
                a1, b1 = np.ceil(uv.max(0)).astype(int) + pad
                if a1 < u0 or b1 < v0 or a0 > u1 or b0 > v1:
                    continue
                grid[max(b0, v0) - v0:min(b1, v1) - v0 + 1,
                     max(a0, u0) - u0:min(a1, u1) - u0 + 1] = True
            else:  # reaching behind the camera: every pixel may see it
                grid[:] = True
            scene.add_triangles(o3d.core.Tensor(Vc.astype(np.float32)), o3d.core.Tensor(F))
            boxes.append((Vc.min(0) - self.margin_m, Vc.max(0) + self.margin_m))
        robot = np.zeros_like(grid)
        if not boxes:
            return out
        vv, uu = np.nonzero(grid)
        vv, uu = vv + v0, uu + u0
        model_z = scene.cast_rays(_rays(uu, vv, K), nthreads=NTHREADS)["t_hit"].numpy()
        depth = np.asarray(frame.depth, np.float32)[vv, uu]
        has = depth > 0
        robot[grid] = np.isfinite(model_z) & (~has | (depth >= model_z - self.front_tol_m))
        # Near a link, in 3D: the hand where the device has deflected it off its model.
        free = has & ~robot[grid]
        pix = vv[free] * W + uu[free]
        if pix.size:
            pts, pix = backproject(frame.depth, K, pix)
            near = np.zeros(len(pts), bool)
            for lo, hi in boxes:
                near |= np.all((pts >= lo) & (pts <= hi), axis=1)
            if near.any():
                d = scene.compute_distance(o3d.core.Tensor(pts[near].astype(np.float32)),
                                           nthreads=NTHREADS).numpy()
                close = pix[near][d < self.margin_m]
                robot[close // W - v0, close % W - u0] = True
        out[v0:v1 + 1, u0:u1 + 1] = robot
        return out

    def in_view(self, intrinsics, world_T_camera, arm_q, opening_m: float,
                mesh_world) -> int:
        """How many pixels of a mesh (trimesh, world frame) the camera would see with the robot
        at arm_q: the mesh ray-cast alone, then the pixels this mask would take out of that
        depth. Before moving there: whether a pose shows what is in the hand."""
        K = intrinsics
        cam = transform(invert(np.asarray(world_T_camera, np.float64)),
                        np.asarray(mesh_world.vertices, np.float64))
        if cam[:, 2].min() <= 0.05:
            return 0
        uv = project(cam, K)
        u0, v0 = np.maximum(np.floor(uv.min(0)).astype(int), 0)
        u1, v1 = np.minimum(np.ceil(uv.max(0)).astype(int), [K.width - 1, K.height - 1])
        if u1 < u0 or v1 < v0:
            return 0
        scene = o3d.t.geometry.RaycastingScene(nthreads=NTHREADS)
        scene.add_triangles(o3d.core.Tensor(cam.astype(np.float32)),
                            o3d.core.Tensor(np.asarray(mesh_world.faces, np.uint32)))
        vv, uu = (g.ravel() for g in np.mgrid[v0:v1 + 1, u0:u1 + 1])
        z = scene.cast_rays(_rays(uu, vv, K), nthreads=NTHREADS)["t_hit"].numpy()
        depth = np.zeros((K.height, K.width), np.float32)
        depth[vv, uu] = np.where(np.isfinite(z), z, 0.0)
        frame = Frame(np.zeros_like(depth), depth, np.zeros(depth.shape, np.int32), K,
                      np.asarray(world_T_camera, np.float64))
        robot = self.mask(frame, arm_q, opening_m, (u0, v0, u1, v1))
        return int(((depth > 0) & ~robot).sum())

