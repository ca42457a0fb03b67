"""One synthetic NUNOCS sample: drop a scaled training instance on a table, settle, look at it.

Everything a sample draws comes from its own generator, seeded by (seed, sample index), so a
sample is the same whichever worker makes it and in whatever order.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sapien
import trimesh
from scipy.spatial.transform import Rotation

from yodo.datagen.config import DatagenConfig
from yodo.errors import ArtifactError
from yodo.perception.cloud import backproject
from yodo.sim.actors import hull_proxy_shape
from yodo.sim.camera import look_at, make_camera
from yodo.sim.physics import PhysicsConfig, make_scene

TABLE_HALF = (0.4, 0.4, 0.02)
TABLE_CENTRE_XY = (0.5, 0.0)
MAX_ATTEMPTS = 20


@dataclass
class Sample:
    points: np.ndarray  # (N, 3) camera frame
    nunocs: np.ndarray  # (N, 3) in [0, 1]
    scale: np.ndarray  # (3,) extents / extents[0]
    camera_T_nunocs: np.ndarray  # (4, 4)
    extents: np.ndarray  # (3,) metres
    instance: int
    n_valid: int
    missing_rate: float
    mask: np.ndarray  # (H, W) bool


def _uniform(rng, pair):
    return float(rng.uniform(pair[0], pair[1]))


class DropSceneGenerator:
    """Makes samples for one category and split; holds one camera and the loaded meshes."""

    def __init__(self, cfg: DatagenConfig, manifest: dict):
        self.cfg = cfg
        self.root = Path(cfg.assets_dir)
        self.instances = [i for i in manifest["instances"] if i["split"] == cfg.split]
        if not self.instances:
            raise ArtifactError(f"{self.root / 'manifest.json'} has no '{cfg.split}' instances")
        self._meshes: dict[str, trimesh.Trimesh] = {}
        self.camera = make_camera(cfg.camera)
        # Not static: the viewpoint changes every sample, so a cached cast of the table would
        # be redone each time; rasterising its 12 triangles is far cheaper.
        self.camera.add_actor("table", trimesh.creation.box(extents=2 * np.asarray(TABLE_HALF)),
                              albedo=0.45, static=False)

    def _mesh(self, entry: dict) -> trimesh.Trimesh:
        name = entry["name"]
        if name not in self._meshes:
            path = self.root / entry["mesh"]
            if not path.is_file():
                raise ArtifactError(f"missing mesh {path} (produced by rule 'assets')")
            self._meshes[name] = trimesh.load(path, force="mesh", process=False)
        return self._meshes[name]

    def sample(self, index: int) -> Sample:
        rng = np.random.default_rng([self.cfg.seed, index])
        for _ in range(MAX_ATTEMPTS):
            out = self._attempt(rng)
            if out is not None:
                return out
        raise RuntimeError(f"sample {index}: no usable view in {MAX_ATTEMPTS} drops")

    def _attempt(self, rng) -> Sample | None:
        cfg = self.cfg
        k = int(rng.integers(len(self.instances)))
        entry = self.instances[k]
        radial, axial = _uniform(rng, cfg.scale_radial), _uniform(rng, cfg.scale_axial)
        mesh = self._mesh(entry).copy()
        mesh.apply_scale([radial, radial, axial])
        table_h = _uniform(rng, cfg.table_height_m)

        scene = make_scene(PhysicsConfig(
            timestep_s=cfg.timestep_s, gravity=(0.0, 0.0, -_uniform(rng, cfg.gravity)),
            static_friction=_uniform(rng, cfg.friction), dynamic_friction=_uniform(rng, cfg.friction),
            restitution=_uniform(rng, cfg.restitution), solver_position_iterations=8))
        material = sapien.physx.get_default_material()
        table = sapien.physx.PhysxRigidStaticComponent()
        table.attach(sapien.physx.PhysxCollisionShapeBox(half_size=list(TABLE_HALF), material=material))
        table_entity = sapien.Entity()
        table_entity.add_component(table)
        table_entity.pose = sapien.Pose([*TABLE_CENTRE_XY, table_h - TABLE_HALF[2]])
        scene.add_entity(table_entity)

        body = sapien.physx.PhysxRigidDynamicComponent()
        # Resting on a plane only touches the convex hull, so the hull is an exact proxy here.
        body.attach(hull_proxy_shape(mesh.vertices, material, density=1200.0))
        obj = sapien.Entity()
        obj.add_component(body)
        R = Rotation.random(random_state=rng).as_matrix()
        lowest = float((mesh.vertices @ R.T)[:, 2].min())
        xy = np.asarray(TABLE_CENTRE_XY) + rng.uniform(-cfg.drop_xy_m, cfg.drop_xy_m, 2)
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = [xy[0], xy[1], table_h - lowest + _uniform(rng, cfg.drop_height_m)]
        obj.pose = sapien.Pose(T.astype(np.float32))
        scene.add_entity(obj)

        still = 0
        for _ in range(int(cfg.settle_max_s / cfg.timestep_s)):
            scene.step()
            if np.linalg.norm(body.linear_velocity) < 2e-3 and np.linalg.norm(body.angular_velocity) < 2e-2:
                still += 1
                if still >= 25:
                    break
            else:
                still = 0
        world_T_obj = obj.pose.to_transformation_matrix().astype(np.float64)
        centre = world_T_obj[:3, 3]
        if abs(centre[0] - TABLE_CENTRE_XY[0]) > TABLE_HALF[0] - 0.02 or \
                abs(centre[1] - TABLE_CENTRE_XY[1]) > TABLE_HALF[1] - 0.02 or centre[2] < table_h - 0.01:
            return None  # rolled off the table

        eye = np.asarray(cfg.camera_eye_m) + rng.uniform(-cfg.eye_jitter_m, cfg.eye_jitter_m, 3)
        target = np.asarray(cfg.camera_target_m) + rng.uniform(-cfg.target_jitter_m, cfg.target_jitter_m, 3)
        target[:2] += np.asarray(centre[:2]) - np.asarray(cfg.camera_target_m[:2])
        target[2] += table_h
        world_T_cam = look_at(eye + [0.0, 0.0, table_h], target)
        self.camera.set_camera_pose(world_T_cam)
        self.camera.set_pose("table", table_entity.pose.to_transformation_matrix())
        self.camera.reseed(rng.integers(2**63))
        obj_id = self.camera.add_actor("object", mesh, albedo=float(rng.uniform(0.3, 0.9)))
        try:
            self.camera.set_pose("object", world_T_obj)
            frame = self.camera.render()
        finally:
            self.camera.remove_actor("object")
        # Labels only: the segmentation image is ground truth and may be used here.
        mask = frame.segmentation == obj_id
        depth = frame.depth.copy()
        missing = _uniform(rng, (0.0, cfg.missing_rate_max))
        depth[rng.random(depth.shape) < missing] = 0.0
        pts, _ = backproject(depth, frame.intrinsics, np.flatnonzero(mask))
        n_valid = len(pts)
        if n_valid < cfg.min_points:
            return None
        pick = rng.choice(n_valid, cfg.points_per_sample, replace=n_valid < cfg.points_per_sample)
        pts = pts[pick]

        lo, hi = mesh.bounds
        extents = hi - lo
        obj_T_nunocs = np.eye(4)
        obj_T_nunocs[:3, 3] = 0.5 * (lo + hi)
        cam_T_nunocs = np.linalg.inv(world_T_cam) @ world_T_obj @ obj_T_nunocs
        nun_T_cam = np.linalg.inv(cam_T_nunocs)
        p_nun = pts @ nun_T_cam[:3, :3].T + nun_T_cam[:3, 3]
        labels = np.clip(p_nun / extents + 0.5, 0.0, 1.0)
        return Sample(points=pts.astype(np.float32), nunocs=labels.astype(np.float32),
                      scale=(extents / extents[0]).astype(np.float32),
                      camera_T_nunocs=cam_T_nunocs.astype(np.float32), extents=extents.astype(np.float32),
                      instance=self._global_index(entry), n_valid=n_valid, missing_rate=missing, mask=mask)

    def _global_index(self, entry) -> int:
        return [i["name"] for i in self.instances].index(entry["name"])
