"""The 140 mm gripper closes on a 5 cm box and holds it while the arm lifts it."""

from __future__ import annotations

import contextlib

import numpy as np
import pytest

pytest.importorskip("mani_skill")
gym = pytest.importorskip("gymnasium")
torch = pytest.importorskip("torch")

import sapien  # noqa: E402
from mani_skill.envs.sapien_env import BaseEnv  # noqa: E402
from mani_skill.utils.registration import register_env  # noqa: E402
from mani_skill.utils.structs.types import SceneConfig, SimConfig  # noqa: E402

from plugins.robots.sapien_ur5e import ur5e_agent as ua  # noqa: E402
from plugins.robots.sapien_ur5e.motion import MotionPlanner  # noqa: E402
from plugins.robots.sapien_ur5e.tracking import actuate_gripper, execute_trajectory, hold  # noqa: E402

BOX_ENV = "UR5eBoxLift-test"
BOX_HALF = 0.025
BOX_XY = (0.0, 0.1)
TOP_DOWN = np.array([0.0, 1.0, 0.0, 0.0])


@register_env(BOX_ENV, max_episode_steps=10)
class BoxLiftEnv(BaseEnv):
    """A table top at z = 0, the robot at the dining table's base pose, one 5 cm box."""

    SUPPORTED_ROBOTS = [ua.AGENT_UID]

    def __init__(self, *args, robot_uids=ua.AGENT_UID, **kwargs):
        super().__init__(*args, robot_uids=robot_uids, **kwargs)

    @property
    def _default_sim_config(self):
        return SimConfig(sim_freq=240, control_freq=20, scene_config=SceneConfig(contact_offset=0.004, solver_position_iterations=20))

    @property
    def _default_sensor_configs(self):
        return []

    def _load_agent(self, options):
        super()._load_agent(options, sapien.Pose(p=[-0.62, 0.0, 0.0]))

    def _load_scene(self, options):
        table = self.scene.create_actor_builder()
        table.add_box_collision(sapien.Pose(p=[0, 0, -0.02]), [0.45, 0.6, 0.02])
        table.initial_pose = sapien.Pose()
        self.table = table.build_static(name="table")
        box = self.scene.create_actor_builder()
        box.add_box_collision(half_size=[BOX_HALF] * 3, density=1000.0,
                              material=sapien.physx.PhysxMaterial(0.6, 0.5, 0.0))
        box.initial_pose = sapien.Pose(p=[BOX_XY[0], BOX_XY[1], BOX_HALF])
        self.box = box.build(name="box")

    def _initialize_episode(self, env_idx, options):
        self.box.set_pose(sapien.Pose(p=[BOX_XY[0], BOX_XY[1], BOX_HALF]))
        self.agent.rest()

    def evaluate(self):
        return {}

    def _get_obs_extra(self, info):
        return {}


ABOVE = ([BOX_XY[0], BOX_XY[1], 0.20], TOP_DOWN)
AT_THE_BOX = ([BOX_XY[0], BOX_XY[1], 0.035], TOP_DOWN)  # fingertips 1 cm above the table


@contextlib.contextmanager
def _jaws_around_the_box():
    """(env, planner, simulated seconds so far) with the open jaws lowered around the box."""
    env = gym.make(BOX_ENV, sim_backend="cpu", render_backend="cpu", obs_mode="none")
    try:
        env.reset(seed=0)
        agent = env.unwrapped.agent
        agent.rest()
        planner = MotionPlanner(base_pose=agent.robot.pose)
        planner.add_box("table", [0.45, 0.6, 0.02], ([0.0, 0.0, -0.02], [1.0, 0.0, 0.0, 0.0]))
        seconds = execute_trajectory(env, planner.plan_to_pose(agent.arm_qpos(), ABOVE), gripper=0.07).sim_seconds
        seconds += execute_trajectory(env, planner.plan_line(agent.arm_qpos(), AT_THE_BOX)).sim_seconds
        yield env, planner, seconds
    finally:
        env.close()


def test_gripper_closes_on_a_5cm_box_and_holds_it_when_lifted():
    with _jaws_around_the_box() as (env, planner, seconds):
        base = env.unwrapped
        agent = base.agent
        seconds += actuate_gripper(env, -0.01).sim_seconds
        assert 0.045 < agent.gripper_opening() < 0.052  # stopped on the box, not through it
        assert bool(agent.is_grasping(base.box)[0])
        seconds += execute_trajectory(env, planner.plan_line(agent.arm_qpos(), ABOVE, check_collisions=False)).sim_seconds
        seconds += hold(env, 1.0)
        box_p = base.box.pose.p[0].numpy()
        tcp_p = agent.tcp_pose.p[0].numpy()
        assert box_p[2] > 0.15, f"box at {box_p}, dropped"
        assert np.linalg.norm(box_p - tcp_p) < 0.03
        assert bool(agent.is_grasping(base.box)[0])
        assert seconds < 8.0


def test_the_grip_force_of_a_grasp_bounds_the_squeeze_on_the_box():
    with _jaws_around_the_box() as (env, _, _):
        base = env.unwrapped
        agent = base.agent

        def squeeze() -> float:
            hold(env, 0.3)
            return float(torch.linalg.norm(base.scene.get_pairwise_contact_forces(agent.left_pad, base.box), dim=-1)[0])

        agent.set_grip_force(25.0)
        actuate_gripper(env, -0.01)  # past closed: the jaws press with the force limit
        light = squeeze()
        agent.set_grip_force()  # the gripper's default
        firm = squeeze()
        assert light == pytest.approx(25.0, rel=0.15)
        assert firm == pytest.approx(ua.GRIPPER_FORCE, rel=0.15)
