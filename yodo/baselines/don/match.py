"""DON's perception: the descriptor image of the object's crop, and the task's semantic keypoints
found in it by their nearest descriptors (Florence et al. 2018, Sec. 5), lifted to 3D with depth.

A keypoint is given once, on the demo object in the demo's first frame
(``yodo.datagen.don_keypoints``): a pixel on the object, its descriptor there, and how far the
keypoint lies behind the surface that pixel sees (``depth_offset_m``, along the camera's z; a
keypoint on the axis of a solid lies inside it). At test time its pixel is the object pixel whose descriptor is nearest, its point that
pixel's depth plus the offset.

Only ever gets a frame and a mask: no simulator import here (tests/test_import_boundary.py).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from yodo.baselines.crop import crop_box, take
from yodo.baselines.crop_net import lift, read_checkpoint
from yodo.baselines.don.configuration_don import DonNetConfig, net_from_dict
from yodo.baselines.don.correspondence import crop_pixels
from yodo.baselines.don.modeling_don import DescriptorNet, descriptor_input
from yodo.baselines.kpam.detect import Detection
from yodo.errors import ArtifactError, YodoError
from yodo.perception.cloud import transform

RULE = "train_don"
KEYPOINTS_RULE = "don_keypoints"


class KeypointNoDepth(YodoError):
    """A keypoint's best match lies on a pixel without depth: it cannot be lifted to 3D."""

    failure_reason = "keypoint_no_depth"  # the trial's recorded reason


@dataclass
class DescriptorModel:
    net: DescriptorNet
    cfg: DonNetConfig
    category: str
    crop_size: int
    crop_margin: float
    crop_min_side_px: float
    path: Path | None = None


@dataclass
class Descriptors:
    """A crop's descriptor image, flattened: per crop pixel its descriptor, full-image pixel,
    depth and whether it is on the object's segment."""

    desc: np.ndarray  # (S*S, D)
    pixels: np.ndarray  # (S*S, 2) full-image (u, v)
    depth: np.ndarray  # (S*S,) metres, 0 = missing
    on_object: np.ndarray  # (S*S,) bool
    box: np.ndarray


def load_model(path: str | Path, *, category: str | None = None) -> DescriptorModel:
    """Load ``model.pt`` of train-don; missing/corrupt -> ArtifactError naming the rule, another
    category than asked for -> YodoError."""
    path = Path(path)
    blob, net = read_checkpoint(path, "yodo-don", RULE, lambda b: DescriptorNet(net_from_dict(b["config"])))
    model = DescriptorModel(net, net_from_dict(blob["config"]), str(blob["category"]), int(blob["crop_size"]),
                            float(blob["crop_margin"]), float(blob["crop_min_side_px"]), path)
    if category is not None and model.category != category:
        raise YodoError(f"the descriptor model {path} is of category {model.category!r}, not {category!r}")
    return model


@torch.no_grad()
def describe(model: DescriptorModel, frame, mask: np.ndarray) -> Descriptors:
    S = model.crop_size
    box = crop_box(mask, model.crop_margin, model.crop_min_side_px)
    c = take(frame.gray, frame.depth, mask, box, S)
    d = model.net(descriptor_input(c.gray[None], c.depth[None], c.mask[None], model.cfg))[0]
    return Descriptors(d.reshape(d.shape[0], -1).T.numpy().astype(np.float64), crop_pixels(box, S),
                       c.depth.ravel().astype(np.float64), c.mask.ravel(), box)


@dataclass
class KeypointReference:
    """The task's semantic keypoints as given on the demo object (``yodo.datagen.don_keypoints``)."""

    category: str
    task: str
    names: tuple[str, ...]
    descriptors: np.ndarray  # (K, D)
    depth_offset_m: np.ndarray  # (K,)
    demo_pixels: np.ndarray  # (K, 2) where they were given, in the demo's first frame
    path: Path | None = None

    def to_json(self) -> dict:
        return dict(format="yodo-don-keypoints", version=1, category=self.category, task=self.task,
                    names=list(self.names), descriptors=self.descriptors.tolist(),
                    depth_offset_m=self.depth_offset_m.tolist(), demo_pixels=self.demo_pixels.tolist())


def load_reference(path: str | Path, *, category: str | None = None, task: str | None = None,
                   descriptor_dim: int | None = None) -> KeypointReference:
    path = Path(path)
    if not path.is_file():
        raise ArtifactError(f"missing DON keypoints {path} (produced by rule '{KEYPOINTS_RULE}')")
    try:
        d = json.loads(path.read_text())
        if d.get("format") != "yodo-don-keypoints":
            raise ValueError("not a yodo-don-keypoints file")
        ref = KeypointReference(str(d["category"]), str(d["task"]), tuple(d["names"]),
                                np.asarray(d["descriptors"], np.float64),
                                np.asarray(d["depth_offset_m"], np.float64),
                                np.asarray(d["demo_pixels"], np.float64), path)
        K = len(ref.names)
        if ref.descriptors.ndim != 2 or len(ref.descriptors) != K or ref.depth_offset_m.shape != (K,):
            raise ValueError(f"{K} names but descriptors {ref.descriptors.shape}, offsets {ref.depth_offset_m.shape}")
    except (ValueError, KeyError, TypeError) as e:
        raise ArtifactError(f"corrupt DON keypoints {path}: {e} (rerun rule '{KEYPOINTS_RULE}')") from e
    if category is not None and ref.category != category:
        raise YodoError(f"the DON keypoints {path} are of category {ref.category!r}, not {category!r}")
    if task is not None and ref.task != task:
        raise YodoError(f"the DON keypoints {path} are of task {ref.task!r}, not {task!r}")
    if descriptor_dim is not None and ref.descriptors.shape[1] != descriptor_dim:
        raise YodoError(f"the DON keypoints {path} have {ref.descriptors.shape[1]}-D descriptors; the "
                        f"descriptor model has {descriptor_dim}-D (rerun rule '{KEYPOINTS_RULE}')")
    return ref


def best_matches(desc: Descriptors, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(flat crop index (K,), descriptor distance (K,)) of each query's nearest object pixel."""
    cand = np.flatnonzero(desc.on_object)
    if cand.size == 0:
        raise YodoError("the object's crop has no object pixel to match")
    dist = np.linalg.norm(desc.desc[cand][None] - queries[:, None], axis=-1)
    j = dist.argmin(1)
    return cand[j], dist[np.arange(len(queries)), j]


@dataclass
class DonKeypoints:
    """DON as a keypoint detector: what the keypoint methods' policy asks of one
    (``yodo.baselines.kpam.policy``)."""

    model: DescriptorModel
    reference: KeypointReference
    variant: str = "don"

    @property
    def category(self) -> str:
        return self.model.category

    @property
    def keypoints(self) -> tuple[str, ...]:
        return self.reference.names

    def detect(self, frame, mask: np.ndarray) -> Detection:
        desc = describe(self.model, frame, mask)
        idx, _ = best_matches(desc, self.reference.descriptors)
        z = desc.depth[idx]
        if (z <= 0).any():
            k = int(np.flatnonzero(z <= 0)[0])
            raise KeypointNoDepth(f"DON's match of keypoint {self.reference.names[k]!r} falls on pixel "
                                  f"{desc.pixels[idx[k]].astype(int).tolist()}, which has no depth")
        uv = desc.pixels[idx]
        cam = lift(uv, z + self.reference.depth_offset_m, frame.intrinsics)
        T = np.asarray(frame.world_T_camera, np.float64)
        return Detection(self.reference.names, transform(T, cam), None, cam, uv, desc.box)
