"""The attention anchor of a sub-goal (paper Sec. IV-D).

With Omega the receptacle's signed distance (positive outside) at the demo model's points posed
at the sub-goal, Attn = 1 - softmax(Omega) and the anchor p* = argmax Attn: the object's point
that the contact is about. It is stored in the demo object's NUNOCS coordinates, so that the
policy can carry it to any instance of the category by their dense correspondence.
"""

from __future__ import annotations

import numpy as np

from yodo.demo.trajectory import ReceptacleDistance


def attention(omega: np.ndarray) -> np.ndarray:
    """1 - softmax(omega): highest where the object is nearest the receptacle (or inside it)."""
    z = np.asarray(omega, np.float64)
    e = np.exp(z - z.max())
    return 1.0 - e / e.sum()


def anchors(rec_T_obj: np.ndarray, model_points: np.ndarray,
            distance: ReceptacleDistance) -> tuple[np.ndarray, np.ndarray]:
    """(indices into model_points of each pose's anchor, Omega there in metres)."""
    idx, omega = [], []
    for T in rec_T_obj:
        om = distance(model_points @ T[:3, :3].T + T[:3, 3])
        k = int(np.argmax(attention(om)))
        idx.append(k)
        omega.append(om[k])
    return np.asarray(idx), np.asarray(omega)
