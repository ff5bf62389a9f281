"""The grasp protocol: what a strategy is given (:class:`GraspView`) and what it proposes (:class:`GraspCandidate`).

A strategy (:class:`GraspStrategy`) is one way to take an object -- from the side, pinching a
rim, straight down, by a raised handle end -- computed from the detection box and the depth image
only (no ground truth).  It returns candidates best first (the jaw orders of one grasp), an empty
list where its approach does not apply, or raises :class:`GraspError` when the depth in the box
shows nothing it can use.  :mod:`.strategies` says which strategies each category tries, in
which order.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..rotations import matrix_to_quat

__all__ = ["GraspCandidate", "GraspError", "GraspStrategy", "GraspView", "MAX_STROKE", "PAD_HALF_LENGTH", "frame"]

PAD_HALF_LENGTH = 0.025  # the pads reach this far past the TCP along the approach axis
MAX_STROKE = 0.140  # the gripper's stroke: metres between the open pads


class GraspError(ValueError):
    """The box and depth image give no usable grasp; the message says why."""


@dataclass(frozen=True, eq=False)
class GraspView:
    """What a strategy sees: the box to grasp, what perception says it is, and the depth frame."""

    category: str
    bbox: tuple[float, float, float, float]  # x1 y1 x2 y2, pixels
    depth: np.ndarray  # (H, W) uint16 millimetres, 0 = no reading
    intrinsics: np.ndarray  # (3, 3)
    camera_pose: np.ndarray  # (4, 4) world from camera, OpenCV axes
    robot_xy: tuple[float, float] = (-0.62, 0.0)  # the robot's base: side grasps come from there
    table_z: float = 0.0
    # the grasp takes what rests on the object along (GraspAction.carries): a plate stack's
    # bottom plate is then held by its own rim, under the others
    carries: bool = True

    @classmethod
    def of(cls, observation, category: str, bbox, **kwargs) -> "GraspView":
        """The view of ``bbox`` in an :class:`executive.messages.Observation`."""
        return cls(category, tuple(bbox), observation.depth, observation.intrinsics, observation.camera_pose, **kwargs)


@dataclass(frozen=True)
class GraspCandidate:
    """A TCP pose for the closed grasp, how to get there and how wide to open."""

    position: np.ndarray  # (3,) world, TCP between the pads
    rotation: np.ndarray  # (3, 3) world-from-TCP: z = approach direction, y = jaw closing axis
    approach: np.ndarray  # (3,) unit, the direction the TCP moves in the last stretch
    opening: float  # metres between the pads before closing
    kind: str  # "top_down", "side", "rim", "chord" or "handle_end"
    support_z: float
    top_z: float
    # the object's width between the jaws from the depth points (None where the jaws do not
    # close on its body: rim pinch, cutlery); a body grasp that closes far tighter holds a wall
    object_width: float | None = None
    # the body's width where the pads meet it, for a grasp that presses with a bounded squeeze
    # (None: the jaws squeeze at their force limit)
    squeeze_width: float | None = None
    # False: the fingers would run into something on their way in (the outer bowl around a
    # nested one), and a rim pinch from above goes first
    path_clear: bool = True
    # newtons per jaw for this grasp (the 2F-140 takes a force with every command; None: the
    # gripper's default, ur5e_agent.GRIPPER_FORCE): a pinch on a sloped or oblique edge is pushed
    # out of the jaws by a squeeze much above what holds it
    grip_force: float | None = None

    def quaternion(self) -> np.ndarray:
        return matrix_to_quat(self.rotation)

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        return self.position.copy(), self.quaternion()

    def offset(self, distance: float) -> tuple[np.ndarray, np.ndarray]:
        """The pose ``distance`` metres back along the approach (pre-grasp, retreat)."""
        return self.position - distance * self.approach, self.quaternion()


class GraspStrategy(Protocol):
    """One way to grasp: candidates for the object in ``view``, best first."""

    def __call__(self, view: GraspView) -> list[GraspCandidate]: ...


def frame(approach: np.ndarray, jaw: np.ndarray) -> np.ndarray:
    """World-from-TCP rotation: z along ``approach``, y along ``jaw`` made square to it."""
    z = approach / np.linalg.norm(approach)
    y = jaw - np.dot(jaw, z) * z
    y = y / np.linalg.norm(y)
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=1)
