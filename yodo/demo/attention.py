"""The attention anchor of a sub-goal (paper Sec. IV-D).

With Omega the receptacle's signed distance (positive outside) at the demo model's points posed
at the sub-goal, Attn = 1 - softmax(Omega) and the paper's anchor p* = argmax Attn: the
object's point that the contact is about (``mode="argmax"``). At a contact many points are
about as near (a bore around its shaft, a face on a base), and the argmax is one of them: a
gear resting on its base was anchored on a point of its rim, and a test gear of another size,
its own rim point put there, landed 3-17 mm off its shaft. ``mode="centroid"`` (the default)
takes the centroid of the contact instead, the points weighted by exp(-(Omega - min) / contact):
the face's centre, on the axis (0.2-0.4 mm). Anchors are stored in the demo object's NUNOCS
coordinates, so that the policy can carry them to any instance of the category.
"""

from __future__ import annotations

import numpy as np

from yodo.demo.trajectory import ReceptacleDistance


def attention(omega: np.ndarray) -> np.ndarray:
    """1 - softmax(omega): highest where the object is nearest the receptacle (or inside it)."""
    z = np.asarray(omega, np.float64)
    e = np.exp(z - z.max())
    return 1.0 - e / e.sum()


# "origin": no attention, the anchor fixed at the category frame's origin (the ablation).
MODES = ("centroid", "argmax", "origin")


def anchors(rec_T_obj: np.ndarray, model_points: np.ndarray, distance: ReceptacleDistance, *,
            mode: str = "centroid", contact_m: float = 5e-4,
            origin=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """(each pose's anchor point (K, 3) in the object's frame, the contact's Omega (K,) in
    metres: the nearest point's). ``origin``: the category frame's origin, the object frame."""
    if mode not in MODES:
        raise ValueError(f"anchor mode {mode!r}; known: {', '.join(MODES)}")
    pts = np.asarray(model_points, np.float64)
    out, omega = [], []
    for T in rec_T_obj:
        om = distance(pts @ T[:3, :3].T + T[:3, 3])
        k = int(np.argmax(attention(om)))
        if mode == "argmax":
            out.append(pts[k])
        elif mode == "origin":
            out.append(np.asarray(origin, np.float64))
        else:
            w = np.exp(-(om - om[k]) / contact_m)
            out.append(w @ pts / w.sum())
        omega.append(om[k])
    return np.asarray(out), np.asarray(omega)
