"""Grasp poses from one RGB-D observation and a detection box -- depth only, numpy only.

:func:`grasp_from_observation` back-projects the depth pixels inside the
box to world points (OpenCV camera axes, the observation's world-from-camera
pose), drops the table (points within ``table_margin`` of the table plane)
and anything behind or far beside the object, then measures the object: top
height, footprint centre, principal axis in the table plane (PCA) and the
extents along and across it.  The approach follows the category, as in the
paper's robot:

* ``side`` (bowl, mug, cup, glass): approach horizontal from the robot's
  side, jaws closing horizontally around the body, at the highest height band
  whose measured width fits between the jaws (a bowl wider than the 140 mm
  stroke is taken low, where it narrows towards its foot);
* ``top_down`` (fruit, bread, cutlery): jaws closing across the principal
  axis (the narrow way), pads at half the object's height as low as the table
  allows; cutlery is measured on its own top layer (it often lies on a bowl
  or plate) and the fingertips go just under its top;
* ``rim`` (plate, saucer): top-down at the rim point nearest the robot, jaws
  closing radially.  A flat plate leaves the jaws little to hold, and the
  inner finger lands on the plate: that difficulty is left to the physics.

The result gives the TCP pose (the point between the pads; its z axis is the
approach direction, its y axis the closing direction), the pre-grasp pose
backed off along the approach, the lift pose above the grasp and the jaw
opening.  ``fits`` is False when the object is wider than the jaws can open.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .rotations import matrix_to_quat, quat_to_matrix, yaw_matrix
from .world.tableware import CUTLERY, MAX_OBJECT_HEIGHT

__all__ = [
    "GraspPose",
    "GraspPoseError",
    "ObjectMeasure",
    "APPROACH_BY_CATEGORY",
    "grasp_from_observation",
    "grasp_from_depth",
    "measure_object",
    "backproject_box",
]

APPROACH_BY_CATEGORY = {
    "bowl": "side", "mug": "side", "cup": "side", "glass": "side",
    "plate": "rim", "saucer": "rim",
    "spoon": "top_down", "fork": "top_down", "knife": "top_down",
    "apple": "top_down", "banana": "top_down", "orange": "top_down", "lemon": "top_down",
    "pear": "top_down", "bread": "top_down",
}

MAX_OPENING = 0.140  # the gripper's stroke, metres between the pads
JAW_MARGIN = 0.015  # opened this much wider than the object on each side
FINGERTIP_BELOW_TCP = 0.025  # half the pad length: the fingertips reach this far past the TCP
TABLE_CLEARANCE = 0.006  # fingertips stay this far above the table
SIDE_BODY_CLEARANCE = 0.045  # side grasps: the gripper housing reaches 35 mm below the TCP, plus room
PREGRASP_DISTANCE = 0.12
SIDE_FINGER_HALF_HEIGHT = 0.015  # side grasps: the fingers reach this far below the TCP (pad width and room)
SIDE_PATH_MIN_POINTS = 15  # this many depth points in the fingers' corridor block a side approach
SIDE_BODY_BAND_SHARE = 0.5  # side grasps: a slice narrower than this share of the widest is no body
LIFT_HEIGHT = 0.15
RIM_INSET = 0.012
RIM_OPENING = 0.06
# a top-rim pinch (nothing to carry): fingertips this far under the measured top, less than the
# 6 mm a nested plate sits above the one under it plus its rim, so only the top plate is held
RIM_TOP_FINGERTIPS = 0.005
STACKED_FLOOR = 0.011  # a plate floor this high above the table lies on another plate
RIM_TOP_LAYER = 0.004  # points this far under the top belong to the top plate's rim
TOP_CAP = 0.008  # points this far under a fruit's top make its cap, straight above its middle
FINGER_WIDTH = 0.024  # pad and finger, outward from the pad's gripping face
FINGER_HALF_DEPTH = 0.015  # half the fingers' extent across the closing direction, plus room
SURROUNDINGS_CLEARANCE = 0.004  # fingertips stay this far above what stands around the object
# but no higher than this under the object's top: pads that stop above a round fruit's equator
# touch it with their lower edges, which squeeze it down and out of the grip when it lifts; an
# upright apple, orange or pear is widest about its radius (35-42 mm) under its top, a lemon or a
# banana lying on its side higher up
SURROUNDINGS_MAX_FINGERTIPS = {"apple": 0.035, "orange": 0.035, "pear": 0.035}
SURROUNDINGS_MAX_FINGERTIPS_DEFAULT = 0.02
ROUND_FROM_ABOVE = ("apple", "orange", "pear")  # any jaw direction holds these alike
JAW_TURNS_DEG = (0.0, 30.0, 60.0, 90.0, 120.0, 150.0)  # the jaw directions tried for them
JAW_TURN_TIE = 0.003  # m: a turn must find the fingers' path this much lower to be taken
CUTLERY_LAYER = 0.02  # points this far below the top still belong to a lying utensil
CUTLERY_FINGERTIP_DEPTH = 0.008  # fingertips this far below a utensil's top  # rim grasps: the pads straddle the rim this far in from the plate's edge


class GraspPoseError(ValueError):
    """The box holds no usable depth of an object above the table."""


@dataclass(frozen=True, eq=False)
class ObjectMeasure:
    """What the depth points say about the object (world frame, metres)."""

    points: np.ndarray  # (n, 3) object points, table and background removed
    centre: np.ndarray  # (3,) footprint centre, z = the table height
    top: float  # height of the top above the table plane's z
    major_axis: np.ndarray  # (2,) unit, principal axis in the table plane
    length: float  # extent along the major axis
    width: float  # extent across it


@dataclass(frozen=True, eq=False)
class GraspPose:
    position: np.ndarray  # (3,) TCP, world
    quaternion: np.ndarray  # (4,) wxyz; TCP z = approach, y = closing direction
    opening: float  # metres between the pads to open to before the approach
    pregrasp_position: np.ndarray
    lift_position: np.ndarray
    approach: str  # "side", "top_down" or "rim"
    object_width: float  # measured width between the jaws' closing faces
    fits: bool  # the object fits between the open jaws
    measure: ObjectMeasure
    # side grasps: nothing stands in the fingers' way from the pre-grasp to the grasp (the outer
    # bowl around a nested one, a mug beside it); False means the wall would be hit or taken too
    path_clear: bool = True

    @property
    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        return self.position, self.quaternion

    @property
    def pregrasp(self) -> tuple[np.ndarray, np.ndarray]:
        return self.pregrasp_position, self.quaternion

    @property
    def lift(self) -> tuple[np.ndarray, np.ndarray]:
        return self.lift_position, self.quaternion

    @property
    def rotation(self) -> np.ndarray:
        return quat_to_matrix(self.quaternion)

    @property
    def approach_direction(self) -> np.ndarray:
        return self.rotation[:, 2]

    @property
    def closing_direction(self) -> np.ndarray:
        return self.rotation[:, 1]


# ---------------------------------------------------------------------- geometry helpers


def _frame(approach: np.ndarray, closing: np.ndarray) -> np.ndarray:
    z = approach / np.linalg.norm(approach)
    y = closing - z * float(np.dot(closing, z))
    y = y / np.linalg.norm(y)
    return np.stack([np.cross(y, z), y, z], axis=1)


# ---------------------------------------------------------------------- points


def backproject_box(depth_mm: np.ndarray, intrinsics: np.ndarray, camera_pose: np.ndarray,
                    bbox: Sequence[float], ellipse: bool = False) -> np.ndarray:
    """World points (n, 3) of the valid depth pixels inside ``bbox`` (x1 y1 x2 y2, pixels).

    Pixel (u, v) covers [u, u+1) x [v, v+1); its ray goes through its centre,
    the convention of intrinsics whose principal point is (W/2, H/2).  ``ellipse`` keeps only
    the pixels inside the ellipse inscribed in the box: a round object fills it, and the box's
    corners show what lies around or under it (the bowl an apple lies in).
    """
    h, w = depth_mm.shape
    x1, y1, x2, y2 = bbox
    u0, v0 = max(0, int(math.floor(x1))), max(0, int(math.floor(y1)))
    u1, v1 = min(w, int(math.ceil(x2))), min(h, int(math.ceil(y2)))
    if u1 <= u0 or v1 <= v0:
        return np.zeros((0, 3))
    crop = depth_mm[v0:v1, u0:u1].astype(np.float64) / 1000.0
    valid = crop > 0
    if ellipse:
        yy, xx = np.mgrid[v0:v1, u0:u1]
        ax, ay = max((x2 - x1) / 2, 1.0), max((y2 - y1) / 2, 1.0)
        valid &= ((xx + 0.5 - (x1 + x2) / 2) / ax) ** 2 + ((yy + 0.5 - (y1 + y2) / 2) / ay) ** 2 <= 1.0
    vs, us = np.nonzero(valid)
    z = crop[vs, us]
    fx, fy, cx, cy = intrinsics[0, 0], intrinsics[1, 1], intrinsics[0, 2], intrinsics[1, 2]
    x = (us + u0 + 0.5 - cx) / fx * z
    y = (vs + v0 + 0.5 - cy) / fy * z
    cam = np.stack([x, y, z, np.ones_like(z)], axis=1)
    return (cam @ np.asarray(camera_pose, dtype=np.float64).T)[:, :3]


def measure_object(points: np.ndarray, table_height: float = 0.0, table_margin: float = 0.004) -> ObjectMeasure:
    """Drop table and background points; the object's footprint, top and principal axis.

    Points higher than ``MAX_OBJECT_HEIGHT`` are no tableware: at the bottom of the wrist
    camera's image the robot sees its own gripper, and a box reaching there holds its points.
    """
    pts = points[(points[:, 2] > table_height + table_margin) & (points[:, 2] < table_height + MAX_OBJECT_HEIGHT)]
    if len(pts) < 10:
        raise GraspPoseError(f"only {len(pts)} depth points above the table inside the box")
    # background and neighbours: keep the points near the dominant cluster in the table plane
    xy = pts[:, :2]
    med = np.median(xy, axis=0)
    dist = np.linalg.norm(xy - med, axis=1)
    scale = max(np.percentile(dist, 80) * 2.0, 0.02)
    pts = pts[dist < scale]
    if len(pts) < 10:
        raise GraspPoseError("no compact object among the depth points in the box")
    xy = pts[:, :2]
    mean = xy.mean(axis=0)
    cov = np.cov((xy - mean).T) if len(xy) > 2 else np.eye(2)
    evals, evecs = np.linalg.eigh(cov)
    major = evecs[:, int(np.argmax(evals))]
    minor = np.array([-major[1], major[0]])
    along = xy @ major
    across = xy @ minor
    lo_a, hi_a = np.percentile(along, [1, 99])
    lo_c, hi_c = np.percentile(across, [1, 99])
    centre_xy = major * (lo_a + hi_a) / 2 + minor * (lo_c + hi_c) / 2
    top = float(np.percentile(pts[:, 2], 98))
    return ObjectMeasure(points=pts, centre=np.array([centre_xy[0], centre_xy[1], table_height]), top=top,
                         major_axis=major, length=float(hi_a - lo_a), width=float(hi_c - lo_c))


# ---------------------------------------------------------------------- grasps


def grasp_from_observation(observation, bbox: Sequence[float], category: str, **kwargs) -> GraspPose:
    """:func:`grasp_from_depth` on an :class:`executive.messages.Observation`."""
    return grasp_from_depth(observation.depth, observation.intrinsics, observation.camera_pose, bbox, category, **kwargs)


def grasp_from_depth(depth_mm: np.ndarray, intrinsics: np.ndarray, camera_pose: np.ndarray, bbox: Sequence[float],
                     category: str, *, table_height: float = 0.0, robot_base_xy: Sequence[float] = (-0.62, 0.0),
                     max_opening: float = MAX_OPENING, carry_stack: bool = True) -> GraspPose:
    """The grasp for the object in ``bbox`` of a depth image (uint16 millimetres, 0 = no reading).

    ``robot_base_xy`` says where the robot stands: side grasps come from its
    direction and rim grasps take the rim point nearest to it.  ``carry_stack`` (rim grasps):
    the fingertips go to the bottom rim of a stack, as when the action carries the plates on
    this one; False, with the plate's floor higher than a lone plate's (it lies on another
    plate), pinches only the top plate's rim: the action carries nothing, and a pinch of both
    rims lifts the plate under it too.
    """
    if category not in APPROACH_BY_CATEGORY:
        raise GraspPoseError(f"no grasp strategy for category {category!r}")
    # fruit and bread fill the middle of their box; cutlery runs corner to corner
    round_object = APPROACH_BY_CATEGORY[category] == "top_down" and category not in CUTLERY
    points = backproject_box(np.asarray(depth_mm), np.asarray(intrinsics, dtype=np.float64), camera_pose, bbox,
                             ellipse=round_object)
    measure = measure_object(points, table_height)
    approach = APPROACH_BY_CATEGORY[category]
    base = np.asarray(robot_base_xy, dtype=np.float64)
    radial = measure.centre[:2] - base
    radial = radial / max(np.linalg.norm(radial), 1e-9)
    low_tcp = table_height + TABLE_CLEARANCE + FINGERTIP_BELOW_TCP
    height = measure.top - table_height
    if approach == "side":
        grasp = _side_grasp(measure, radial, table_height, max_opening)
        clear = _side_path_clear(depth_mm, intrinsics, camera_pose, grasp, radial, table_height)
        return grasp if clear else dataclasses.replace(grasp, path_clear=False)
    if approach == "rim":
        radius = max(measure.length, measure.width) / 2
        to_robot = -radial
        point = measure.centre[:2] + to_robot * max(radius - RIM_INSET, 0.0)
        # the top plate of a stack: its floor lies well above a lone plate's (a plate's floor is 6 mm)
        central = measure.points[np.linalg.norm(measure.points[:, :2] - measure.centre[:2], axis=1) < 0.35 * radius]
        on_plate = len(central) >= 10 and float(np.percentile(central[:, 2], 30)) > table_height + STACKED_FLOOR
        top_only = on_plate and not carry_stack
        if top_only:
            # the top plate of a stack can be smaller than the one under it: its own rim is the
            # ring of points just under the top, and the pinch goes in from that ring's near edge
            layer = measure.points[measure.points[:, 2] > measure.top - RIM_TOP_LAYER]
            if len(layer) >= 10:
                edge = float(np.percentile((layer[:, :2] - measure.centre[:2]) @ to_robot, 99))
                point = measure.centre[:2] + to_robot * max(edge - RIM_INSET, 0.0)
        # Otherwise the fingertips go to the bottom plate's rim: a lone plate's rim is held best
        # low, and when the planner grasps a stack's lowest plate it means to carry the stack
        # (GraspAction.carries); taking only the top plate's rim made those grasps close on nothing.
        z = max(low_tcp, measure.top - RIM_TOP_FINGERTIPS + FINGERTIP_BELOW_TCP) if top_only else low_tcp
        position = np.array([point[0], point[1], z])
        rotation = _frame(np.array([0.0, 0.0, -1.0]), np.array([radial[0], radial[1], 0.0]))
        opening = min(max_opening, RIM_OPENING)
        return _finish(position, rotation, opening, approach, object_width=0.02, fits=True, measure=measure)
    if category in CUTLERY:
        # cutlery often lies on a bowl or a plate, whose points share the box: keep
        # only its own thin layer, and let the fingertips reach just under its top
        layer = measure.points[measure.points[:, 2] > measure.top - CUTLERY_LAYER]
        if len(layer) >= 10:
            top_layer = measure_object(layer, table_height)
            # a utensil is long and thin; a top layer that is not (the rim of a cup it leans on) is not it
            if top_layer.length > 2.5 * max(top_layer.width, 1e-3):
                measure = top_layer
        z = max(low_tcp, measure.top - CUTLERY_FINGERTIP_DEPTH + FINGERTIP_BELOW_TCP)
    else:
        z = max(low_tcp, measure.top - min(height / 2, FINGERTIP_BELOW_TCP))
        # the camera sees a fruit's near side only, so the visible points' extents lie towards the
        # camera; the top of a round object is straight above its middle
        cap = measure.points[measure.points[:, 2] > measure.top - TOP_CAP]
        if len(cap) >= 10:
            centre_xy = np.median(cap[:, :2], axis=0)
            measure = ObjectMeasure(points=measure.points, centre=np.array([centre_xy[0], centre_xy[1], measure.centre[2]]),
                                    top=measure.top, major_axis=measure.major_axis, length=measure.length,
                                    width=measure.width)
    # top-down: close across the principal axis; for round fruit that is the narrower way
    minor = np.array([-measure.major_axis[1], measure.major_axis[0]])
    width = measure.width
    position = np.array([measure.centre[0], measure.centre[1], z])
    closing = np.array([minor[0], minor[1], 0.0])
    opening = min(max_opening, width + 2 * JAW_MARGIN)
    if round_object:
        around = _surroundings(depth_mm, intrinsics, camera_pose, bbox, measure)
        # a fruit that is round from above holds the same whichever way the jaws close: they close
        # where the fingers come down on the least (in a bowl, along the wall the fruit leans on
        # rather than across it); within a few millimetres the principal axis's way stays
        turns = JAW_TURNS_DEG if category in ROUND_FROM_ABOVE else (0.0,)
        best = None
        for turn in turns:
            jaw = yaw_matrix(math.radians(turn)) @ closing
            obstacle = _finger_obstacle(around, measure, position, jaw, opening)
            if best is None or obstacle < best[0] - JAW_TURN_TIE:
                best = (obstacle, jaw)
        obstacle, closing = best
        min_depth = SURROUNDINGS_MAX_FINGERTIPS.get(category, SURROUNDINGS_MAX_FINGERTIPS_DEFAULT)
        position[2] = _above_surroundings(float(position[2]), obstacle, measure, min_depth)
    rotation = _frame(np.array([0.0, 0.0, -1.0]), closing)
    if float(np.dot(rotation[:2, 0], radial)) < 0:  # same grasp turned 180 deg: keeps the wrist near its rest turn
        rotation = _frame(np.array([0.0, 0.0, -1.0]), -closing)
    return _finish(position, rotation, opening, approach, width, width + 0.01 <= max_opening, measure)


def _surroundings(depth_mm, intrinsics, camera_pose, bbox, measure: ObjectMeasure) -> np.ndarray:
    """World points of the depth image around the box, up to the tallest tableware above the object."""
    x1, y1, x2, y2 = (float(v) for v in bbox)
    grow = 0.6 * max(x2 - x1, y2 - y1)
    around = backproject_box(np.asarray(depth_mm), np.asarray(intrinsics, dtype=np.float64), camera_pose,
                             (x1 - grow, y1 - grow, x2 + grow, y2 + grow))
    return around[around[:, 2] < measure.centre[2] + MAX_OBJECT_HEIGHT]


def _finger_obstacle(around: np.ndarray, measure: ObjectMeasure, position, closing, opening: float) -> float:
    """The height of what the fingers of a top-down grasp come down on beside the object (-inf: nothing).

    The fingers come down outside the object, on both sides along the closing direction, as far
    out as the opening and their own width reach.
    """
    rel = around[:, :2] - np.asarray(position[:2])
    jaw = np.asarray(closing[:2], dtype=float)
    jaw = jaw / max(np.linalg.norm(jaw), 1e-9)
    across = np.abs(rel @ jaw)
    along = np.abs(rel @ np.array([-jaw[1], jaw[0]]))
    zone = (across > measure.width / 2 + 0.004) & (across < opening / 2 + FINGER_WIDTH) & (along < FINGER_HALF_DEPTH)
    if zone.sum() < 5:
        return -math.inf
    return float(np.percentile(around[zone, 2], 95))


def _above_surroundings(z: float, obstacle: float, measure: ObjectMeasure,
                        min_depth: float = SURROUNDINGS_MAX_FINGERTIPS_DEFAULT) -> float:
    """The TCP height ``z`` of a top-down grasp raised so its fingers clear ``obstacle``.

    Where the object lies in something (an apple in a bowl), the container's wall stands beside
    it: pads that go down past it pinch the wall too and carry the container off.  Then the
    fingertips stop just above the wall and the pads hold the object above its widest part, but
    never higher than ``min_depth`` under its top (:data:`SURROUNDINGS_MAX_FINGERTIPS`).
    """
    fingertips = z - FINGERTIP_BELOW_TCP
    if obstacle + SURROUNDINGS_CLEARANCE <= fingertips:
        return z
    fingertips = min(obstacle + SURROUNDINGS_CLEARANCE, measure.top - min_depth)
    return max(z, fingertips + FINGERTIP_BELOW_TCP)


def _side_path_clear(depth_mm, intrinsics, camera_pose, grasp: GraspPose, radial: np.ndarray,
                     table_height: float) -> bool:
    """Whether the fingers of a side grasp sweep free space from the pre-grasp to the grasp.

    The fingers travel along the approach beside the object, at the jaws' opening on either
    side of the TCP and at the TCP's height.  A surface in that corridor higher than the fingers'
    lower edge, outside the object's own width, is something else (the wall of the bowl a
    nested bowl sits in): the horizontal approach would push it or take it along.
    """
    points = backproject_box(np.asarray(depth_mm), np.asarray(intrinsics, dtype=np.float64), camera_pose,
                             (0, 0, depth_mm.shape[1], depth_mm.shape[0]))
    points = points[points[:, 2] < table_height + MAX_OBJECT_HEIGHT]
    rel = points[:, :2] - grasp.position[:2]
    tangent = np.array([-radial[1], radial[0]])
    along = rel @ radial
    across = np.abs(rel @ tangent)
    corridor = ((along > -PREGRASP_DISTANCE - FINGERTIP_BELOW_TCP) & (along < FINGERTIP_BELOW_TCP)
                & (across > max(grasp.opening / 2, grasp.object_width / 2 + 0.004))
                & (across < grasp.opening / 2 + FINGER_WIDTH))
    # within the fingers' height, with room above: the object's own wider rim stays higher
    z = points[corridor, 2]
    lower_edge = grasp.position[2] - SIDE_FINGER_HALF_HEIGHT
    upper_edge = grasp.position[2] + 2 * SIDE_FINGER_HALF_HEIGHT
    return int(np.sum((z > lower_edge) & (z < upper_edge))) < SIDE_PATH_MIN_POINTS


def body_top(pts: np.ndarray, tangent: np.ndarray, top: float) -> float:
    """The height of a body's top under whatever stands up out of it (the handle of a spoon in a mug).

    Thin slices from the top down: the first as wide as ``SIDE_BODY_BAND_SHARE`` of the widest
    slice is the body's rim; a narrower slice above it is the thing standing in it.
    """
    slices = []
    for z0 in np.arange(top, top - 0.2, -0.003):
        band = pts[np.abs(pts[:, 2] - z0) < 0.0015]
        if len(band) >= 5:
            across = band[:, :2] @ tangent
            lo, hi = np.percentile(across, [2, 98])
            slices.append((float(z0), float(hi - lo)))
    if not slices:
        return top
    widest = max(w for _, w in slices)
    return next(z for z, w in slices if w >= SIDE_BODY_BAND_SHARE * widest)


def _side_grasp(measure: ObjectMeasure, radial: np.ndarray, table_height: float, max_opening: float) -> GraspPose:
    pts = measure.points
    tangent = np.array([-radial[1], radial[0]])
    lowest = table_height + SIDE_BODY_CLEARANCE
    highest = body_top(pts, tangent, measure.top) - 0.012
    bands = []
    if highest > lowest:
        for z0 in np.arange(lowest, highest + 1e-9, 0.01):
            band = pts[np.abs(pts[:, 2] - z0) < 0.008]
            if len(band) >= 5:
                across = band[:, :2] @ tangent
                lo, hi = np.percentile(across, [2, 98])
                bands.append((z0, float(hi - lo)))
    if not bands:
        # too flat to take from the side above the housing's clearance: as low as it allows
        z, width = max(lowest, measure.top - 0.01), measure.width
    else:
        fitting = [b for b in bands if b[1] + 0.01 <= max_opening]
        # the highest band that fits holds the object above its centre of mass; else the narrowest
        z, width = max(fitting) if fitting else min(bands, key=lambda b: b[1])
    position = np.array([measure.centre[0], measure.centre[1], z])
    rotation = _frame(np.array([radial[0], radial[1], 0.0]), np.array([tangent[0], tangent[1], 0.0]))
    opening = min(max_opening, width + 2 * JAW_MARGIN)
    return _finish(position, rotation, opening, "side", width, width + 0.01 <= max_opening, measure)


def _finish(position, rotation, opening, approach, object_width, fits, measure) -> GraspPose:
    approach_dir = rotation[:, 2]
    pregrasp = position - approach_dir * PREGRASP_DISTANCE
    lift = position + np.array([0.0, 0.0, LIFT_HEIGHT])
    return GraspPose(position=position, quaternion=matrix_to_quat(rotation), opening=float(opening),
                     pregrasp_position=pregrasp, lift_position=lift, approach=approach,
                     object_width=float(object_width), fits=bool(fits), measure=measure)
