"""Motion: IK across the table, TOPP under the UR5e's limits, PD tracking in the simulator."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("mplib")
pytest.importorskip("toppra")
torch = pytest.importorskip("torch")

from plugins.robots.sapien_ur5e import ur5e_agent as ua  # noqa: E402
from plugins.robots.sapien_ur5e.motion import MotionPlanner, PlanningError, time_parameterize  # noqa: E402
from plugins.robots.sapien_ur5e.tracking import actuate_gripper, execute_trajectory  # noqa: E402

BASE = ([-0.62, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0])  # the dining table's ROBOT_BASE_POSE
TOP_DOWN = np.array([0.0, 1.0, 0.0, 0.0])  # TCP z (approach) pointing down


def side_quat(x: float, y: float) -> np.ndarray:
    """Approach horizontal, pointing away from the base; jaws close horizontally."""
    from plugins.robots.sapien_ur5e.rotations import matrix_to_quat

    z = np.array([x - BASE[0][0], y - BASE[0][1], 0.0])
    z /= np.linalg.norm(z)
    yv = np.cross([0.0, 0.0, 1.0], z)
    return matrix_to_quat(np.stack([np.cross(yv, z), yv, z], axis=1))


@pytest.fixture(scope="module")
def planner():
    p = MotionPlanner(base_pose=BASE)
    p.add_box("table", [0.45, 0.6, 0.02], ([0.0, 0.0, -0.02], [1.0, 0.0, 0.0, 0.0]))
    return p


@pytest.mark.parametrize("x", [-0.15, 0.0, 0.12])
@pytest.mark.parametrize("y", [-0.3, 0.0, 0.3])
def test_ik_reaches_top_down_and_side_poses_over_the_table(planner, x, y):
    seed = ua.REST_QPOS[:6]
    for z in (0.10, 0.20, 0.30):
        for quat in (TOP_DOWN, side_quat(x, y)):
            q = planner.ik(([x, y, z], quat), seed=seed)
            assert q is not None, f"no IK for {(x, y, z)} {quat}"
            p, qq = planner.fk(q)
            assert np.linalg.norm(p - [x, y, z]) < 2e-3
            assert abs(abs(float(np.dot(qq, quat))) - 1.0) < 1e-4
            assert np.all(np.abs(q) <= ua_limits() + 1e-6)


def ua_limits():
    return np.array([2 * math.pi, 2 * math.pi, math.pi, 2 * math.pi, 2 * math.pi, 2 * math.pi])


def test_far_corner_is_beyond_the_arm_top_down(planner):
    # 0.87 m from the base with the TCP 18 cm below the flange: the UR5e's reach ends before
    assert planner.ik(([0.2, 0.3, 0.3], TOP_DOWN), seed=ua.REST_QPOS[:6]) is None


def test_ik_keeps_the_seed_turn(planner):
    seed = ua.REST_QPOS[:6].copy()
    seed[5] += 2 * math.pi  # the wrist one turn further: still within +-2 pi
    q = planner.ik(([0.0, 0.1, 0.2], TOP_DOWN), seed=seed)
    assert q is not None and abs(q[5] - seed[5]) <= math.pi + 1e-6


def test_topp_respects_velocity_and_acceleration_limits():
    path = np.array([[0.0] * 6, [1.5, -1.0, 1.2, 0.5, -0.8, 2.0], [2.0, -0.5, 0.3, 0.0, 0.0, 2.5]])
    traj = time_parameterize(path)
    assert np.allclose(traj.positions[0], path[0]) and np.allclose(traj.positions[-1], path[-1], atol=1e-6)
    assert np.all(np.abs(traj.velocities).max(axis=0) <= ua.JOINT_VELOCITY_LIMITS * 1.02 + 1e-6)
    acc = np.diff(traj.velocities, axis=0) / np.diff(traj.times)[:, None]
    assert np.abs(acc).max(axis=0).max() <= ua.JOINT_ACCELERATION_LIMITS.max() * 1.1
    # 2 rad on the base at pi rad/s and 5 rad/s^2 needs at least 2/pi + pi/5 s
    assert traj.duration >= 2.0 / math.pi + math.pi / 5 - 0.05


def test_a_tiny_motion_still_ends_at_its_goal():
    start = np.zeros(6)
    goal = start + 1e-4
    traj = time_parameterize(np.stack([start, goal]))
    assert len(traj.times) >= 2 and np.allclose(traj.goal, goal)


def test_plan_line_moves_the_tcp_straight(planner):
    start = planner.ik(([0.0, 0.1, 0.25], TOP_DOWN), seed=ua.REST_QPOS[:6])
    traj = planner.plan_line(start, ([0.0, 0.1, 0.08], TOP_DOWN))
    for q in traj.positions[:: max(1, len(traj.positions) // 20)]:
        p, _ = planner.fk(q)
        assert abs(p[0]) < 3e-3 and abs(p[1] - 0.1) < 3e-3
    assert np.linalg.norm(planner.fk(traj.goal)[0] - [0.0, 0.1, 0.08]) < 2e-3


def test_planning_into_the_table_fails(planner):
    start = planner.ik(([0.0, 0.1, 0.25], TOP_DOWN), seed=ua.REST_QPOS[:6])
    with pytest.raises(PlanningError):
        planner.plan_line(start, ([0.0, 0.1, -0.05], TOP_DOWN))
    assert planner.ik(([0.0, 0.1, 0.01], TOP_DOWN), seed=ua.REST_QPOS[:6]) is None  # fingertips 25 mm below the TCP


@pytest.fixture(scope="module")
def env():
    gym = pytest.importorskip("gymnasium")
    import plugins.robots.sapien_ur5e.world.dining_table_env  # noqa: F401

    env = gym.make("DiningTable-v1", robot_uids=ua.AGENT_UID, sim_backend="cpu", render_backend="cpu", obs_mode="none",
                   num_objects=(1, 1), settle_time=0.3)
    env.reset(seed=0)
    yield env.unwrapped
    env.close()


def test_planned_motion_executes_with_pd_tracking_in_realistic_time(env):
    agent = env.agent
    agent.rest()
    planner = MotionPlanner(base_pose=agent.robot.pose)
    planner.add_box("table", [0.45, 0.6, 0.02], ([0.0, 0.0, -0.02], [1.0, 0.0, 0.0, 0.0]))
    goal = planner.ik(([0.1, -0.2, 0.15], TOP_DOWN), seed=agent.arm_qpos())
    traj = planner.plan_to_qpos(agent.arm_qpos(), goal)
    report = execute_trajectory(env, traj)
    assert report.final_error < 5e-3
    assert report.max_tracking_error < 0.05
    assert 0.5 < report.sim_seconds < 6.0  # a real UR5e takes about a second or two for this move
    assert report.sim_seconds >= traj.duration
    p = agent.tcp_pose.p[0].numpy()
    assert np.linalg.norm(p - [0.1, -0.2, 0.15]) < 0.01


def test_gripper_opens_and_closes_at_its_speed(env):
    agent = env.agent
    actuate_gripper(env, ua.GRIPPER_MAX_OPENING / 2)
    assert agent.gripper_opening() == pytest.approx(0.14, abs=2e-3)
    report = actuate_gripper(env, 0.0)
    assert agent.gripper_opening() < 3e-3
    assert report.sim_seconds >= 0.07 / ua.GRIPPER_SPEED * 0.9
