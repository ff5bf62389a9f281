"""The UR5e with a 140 mm parallel gripper and a wrist RGB-D camera as a ManiSkill agent.

Importing this module registers the agent uid ``"ur5e_2f140"``; an env that
accepts ``robot_uids`` then builds it from the project's own files (nothing
is downloaded)::

    import plugins.robots.sapien_ur5e.ur5e_agent  # registers the agent
    env = gym.make("DiningTable-v1", robot_uids="ur5e_2f140", sim_backend="cpu", render_backend="cpu")

The model (``assets/ur5e/``, written by ``make_urdf.py``):

* arm: UR5e kinematics from UR's DH parameters, cylinder geometry, UR's link
  masses, joint limits +-2 pi (elbow +-pi), 180 deg/s on every joint;
* gripper: a simplified Robotiq 2F-140 -- two prismatic jaws of 0..70 mm
  each (140 mm stroke) with rubber pads, instead of the real linkage;
* camera: a D435i-like RGB-D camera on the gripper's side, looking along the
  approach axis, 640 x 480 with the D435i colour stream's intrinsics.

Controllers (joint-space PD on the arm, PD on the jaws):
``pd_joint_pos_vel`` (default: 6 arm position targets, 6 arm velocity
targets, 1 jaw target) for tracking time-parameterised trajectories, and
``pd_joint_pos`` (6 arm position targets, 1 jaw target).  The jaw target is
metres per side from the tool axis (0.07 = fully open, below 0 squeezes).
"""

from __future__ import annotations

from .world import lean_imports  # noqa: F401  (first: ManiSkill loads without its task zoo)

import math
from copy import deepcopy
from pathlib import Path

import numpy as np
import sapien
import torch

from mani_skill.agents.base_agent import BaseAgent, Keyframe
from mani_skill.agents.controllers import (
    PDJointPosControllerConfig,
    PDJointPosMimicControllerConfig,
    PDJointPosVelControllerConfig,
)
from mani_skill.agents.registration import register_agent
from mani_skill.sensors.camera import CameraConfig
from mani_skill.utils import sapien_utils

from .world.wrist_view import CAMERA_FAR, CAMERA_HEIGHT, CAMERA_INTRINSICS, CAMERA_NEAR, CAMERA_WIDTH

__all__ = [
    "UR5e2F140",
    "AGENT_UID",
    "ASSET_DIR",
    "URDF_PATH",
    "PLANNING_URDF_PATH",
    "PLANNING_SRDF_PATH",
    "ARM_JOINTS",
    "GRIPPER_JOINTS",
    "TCP_LINK",
    "CAMERA_LINK",
    "REST_QPOS",
    "JOINT_VELOCITY_LIMITS",
    "JOINT_ACCELERATION_LIMITS",
    "GRIPPER_MAX_OPENING",
]

AGENT_UID = "ur5e_2f140"
ASSET_DIR = Path(__file__).resolve().parent / "assets" / "ur5e"
URDF_PATH = ASSET_DIR / "ur5e_2f140.urdf"
# same robot with +-pi joint limits: mplib 0.1.1 wraps IK results into [lower, lower + 2 pi)
PLANNING_URDF_PATH = ASSET_DIR / "ur5e_2f140_planning.urdf"
# deliberately not "ur5e_2f140.srdf", which SAPIEN's URDF loader would pick up silently
PLANNING_SRDF_PATH = ASSET_DIR / "ur5e_2f140_mplib.srdf"

ARM_JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
GRIPPER_JOINTS = ("left_finger_joint", "right_finger_joint")
TCP_LINK = "tcp"  # between the pad centres, 180 mm along the flange axis
CAMERA_LINK = "camera_link"

# UR5e datasheet: 180 deg/s on every joint.  UR publishes no acceleration
# limit; 5 rad/s^2 for the three big joints and 8 rad/s^2 for the wrists is
# what URSim allows for brisk but not violent moves (its default movej uses
# 1.4 rad/s^2, its maximum is about 40 rad/s^2).
JOINT_VELOCITY_LIMITS = np.full(6, math.pi)
JOINT_ACCELERATION_LIMITS = np.array([5.0, 5.0, 5.0, 8.0, 8.0, 8.0])
GRIPPER_MAX_OPENING = 0.140  # metres between the pads
GRIPPER_SPEED = 0.15  # m/s per jaw (2F-140: 30-250 mm/s closing speed)
GRIPPER_FORCE = 60.0  # N per jaw (2F-140: 10-125 N grip force)

# the rest keyframe: the observation pose, the wrist camera at world.wrist_view.REST_CAMERA_EYE
# with the jaws closed: the first look sees the closed fingers at the image's bottom
REST_QPOS = np.array([2.650, -2.054, 1.599, -1.457, -1.393, 1.110, 0.0, 0.0])


@register_agent()
class UR5e2F140(BaseAgent):
    uid = AGENT_UID
    urdf_path = str(URDF_PATH)
    urdf_config = dict(
        # rubber pads on ceramic/fruit; the rest of the gripper is plastic
        _materials=dict(
            pad=dict(static_friction=1.5, dynamic_friction=1.2, restitution=0.0),
            finger=dict(static_friction=0.5, dynamic_friction=0.4, restitution=0.0),
        ),
        link=dict(
            left_pad=dict(material="pad", patch_radius=0.02, min_patch_radius=0.01),
            right_pad=dict(material="pad", patch_radius=0.02, min_patch_radius=0.01),
            left_finger=dict(material="finger"),
            right_finger=dict(material="finger"),
        ),
    )
    # the planner keeps the arm clear of itself; simulating self-contacts of
    # primitive link shapes would only add spurious forces at the joints
    disable_self_collisions = True

    keyframes = dict(rest=Keyframe(pose=sapien.Pose(), qpos=REST_QPOS.copy()))

    arm_stiffness = 2.0e4
    arm_damping = 2.0e3
    arm_force_limit = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)
    gripper_stiffness = 4.0e3
    gripper_damping = 2.0e2

    @property
    def _controller_configs(self):
        arm_pos = PDJointPosControllerConfig(
            list(ARM_JOINTS), lower=None, upper=None, stiffness=self.arm_stiffness, damping=self.arm_damping,
            force_limit=list(self.arm_force_limit), normalize_action=False,
        )
        arm_pos_vel = PDJointPosVelControllerConfig(
            list(ARM_JOINTS), lower=None, upper=None, stiffness=self.arm_stiffness, damping=self.arm_damping,
            force_limit=list(self.arm_force_limit), normalize_action=False,
            vel_lower=-JOINT_VELOCITY_LIMITS, vel_upper=JOINT_VELOCITY_LIMITS,
        )
        # one action per side, metres from the tool axis; a target 10 mm past
        # closed keeps squeezing thin things (cutlery) with the force limit
        gripper = PDJointPosMimicControllerConfig(
            list(GRIPPER_JOINTS), lower=-0.01, upper=GRIPPER_MAX_OPENING / 2, stiffness=self.gripper_stiffness,
            damping=self.gripper_damping, force_limit=GRIPPER_FORCE, normalize_action=False,
            mimic={"right_finger_joint": {"joint": "left_finger_joint"}},
        )
        # position + velocity targets first (the default): with position targets
        # alone the damping term drags the arm ~0.3 rad behind a fast trajectory
        return deepcopy(dict(
            pd_joint_pos_vel=dict(arm=arm_pos_vel, gripper=gripper),
            pd_joint_pos=dict(arm=arm_pos, gripper=gripper),
        ))

    @property
    def _sensor_configs(self):
        return [
            CameraConfig(
                "wrist_camera", pose=sapien.Pose(), width=CAMERA_WIDTH, height=CAMERA_HEIGHT,
                intrinsic=CAMERA_INTRINSICS.copy(), near=CAMERA_NEAR, far=CAMERA_FAR, mount=self.robot.links_map[CAMERA_LINK],
            )
        ]

    def _after_init(self):
        self.tcp = sapien_utils.get_obj_by_name(self.robot.get_links(), TCP_LINK)
        self.left_pad = sapien_utils.get_obj_by_name(self.robot.get_links(), "left_pad")
        self.right_pad = sapien_utils.get_obj_by_name(self.robot.get_links(), "right_pad")
        self.left_finger = sapien_utils.get_obj_by_name(self.robot.get_links(), "left_finger")
        self.right_finger = sapien_utils.get_obj_by_name(self.robot.get_links(), "right_finger")

    # ------------------------------------------------------------------ queries
    @property
    def tcp_pose(self):
        return self.tcp.pose

    def arm_qpos(self) -> np.ndarray:
        return _numpy(self.robot.get_qpos())[0, :6].astype(np.float64)

    def gripper_opening(self) -> float:
        """Distance between the pads in metres."""
        q = _numpy(self.robot.get_qpos())[0, 6:8]
        return float(q.sum())

    def jaw_target(self) -> float:
        """The jaws' commanded position, metres per side from the tool axis (below 0 squeezes)."""
        controller = self.controller.controllers["gripper"]
        return float(_numpy(controller._target_qpos).reshape(-1)[0])

    def set_grip_force(self, newtons: float = GRIPPER_FORCE) -> None:
        """The jaws' force limit from now on, newtons per jaw (the 2F-140's per-command force)."""
        controller = self.controller.controllers["gripper"]
        config = controller.config
        for joint in controller.joints:
            joint.set_drive_properties(config.stiffness, config.damping, force_limit=float(newtons), mode=config.drive_mode)

    def is_grasping(self, object=None, min_force: float = 0.5) -> torch.Tensor:
        """Both pads (or fingers) press on ``object`` with at least ``min_force`` newtons."""
        if object is None:
            raise ValueError("is_grasping needs the object to check")
        forces = []
        for pad, finger in ((self.left_pad, self.left_finger), (self.right_pad, self.right_finger)):
            f = torch.linalg.norm(self.scene.get_pairwise_contact_forces(pad, object), dim=-1)
            f = f + torch.linalg.norm(self.scene.get_pairwise_contact_forces(finger, object), dim=-1)
            forces.append(f)
        return torch.logical_and(forces[0] >= min_force, forces[1] >= min_force)

    def rest(self) -> None:
        """Put the arm at the rest keyframe (the observation pose), at rest, targets included."""
        self.reset(torch.as_tensor(REST_QPOS, dtype=torch.float32))
        self.controller.reset()
        # the controllers' reset sets their targets, not the joints' drives: without this the
        # drives pulled the arm towards all-zero joints (stretched out, above the table) while
        # the scene settled, and the first look began by bringing it back
        for controller in self.controller.controllers.values():
            controller.set_drive_targets(controller._target_qpos)


def _numpy(x) -> np.ndarray:
    return x.cpu().numpy() if hasattr(x, "cpu") else np.asarray(x)
