"""PhysX settings for the cell, and the headless SAPIEN scene they configure.

- timestep 1 ms: the spring-loaded battery tray and 0.1 mm gear clearances need small steps to
  stay stable and penetration-free; PhysX CPU still runs far faster than real time at this rate.
- rest_offset 0: contacts act at true contact, so a 0.05 mm radial gap is a real gap.
- contact_offset 1 mm: contacts are generated before touch, so fast approaches don't tunnel;
  they produce no force while the gap is positive.
- TGS solver with 20 position / 2 velocity iterations: stiff stacks (gear on shaft, battery
  against spring) converge without jitter.
- friction 0.5 static/dynamic, restitution 0: plastic and metal parts, no bouncing.
- PCM off: PhysX's persistent contact manifolds use margin-based GJK, which reported
  millimetre-deep penetrations between a shaft's top edge and the thin convex parts around a
  gear's hub and jammed the gear on a 0.1 mm shaft it fits; SAT contact generation does not.
- fit_contact_offset 10 um, for the shapes that carry a task's tight fit (a gear's exact bore
  and its shaft, ``GearInsertionEnv``): a pair's contact distance is the sum of its shapes'
  offsets, and it must stay below the fit's radial gap (50 um at 0.1 mm). At 1 mm, SAT met a
  centred, level gear descending onto its shaft with the bore's lower edge against the shaft's
  top edge along a vertical axis, a contact PhysX then kept while the gear rested on it: the
  gear stopped on the shaft top (at 0.1 mm, 1 of 20 oracle episodes across the wall with the
  robot as one articulation, 5 of 20 in the open cell once split; none of 120 at 10 um).
  Insertion is slow (40 um a step), so the small offset does not let the bore tunnel into the
  shaft.
"""

from __future__ import annotations

from dataclasses import dataclass

import sapien


@dataclass
class PhysicsConfig:
    timestep_s: float = 1e-3
    contact_offset_m: float = 1e-3
    fit_contact_offset_m: float = 1e-5
    rest_offset_m: float = 0.0
    solver_position_iterations: int = 20
    solver_velocity_iterations: int = 2
    static_friction: float = 0.5
    dynamic_friction: float = 0.5
    restitution: float = 0.0
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    enable_pcm: bool = False


def make_scene(cfg: PhysicsConfig | None = None) -> sapien.Scene:
    """A headless SAPIEN scene (PhysX CPU, no render system) with these settings."""
    cfg = cfg or PhysicsConfig()
    shape = sapien.physx.PhysxShapeConfig()
    shape.contact_offset = cfg.contact_offset_m
    shape.rest_offset = cfg.rest_offset_m
    sapien.physx.set_shape_config(shape)
    scene_cfg = sapien.physx.PhysxSceneConfig()
    scene_cfg.gravity = list(cfg.gravity)
    scene_cfg.enable_tgs = True
    scene_cfg.enable_pcm = cfg.enable_pcm
    scene_cfg.bounce_threshold = 2.0
    sapien.physx.set_scene_config(scene_cfg)
    body = sapien.physx.PhysxBodyConfig()
    body.solver_position_iterations = cfg.solver_position_iterations
    body.solver_velocity_iterations = cfg.solver_velocity_iterations
    sapien.physx.set_body_config(body)
    sapien.physx.set_default_material(cfg.static_friction, cfg.dynamic_friction, cfg.restitution)
    scene = sapien.Scene([sapien.physx.PhysxCpuSystem()])
    scene.set_timestep(cfg.timestep_s)
    return scene
