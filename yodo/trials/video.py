"""A trial as an animated GIF: the camera's gray view with the policy's tracked box (green) and
the box at the sub-goal it steers to (red) drawn in, so that a failure reason becomes something
to look at."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from yodo.io import atomic_write_bytes
from yodo.perception.cloud import project, transform

EDGES = [(0, 1), (0, 2), (0, 4), (1, 3), (1, 5), (2, 3), (2, 6), (3, 7), (4, 5), (4, 6), (5, 7),
         (6, 7)]


def _box_lines(draw, frame, world_T_box, extents, colour) -> None:
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    corners = transform(world_T_box, signs * np.asarray(extents) / 2)
    uv = project(transform(np.linalg.inv(frame.world_T_camera), corners), frame.intrinsics)
    for a, b in EDGES:
        draw.line([tuple(uv[a]), tuple(uv[b])], fill=colour, width=1)


def write_gif(path: str | Path, rows, *, fps: float = 10.0) -> Path:
    """rows: ``CameraSampler`` samples whose extra is (tracked world_T_box, sub-goal world_T_box
    or None, box extents) or None."""
    images = []
    for r in rows:
        img = Image.fromarray(r.frame.gray).convert("RGB")
        if r.extra is not None:
            tracked, goal, extents = r.extra
            draw = ImageDraw.Draw(img)
            if goal is not None:
                _box_lines(draw, r.frame, goal, extents, (255, 60, 60))
            _box_lines(draw, r.frame, tracked, extents, (60, 255, 60))
        images.append(img)
    buf = io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:],
                   duration=int(1000 / fps), loop=0)
    return atomic_write_bytes(path, buf.getvalue())
