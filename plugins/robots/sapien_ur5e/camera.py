"""The wrist camera as the robot plugin uses it: frames at the asked-for size with sensor noise, and the wide look.

The task trees look again when a target is out of sight, and a second look from the same place
sees the same: an object pushed to the table's edge, or close to the robot under the camera,
stays out of the frame.  So every second look without a grasp between looks wider: the camera
further back along the same view (``WIDE_LOOK_BACK``), so the frame covers about 1.4 times the
table in each direction.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .rotations import matrix_to_quat, quat_to_matrix
from .world.rendering import capture_view
from .world.wrist_view import WIDE_LOOK_BACK

__all__ = ["Frame", "WristCamera"]


@dataclass
class Frame:
    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) uint16 millimetres, 0 = no reading
    segmentation: np.ndarray  # (H, W) env object index per pixel, -1 for the rest
    intrinsics: np.ndarray  # (3, 3)
    camera_pose: np.ndarray  # (4, 4) world from camera, OpenCV axes
    robot_mask: np.ndarray | None = None  # (H, W) bool: the robot's own links (the gripper's fingers)


def _robot_pixels(env, segment_ids: np.ndarray | None) -> np.ndarray | None:
    """Which pixels show one of the robot's own links (None where the env has no robot)."""
    agent = getattr(env, "agent", None)
    if segment_ids is None or agent is None:
        return None
    ids = [int(np.asarray(link.per_scene_id).reshape(-1)[0]) for link in agent.robot.get_links()]
    return np.isin(segment_ids, ids)


class WristCamera:
    """The frames of the wrist camera and the looks of one episode (:meth:`reset` starts the next).

    ``seed`` is the robot's: with 0 (the default) an episode's depth noise is drawn from its scene
    seed alone, with another value from both seeds; never from what earlier episodes drew.
    """

    def __init__(self, image_size: tuple[int, int], noise: bool, seed: int = 0):
        self.image_size = image_size
        self.noise = noise
        self.seed = int(seed)
        self.reset(0)

    def reset(self, scene_seed: int) -> None:
        """A new episode of ``scene_seed``: its own noise draws, no look yet, no remembered pose or IK."""
        self.rng = np.random.default_rng(int(scene_seed) if self.seed == 0 else [self.seed, int(scene_seed)])
        self.looks_since_grasp = 0  # observations since the last grasp: every second one looks wider
        self.usual_pose: np.ndarray | None = None  # the camera at the usual observation pose
        self._wide_qpos = None  # the wide look's arm pose, once computed (False: out of reach)

    def frame(self, env) -> Frame:
        """The wrist camera's frame at the image size, with the depth noise."""
        view = capture_view(env, env._sensors["wrist_camera"])
        rgb, depth, segmentation, intrinsics, camera_pose = view.rgb, view.depth_mm, view.segmentation, view.intrinsics, view.camera_pose
        robot = _robot_pixels(env, view.segment_ids)
        width, height = self.image_size
        if (width, height) != (rgb.shape[1], rgb.shape[0]):
            sx, sy = width / rgb.shape[1], height / rgb.shape[0]
            rgb = cv2.resize(rgb, (width, height), interpolation=cv2.INTER_AREA)
            depth = cv2.resize(depth, (width, height), interpolation=cv2.INTER_NEAREST)
            segmentation = cv2.resize(segmentation, (width, height), interpolation=cv2.INTER_NEAREST)
            if robot is not None:
                robot = cv2.resize(robot.astype(np.uint8), (width, height), interpolation=cv2.INTER_NEAREST).astype(bool)
            intrinsics = intrinsics.copy()
            intrinsics[0, :] *= sx
            intrinsics[1, :] *= sy
        if self.noise:
            depth = self._depth_noise(depth)
        return Frame(rgb, depth, segmentation, intrinsics, camera_pose, robot)

    def _depth_noise(self, depth: np.ndarray) -> np.ndarray:
        """D435i-like: error grows with the square of the range, a few pixels read nothing."""
        z = depth.astype(np.float64) / 1000.0
        sigma_mm = 0.8 + 2.5 * z ** 2
        noisy = depth + self.rng.normal(0.0, 1.0, depth.shape) * sigma_mm
        noisy[self.rng.random(depth.shape) < 0.005] = 0
        noisy[depth == 0] = 0
        return np.clip(np.round(noisy), 0, 65535).astype(np.uint16)

    def next_look(self, arm):
        """The arm pose of this look, with the arm at the usual observation pose: the wide look's on
        every second look since the last grasp, None for the usual one (or a wide look out of reach)."""
        qpos = None
        if self.looks_since_grasp % 2 == 1 and self.usual_pose is not None:
            qpos = self._wide_look_qpos(arm, self.usual_pose)
        self.looks_since_grasp += 1
        return qpos

    def _wide_look_qpos(self, arm, camera_pose: np.ndarray):
        """The arm pose that puts the camera ``WIDE_LOOK_BACK`` further back along its view (None: no IK).

        Computed once per episode, from a frame taken at the usual observation pose: the camera's
        mount on the gripper is what that frame and the arm's forward kinematics say it is.
        """
        if self._wide_qpos is None:
            planner = arm.planner
            p, q = planner.fk(arm.qpos())
            tcp = np.eye(4)
            tcp[:3, :3], tcp[:3, 3] = quat_to_matrix(q), p
            mount = np.linalg.inv(tcp) @ camera_pose
            wide = camera_pose.copy()
            wide[:3, 3] = camera_pose[:3, 3] - camera_pose[:3, 2] * WIDE_LOOK_BACK
            target = wide @ np.linalg.inv(mount)
            qpos = planner.ik((target[:3, 3], matrix_to_quat(target[:3, :3])), seed=arm.qpos())
            self._wide_qpos = False if qpos is None else np.asarray(qpos, dtype=float)
        return None if self._wide_qpos is False else self._wide_qpos

