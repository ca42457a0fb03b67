"""The virtual target trajectory of a test object (paper Sec. IV-C, IV-D): the parsed demo's
sub-goals carried over to a novel instance through NUNOCS space.

For each sub-goal, the demo's anchor (stored in the demo object's NUNOCS coordinates) is carried
to the test object by its nearest neighbour in NUNOCS space among the test object's points. The
test object's target is the demo's orientation of the category frame, translated so that the
test object's anchor lands where the demo's anchor was. Poses are the category frame's (the
NUNOCS box centred on the object, axes the category's) in the receptacle frame; the receptacle
pose estimated in the test scene takes them to the world.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from yodo.errors import ArtifactError, YodoError
from yodo.io import read_npz
from yodo.perception.cloud import rigid

RULE = "parse_demo"


@dataclass
class DemoTrajectory:
    """What the method takes from a parsed demonstration."""

    meta: dict  # task, strategy, object, category, receptacle, receptacle_kind
    subgoals: np.ndarray  # (K, 4, 4) receptacle_T_box of the demo object
    anchors_nunocs: np.ndarray  # (K, 3) each sub-goal's anchor, demo NUNOCS coordinates
    extents: np.ndarray  # (3,) the demo object's box, metres
    shape_nunocs: np.ndarray  # (M, 3) the demo object's NUNOCS shape
    keypose: int  # index of the keypose's frame in the demo video
    # (4, 4) receptacle_T_box of the demo object in the video's first frame, as parsed (Fig. 5a)
    start: np.ndarray = field(default_factory=lambda: np.eye(4))

    @property
    def anchors_box(self) -> np.ndarray:
        """(K, 3) the anchors in the demo object's box frame, metres."""
        return (self.anchors_nunocs - 0.5) * self.extents

    @classmethod
    def load(cls, path: str | Path, *, task: str | None = None) -> "DemoTrajectory":
        a = read_npz(path, what="parsed demo", produced_by=RULE)
        try:
            meta = ast.literal_eval(str(a["meta"]))
            demo = cls(meta=meta, subgoals=rigid(a["subgoals"]), anchors_nunocs=a["anchors_nunocs"],
                       extents=a["extents"], shape_nunocs=a["shape_nunocs"],
                       keypose=int(a["keypose_frame"]),
                       start=rigid(a["trajectory"][:1] @ a["obj_T_box"])[0])
        except (KeyError, ValueError, SyntaxError) as e:
            raise ArtifactError(f"corrupt parsed demo {path}: {e!r} (rerun rule '{RULE}')") from None
        if task is not None and meta["task"] != task:
            raise YodoError(f"the parsed demo {path} is of {meta['task']}, not {task}")
        return demo


def transfer_anchors(anchors_nunocs: np.ndarray, test_nunocs: np.ndarray) -> np.ndarray:
    """Indices of the test points nearest in NUNOCS space to each anchor."""
    if len(test_nunocs) == 0:
        raise YodoError("the test object has no points to carry the anchors to")
    return cKDTree(np.asarray(test_nunocs, np.float64)).query(np.asarray(anchors_nunocs))[1]


TRANSFERS = ("box", "nearest")


def virtual_trajectory(demo: DemoTrajectory, test_points_box: np.ndarray,
                       test_nunocs: np.ndarray, *, transfer: str = "box",
                       test_extents=None) -> tuple[np.ndarray, np.ndarray]:
    """(receptacle_T_box targets of the test object (K, 4, 4), its anchor points (K, 3)).

    test_points_box: the test object's points in its own estimated box frame (metres), and
    test_nunocs their NUNOCS coordinates (from NUNOCS, or from the test object's box).
    transfer: "nearest", the observed test point nearest each anchor in NUNOCS space (the
    paper's dense correspondence), or "box" (the default), the point of the test object's box
    with the anchor's NUNOCS coordinates (test_extents: the box): an anchor where the camera
    sees nothing of the test object (a face on the table, a bore) has no observed point near it
    in NUNOCS space, and the nearest one elsewhere (a gear's rim for its bore) moves the target
    by their distance."""
    if transfer == "nearest":
        anchor_test = np.asarray(test_points_box, np.float64)[
            transfer_anchors(demo.anchors_nunocs, test_nunocs)]
    elif transfer == "box":
        if test_extents is None:
            raise YodoError("the box transfer needs the test object's box (test_extents)")
        anchor_test = (np.asarray(demo.anchors_nunocs) - 0.5) * np.asarray(test_extents)
    else:
        raise YodoError(f"unknown anchor transfer {transfer!r}; known: {', '.join(TRANSFERS)}")
    return place_anchors(demo, anchor_test), anchor_test


def place_anchors(demo: DemoTrajectory, anchor_test: np.ndarray) -> np.ndarray:
    """(K, 4, 4) receptacle_T_box: each sub-goal's demo orientation, translated so that the test
    object's anchor (its box frame, (K, 3)) lands where the demo's anchor was."""
    R, t = demo.subgoals[:, :3, :3], demo.subgoals[:, :3, 3]
    anchor_rec = np.einsum("kij,kj->ki", R, demo.anchors_box) + t  # where the demo's anchor was
    out = demo.subgoals.copy()
    out[:, :3, 3] = anchor_rec - np.einsum("kij,kj->ki", R, np.asarray(anchor_test, np.float64))
    return out
