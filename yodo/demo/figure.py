"""The picture of a parse, the first thing to look at when one goes wrong: a few frames of the
video with the tracked model overlaid, and the trajectory from the keypose on in the receptacle
frame, with its sub-goals and their attention anchors."""

from __future__ import annotations

import io

import numpy as np

from yodo.perception.cloud import invert, project


def parse_figure(video, parsed: dict, models, n_frames: int = 4) -> bytes:
    """PNG bytes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    key = int(parsed["keypose_frame"])
    frames = np.unique(np.linspace(0, len(video) - 1, n_frames).astype(int).tolist() + [key])
    fig = plt.figure(figsize=(3.2 * len(frames), 6.6))
    pts = parsed["shape_points"][::4]
    K = video.intrinsics
    cam_T_world = invert(np.asarray(video.world_T_camera))
    for j, i in enumerate(frames):
        ax = fig.add_subplot(2, len(frames), j + 1)
        T = cam_T_world @ parsed["world_T_object"][i]
        uv = project(pts @ T[:3, :3].T + T[:3, 3], K)
        centre = uv.mean(0)
        half = max(60.0, float(np.ptp(uv, axis=0).max()) * 1.5)
        ax.imshow(video.gray[i], cmap="gray", vmin=0, vmax=255)
        ax.scatter(uv[:, 0], uv[:, 1], s=1, c="tab:orange", alpha=0.6, linewidths=0)
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] + half, centre[1] - half)
        ax.set_title(f"frame {i} (t={video.t[i]:.1f} s){' keypose' if i == key else ''}",
                     fontsize=8)
        ax.axis("off")
    traj = parsed["trajectory"][key:] @ parsed["obj_T_box"]
    sub = parsed["subgoals"]
    # The anchors, posed at their sub-goals in the receptacle frame.
    anchor_obj = parsed["anchors_nunocs"] * parsed["extents"] + models.bounds[0]
    anchor_rec = np.einsum("nij,nj->ni", parsed["subgoals_object"][:, :3, :3], anchor_obj) + \
        parsed["subgoals_object"][:, :3, 3]
    import trimesh

    rec = np.asarray(trimesh.sample.sample_surface(models.receptacle_mesh, 3000, seed=0)[0])
    for j, (a, b, name) in enumerate(((0, 2, "x-z"), (1, 2, "y-z"), (0, 1, "x-y"))):
        ax = fig.add_subplot(2, 3, 4 + j)
        ax.scatter(rec[:, a] * 1e3, rec[:, b] * 1e3, s=0.5, c="0.75", label="receptacle",
                   linewidths=0)
        ax.plot(traj[:, a, 3] * 1e3, traj[:, b, 3] * 1e3, "-", c="tab:blue", lw=0.8,
                label="tracked (box centre)")
        ax.plot(sub[:, a, 3] * 1e3, sub[:, b, 3] * 1e3, ".", c="tab:blue", ms=3, label="sub-goals")
        ax.plot(anchor_rec[:, a] * 1e3, anchor_rec[:, b] * 1e3, "x", c="tab:red", ms=3,
                label="anchors")
        ax.set_aspect("equal")
        ax.set_xlabel(f"{'xyz'[a]} (mm)")
        ax.set_ylabel(f"{'xyz'[b]} (mm)")
        ax.set_title(f"receptacle frame, {name}", fontsize=8)
        if j == 2:
            ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.02, 1.0), markerscale=3)
    meta = video.meta
    fig.suptitle(f"{meta['task']} / {meta['strategy']}: {meta['object']}, keypose at frame "
                 f"{key}, {len(sub)} sub-goals", fontsize=10)
    fig.subplots_adjust(left=0.04, right=0.9, top=0.9, bottom=0.08, wspace=0.35, hspace=0.3)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    return buf.getvalue()
