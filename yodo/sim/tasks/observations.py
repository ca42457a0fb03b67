"""The task envs' gym observations in ManiSkill3's observation modes, for policies from outside.

- ``state_dict``: ``agent`` (``qpos``, the URDF's 13 joints; ``qvel``, the arm's and fingers'
  9 rates) and ``extra``: ``tcp_pose`` and, privileged (simulator ground truth), ``obj_pose``,
  ``receptacle_pose`` (each 7: position, quaternion wxyz, in the robot base frame, which is
  the world) and the task's parameters (``task``: the gear's clearance, the spring's state).
  ``state`` is the same, flattened.
- ``sensor_data``: ``agent``, ``extra`` (``tcp_pose`` only), and the cell camera
  (``CAMERA_UID``): ``sensor_data`` with ``gray`` (H, W, 1 uint8) and ``depth`` (H, W, 1 float32
  metres, 0 where nothing was measured), ``sensor_param`` with ``intrinsic_cv``,
  ``extrinsic_cv`` (base to camera, OpenCV axes) and ``cam2world_gl``, as ManiSkill's cameras.
- ``pointcloud``: ``agent``, ``extra``, and ``pointcloud``: ``xyzw`` (H*W, 4), the camera's
  points in the base frame with w = 1 where depth was measured, 0 elsewhere, and ``gray``.

The camera is the ray-cast one that the project's policies see through ``observe()``: no
Vulkan device needed. Those policies keep to ``observe()`` and the ground-truth guard; reading
a privileged mode inside ``policy_step()`` raises like any other ground truth.
"""

from __future__ import annotations

import numpy as np
import sapien
import torch

from yodo.perception.cloud import backproject, transform

CAMERA_UID = "cell_camera"
STATE_MODES = ("state", "state_dict")
CAMERA_MODES = ("sensor_data", "pointcloud")
OBS_MODES = ("none", *STATE_MODES, *CAMERA_MODES)
OPENCV_TO_OPENGL = np.diag([1.0, -1.0, -1.0, 1.0])


def batched(x, dtype=np.float32) -> torch.Tensor:
    """One env's array as ManiSkill hands it out: a tensor with a batch axis of 1."""
    return torch.from_numpy(as_row(x, dtype))


def as_row(x, dtype=np.float32) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(x, dtype)[None])


def pose7(pose: sapien.Pose) -> np.ndarray:
    """A pose as ManiSkill's 7-vector: position, then quaternion (w, x, y, z); (1, 7)."""
    return as_row(np.concatenate([pose.p, pose.q]))


def agent_state(env) -> dict:
    """``agent`` of the state observation as (1, n) float32 arrays (``get_proprioception``)."""
    return {k: as_row(v) for k, v in env.agent.proprioception().items()}


def extra(env, privileged: bool) -> dict:
    """``extra`` as (1, n) float32 arrays."""
    out = dict(tcp_pose=pose7(env.agent.gripper.tcp_pose()))
    if privileged:
        truth = env.privileged_state()
        out.update(obj_pose=pose7(truth["object"]), receptacle_pose=pose7(truth["receptacle"]))
        if truth["task"]:
            out["task"] = {k: as_row([v]) for k, v in truth["task"].items()}
    return out


def state_observation(env, flat: bool):
    """The ``state_dict`` observation as ManiSkill's tensors, or flattened (``state``) in the
    order of ManiSkill's ``flatten_state_dict``: made in numpy, one tensor at the end (the
    torch round trips of ManiSkill's flattening cost as much as the rest of the observation)."""
    state = dict(agent=agent_state(env), extra=extra(env, privileged=True))
    if flat:
        return torch.from_numpy(np.concatenate(list(_leaves(state)), axis=1))
    return to_torch(state)


def _leaves(d: dict):
    for v in d.values():
        if isinstance(v, dict):
            yield from _leaves(v)
        else:
            yield v


def to_torch(d):
    return {k: to_torch(v) for k, v in d.items()} if isinstance(d, dict) else torch.from_numpy(d)


def camera_observation(env, mode: str) -> dict:
    """agent, extra and the camera's data of the current frame, in ``mode``."""
    frame = env._posed_camera().render(env.elapsed_s)
    out = to_torch(dict(agent=agent_state(env), extra=extra(env, privileged=False)))
    if mode == "sensor_data":
        world_T_cam = frame.world_T_camera
        out["sensor_param"] = {CAMERA_UID: dict(
            intrinsic_cv=batched(frame.intrinsics.K),
            extrinsic_cv=batched(np.linalg.inv(world_T_cam)[:3]),
            cam2world_gl=batched(world_T_cam @ OPENCV_TO_OPENGL))}
        out["sensor_data"] = {CAMERA_UID: dict(gray=batched(frame.gray[..., None], np.uint8),
                                               depth=batched(frame.depth[..., None]))}
        return out
    out["pointcloud"] = dict(xyzw=batched(world_points(frame)),
                             gray=batched(frame.gray.reshape(-1, 1), np.uint8))
    return out


def world_points(frame) -> np.ndarray:
    """(H*W, 4): every pixel's point in the world (base) frame, w = 1 where depth was measured."""
    pts, idx = backproject(frame.depth, frame.intrinsics)
    out = np.zeros((frame.depth.size, 4))
    out[idx, :3] = transform(frame.world_T_camera, pts)
    out[idx, 3] = 1.0
    return out


def rgb_image(env) -> torch.Tensor:
    """The camera's gray image as (1, H, W, 3) uint8: ``render_mode="rgb_array"``'s frame."""
    gray = env._posed_camera().render(env.elapsed_s).gray
    return batched(np.repeat(gray[..., None], 3, axis=-1), np.uint8)
