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

from .grasp.candidate import PAD_HALF_LENGTH
from .grasp.points import backproject_box
from .rotations import yaw_matrix
from .world.tableware import CUTLERY, MAX_OBJECT_HEIGHT

__all__ = ["APPROACH_TILTS", "MAX_TRIES_PER_OBJECT", "RETRY_VARIATIONS", "FailedGrasps", "Footprint", "footprint",
           "tilted", "varied"]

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
SAME_OBJECT_SHIFT = 0.5  # a footprint whose centre moved less than this share of its diagonal is the same object ...
SAME_OBJECT_SIZE = 0.3  # ... when its diagonal changed by less than this share of it
FOOTPRINT_MIN_HEIGHT = 0.004  # m above the table: a depth point of the object, not of the table
FOOTPRINT_MIN_POINTS = 10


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


@dataclasses.dataclass(frozen=True)
class Footprint:
    """Where an object lies on the table: the world rectangle (metres) its box's depth points
    cover, so that the same object seen from the usual and the wide look is one object."""

    x1: float
    y1: float
    x2: float
    y2: float

    @property
    def centre(self) -> np.ndarray:
        return np.array([(self.x1 + self.x2) / 2, (self.y1 + self.y2) / 2])

    @property
    def diagonal(self) -> float:
        return max(math.hypot(self.x2 - self.x1, self.y2 - self.y1), 0.01)

    def holds(self, point) -> bool:
        return bool(self.x1 <= point[0] <= self.x2 and self.y1 <= point[1] <= self.y2)


def footprint(observation, bbox, table_z: float = 0.0) -> Footprint:
    """The table rectangle under ``bbox`` of ``observation``: its depth points above the table
    (5th to 95th percentile), or where its corners' rays meet the table where it has none (a
    phantom box)."""
    points = backproject_box(np.asarray(observation.depth), np.asarray(observation.intrinsics, dtype=np.float64),
                             observation.camera_pose, bbox)
    points = points[(points[:, 2] > table_z + FOOTPRINT_MIN_HEIGHT) & (points[:, 2] < table_z + MAX_OBJECT_HEIGHT)]
    if len(points) >= FOOTPRINT_MIN_POINTS:
        (x1, y1), (x2, y2) = np.percentile(points[:, :2], [5, 95], axis=0)
        return Footprint(float(x1), float(y1), float(x2), float(y2))
    pose = np.asarray(observation.camera_pose, dtype=np.float64)
    k = np.asarray(observation.intrinsics, dtype=np.float64)
    corners = []
    for u, v in ((bbox[0], bbox[1]), (bbox[2], bbox[1]), (bbox[0], bbox[3]), (bbox[2], bbox[3])):
        ray = pose[:3, :3] @ np.array([(u - k[0, 2]) / k[0, 0], (v - k[1, 2]) / k[1, 1], 1.0])
        t = (table_z - pose[2, 3]) / ray[2] if abs(ray[2]) > 1e-9 else 0.0
        corners.append(pose[:3, 3] + max(t, 0.0) * ray)
    xy = np.array(corners)[:, :2]
    return Footprint(float(xy[:, 0].min()), float(xy[:, 1].min()), float(xy[:, 0].max()), float(xy[:, 1].max()))


class FailedGrasps:
    """The failed grasps since the reset, by category and table footprint (:func:`footprint`).

    A footprint whose centre lies about where a failed one's did (:data:`SAME_OBJECT_SHIFT` of
    its diagonal), and about as large (:data:`SAME_OBJECT_SIZE`), is the same object: the size
    tells a plate from the sliver of another plate under it (or from a second, partial detection
    of it).  Image boxes would not do: every second look is the wider one, from another pose.
    A successful grasp forgets its own object's failures and those of every object whose centre
    lay within the grasped object's footprint: what lay on or under it is in a new situation.
    """

    def __init__(self) -> None:
        self._failed: list[tuple[str, Footprint]] = []

    def clear(self) -> None:
        self._failed = []

    @staticmethod
    def _same_object(failure: tuple[str, Footprint], category: str, where: Footprint) -> bool:
        failed_category, failed_where = failure
        shift = float(np.linalg.norm(failed_where.centre - where.centre))
        size_change = abs(where.diagonal - failed_where.diagonal)
        return (failed_category == category and shift <= SAME_OBJECT_SHIFT * failed_where.diagonal
                and size_change <= SAME_OBJECT_SIZE * failed_where.diagonal)

    def attempts(self, category: str, where: Footprint) -> int:
        """How many grasps of this object failed since the reset."""
        return sum(1 for f in self._failed if self._same_object(f, category, where))

    def remember(self, category: str, where: Footprint, success: bool) -> None:
        """A success forgets the object's failures and those of what lay within its footprint; a failure counts one more."""
        if success:
            self._failed = [f for f in self._failed
                            if not self._same_object(f, category, where) and not where.holds(f[1].centre)]
        else:
            self._failed.append((category, where))
