"""`yodo bench sim`: real-time factor of the full cell and RRT* plan times, on one core.

Runs the privileged oracle over seeded episodes of gear insertion (0.1 mm) and battery
standing, in the variant with a wall between the object and the receptacle (paper Fig. 5d), so
every transfer needs a real plan. Figures:

- ``real_time_factor``: simulated seconds / wall seconds of the full cell's simulation over
  whole episodes: arm, gripper, compliance device, object and receptacle, contact-rich
  insertion included. The time is what stepping the cell costs (the env's ``command``: drive
  targets written to PhysX, the PhysX substeps, the env's collision/release watch); the
  oracle's planning and IK are the policy's time, not the simulator's, and are measured apart
  (``rrt_plan_s_*``, ``real_time_factor_with_planning``);
- ``real_time_factor_with_planning``: the same over the episodes' whole wall time, the oracle's
  planning and IK included;
- ``real_time_factor_with_planning_and_reset``: that, with each episode's ``reset`` (ManiSkill
  rebuilds the scene for every instance: robot, object and receptacle hulls) added;
- ``real_time_factor_gripper_closed`` / ``_open``: ``real_time_factor`` split by the commanded
  gripper: closed is grasping, carrying and inserting (the object in the hand, the costly
  part), open is reaching, retreating and settling;
- ``real_time_factor_by_task``: ``real_time_factor`` of each task (wall, CPU);
- ``real_time_factor_free_motion``: the cell stepping while the arm swings through the
  workspace, nothing in contact;
- ``rrt_plan_s_median`` / ``_p90``: wall time per joint-space plan, simplification included;
- ``*_cpu``: the same ratios over this process's CPU time instead of wall time, which other
  jobs sharing the cores do not inflate (the machine's 2 cores are often shared).

Args: episodes=N per task (default 3), seed=N, obstacle=true|false, assets=DIR (the asset
manifests, default results/assets).
"""

from __future__ import annotations

import time

import numpy as np

from yodo.bench.options import parse

DEFAULTS = dict(episodes=3, seed=0, obstacle=True, assets="results/assets")


def _free_motion_rtf(env, seconds: float = 4.0) -> tuple[float, float]:
    """(wall, CPU) real-time factors of the cell while the arm swings, nothing in contact."""
    q0 = env.agent.arm_qpos()
    steps = round(seconds * env.task.cell.control_hz)
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(steps):
        phase = 2 * np.pi * k / steps
        env.command(q0 + 0.4 * np.sin(phase) * np.array([1, 0.5, 0.5, 0.5, 0.5, 0.5, 1]), 0.025)
    return seconds / (time.perf_counter() - t0), seconds / (time.process_time() - c0)


def _grip_rtf(steps_wall_cpu, control_hz: int) -> dict:
    steps, wall, cpu = steps_wall_cpu
    return dict(wall=steps / control_hz / wall, cpu=steps / control_hz / cpu,
                sim_s=steps / control_hz) if steps else {}


def run(args: list[str]) -> dict:
    import torch

    from yodo.sim.oracle import Oracle, OracleConfig
    from yodo.sim.oracle_stage import frozen_heap, make_env

    opts, _ = parse(args, DEFAULTS, minimum=dict(episodes=1))
    torch.set_num_threads(1)
    settings = [("gear_insertion", dict(clearance_mm=0.1)), ("battery_standing", {})]
    sim_s = wall_s = step_s = cpu_s = step_cpu_s = reset_s = reset_cpu_s = 0.0
    plans, successes, free, failures = [], [], [], []
    by_grip = {"closed": [0, 0.0, 0.0], "open": [0, 0.0, 0.0]}  # control steps, wall, CPU
    by_task = {}
    for task, extra in settings:
        env = make_env(task, assets_dir=opts["assets"], obstacle=opts["obstacle"])
        tests = [e["name"] for e in env._manifest["instances"] if e["split"] == "test"]
        command = env.command
        spent = [0.0, 0.0]
        open_m = env.agent.spec.half_stroke_m
        task_sim_s = sim_s

        def timed(q, opening, _command=command, _spent=spent, _open_m=open_m):
            t, c = time.perf_counter(), time.process_time()
            _command(q, opening)
            wall, cpu = time.perf_counter() - t, time.process_time() - c
            _spent[0] += wall
            _spent[1] += cpu
            grip = by_grip["open" if opening >= _open_m else "closed"]
            grip[0] += 1
            grip[1] += wall
            grip[2] += cpu

        env.command = timed
        with frozen_heap():
            for k in range(opts["episodes"]):
                seed = opts["seed"] * 1000 + k
                t0, c0 = time.perf_counter(), time.process_time()
                env.reset(seed=seed, options=dict(instance=tests[k % len(tests)], **extra))
                reset_s += time.perf_counter() - t0
                reset_cpu_s += time.process_time() - c0
                c0 = time.process_time()
                result = Oracle(env, OracleConfig(seed=seed)).run()
                cpu_s += time.process_time() - c0
                sim_s += result["sim_s"]
                wall_s += result["wall_s"]
                plans += result["plan_s"]
                successes.append(result["success"])
                if not result["success"]:
                    why = result["failure_detail"] or result["failure_reason"]
                    failures.append(f"{task} {tests[k % len(tests)]}: {why}")
        step_s += spent[0]
        step_cpu_s += spent[1]
        by_task[task] = dict(wall=(sim_s - task_sim_s) / spent[0], cpu=(sim_s - task_sim_s) / spent[1])
        env.command = command
        free.append(_free_motion_rtf(env))
        env.close()
    plans = np.asarray(plans) if plans else np.array([np.nan])
    control_hz = env.task.cell.control_hz
    return dict(
        real_time_factor=sim_s / step_s,
        real_time_factor_with_planning=sim_s / wall_s,
        real_time_factor_with_planning_and_reset=sim_s / (wall_s + reset_s),
        real_time_factor_gripper_closed=_grip_rtf(by_grip["closed"], control_hz),
        real_time_factor_gripper_open=_grip_rtf(by_grip["open"], control_hz),
        real_time_factor_by_task=by_task,
        real_time_factor_free_motion=float(np.mean([f[0] for f in free])),
        real_time_factor_cpu=sim_s / step_cpu_s,
        real_time_factor_with_planning_cpu=sim_s / cpu_s,
        real_time_factor_with_planning_and_reset_cpu=sim_s / (cpu_s + reset_cpu_s),
        real_time_factor_free_motion_cpu=float(np.mean([f[1] for f in free])),
        rrt_plan_s_median=float(np.median(plans)),
        rrt_plan_s_p90=float(np.percentile(plans, 90)),
        sim_s=sim_s,
        plans=int(len(plans)),
        episodes=len(successes),
        oracle_success_rate=float(np.mean(successes)),
        oracle_failures=failures,
        obstacle=opts["obstacle"],
        timestep_s=env.task.cell.physics.timestep_s,
        control_hz=env.task.cell.control_hz,
    )
