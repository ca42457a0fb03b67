"""Collision checking of the cell's arm (coal, through pinocchio's GeometryModel).

What is checked, at joint positions q of an ``ArmModel``:

- the arm's and gripper's links against each other, as convex hulls of their collision meshes
  (exact enough at planning margins and an order of magnitude faster than the meshes). Pairs
  on the same or adjacent joints are skipped (they touch by construction), so are arm links
  one joint apart (their hulls meet at a bent joint; the meshes never did, in 20 000 random
  configurations and at the wrist's limits), and so are pairs already in contact at the
  neutral pose (touching in the CAD model, never a real collision);
- every moving link against static obstacles given in the world frame: boxes, cylinders and
  convex meshes (the table, the receptacle's convex parts, an obstacle). The base link never
  moves, so it is not checked against them;
- optionally an attached object (the grasped object, as its convex hull) fixed in the TCP frame,
  against the obstacles and the arm's links, but not against the gripper that holds it.

``margin_m`` inflates every pair with the environment (obstacles, attached object): two shapes
closer than it count as colliding. Self-collision pairs use no margin: neighbouring links of the
iiwa come within centimetres of each other in ordinary poses, and their hulls are already larger
than the links.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass, field

import numpy as np
import trimesh

from yodo.errors import YodoError
from yodo.robot.cell_urdf import COMPLIANCE_JOINTS, FINGER_LINKS, GRIPPER_LINK, TCP_LINK
from yodo.robot.kinematics import ArmModel, IKConfig, IKResult, as_pose, geometry_mesh

GRIPPER_LINKS = (*(f"{j}_link" for j in COMPLIANCE_JOINTS), GRIPPER_LINK, *FINGER_LINKS)
ATTACHED = "attached_object"


def convex_hull_shape(vertices, faces=None):
    """A coal Convex, the convex hull (qhull) of the given points."""
    import coal

    vertices = np.asarray(vertices, np.float64)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) < 4 \
            or not np.isfinite(vertices).all():
        raise YodoError(f"convex shape: expected >= 4 finite 3D points, got {vertices.shape}")
    faces = np.zeros((0, 3), np.int64) if faces is None else np.asarray(faces, np.int64)
    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(len(faces), len(vertices))
    bvh.addVertices(vertices)
    if len(faces):
        bvh.addTriangles(faces)
    bvh.endModel()
    bvh.buildConvexHull(False, "Qt")
    return bvh.convex


@dataclass(frozen=True)
class Obstacle:
    """A static obstacle: a shape in its own frame, placed at world_T_shape.

    Build one with ``Obstacle.box``, ``Obstacle.cylinder`` or ``Obstacle.convex``.
    """

    name: str
    kind: str  # "box" | "cylinder" | "convex"
    world_T_shape: np.ndarray
    size: tuple[float, ...] = ()  # box: extents (x, y, z); cylinder: (radius, height)
    mesh: trimesh.Trimesh | None = field(default=None, repr=False)  # convex: its points

    @classmethod
    def box(cls, name: str, extents, world_T_box) -> "Obstacle":
        """A box centred on its frame, with full side lengths ``extents``."""
        return cls(name, "box", as_pose(world_T_box, name), _positive(name, extents, 3))

    @classmethod
    def cylinder(cls, name: str, radius: float, height: float, world_T_cylinder) -> "Obstacle":
        """A cylinder centred on its frame, axis along the frame's z."""
        return cls(name, "cylinder", as_pose(world_T_cylinder, name),
                   _positive(name, (radius, height), 2))

    @classmethod
    def convex(cls, name: str, mesh: trimesh.Trimesh, world_T_mesh) -> "Obstacle":
        """The convex hull of a mesh, in the mesh's frame.

        A concave object (a receptacle with a cavity) is one Obstacle per convex part, e.g. the
        assets' collision parts; its single hull would fill the cavity.
        """
        vertices = np.asarray(getattr(mesh, "vertices", ()), np.float64)
        if vertices.ndim != 2 or len(vertices) < 4 or not np.isfinite(vertices).all():
            raise YodoError(f"obstacle {name!r}: expected a mesh with >= 4 finite vertices")
        return cls(name, "convex", as_pose(world_T_mesh, name), mesh=mesh)

    def shape(self):
        import coal

        if self.kind == "box":
            return coal.Box(*self.size)
        if self.kind == "cylinder":
            return coal.Cylinder(*self.size)
        if self.kind == "convex":
            return _mesh_hull(self.mesh)
        raise YodoError(f"obstacle {self.name!r}: unknown kind {self.kind!r}")


def obstacles_from(entries) -> list[Obstacle]:
    """Obstacles from the planning world's entries (dicts of name, kind "box" | "mesh", world_T
    and size or mesh), as the env's ``planning_obstacles()`` and ``policy.scene`` give them."""
    out = []
    for o in entries:
        if o["kind"] == "box":
            out.append(Obstacle.box(o["name"], o["size"], o["world_T"]))
        else:
            out.append(Obstacle.convex(o["name"], o["mesh"], o["world_T"]))
    return out


def _positive(name: str, values, n: int) -> tuple[float, ...]:
    v = np.asarray(values, np.float64).reshape(-1)
    if v.shape != (n,) or not np.isfinite(v).all() or (v <= 0).any():
        raise YodoError(f"obstacle {name!r}: expected {n} positive sizes, got {values!r}")
    return tuple(float(x) for x in v)


# What a checker needs of its arm alone (link hulls, self-collision pairs), per arm: qhull over
# the link meshes is most of a checker's construction, and a policy builds a checker per grasp
# candidate or attached object.
_HULLS: "weakref.WeakKeyDictionary[ArmModel, list]" = weakref.WeakKeyDictionary()
_SELF_PAIRS: "weakref.WeakKeyDictionary[ArmModel, list]" = weakref.WeakKeyDictionary()
# Obstacle hulls per mesh: an episode's receptacle is one mesh, in every checker of the episode.
_MESH_HULLS: "weakref.WeakKeyDictionary[trimesh.Trimesh, object]" = weakref.WeakKeyDictionary()


def _link_hulls(arm: ArmModel) -> list:
    """(GeometryObject, coal Convex hull) of each collision geometry of the arm, cached."""
    if arm not in _HULLS:
        _HULLS[arm] = [(g, convex_hull_shape(geometry_mesh(g).vertices))
                       for g in arm.collision_model.geometryObjects]
    return _HULLS[arm]


def _mesh_hull(mesh: trimesh.Trimesh):
    """The coal Convex hull of a mesh, cached while the mesh lives (meshes are not mutated)."""
    hull = _MESH_HULLS.get(mesh)
    if hull is None:
        hull = _MESH_HULLS[mesh] = convex_hull_shape(mesh.vertices, mesh.faces)
    return hull


def _checked(obstacles) -> tuple[Obstacle, ...]:
    obstacles = tuple(obstacles)
    if not all(isinstance(o, Obstacle) for o in obstacles):
        raise YodoError("obstacles: expected Obstacle.box / cylinder / convex instances")
    names = [o.name for o in obstacles]
    if len(set(names)) != len(names) or ATTACHED in names:
        raise YodoError(f"obstacle names must be unique and not {ATTACHED!r}, got {names}")
    return obstacles


class CollisionChecker:
    """Is the arm, at joint positions q, in collision with itself, the scene or what it holds?

    arm: the ArmModel (its world_T_base places the obstacles relative to the robot).
    obstacles: static Obstacles in the world frame.
    margin_m: safety distance to the obstacles and the attached object; shapes closer collide.
    """

    def __init__(self, arm: ArmModel, obstacles=(), *, margin_m: float = 0.0):
        import pinocchio as pin

        self._pin = pin
        if not (np.isfinite(margin_m) and margin_m >= 0):
            raise YodoError(f"margin_m must be >= 0, got {margin_m}")
        self.arm = arm
        self.margin_m = float(margin_m)
        self.obstacles: tuple[Obstacle, ...] = _checked(obstacles)
        self._attached: tuple[trimesh.Trimesh, np.ndarray] | None = None
        self._data = arm.model.createData()
        self._link_shapes = _link_hulls(arm)
        if arm not in _SELF_PAIRS:
            _SELF_PAIRS[arm] = self._self_collision_pairs()
        self._self_pairs = _SELF_PAIRS[arm]
        self._build()

    # --- what the checker holds -------------------------------------------------------------

    def attach(self, mesh: trimesh.Trimesh, tcp_T_object) -> None:
        """Carry an object (its convex hull) rigidly in the TCP frame, e.g. after a grasp."""
        self._attached = (mesh, as_pose(tcp_T_object, "tcp_T_object"))
        self._build()

    def detach(self) -> None:
        self._attached = None
        self._build()

    def set_obstacles(self, obstacles) -> None:
        """Replace the static obstacles (a new episode's receptacle pose, say)."""
        self.obstacles = _checked(obstacles)
        self._build()

    @property
    def geometry_names(self) -> list[str]:
        return [g.name for g in self._geom.geometryObjects]

    # --- queries ------------------------------------------------------------------------------

    def in_collision(self, q) -> bool:
        """True if any checked pair is closer than the margin at q (stops at the first)."""
        pin = self._pin
        return bool(pin.computeCollisions(self.arm.model, self._data, self._broadphase,
                                          self.arm.check_q(q), True))

    def colliding_pairs(self, q) -> list[tuple[str, str]]:
        """Names of every colliding pair at q, for diagnostics (slower than in_collision)."""
        pin = self._pin
        pin.computeCollisions(self.arm.model, self._data, self._geom, self._gdata,
                              self.arm.check_q(q), False)
        objects = self._geom.geometryObjects
        return [(objects[p.first].name, objects[p.second].name)
                for p, res in zip(self._geom.collisionPairs, self._gdata.collisionResults)
                if res.isCollision()]

    def is_valid(self, q) -> bool:
        """Within the joint limits and collision-free."""
        q = self.arm.check_q(q)
        lo, hi = self.arm.joint_limits
        return bool(np.all(q >= lo) and np.all(q <= hi)) and not self.in_collision(q)

    def ik_collision_free(self, world_T_target, *, frame: str = TCP_LINK, q_seed=None,
                          seed: int = 0, config: IKConfig | None = None) -> IKResult:
        """IK whose accepted solution is also collision-free; tries restarts until one is.

        To choose among symmetric goal poses, call it per candidate and keep the successes.
        """
        return self.arm.ik(world_T_target, frame=frame, q_seed=q_seed, seed=seed, config=config,
                           accept=lambda q: not self.in_collision(q))

    # --- construction -------------------------------------------------------------------------

    def _links_geometry(self):
        """A GeometryModel holding the arm's convex link shapes, in collision_model's order."""
        pin = self._pin
        geom = pin.GeometryModel()
        for g, shape in self._link_shapes:
            geom.addGeometryObject(pin.GeometryObject(g.name, g.parentJoint, g.parentFrame,
                                                      g.placement, shape))
        return geom

    def _self_collision_pairs(self) -> list[tuple[int, int]]:
        """Link pairs worth checking: not on the same or adjacent joints, apart at neutral."""
        pin = self._pin
        model = self.arm.model
        geom = self._links_geometry()
        candidates = []
        for i, (a, _) in enumerate(self._link_shapes):
            for j in range(i + 1, len(self._link_shapes)):
                b = self._link_shapes[j][0]
                ja, jb = a.parentJoint, b.parentJoint
                if ja == jb or model.parents[ja] == jb or model.parents[jb] == ja:
                    continue
                # Two arm links one joint apart (e.g. links 5 and 7 around the wrist joint 6):
                # their convex hulls fill the elbow between them and meet when it bends, which
                # the real links do not. The gripper's boxes are still checked against them.
                arm_links = a.name.startswith("lbr_iiwa_link") and b.name.startswith("lbr_iiwa_link")
                if arm_links and (model.parents[model.parents[jb]] == ja
                                  or model.parents[model.parents[ja]] == jb):
                    continue
                candidates.append((i, j))
                geom.addCollisionPair(pin.CollisionPair(i, j))
        data = pin.GeometryData(geom)
        pin.computeCollisions(model, model.createData(), geom, data, self.arm.neutral, False)
        return [c for c, res in zip(candidates, data.collisionResults) if not res.isCollision()]

    def _build(self) -> None:
        pin = self._pin
        model = self.arm.model
        base_T_world = np.linalg.inv(self.arm.world_T_base)
        geom = self._links_geometry()
        links = list(range(len(self._link_shapes)))
        moving = [i for i in links if self._link_shapes[i][0].parentJoint != 0]
        for o in self.obstacles:
            # pinocchio's universe is the robot base, so world placements move into it.
            M = base_T_world @ o.world_T_shape
            geom.addGeometryObject(pin.GeometryObject(o.name, 0, 0, pin.SE3(M[:3, :3], M[:3, 3]),
                                                      o.shape()))
        obstacles = list(range(len(links), len(links) + len(self.obstacles)))
        pairs = list(self._self_pairs) + [(i, k) for i in moving for k in obstacles]
        if self._attached is not None:
            mesh, tcp_T_object = self._attached
            fid = model.getFrameId(TCP_LINK)
            tcp = model.frames[fid]
            placement = tcp.placement * pin.SE3(tcp_T_object[:3, :3], tcp_T_object[:3, 3])
            held = geom.addGeometryObject(pin.GeometryObject(
                ATTACHED, tcp.parentJoint, fid, placement,
                _mesh_hull(mesh)))
            gripper = {i for i in links
                       if model.frames[self._link_shapes[i][0].parentFrame].name in GRIPPER_LINKS}
            pairs += [(i, held) for i in links if i not in gripper]
            pairs += [(k, held) for k in obstacles]
        for i, j in pairs:
            geom.addCollisionPair(pin.CollisionPair(i, j))
        data = pin.GeometryData(geom)
        for k in range(len(self._self_pairs), len(pairs)):
            data.collisionRequests[k].security_margin = self.margin_m
        self._geom, self._gdata = geom, data
        # Bounding-box culling halves the cost of a check; it keeps the pair list and margins.
        self._broadphase = pin.BroadPhaseManager_DynamicAABBTreeCollisionManager(model, geom, data)
