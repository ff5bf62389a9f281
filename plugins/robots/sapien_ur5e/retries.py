"""Retries and variations of a grasp: failed tries remembered per object, a retry's varied pose, a far reach's lean.

A retry of the same object does not repeat the pose that failed: per failed attempt the next
variation of the grasp (:data:`RETRY_VARIATIONS`), until :data:`MAX_TRIES_PER_OBJECT` tries
failed and the robot gives up on it.  An object far from the base is out of reach straight down:
the approach leans away from the robot (:data:`APPROACH_TILTS`, :func:`tilted`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.spatial.transform import Rotation

from executive.messages import GraspAction

from .grasp.candidate import PAD_HALF_LENGTH
from .rotations import yaw_matrix
from .world.tableware import CUTLERY

__all__ = ["APPROACH_TILTS", "MAX_TRIES_PER_OBJECT", "RETRY_VARIATIONS", "FailedGrasps", "tilted", "varied"]

# per kind (cutlery: along the utensil; other top-down grasps: the jaws turned about the vertical
# and lower; rim and side grasps: other heights on the wall; chord grasps: higher on the rim), cycling
RETRY_VARIATIONS = {
    "cutlery": [(0.0, 0.0, 0.0), (0.0, 0.0, 0.02), (0.0, 0.0, -0.02), (0.0, 0.0, 0.035), (0.0, 0.0, -0.035)],
    "top_down": [(0.0, 0.0, 0.0), (90.0, 0.0, 0.0), (0.0, -0.008, 0.0), (90.0, -0.008, 0.0), (45.0, 0.005, 0.0)],
    "rim": [(0.0, 0.0, 0.0), (0.0, -0.004, 0.0), (0.0, 0.004, 0.0), (0.0, -0.008, 0.0), (0.0, 0.008, 0.0)],
    "side": [(0.0, 0.0, 0.0), (0.0, -0.01, 0.0), (0.0, 0.01, 0.0), (0.0, -0.02, 0.0), (0.0, 0.02, 0.0)],
    "handle_end": [(0.0, 0.0, 0.0), (0.0, -0.004, 0.0), (0.0, 0.004, 0.0)],
    "chord": [(0.0, 0.0, 0.0), (0.0, 0.004, 0.0), (0.0, 0.008, 0.0)],
}  # (yaw about the vertical in degrees, height change m, shift along the jaws' x axis m)
MAX_TRIES_PER_OBJECT = 6
APPROACH_TILTS = (0.0, 15.0, 30.0, 45.0)  # degrees, tried in this order until the arm reaches
SAME_OBJECT_SHIFT = 0.5  # a box whose centre moved less than this share of its diagonal is the same object ...
SAME_OBJECT_SIZE = 0.3  # ... when its diagonal changed by less than this share of it


def varied(candidate, category: str, attempt: int):
    """``candidate`` with the ``attempt``-th retry variation (:data:`RETRY_VARIATIONS`)."""
    key = "cutlery" if category in CUTLERY and candidate.kind == "top_down" else candidate.kind
    variations = RETRY_VARIATIONS.get(key)
    if not variations or attempt <= 0:
        return candidate
    yaw_deg, dz, shift = variations[attempt % len(variations)]
    rotation = yaw_matrix(math.radians(yaw_deg)) @ candidate.rotation
    position = candidate.position + shift * rotation[:, 0] + np.array([0.0, 0.0, dz])
    if candidate.kind in ("top_down", "rim", "chord"):
        # never lower than the table allows: the fingertips stay at most a millimetre into it
        position[2] = max(position[2], candidate.support_z + PAD_HALF_LENGTH - 0.001)
    elif candidate.kind == "side":
        position[2] = float(np.clip(position[2], candidate.support_z + 0.045, max(candidate.top_z - 0.01,
                                                                                   candidate.support_z + 0.045)))
    return dataclasses.replace(candidate, position=position, rotation=rotation, approach=rotation[:, 2])


def tilted(candidate, degrees: float, base_xy):
    """``candidate`` with its approach leaned ``degrees`` away from the robot about the grasp point.

    The TCP stays where it was; when the lean brings a fingertip lower than before, the grasp
    rises by that much, so no pad goes deeper into the table than the upright grasp did.
    """
    radial = np.array([candidate.position[0] - base_xy[0], candidate.position[1] - base_xy[1], 0.0])
    radial /= max(np.linalg.norm(radial), 1e-9)
    axis = np.cross(radial, [0.0, 0.0, 1.0])  # rotating (0, 0, -1) about it tips the approach towards +radial
    rotation = Rotation.from_rotvec(math.radians(degrees) * axis).as_matrix() @ candidate.rotation

    def lowest(r):
        half_open = candidate.opening / 2
        corners = [r @ np.array([x, y, PAD_HALF_LENGTH]) for x in (-0.011, 0.011) for y in (-half_open, half_open)]
        return min(c[2] for c in corners)

    position = candidate.position.copy()
    position[2] += max(0.0, lowest(candidate.rotation) - lowest(rotation))
    return dataclasses.replace(candidate, position=position, rotation=rotation, approach=rotation[:, 2])


def _box_centre(bbox) -> np.ndarray:
    return np.array([(bbox[0] + bbox[2]) / 2, (bbox[1] + bbox[3]) / 2])


def _diagonal(bbox) -> float:
    return max(math.hypot(bbox[2] - bbox[0], bbox[3] - bbox[1]), 1.0)


def _inside(point, bbox) -> bool:
    return bool(bbox[0] <= point[0] <= bbox[2] and bbox[1] <= point[1] <= bbox[3])


class FailedGrasps:
    """The failed grasps since the reset, by category and box.

    A box about where a failed one was (:data:`SAME_OBJECT_SHIFT`), and about as large
    (:data:`SAME_OBJECT_SIZE`), is the same object: the size tells a plate from the sliver of
    another plate under it (or from a second, partial detection of it).
    A successful grasp forgets its own object's failures and those of every object whose box
    centre lay inside the grasped object's box: what lay on or under it is in a new situation.
    """

    def __init__(self) -> None:
        self._failed: list[dict] = []

    def clear(self) -> None:
        self._failed = []

    def _same_object(self, failure: dict, action: GraspAction) -> bool:
        diagonal = _diagonal(failure["bbox"])
        shift = np.linalg.norm(_box_centre(failure["bbox"]) - _box_centre(action.bbox))
        size_change = abs(_diagonal(action.bbox) - diagonal)
        return (failure["category"] == action.category and shift <= SAME_OBJECT_SHIFT * diagonal
                and size_change <= SAME_OBJECT_SIZE * diagonal)

    def attempts(self, action: GraspAction) -> int:
        """How many grasps of this object failed since the reset."""
        return sum(1 for f in self._failed if self._same_object(f, action))

    def remember(self, action: GraspAction, success: bool) -> None:
        """A success forgets the object's failures and those of what lay within its box; a failure counts one more."""
        if success:
            self._failed = [f for f in self._failed
                            if not self._same_object(f, action) and not _inside(_box_centre(f["bbox"]), action.bbox)]
        else:
            self._failed.append({"category": action.category, "bbox": tuple(float(v) for v in action.bbox)})
