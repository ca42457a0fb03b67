"""The ``don-keypoints`` stage: the task's semantic keypoints given once on the demo object, in
the first frame of the demo video, as DON's user gives them (paper Sec. V-B; rule
``don_keypoints``).

A person would click each keypoint on the image. Here the click is the projection of the demo
object's annotated keypoint (``yodo.baselines.keypoints.ordered`` at the demo's recorded first
pose): the one place DON's specification reads the demo's ground truth, standing in for that
person, as kPAM's task files stand in for the one who wrote them. Where the projection misses the
object (a gear's bore is a hole; a cell's far end is behind it), the click is the nearest object
pixel, and the keypoint is said to lie ``depth_offset_m`` behind the surface seen there. The
object pixels are the policy's own segmentation of the frame (``yodo.demo.parse.first_segment``);
the descriptors there are the net's. Output: ``keypoints.json`` (``match.KeypointReference``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from omegaconf import MISSING

from yodo.errors import ArtifactError, YodoError, require
from yodo.io import atomic_write_json


@dataclass
class DonKeypointsConfig:
    demo_dir: str = MISSING  # results/demos/<task>/<strategy>: video.npz, ground_truth.npz
    checkpoint: str = MISSING  # model.pt of rule train_don
    assets_dir: str = "results/assets"  # the folder of every category's assets
    out: str = MISSING  # keypoints.json


def validate(cfg: DonKeypointsConfig) -> None:
    for name in ("demo_dir", "checkpoint", "out"):
        require(bool(getattr(cfg, name)), name, "must be set")


def annotate(video, world_T_object0: np.ndarray, models, model, cfg=None, masker=None):
    """The KeypointReference of the demo's first frame (video: a DemoVideo; models: its
    ``yodo.demo.parse.SceneModels``; model: a DescriptorModel of the demo's category)."""
    from yodo.baselines.don.match import KeypointReference, describe
    from yodo.baselines.keypoints import names, ordered
    from yodo.demo.parse import ParseDemoConfig, first_segment
    from yodo.perception.cloud import project

    category = video.meta["category"]
    if model.category != category:
        raise YodoError(f"the descriptor model {model.path} is of category {model.category!r}; the demo's "
                        f"object is a {category!r}")
    frame, seg = first_segment(video, models, cfg or ParseDemoConfig(demo_dir=""), masker)
    desc = describe(model, frame, seg.mask)
    pts_world, _ = ordered(models.entry, world_T_object0)
    T = np.asarray(frame.world_T_camera, np.float64)
    cam = (pts_world - T[:3, 3]) @ T[:3, :3]
    uv = project(cam, frame.intrinsics)
    cand = np.flatnonzero(desc.on_object & (desc.depth > 0))
    if cand.size == 0:
        raise YodoError("the demo object's crop has no object pixel with depth")
    idx = cand[np.linalg.norm(desc.pixels[cand][None] - uv[:, None], axis=-1).argmin(1)]
    return KeypointReference(category, video.meta["task"], names(category), desc.desc[idx],
                             cam[:, 2] - desc.depth[idx], desc.pixels[idx])


def run_stage(cfg: DonKeypointsConfig) -> None:
    from yodo.baselines.don.match import load_model
    from yodo.demo.parse import load_models
    from yodo.demo.video import DemoVideo

    demo = Path(cfg.demo_dir)
    video = DemoVideo.load(demo / "video.npz")
    truth = demo / "ground_truth.npz"
    try:
        with np.load(truth, allow_pickle=False) as z:
            pose0 = np.asarray(z["object_pose"][0], np.float64)
    except (OSError, KeyError, ValueError, EOFError) as e:
        raise ArtifactError(f"missing or corrupt {truth}: {e} (rerun rule 'record_demo')") from e
    masker = None
    if video.robot:
        from yodo.perception.robot_mask import RobotMasker

        masker = RobotMasker(None)
    model = load_model(cfg.checkpoint)
    ref = annotate(video, pose0, load_models(cfg.assets_dir, video.meta), model, masker=masker)
    atomic_write_json(cfg.out, ref.to_json())
    print(f"don-keypoints {ref.task}: {', '.join(f'{n} at {p.round(1).tolist()} (+{o * 1e3:.1f} mm)' for n, p, o in zip(ref.names, ref.demo_pixels, ref.depth_offset_m))} -> {cfg.out}")
