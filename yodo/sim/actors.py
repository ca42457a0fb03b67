"""SAPIEN actors from asset-manifest entries (collision only: headless SAPIEN has no renderer).

PhysX drops hull vertices that lie within ``planeTolerance`` (0.7 mm at SAPIEN's 1 m tolerance
scale) of the hull while cooking, which turns a tooth flank into a chord and rounds a 0.05 mm
radial gap away. We therefore cook every convex part in millimetres and give the shape a 1e-3
mesh scale, and yodo.geometry.solid cuts tall prisms into squat ones, since the tolerance also
grows with the hull's size. A vertex may still go where it is within a few microns of its
neighbours' chord (tooth flanks); a part whose cooked hull misses any of its vertices by more
than ``COOK_TOLERANCE_REL`` of its size (min ``COOK_TOLERANCE_M``) is an error, not a silent
approximation. Shaft and bore clearances survive cooking exactly (tests/sim/test_actors.py).
"""

from __future__ import annotations

import functools
import logging
from pathlib import Path

import numpy as np
import sapien
import trimesh
from scipy.spatial import ConvexHull

from yodo.errors import ArtifactError
from yodo.sim import contact_groups

log = logging.getLogger("yodo.sim")

BODY_TYPES = ("dynamic", "kinematic", "static")
COOK_SCALE = 1e3  # metres -> millimetres for cooking
COOK_TOLERANCE_M = 2e-6
COOK_TOLERANCE_REL = 1e-3
# How far the cooked contact hull may fall inside the object: far below the depth camera's noise;
# PhysX caps a hull at 255 vertices, which shaves up to ~0.08 mm off a battery's round side.
CONTACT_HULL_TOLERANCE_M = 1e-4


def load_part_vertices(path: Path) -> np.ndarray:
    """A collision part's distinct vertices (read-only: every episode's rebuild shares them)."""
    return _read_part(*_part_key(path))


def _part_key(path: Path) -> tuple[str, int]:
    """A part file's cache key: a rebuilt asset has a new modification time."""
    path = Path(path)
    if not path.is_file():
        raise ArtifactError(f"missing collision part {path} (produced by rule 'assets')")
    return str(path.resolve()), path.stat().st_mtime_ns


# ManiSkill rebuilds the scene on every reset; parsing the parts' files again was a third of it.
@functools.lru_cache(maxsize=8192)
def _read_part(path: str, mtime_ns: int) -> np.ndarray:
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as e:  # trimesh raises many types on a corrupt file
        raise ArtifactError(f"corrupt collision part {path}: {e} (rerun rule 'assets')") from e
    if len(mesh.vertices) < 4:
        raise ArtifactError(f"corrupt collision part {path}: fewer than 4 vertices (rerun rule 'assets')")
    vertices = np.unique(np.asarray(mesh.vertices, dtype=np.float64), axis=0)
    vertices.setflags(write=False)
    return vertices


@functools.lru_cache(maxsize=256)
def _mass_properties(part_keys: tuple[tuple[str, int], ...], density: float):
    """(mass, centre of mass, principal moments) of non-overlapping convex parts."""
    props = trimesh.util.concatenate([trimesh.convex.convex_hull(_read_part(*k)) for k in part_keys])
    props.density = density
    return float(props.mass), props.center_mass, np.diag(props.moment_inertia).astype(np.float32)


def _part_keys(manifest_dir: str | Path, entry: dict) -> tuple[tuple[str, int], ...]:
    return tuple(_part_key(Path(manifest_dir) / rel) for rel in entry["collision"])


def hull_vertices(manifest_dir: str | Path, entry: dict) -> np.ndarray:
    """The vertices of the convex hull of an entry's collision parts, in its own frame
    (read-only: shared by every episode's rebuild)."""
    return _hull_points(_part_keys(manifest_dir, entry))


@functools.lru_cache(maxsize=256)
def _hull_points(part_keys: tuple[tuple[str, int], ...]) -> np.ndarray:
    points = np.concatenate([_read_part(*k) for k in part_keys])
    hull = points[ConvexHull(points).vertices]
    hull.setflags(write=False)
    return hull


def cooking_loss_m(shape: sapien.physx.PhysxCollisionShapeConvexMesh, vertices_m: np.ndarray) -> float:
    """How far the farthest of the distinct ``vertices_m`` lies outside the hull PhysX cooked
    (0 if it kept them all)."""
    cooked = np.asarray(shape.get_vertices(), dtype=np.float64) / COOK_SCALE
    if len(cooked) == len(vertices_m):
        return 0.0
    planes = ConvexHull(cooked).equations  # signed distances to the cooked hull's facets
    return max(0.0, float((vertices_m @ planes[:, :3].T + planes[:, 3]).max(axis=1).max()))


def convex_shape(vertices_m: np.ndarray, material: sapien.physx.PhysxMaterial, *, density: float,
                 source: str = "part") -> sapien.physx.PhysxCollisionShapeConvexMesh:
    shape = sapien.physx.PhysxCollisionShapeConvexMesh(
        vertices=(vertices_m * COOK_SCALE).astype(np.float32),
        scale=np.full(3, 1.0 / COOK_SCALE, dtype=np.float32), material=material)
    outside = cooking_loss_m(shape, vertices_m)
    size = float(np.ptp(vertices_m, axis=0).max())
    if outside > max(COOK_TOLERANCE_M, COOK_TOLERANCE_REL * size):
        raise ArtifactError(f"PhysX cooked {source} into {len(shape.get_vertices())} of its "
                            f"{len(vertices_m)} vertices, losing {outside * 1e6:.1f} um of its "
                            "shape; the part is not convex")
    shape.set_density(density)
    return shape


def hull_proxy_shape(vertices_m: np.ndarray, material: sapien.physx.PhysxMaterial, *,
                     density: float) -> sapien.physx.PhysxCollisionShapeConvexMesh:
    """One convex hull as the collision shape: exact for resting on a plane (data generation).

    PhysX caps a hull at 255 vertices and may shave a few microns off a dense one; a resting pose
    on a table does not notice.
    """
    hull = trimesh.convex.convex_hull(np.asarray(vertices_m, dtype=np.float64))
    shape = sapien.physx.PhysxCollisionShapeConvexMesh(
        vertices=(hull.vertices * COOK_SCALE).astype(np.float32),
        scale=np.full(3, 1.0 / COOK_SCALE, dtype=np.float32), material=material)
    shape.set_density(density)
    return shape


def build_actor(scene: sapien.Scene, manifest_dir: str | Path, entry: dict, *, body_type: str = "dynamic",
                density: float = 1200.0, name: str | None = None, pose: sapien.Pose | None = None,
                material: sapien.physx.PhysxMaterial | None = None,
                contact_hull: bool = False) -> sapien.Entity:
    """An actor whose collision shape is the entry's exact convex parts, one convex shape each.

    ``contact_hull``: the object a cell's gripper grasps. One more shape, the parts' convex hull,
    takes the contacts with the fingers and the flat supports (see ``yodo.sim.contact_groups``);
    mass and inertia still come from the exact parts. Where PhysX cannot cook the hull within
    ``CONTACT_HULL_TOLERANCE_M`` of the parts, the parts take every contact (slower, not wrong).
    """
    if body_type not in BODY_TYPES:
        raise ValueError(f"body_type must be one of {BODY_TYPES}, got {body_type!r}")
    root = Path(manifest_dir)
    material = material or sapien.physx.get_default_material()
    if body_type == "static":
        component = sapien.physx.PhysxRigidStaticComponent()
    else:
        component = sapien.physx.PhysxRigidDynamicComponent()
        component.kinematic = body_type == "kinematic"
    keys = _part_keys(root, entry)
    parts = [_read_part(*k) for k in keys]
    shapes = [convex_shape(verts, material, density=density, source=rel)
              for verts, rel in zip(parts, entry["collision"])]
    if contact_hull:
        points = _hull_points(keys)
        hull = hull_proxy_shape(points, material, density=density)
        loss = cooking_loss_m(hull, points)
        if loss <= CONTACT_HULL_TOLERANCE_M:
            contact_groups.assign(shapes, "part")
            contact_groups.assign([hull], "hull")
            shapes.append(hull)
        else:
            log.info("%s: its convex hull cooks %.0f um short, so its exact parts take the "
                     "fingers' and the supports' contacts", entry["name"], loss * 1e6)
    for shape in shapes:
        component.attach(shape)
    if body_type == "dynamic":
        # PhysX derives mass from the cooked (millimetre, rescaled) hulls wrongly, so set it from
        # the parts: they do not overlap, so their mass properties add.
        mass, centre, inertia = _mass_properties(keys, density)
        component.mass = mass
        component.cmass_local_pose = sapien.Pose(centre)
        component.inertia = inertia
    entity = sapien.Entity()
    entity.name = name or entry["name"]
    entity.add_component(component)
    if pose is not None:
        entity.pose = pose
    scene.add_entity(entity)
    return entity
