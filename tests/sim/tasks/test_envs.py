"""The three task envs: registration, seeded resets, and the success checks on hand-placed states."""

from __future__ import annotations

import numpy as np
import pytest
import sapien

from yodo.errors import YodoError
from yodo.sim.tasks import TASK_IDS
from yodo.sim.tasks.base import to_sapien_pose, yaw_pose

MM = 1e-3


def place(env, receptacle_T_object: np.ndarray) -> None:
    env.object_actor.pose = to_sapien_pose(env.receptacle_pose @ receptacle_T_object)


def test_every_task_is_registered():
    from mani_skill.utils.registration import REGISTERED_ENVS

    for env_id in TASK_IDS.values():
        assert env_id in REGISTERED_ENVS


@pytest.mark.parametrize("env_id", sorted(TASK_IDS.values()))
def test_seeded_reset_is_deterministic(make_env, env_id):
    env = make_env(env_id)
    env.reset(seed=7)
    first = (env.episode.instance["name"], env.receptacle_pose.copy(), env.object_pose.copy())
    env.reset(seed=8)
    env.reset(seed=7)
    assert env.episode.instance["name"] == first[0]
    np.testing.assert_allclose(env.receptacle_pose, first[1], atol=1e-7)
    np.testing.assert_allclose(env.object_pose, first[2], atol=1e-7)
    assert env.episode.instance["split"] == "test"


def test_gear_below_the_shaft_top_succeeds_and_one_on_top_fails(make_env):
    env = make_env("YODO-GearInsertion-v1")
    env.reset(seed=0, options=dict(instance="gear3", clearance_mm=0.5))
    shaft = env.episode.receptacle["params"]
    base = shaft["base_height_mm"] * MM
    place(env, yaw_pose(0, 0, base + 1e-3, 0.3))
    env.hold(0.5)
    assert env.verdict() == (True, "")
    top = base + shaft["shaft_length_mm"] * MM
    # A flat gear cannot rest on a flat shaft top for long (it tips off), so judge the state as
    # placed: off-centre by more than the clearance, on the top face.
    place(env, yaw_pose(0.003, 0, top, 0.0))
    assert env.verdict() == (False, "stuck_on_top")


def test_a_gear_rests_on_its_shafts_base_through_its_hull(make_env):
    from yodo.sim.contact_groups import ROLES

    env = make_env("YODO-GearInsertion-v1")
    env.reset(seed=0, options=dict(instance="gear5", clearance_mm=0.5))
    place(env, yaw_pose(0, 0, env.episode.receptacle["params"]["base_height_mm"] * MM + 1e-3, 0.3))
    env.hold(0.5)
    gear = env.object_actor.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent)
    shaft = env.receptacle_actor.find_component_by_type(sapien.physx.PhysxRigidStaticComponent)
    role = {s: tuple(s.get_collision_groups()[:2]) for s in (*gear.collision_shapes, *shaft.collision_shapes)}
    assert sorted(role[s] for s in shaft.collision_shapes) == [(1, 1), ROLES["support"]]
    touching = [c for c in env._scene.physx_system.get_contacts()
                if {gear, shaft} == set(c.bodies) and any(np.linalg.norm(p.impulse) > 0 for p in c.points)]
    on_base = [c for c in touching if any(role[s] == ROLES["support"] for s in c.shapes)]
    assert on_base and all(any(role[s] == ROLES["hull"] for s in c.shapes) for c in on_base)
    assert all(role[s] != ROLES["hull"] for c in touching if c not in on_base for s in c.shapes)
    assert env.verdict() == (True, "")


def test_bore_and_shaft_meet_at_the_fits_contact_offset(make_env):
    """Their pair's contact distance stays below the 0.1 mm fit's 50 um radial gap; the hull and
    the shaft's base keep the cell's offset (yodo.sim.physics says why)."""
    from yodo.sim.contact_groups import ROLES

    env = make_env("YODO-GearInsertion-v1")
    env.reset(seed=0, options=dict(instance="gear5", clearance_mm=0.1))
    physics = env.task.cell.physics
    gear = env.object_actor.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent)
    shaft = env.receptacle_actor.find_component_by_type(sapien.physx.PhysxRigidStaticComponent)
    offsets = {}
    for s in (*gear.collision_shapes, *shaft.collision_shapes):
        offsets.setdefault(tuple(s.get_collision_groups()[:2]), set()).add(round(s.contact_offset, 9))
    assert offsets[ROLES["part"]] == offsets[(1, 1)] == {physics.fit_contact_offset_m}
    assert offsets[ROLES["hull"]] == offsets[ROLES["support"]] == {physics.contact_offset_m}
    assert 2 * physics.fit_contact_offset_m < 0.05e-3


def test_every_clearance_of_a_gear_has_a_shaft(make_env):
    env = make_env("YODO-GearInsertion-v1")
    for clearance in (0.1, 0.5, 5.0):
        env.reset(seed=0, options=dict(instance="gear3", clearance_mm=clearance))
        assert env.episode.tolerance_mm == clearance
    with pytest.raises(YodoError, match="no shaft with clearance 2.0 mm"):
        env.reset(seed=0, options=dict(instance="gear3", clearance_mm=2.0))
    with pytest.raises(YodoError, match="not in the gear manifest"):
        env.reset(seed=0, options=dict(instance="gear99"))


def test_battery_standing_succeeds_and_a_toppled_one_fails(make_env):
    env = make_env("YODO-BatteryStanding-v1")
    env.reset(seed=0, options=dict(instance="battery4"))
    top = env.episode.receptacle["params"]["height_mm"] * MM
    place(env, yaw_pose(0, 0, top + 2e-4, 0.0))
    env.hold(1.0)
    assert env.verdict() == (True, "")
    place(env, yaw_pose(0.03, 0.0, env.episode.instance["extents_m"][0] / 2 + 1e-4, 0.0,
                        np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])))
    env.hold(0.5)
    assert env.verdict() == (False, "dropped")


def test_a_cell_standing_on_its_nub_is_reversed(make_env):
    env = make_env("YODO-BatteryStanding-v1")
    env.reset(seed=0, options=dict(instance="battery4"))
    top = env.episode.receptacle["params"]["height_mm"] * MM
    length = env.episode.instance["extents_m"][2]
    flipped = np.diag([1.0, -1.0, -1.0])  # negative end up
    place(env, yaw_pose(0, 0, top + length + 2e-4, 0.0, flipped))
    env.hold(1.0)
    assert env.verdict() == (False, "reversed")


def seat_battery(env) -> np.ndarray:
    """The battery lying in the tray with its flat end pressing the spring to its seated length."""
    tray, spring = env.episode.receptacle["params"], env.spring
    r = env.episode.instance["extents_m"][0] / 2
    R = np.array([[0, 0, 1.0], [0, 1.0, 0], [-1.0, 0, 0]])  # cell axis along the tray's +x
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = (spring["anchor_m"][0] + spring["seated_length_m"], 0.0,
                tray["floor_thickness_mm"] * MM + r + 1e-4)
    return T


def test_battery_in_the_receptacle_succeeds_unless_the_spring_is_bent_sideways(make_env):
    env = make_env("YODO-BatteryAssembly-v1")
    env.reset(seed=0, options=dict(instance="battery5"))
    place(env, seat_battery(env))
    env.spring_plate.pose = to_sapien_pose(
        env.receptacle_pose @ _along_spring(env, env.spring["seated_length_m"]))
    env.hold(1.0)
    state = env.spring_state()
    assert state["compression_m"] > 5 * MM, state
    assert env.verdict() == (True, ""), state
    bent = _along_spring(env, env.spring["seated_length_m"], lateral=2.5 * MM)
    env.spring_plate.pose = to_sapien_pose(env.receptacle_pose @ bent)
    assert env.verdict() == (False, "spring_sideways")


def test_a_cell_with_its_nub_at_the_spring_is_reversed(make_env):
    env = make_env("YODO-BatteryAssembly-v1")
    env.reset(seed=0, options=dict(instance="battery5"))
    T = seat_battery(env)
    length = env.episode.instance["extents_m"][2]
    T[:3, :3] = T[:3, :3] @ np.diag([-1.0, 1.0, -1.0])  # axis along -x: the nub end at the spring
    T[0, 3] += length
    place(env, T)
    env.hold(0.5)
    assert env.verdict() == (False, "reversed")


def test_a_cell_lying_on_the_walls_is_outside(make_env):
    env = make_env("YODO-BatteryAssembly-v1")
    env.reset(seed=0, options=dict(instance="battery5"))
    on_walls = seat_battery(env)
    on_walls[2, 3] += env.episode.receptacle["params"]["wall_height_mm"] * MM
    place(env, on_walls)
    assert env.verdict() == (False, "outside")
    past_far_wall = seat_battery(env)
    past_far_wall[0, 3] += 2 * MM
    place(env, past_far_wall)
    assert env.verdict() == (False, "outside")


def _along_spring(env, length: float, lateral: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = np.asarray(env.spring["anchor_m"]) + [length, lateral, 0.0]
    return T


def test_a_battery_left_on_the_table_is_not_assembled(make_env):
    env = make_env("YODO-BatteryAssembly-v1")
    env.reset(seed=1)
    env.hold(0.3)
    ok, reason = env.verdict()
    assert not ok and reason == "dropped"


def test_obstacle_variant_adds_a_wall(make_env):
    env = make_env("YODO-GearInsertion-v1", obstacle=True)
    env.reset(seed=0)
    names = [o["name"] for o in env.planning_obstacles()]
    assert names == ["table", "receptacle", "obstacle"]
    assert isinstance(env._obstacle, sapien.Entity)


def test_observe_sees_the_object_and_the_robot_state(make_env):
    env = make_env("YODO-GearInsertion-v1")
    env.reset(seed=0, options=dict(instance="gear3"))
    obs = env.observe()
    frame = obs.frame
    ids = env._camera[0].actor_ids()
    assert (frame.segmentation == ids["object"]).sum() > 200  # the gear on the table is in view
    assert (frame.segmentation == ids["receptacle"]).sum() > 200
    assert np.isfinite(frame.depth).all() and frame.depth.max() > 0
    np.testing.assert_allclose(frame.world_T_camera, env.task.cell.world_T_camera)
    assert obs.arm_qpos.shape == (7,) and obs.gripper_opening_m == pytest.approx(0.05, abs=1e-6)


def _block_under_the_gripper(env, top_above_tcp_m: float) -> None:
    """The obstacle (a block, see the test's TaskConfig) moved under the hand at home."""
    tcp = env.agent.link_pose("tcp")[:3, 3]
    height = env.task.obstacle_size_m[2]
    env._obstacle.pose = sapien.Pose([tcp[0], tcp[1], tcp[2] + top_above_tcp_m - height / 2])


def test_the_arm_pressing_on_the_cell_is_a_collision_the_fingers_are_not(make_env):
    from yodo.robot.cell_urdf import GripperSpec

    spec = GripperSpec()
    env = make_env("YODO-BatteryStanding-v1", obstacle=True, obstacle_size_m=(0.1, 0.1, 0.1))
    env.reset(seed=0)
    # Fingertips into the block, the gripper body above it: the fingers may touch the cell.
    body_above_tcp = spec.finger_size_m[2] - spec.pad_height_m / 2
    _block_under_the_gripper(env, body_above_tcp - 0.01)
    env.hold(0.2)
    block = env._obstacle.find_component_by_type(sapien.physx.PhysxRigidStaticComponent)
    pressing = {b.entity.name for c in env._scene.physx_system.get_contacts() if block in c.bodies
                for b in c.bodies if b is not block and any(np.linalg.norm(p.impulse) > 0 for p in c.points)}
    assert pressing == {"finger_left_link", "finger_right_link"}
    assert env.collision is None
    # Into the gripper body as well.
    _block_under_the_gripper(env, body_above_tcp + 0.01)
    env.hold(0.2)
    assert env.collision is not None and env.collision["body"] == "obstacle"
    assert env.collision["force_n"] > env.task.collision_force_n
    assert env.verdict() == (False, "collision")
    env.reset(seed=0)
    assert env.collision is None


def test_holding_on_past_the_time_budget_is_a_timeout(make_env):
    from yodo.robot.cell_urdf import GripperSpec

    env = make_env("YODO-BatteryStanding-v1", time_budget_s=0.2)
    env.reset(seed=0, options=dict(instance="battery4"))
    env.hold(0.3)  # never grasped anything, past the budget
    assert env.verdict() == (False, "timeout")
    # A cell between the open fingers, across them; squeezed, then let go at 0.6 s.
    env.reset(seed=0, options=dict(instance="battery4"))
    axis_along_x = np.array([[0, 0, 1.0], [0, 1.0, 0], [-1.0, 0, 0]])
    middle = np.mean(env.episode.instance["bounds_m"], axis=0)
    T = np.eye(4)
    T[:3, :3] = axis_along_x
    T[:3, 3] = env.agent.link_pose("tcp")[:3, 3] - axis_along_x @ middle
    env.object_actor.pose = to_sapien_pose(T)
    q = env.agent.arm_qpos()
    for _ in range(15):
        env.command(q, 0.0)
    assert env.release_s is None and env.gripper_touches_object()
    env.command(q, GripperSpec().half_stroke_m)
    assert env.release_s == pytest.approx(0.3)
    env.hold(0.3)
    assert env.verdict() == (False, "timeout")  # let go after the 0.2 s budget
    env.task.time_budget_s = 0.5
    assert env.verdict() == (False, "dropped")  # in time: the cell fell to the table


def test_a_still_cell_sleeps_and_a_new_target_wakes_it(make_env):
    env = make_env("YODO-GearInsertion-v1")
    env.reset(seed=0)
    link = env.agent.robot.links_map["lbr_iiwa_link_4"]._objs[0]
    q = env.agent.arm_qpos()
    env.hold(1.5)  # the arm settles at its targets, then holds still
    assert link.sleeping
    moved = q + np.array([0.0, 0.0, 0.0, 0.05, 0.0, 0.0, 0.0])
    env.command(moved, env.agent.spec.half_stroke_m)
    assert not link.sleeping
    env.hold(0.5)
    np.testing.assert_allclose(env.agent.arm_qpos()[3], moved[3], atol=2e-3)


def test_step_then_command_writes_the_targets_again(make_env):
    env = make_env("YODO-GearInsertion-v1")
    env.reset(seed=0)
    q = env.agent.arm_qpos()
    opening = env.agent.spec.half_stroke_m
    env.command(q, opening)
    # The gym API's controller writes its own targets: the elbow bent by 0.1 rad.
    action = np.concatenate([q + np.array([0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0]), [1.0]])  # open
    env.step(action.astype(np.float32))
    elbow = env.agent.drive_joints[3]
    assert float(np.ravel(elbow.get_drive_target())[0]) == pytest.approx(q[3] + 0.1, abs=1e-6)
    env.command(q, opening)  # the same targets as before step(): written again all the same
    assert float(np.ravel(elbow.get_drive_target())[0]) == pytest.approx(q[3], abs=1e-6)


def test_a_thin_gear_stays_put_in_the_hand_while_the_arm_swings(make_env):
    """The gear task's grip must not let a light part creep: a light body squeezed hard between
    two articulation links is a stiff mass ratio for PhysX. In this swing the 6 mm gear moved
    1.1-1.5 mm and tilted 7-11 degrees in a 63 N grip, 0.5 mm and 3 degrees in the task's 21 N."""
    env = make_env("YODO-GearInsertion-v1")
    env.reset(seed=0, options=dict(instance="gear4", clearance_mm=0.5))
    tcp = env.agent.link_pose("tcp")
    middle = np.mean(env.episode.instance["bounds_m"], axis=0)
    flat = np.eye(4)
    flat[:3, 3] = tcp[:3, 3] - middle
    env.object_actor.pose = to_sapien_pose(flat)
    q0 = env.agent.arm_qpos()
    for _ in range(30):
        env.command(q0, 0.0)
    assert env.gripper_touches_object()
    held = np.linalg.inv(env.agent.link_pose("tcp")) @ env.object_pose
    steps = 150  # 3 s: two swings of every joint, harder than any planned transfer
    for k in range(steps):
        swing = 0.4 * np.sin(2 * np.pi * k / (steps / 2)) * np.array([1, 0.5, 0.5, 0.5, 0.5, 0.5, 1])
        env.command(q0 + swing, 0.0)
    env.hold(0.2)
    now = np.linalg.inv(env.agent.link_pose("tcp")) @ env.object_pose
    assert np.linalg.norm(now[:3, 3] - held[:3, 3]) < 1e-3
    assert np.degrees(np.arccos(np.clip(now[:3, 2] @ held[:3, 2], -1, 1))) < 5.0


def test_the_tasks_cell_config_reaches_the_robot(make_env):
    from yodo.sim.cell import CellConfig

    def finger_stiffness(env):
        return env.agent.gripper.finger_joints[0].stiffness

    env = make_env("YODO-BatteryStanding-v1", cell=CellConfig(gripper_stiffness=1234.0,
                                                              compliance_tilt_stiffness=222.0))
    env.reset(seed=0)
    assert finger_stiffness(env) == pytest.approx(1234.0)
    assert env.agent.gripper.device.get_drive_property_swing()[0] == pytest.approx(222.0)
    # Unset, the grip is the task's: the gears' is softer than the cells'.
    for env_id, stiffness in (("YODO-BatteryStanding-v1", 3000.0), ("YODO-GearInsertion-v1", 1000.0)):
        env = make_env(env_id)
        env.reset(seed=0)
        assert finger_stiffness(env) == pytest.approx(stiffness), env_id


def test_ground_truth_raises_inside_a_policy_step(make_env):
    from yodo.sim.tasks.base import GroundTruthError

    env = make_env("YODO-BatteryAssembly-v1")
    env.reset(seed=0)
    truth = env.object_pose  # the harness may read it
    with env.policy_step():
        obs = env.observe()  # what a policy may see
        env.command(obs.arm_qpos, env.agent.spec.half_stroke_m)
        with pytest.raises(GroundTruthError, match="object_pose"):
            env.object_pose
        for read in (env.object_mesh, env.planning_obstacles, env.spring_state, env.verdict):
            with pytest.raises(GroundTruthError):
                read()
        with pytest.raises(GroundTruthError):
            env.receptacle_pose
        assert env.background_depth().shape == obs.frame.depth.shape  # an observation
    assert np.allclose(env.object_pose, truth, atol=1e-3)  # after the step, the harness reads it
