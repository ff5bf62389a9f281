"""The UR5e model: URDF kinematics against UR's DH parameters, physical data, agent registration."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("mani_skill")

from plugins.robots.sapien_ur5e import ur5e_agent as ua  # noqa: E402
from plugins.robots.sapien_ur5e.world import wrist_view  # noqa: E402

# UR5e DH (d, a, alpha), from Universal Robots' published kinematics
UR5E_DH = [(0.1625, 0.0, math.pi / 2), (0.0, -0.425, 0.0), (0.0, -0.3922, 0.0),
           (0.1333, 0.0, math.pi / 2), (0.0997, 0.0, -math.pi / 2), (0.0996, 0.0, 0.0)]


def dh_flange(q: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    for (d, a, alpha), theta in zip(UR5E_DH, q):
        ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
        T = T @ np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]])
    return T


@pytest.fixture(scope="module")
def env():
    # one renderer per process: SAPIEN renders on a single device, so every
    # test here shares the env instead of building bare scenes beside it
    gym = pytest.importorskip("gymnasium")
    import plugins.robots.sapien_ur5e.world.dining_table_env  # noqa: F401  (registers the env)

    env = gym.make("DiningTable-v1", robot_uids=ua.AGENT_UID, sim_backend="cpu", render_backend="cpu", obs_mode="none",
                   num_objects=(1, 1), settle_time=0.5)
    env.reset(seed=0)
    yield env.unwrapped
    env.close()


def test_flange_matches_ur_dh_within_a_millimetre(env):
    robot = env.agent.robot
    base = np.linalg.inv(robot.links_map["base_link"].pose.to_transformation_matrix()[0].numpy())
    rng = np.random.default_rng(7)
    for _ in range(8):
        q = rng.uniform(-math.pi, math.pi, 6)
        robot.set_qpos(torch.as_tensor(np.concatenate([q, [0.03, 0.03]]), dtype=torch.float32))
        T = base @ robot.links_map["tool0"].pose.to_transformation_matrix()[0].numpy().astype(np.float64)
        D = dh_flange(q)
        assert np.linalg.norm(T[:3, 3] - D[:3, 3]) < 1e-3
        assert np.abs(T[:3, :3] - D[:3, :3]).max() < 1e-3


def test_planning_model_has_the_same_kinematics():
    mplib = pytest.importorskip("mplib")
    planner = mplib.Planner(urdf=str(ua.PLANNING_URDF_PATH), srdf=str(ua.PLANNING_SRDF_PATH), move_group="tool0")
    model = planner.pinocchio_model
    index = planner.link_name_2_idx["tool0"]
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-math.pi, math.pi, 6)
        model.compute_forward_kinematics(np.concatenate([q, [0.0, 0.0]]))
        pose = model.get_link_pose(index)
        assert np.linalg.norm(pose[:3] - dh_flange(q)[:3, 3]) < 1e-3


def _joints(path):
    root = ET.parse(path).getroot()
    return {j.get("name"): j for j in root.findall("joint")}


def test_joint_limits_masses_and_gripper_stroke():
    joints = _joints(ua.URDF_PATH)
    planning = _joints(ua.PLANNING_URDF_PATH)
    for name in ua.ARM_JOINTS:
        limit = joints[name].find("limit")
        expected = math.pi if name == "elbow_joint" else 2 * math.pi
        assert float(limit.get("upper")) == pytest.approx(expected) and float(limit.get("lower")) == pytest.approx(-expected)
        assert float(limit.get("velocity")) == pytest.approx(math.pi)
        assert float(planning[name].find("limit").get("upper")) == pytest.approx(math.pi)
    stroke = sum(float(joints[n].find("limit").get("upper")) for n in ua.GRIPPER_JOINTS)
    assert stroke == pytest.approx(0.140)
    root = ET.parse(ua.URDF_PATH).getroot()
    masses = {link.get("name"): float(link.find("inertial/mass").get("value")) for link in root.findall("link") if link.find("inertial") is not None}
    assert masses["shoulder_link"] == pytest.approx(3.761)
    assert masses["upper_arm_link"] == pytest.approx(8.058)
    assert masses["forearm_link"] == pytest.approx(2.846)
    assert masses["wrist_3_link"] == pytest.approx(0.365)


def test_no_sibling_srdf_for_sapien_to_pick_up():
    assert not ua.URDF_PATH.with_suffix(".srdf").exists()
    assert ua.PLANNING_SRDF_PATH.exists()


def test_agent_in_the_dining_table_env_has_rest_pose_and_wrist_camera(env):
    agent = env.agent
    assert isinstance(agent, ua.UR5e2F140)
    assert agent.control_mode == "pd_joint_pos_vel" and agent.action_space.shape == (13,)
    agent.rest()
    assert np.allclose(agent.arm_qpos(), ua.REST_QPOS[:6], atol=1e-4)
    assert agent.gripper_opening() == pytest.approx(0.0, abs=1e-4)  # the jaws closed, as in every first look
    # and it stays there while a scene settles: the joints' drives hold the rest pose (they pulled
    # the arm to all-zero joints, stretched out over the table, while only the controllers knew it)
    env.step_physics(int(env.sim_freq))  # one simulated second
    assert np.allclose(agent.arm_qpos(), ua.REST_QPOS[:6], atol=2e-3)
    assert agent.gripper_opening() == pytest.approx(0.0, abs=1e-3)
    camera = env._sensors["wrist_camera"]
    assert np.allclose(camera.camera.get_intrinsic_matrix()[0].numpy(), wrist_view.CAMERA_INTRINSICS)
    eye = agent.robot.links_map[ua.CAMERA_LINK].pose.p[0].numpy()
    assert np.allclose(eye, wrist_view.REST_CAMERA_EYE, atol=0.01)
