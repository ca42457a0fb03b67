"""The ``baseline-data`` stage: kPAM's (and DON's) training data, collected the way kPAM collects
it. One TRAINING instance at a time lies on the cell's table at a seeded rest pose (a cell on its
side, a gear flat: a plain, flip-symmetric gear also upside down, a hub gear only hub up, as the
tasks start them; random yaw, xy within ``placement_xy_m`` of the cell camera's target). A camera
on a fixed scanning trajectory looks at it: the cell's static view plus rings around the
workspace at several elevations and distances. The keypoints are "annotated" once per placement
(``yodo.baselines.keypoints.ordered``) and every image inherits them.

The object's mask is the POLICY's segmentation (``yodo.perception.segmentation.object_on_table``
against a frame of the empty table from the same camera pose, as ``yodo.policy.observe``'s first
look does), never the renderer's ground truth. A view where it finds nothing, or fewer than
``min_mask_px`` pixels, is skipped and counted. Test instances never appear.

Seeding: a placement draws from ``default_rng([seed, train_index, placement])`` and the camera
noise of its view v from ``[seed, train_index, placement, v, 1]`` (train_index: the instance's
position among the assets manifest's training instances). The empty table is captured once per
view, as a scanning rig would before the objects go on it, its noise from ``[seed, v]``. So the
data do not depend on the worker count or on which instances a run scans.

Layout of ``out_dir`` (built beside it and renamed into place whole, so a partial run never
looks complete): ``manifest.json`` and one ``shard_NNNNN.npz`` per (instance, placement), N images each:

========================  ===================  ==========================================
array                     shape, dtype         meaning
========================  ===================  ==========================================
gray                      (N, S, S) uint8      crop of the gray image (S = crop_size)
depth                     (N, S, S) float32    crop of the depth, metres, 0 = missing
mask_packed               (N, ceil(S*S/8)) u8  crop of the segmentation mask, np.packbits
box                       (N, 3) float64       crop box u0, v0, side in full-image pixels
uv                        (N, K, 2) float64    keypoints' full-image pixel (u, v)
kp_depth                  (N, K) float32       keypoints' camera z, metres
kp_camera                 (N, K, 3) float32    keypoints in the camera frame, metres
axis_camera               (N, K, 3) float32    keypoints' unit axes in the camera frame
world_T_camera            (N, 4, 4) float64    camera pose (OpenCV frame), world = robot base
world_T_object            (N, 4, 4) float64    the instance's pose (label source only)
instance                  (N,) int32           index into the manifest's ``instances``
placement                 (N,) int32           placement index of the instance
view                      (N,) int32           index into the manifest's ``views``
mask_px                   (N,) int32           full-image segment size, pixels
seg_iou                   (N,) float32         IoU of the segment with the renderer's object
                                               mask (a diagnostic, never an input)
========================  ===================  ==========================================

K keypoints in ``manifest["keypoints"]`` order (``yodo.baselines.keypoints.names``). Hidden
keypoints (under the object, behind it) are labelled all the same.

Pixel convention: ``yodo.perception.cloud.project``/``backproject``'s and ``yodo.baselines.crop``'s,
continuous image coordinates with pixel k's centre at k (pixel k spans [k - 0.5, k + 0.5)), in
which the manifest's ``intrinsics`` (fx, fy, cx, cy, width, height) are given. So
``uv = project(kp_camera, intrinsics)``, ``round(uv)`` is the pixel a keypoint falls in, and
``yodo.baselines.crop.to_crop(uv, box, S)`` its crop coordinates (crop pixel i centred at i).

``load_scans(dir)`` reads it all back, checked (sha256, names, shapes, dtypes, finiteness).
"""

from __future__ import annotations

import json
import logging
import math
import multiprocessing as mp
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from omegaconf import MISSING

from yodo.assets.config import CategoryConfig
from yodo.errors import ArtifactError, ConfigError, require
from yodo.sim.camera import CameraConfig
from yodo.sim.camera import validate as validate_camera

log = logging.getLogger("yodo.datagen.scan")

RULE = "baseline_data"
MANIFEST_VERSION = 1
# The cell's geometry (yodo.sim.cell.CellConfig): its camera sits at azimuth 0 (+x) of its target.
CELL_TARGET_XY = (0.55, 0.0)


@dataclass
class ScanConfig:
    # The category group (conf/category/*.yaml): `category=gear` selects it, as for `assets`.
    category: CategoryConfig = field(default_factory=CategoryConfig)
    assets_dir: str = MISSING  # the `assets` rule's output for this category
    out_dir: str = MISSING
    instances: list[str] = field(default_factory=list)  # training instances to scan; [] = all
    placements_per_instance: int = 2
    # Where the object lies: within this of the cell camera's target (0.55, 0), yaw uniform.
    placement_xy_m: float = 0.03
    # The scanning trajectory, fixed in the world: the cell's static view, then rings about
    # the target raised by ring_target_height_m, for each distance, each elevation, and
    # ring_azimuths azimuths from +x (the cell camera's side), each elevation's ring turned by
    # a further 1/len(elevations) of the azimuth step so that no two rings share an azimuth.
    cell_view: bool = True
    ring_distances_m: list[float] = field(default_factory=lambda: [0.5, 0.7, 0.9])
    ring_elevations_deg: list[float] = field(default_factory=lambda: [30.0, 50.0, 70.0])
    ring_azimuths: int = 10
    ring_target_height_m: float = 0.01
    object_albedo: tuple[float, float] = (0.45, 0.75)  # per placement, uniform (the cell: 0.6)
    min_mask_px: int = 50  # views whose segment is smaller are skipped
    crop_size: int = 64
    crop_margin: float = 0.25  # the crop is this much wider than the mask's longer side
    crop_min_side_px: float = 24.0
    workers: int = 2
    seed: int = 0
    camera: CameraConfig = field(default_factory=CameraConfig)


def validate(cfg: ScanConfig) -> None:
    from yodo.assets.categories import get
    from yodo.baselines.keypoints import names

    get(cfg.category.name)
    try:
        names(cfg.category.name)
    except KeyError as e:
        raise ConfigError("category", str(e.args[0])) from None
    require(all(isinstance(n, str) and n for n in cfg.instances), "instances",
            "must be a list of instance names")
    require(cfg.placements_per_instance >= 1, "placements_per_instance",
            f"must be >= 1, got {cfg.placements_per_instance}")
    require(0.0 <= cfg.placement_xy_m <= 0.15, "placement_xy_m",
            f"must be in [0, 0.15] (the camera's target), got {cfg.placement_xy_m}")
    validate_camera(cfg.camera, "camera")
    cam = cfg.camera
    for d in cfg.ring_distances_m:
        require(math.isfinite(d) and cam.near_m + 0.1 <= d <= cam.far_m - 0.1, "ring_distances_m",
                f"each must lie 0.1 m inside the camera's range [{cam.near_m}, {cam.far_m}] m, got {d}")
    for e in cfg.ring_elevations_deg:
        require(math.isfinite(e) and 5.0 <= e <= 85.0, "ring_elevations_deg",
                f"each must be in [5, 85] deg (above the table, not straight down), got {e}")
    require(cfg.ring_azimuths >= 0, "ring_azimuths", f"must be >= 0, got {cfg.ring_azimuths}")
    require(abs(cfg.ring_target_height_m) <= 0.1, "ring_target_height_m",
            f"must be within 0.1 m of the table, got {cfg.ring_target_height_m}")
    rings = len(cfg.ring_distances_m) * len(cfg.ring_elevations_deg) * cfg.ring_azimuths
    require(cfg.cell_view or rings > 0, "ring_azimuths",
            "the trajectory has no view: set cell_view=true or rings")
    a, b = cfg.object_albedo
    require(0.0 <= a <= b <= 1.0, "object_albedo", f"needs 0 <= low <= high <= 1, got {[a, b]}")
    require(cfg.min_mask_px >= 1, "min_mask_px", f"must be >= 1, got {cfg.min_mask_px}")
    require(8 <= cfg.crop_size <= 512, "crop_size", f"must be in [8, 512], got {cfg.crop_size}")
    require(0.0 <= cfg.crop_margin <= 2.0, "crop_margin", f"must be in [0, 2], got {cfg.crop_margin}")
    require(cfg.crop_min_side_px >= 1.0, "crop_min_side_px", f"must be >= 1, got {cfg.crop_min_side_px}")
    require(cfg.workers >= 1, "workers", f"must be >= 1, got {cfg.workers}")


# -- the trajectory and the placements ----------------------------------------------------------
def scan_views(cfg: ScanConfig) -> list[np.ndarray]:
    """world_T_camera of every view of the trajectory, in view-index order."""
    from yodo.sim.camera import look_at
    from yodo.sim.cell import CellConfig

    views = [CellConfig().world_T_camera] if cfg.cell_view else []
    target = np.array([*CELL_TARGET_XY, cfg.ring_target_height_m])
    n_el = max(len(cfg.ring_elevations_deg), 1)
    for d in cfg.ring_distances_m:
        for j, el in enumerate(cfg.ring_elevations_deg):
            e = math.radians(el)
            for k in range(cfg.ring_azimuths):
                az = 2.0 * math.pi * (k + j / n_el) / cfg.ring_azimuths
                eye = target + d * np.array([math.cos(e) * math.cos(az), math.cos(e) * math.sin(az),
                                             math.sin(e)])
                views.append(look_at(eye, target))
    return views


def rest_pose(instance: dict, category: str, xy, yaw: float, upside_down: bool) -> np.ndarray:
    """world_T_object of an instance lying on the table (z = 0) as the tasks start it: a cell on
    its side, a gear flat on its bottom face or, upside_down, on its top face."""
    from yodo.sim.tasks.base import yaw_pose
    from yodo.sim.tasks.battery_standing import on_its_side

    if category == "battery":
        return on_its_side(instance, xy, yaw)
    lo, hi = np.asarray(instance["bounds_m"], np.float64)[:, 2]
    if upside_down:
        return yaw_pose(xy[0], xy[1], hi, yaw, np.diag([1.0, -1.0, -1.0]))
    return yaw_pose(xy[0], xy[1], -lo, yaw)


def training_instances(cfg: ScanConfig, assets: dict) -> list[tuple[int, dict]]:
    """(index among the assets' training instances, entry) of each instance to scan. Naming a
    test instance, or one the category lacks, is a ConfigError."""
    train = [i for i in assets["instances"] if i["split"] == "train"]
    if not train:
        raise ArtifactError(f"{cfg.assets_dir}/manifest.json has no 'train' instances (rerun rule 'assets')")
    if not cfg.instances:
        return list(enumerate(train))
    by_name = {e["name"]: k for k, e in enumerate(train)}
    split = {e["name"]: e["split"] for e in assets["instances"]}
    out = []
    for name in cfg.instances:
        require(split.get(name) != "test", "instances",
                f"{name!r} is a test instance: the baselines train on training instances only")
        require(name in by_name, "instances",
                f"unknown instance {name!r}; training instances: {', '.join(by_name)}")
        out.append((by_name[name], train[by_name[name]]))
    return out


# -- one placement, all views --------------------------------------------------------------------
def _stack(rows: list[dict], key: str, shape: tuple, dtype) -> np.ndarray:
    if not rows:
        return np.zeros((0, *shape), dtype)
    return np.stack([r[key] for r in rows]).astype(dtype)


def arrays_spec(crop_size: int, k: int) -> dict[str, tuple[tuple, np.dtype]]:
    """name -> (per-image shape, dtype) of a shard's arrays for crop size S and K keypoints."""
    s = int(crop_size)
    return {
        "gray": ((s, s), np.uint8),
        "depth": ((s, s), np.float32),
        "mask_packed": (((s * s + 7) // 8,), np.uint8),
        "box": ((3,), np.float64),
        "uv": ((k, 2), np.float64),
        "kp_depth": ((k,), np.float32),
        "kp_camera": ((k, 3), np.float32),
        "axis_camera": ((k, 3), np.float32),
        "world_T_camera": ((4, 4), np.float64),
        "world_T_object": ((4, 4), np.float64),
        "instance": ((), np.int32),
        "placement": ((), np.int32),
        "view": ((), np.int32),
        "mask_px": ((), np.int32),
        "seg_iou": ((), np.float32),
    }


class Scanner:
    """Scans one category's instances; holds one camera with the cell's table, and the meshes."""

    def __init__(self, cfg: ScanConfig, instances: list[tuple[int, dict]]):
        import trimesh

        from yodo.baselines.keypoints import names
        from yodo.policy.observe import ObserveConfig
        from yodo.sim.camera import make_camera
        from yodo.sim.cell import CellConfig

        self.cfg = cfg
        self.root = Path(cfg.assets_dir)
        self.instances = instances
        self.views = scan_views(cfg)
        self.keypoints = names(cfg.category.name)
        self.observe = ObserveConfig()
        cell = CellConfig()
        self.camera = make_camera(cfg.camera)
        # Not static: the camera moves every frame, so a cached cast would be redone each time.
        self.camera.add_actor("table", trimesh.creation.box(extents=cell.table_size_m))
        table = np.eye(4)
        table[:3, 3] = [*cell.table_center_xy_m, -cell.table_size_m[2] / 2]
        self.camera.set_pose("table", table)
        self._meshes: dict[str, object] = {}
        self._backgrounds: dict[int, np.ndarray] = {}

    def _mesh(self, entry: dict):
        """The instance's render mesh, loaded once (datagen's loader: it reads self.root and
        caches in self._meshes)."""
        from yodo.datagen.drop_scene import DropSceneGenerator

        return DropSceneGenerator._mesh(self, entry)

    def background(self, v: int) -> np.ndarray:
        """The depth of the empty table from view v (any object must be out of sight), captured
        once per view, as a scanning rig would before the objects go on the table; its noise
        seeded by (seed, v). Leaves the camera at view v."""
        self.camera.set_camera_pose(self.views[v])
        if v not in self._backgrounds:
            self.camera.reseed([self.cfg.seed, v])
            self._backgrounds[v] = self.camera.render().depth
        return self._backgrounds[v]

    def placement(self, j: int, p: int) -> tuple[np.ndarray, float, bool]:
        """(world_T_object, albedo, upside_down) of placement p of the j-th scanned instance."""
        from yodo.baselines.keypoints import flip_symmetric

        cfg = self.cfg
        train_index, entry = self.instances[j]
        rng = np.random.default_rng([cfg.seed, train_index, p])
        xy = np.asarray(CELL_TARGET_XY) + rng.uniform(-cfg.placement_xy_m, cfg.placement_xy_m, 2)
        yaw = float(rng.uniform(-np.pi, np.pi))
        albedo = float(rng.uniform(*cfg.object_albedo))
        # A plain gear lies on either face, alternately: with two placements or more an instance
        # shows both; with one, every other instance lies upside down.
        upside_down = cfg.category.name == "gear" and flip_symmetric(entry) and (train_index + p) % 2 == 1
        return rest_pose(entry, cfg.category.name, xy, yaw, upside_down), albedo, upside_down

    def scan(self, j: int, p: int) -> tuple[dict[str, np.ndarray], dict]:
        """The shard arrays of placement p of the j-th scanned instance, and its counts."""
        from yodo.baselines.crop import crop_box, take
        from yodo.baselines.keypoints import ordered
        from yodo.perception.cloud import PerceptionError, invert, project, transform
        from yodo.perception.segmentation import object_on_table

        cfg, cam, obs = self.cfg, self.camera, self.observe
        train_index, entry = self.instances[j]
        world_T_obj, albedo, upside_down = self.placement(j, p)
        kp_world, axes_world = ordered(entry, world_T_obj)
        gone = np.eye(4)
        gone[:3, 3] = (0.0, 0.0, -10.0)
        obj_id = cam.add_actor("object", self._mesh(entry), albedo=albedo)
        rows, skipped = [], {"no_segment": 0, "small_segment": 0}
        try:
            for v in range(len(self.views)):
                cam.set_pose("object", gone)
                background = self.background(v)
                cam.set_pose("object", world_T_obj)
                cam.reseed([cfg.seed, train_index, p, v, 1])
                frame = cam.render()
                try:
                    seg = object_on_table(frame, background_depth=background, cfg=obs.segmentation,
                                          max_size_m=obs.max_object_m, max_height_m=obs.max_object_height_m)
                except PerceptionError:
                    skipped["no_segment"] += 1
                    continue
                if seg.size < cfg.min_mask_px:
                    skipped["small_segment"] += 1
                    continue
                box = crop_box(seg.mask, cfg.crop_margin, cfg.crop_min_side_px)
                crop = take(frame.gray, frame.depth, seg.mask, box, cfg.crop_size)
                cam_T_world = invert(frame.world_T_camera)
                kp_cam = transform(cam_T_world, kp_world)
                truth = frame.segmentation == obj_id  # labels only: a diagnostic of the segment
                rows.append(dict(
                    gray=crop.gray, depth=crop.depth, mask_packed=np.packbits(crop.mask.ravel()),
                    box=crop.box, uv=project(kp_cam, frame.intrinsics), kp_depth=kp_cam[:, 2],
                    kp_camera=kp_cam, axis_camera=axes_world @ cam_T_world[:3, :3].T,
                    world_T_camera=frame.world_T_camera, world_T_object=world_T_obj,
                    instance=j, placement=p, view=v, mask_px=seg.size,
                    seg_iou=(seg.mask & truth).sum() / max((seg.mask | truth).sum(), 1)))
        finally:
            cam.remove_actor("object")
        arrays = {k: _stack(rows, k, shape, dtype)
                  for k, (shape, dtype) in arrays_spec(cfg.crop_size, len(self.keypoints)).items()}
        info = {"instance": j, "instance_name": entry["name"], "placement": p,
                "upside_down": bool(upside_down), "images": len(rows),
                "skipped": sum(skipped.values()), "skip_reasons": skipped}
        return arrays, info


# -- the stage -----------------------------------------------------------------------------------
_scanner: Scanner | None = None  # one per worker process


def _init_worker(cfg_dict: dict, instances: list[tuple[int, dict]]) -> None:
    global _scanner
    from omegaconf import OmegaConf

    cfg = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(ScanConfig), cfg_dict))
    _scanner = Scanner(cfg, instances)


def _make_shard(job: tuple[int, int, int, str]) -> dict:
    from yodo.datagen.shards import shard_name, write_shard

    k, j, p, out_dir = job
    t0 = time.perf_counter()
    arrays, info = _scanner.scan(j, p)
    path = Path(out_dir) / shard_name(k)
    info.update(file=path.name, sha256=write_shard(path, arrays),
                seconds=round(time.perf_counter() - t0, 3))
    return info


def scan(cfg: ScanConfig) -> dict:
    """Write the scans of cfg's category; return the manifest (plus ``_seconds``)."""
    from yodo.io import read_json, staged_directory

    validate(cfg)
    assets = read_json(Path(cfg.assets_dir) / "manifest.json", produced_by="assets")
    instances = training_instances(cfg, assets)
    with staged_directory(cfg.out_dir) as out:
        manifest = _scan(cfg, instances, out)
    log.info("%s: %d images (%d views skipped) of %d placements in %.1f s (%.3f s/image) -> %s",
             cfg.category.name, manifest["images"], manifest["skipped"], len(manifest["shards"]),
             manifest["_seconds"], manifest["_seconds"] / max(manifest["images"], 1),
             Path(cfg.out_dir) / "manifest.json")
    return manifest


def _scan(cfg: ScanConfig, instances: list, out: Path) -> dict:
    from rich.console import Console
    from rich.progress import Progress

    from yodo.baselines.keypoints import names
    from yodo.io import atomic_write_json
    from yodo.observation import Intrinsics

    views = scan_views(cfg)
    P = cfg.placements_per_instance
    jobs = [(j * P + p, j, p, str(out)) for j in range(len(instances)) for p in range(P)]
    cfg_dict = asdict(cfg)
    t0 = time.perf_counter()
    shards = []
    with Progress(console=Console(stderr=True)) as progress:
        task = progress.add_task(f"baseline-data {cfg.category.name}", total=len(jobs) * len(views))
        if cfg.workers == 1 or len(jobs) == 1:
            _init_worker(cfg_dict, instances)
            for job in jobs:
                shards.append(_make_shard(job))
                progress.advance(task, len(views))
        else:
            # spawn: PhysX and Open3D hold threads and state that a fork would copy half-made.
            workers = min(cfg.workers, len(jobs))
            with mp.get_context("spawn").Pool(workers, _init_worker, (cfg_dict, instances)) as pool:
                for info in pool.imap(_make_shard, jobs):
                    shards.append(info)
                    progress.advance(task, len(views))
    seconds = time.perf_counter() - t0
    K = Intrinsics.from_config(cfg.camera)
    images = sum(s["images"] for s in shards)
    reasons = {r: sum(s["skip_reasons"][r] for s in shards) for r in shards[0]["skip_reasons"]}
    manifest = {
        "version": MANIFEST_VERSION,
        "category": cfg.category.name,
        "split": "train",
        "instances": [e["name"] for _, e in instances],
        "keypoints": list(names(cfg.category.name)),
        "images": images,
        "skipped": sum(reasons.values()),
        "skip_reasons": reasons,
        "crop_size": cfg.crop_size,
        "image_size": [cfg.camera.height, cfg.camera.width],
        "intrinsics": {"fx": K.fx, "fy": K.fy, "cx": K.cx, "cy": K.cy, "width": K.width, "height": K.height},
        "pixel_convention": "pixel k centred at coordinate k (yodo.perception.cloud.project, "
                            "yodo.baselines.crop): uv = project(kp_camera, intrinsics)",
        "views": [np.round(T, 12).tolist() for T in views],
        "shards": shards,
        "seed": cfg.seed,
        "seconds": round(seconds, 2),
        "config": json.loads(json.dumps(cfg_dict)),
    }
    atomic_write_json(out / "manifest.json", manifest)
    manifest["_seconds"] = seconds
    return manifest


def run_stage(cfg: ScanConfig) -> None:
    scan(cfg)


# -- the reader ----------------------------------------------------------------------------------
def _bad(path: Path, why: str) -> ArtifactError:
    return ArtifactError(f"corrupt artifact {path}: {why} (rerun rule '{RULE}')")


def read_manifest(data_dir: str | Path) -> dict:
    """The scans' manifest, its required fields checked."""
    from yodo.io import read_json

    path = Path(data_dir) / "manifest.json"
    m = read_json(path, produced_by=RULE)
    if not isinstance(m, dict) or m.get("version") != MANIFEST_VERSION:
        raise _bad(path, f"expected version {MANIFEST_VERSION}, got "
                         f"{m.get('version') if isinstance(m, dict) else type(m).__name__}")
    try:
        ok = (int(m["crop_size"]) >= 1 and len(m["keypoints"]) >= 1 and m["split"] == "train"
              and len(m["instances"]) >= 1 and len(m["views"]) >= 1
              and all(isinstance(s["file"], str) and int(s["images"]) >= 0 and isinstance(s["sha256"], str)
                      for s in m["shards"]) and len(m["shards"]) > 0)
        [m["intrinsics"][k] for k in ("fx", "fy", "cx", "cy", "width", "height")]
    except (KeyError, TypeError, ValueError) as e:
        raise _bad(path, f"missing or malformed field {e}") from e
    if not ok:
        raise _bad(path, "needs crop_size >= 1, keypoints, instances, views, split 'train' and shards")
    return m


def load_scans(data_dir: str | Path, *, verify_sha256: bool = True) -> dict[str, np.ndarray]:
    """Every image of a ``baseline-data`` output, shards concatenated in manifest order: the shard
    arrays (module docstring) plus ``mask`` (N, S, S) bool unpacked from ``mask_packed``.
    Missing or corrupt -> ArtifactError naming the file and rule 'baseline_data'."""
    import zipfile

    from yodo.nunocs.dataset import sha256_file

    data_dir = Path(data_dir)
    m = read_manifest(data_dir)
    s = int(m["crop_size"])
    spec = arrays_spec(s, len(m["keypoints"]))
    for entry in m["shards"]:
        if not (data_dir / entry["file"]).is_file():
            raise ArtifactError(f"missing shard {data_dir / entry['file']} listed in "
                                f"{data_dir / 'manifest.json'} (rerun rule '{RULE}')")
    parts: dict[str, list[np.ndarray]] = {k: [] for k in spec}
    for entry in m["shards"]:
        path = data_dir / entry["file"]
        if verify_sha256:
            got = sha256_file(path)
            if got != entry["sha256"]:
                raise _bad(path, f"sha256 {got[:12]}... does not match the manifest's "
                                 f"{entry['sha256'][:12]}...")
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in spec if k in z.files}
        except (zipfile.BadZipFile, ValueError, OSError, EOFError, KeyError) as e:
            raise _bad(path, f"{type(e).__name__}: {e}") from e
        n = int(entry["images"])
        for k, (shape, dtype) in spec.items():
            if k not in arrays:
                raise _bad(path, f"missing array '{k}'")
            a = arrays[k]
            if a.shape != (n, *shape) or a.dtype != dtype:
                raise _bad(path, f"array '{k}' is {a.dtype}{list(a.shape)}, expected "
                                 f"{np.dtype(dtype)}{[n, *shape]}")
            if a.dtype.kind == "f" and not np.isfinite(a).all():
                raise _bad(path, f"array '{k}' has non-finite values")
            parts[k].append(a)
    out = {k: np.concatenate(v) for k, v in parts.items()}
    if out["instance"].size and (out["instance"].min() < 0 or out["instance"].max() >= len(m["instances"])
                                 or out["view"].min() < 0 or out["view"].max() >= len(m["views"])):
        raise _bad(data_dir / "manifest.json", "an image's instance or view index is out of range")
    out["mask"] = np.unpackbits(out["mask_packed"], axis=1)[:, : s * s].reshape(-1, s, s).astype(bool)
    return out
