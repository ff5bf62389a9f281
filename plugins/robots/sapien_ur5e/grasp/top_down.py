"""Top-down grasps: straight down, the jaws closing across the object's short axis.

* :func:`top_down_centre` (fruit, bread, cutlery, measured): fruit and bread at the centre of
  their cap (the camera sees a fruit's near side only), the pads down to half the object's height
  (less for a lemon or a roll of bread lying on its side) unless what the object lies in stands
  beside it, and then the jaws turned to where the fingers come down on the least; cutlery on
  its own top layer (it often lies on a bowl or plate), the fingertips just under its top;
* :func:`top_down_grip` (fruit, bread, cutlery): fruit and bread at the middle of what is
  visible, at half their height; cutlery at the best grip along a raised utensil
  (:func:`.utensil.utensil_grip`), else at its volume's centroid with the fingertips at the
  support -- a fork is only 4 mm thick.

A fruit round from above that the image shows only part of (:func:`.points.cut_off`) is taken
with the jaws wide open by both: its width is unknown.
"""

from __future__ import annotations

import math

import numpy as np

from ..rotations import yaw_matrix
from ..world.tableware import CUTLERY, MAX_OBJECT_HEIGHT
from .candidate import MAX_STROKE, PAD_HALF_LENGTH, GraspCandidate, GraspError, GraspView, frame
from .points import ObjectMeasure, backproject_box, cut_off, measure_object, measured_candidates, measured_object, supported_object
from .utensil import CUTLERY_FINGERTIP_CLEARANCE, utensil_grip

__all__ = ["top_down_centre", "top_down_grip"]

JAW_MARGIN = 0.015  # opened this much wider than the object on each side
TABLE_CLEARANCE = 0.006  # fingertips stay this far above the table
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
# bodies lying on their side close on nothing when the pads go as deep as for an upright fruit:
# the fingertips meet the body low on its flank and, closing, squeeze it out sideways; pads this
# much higher hold it (measured per category, isolated instances)
LYING_BODY_RAISE = {"lemon": 0.020, "bread": 0.028}
# bodies pressed with a bounded squeeze (the jaws aim ``arm.SIDE_SQUEEZE_DEPTH`` inside the width
# the depth points show across the jaws at the grasp, not past closed at the force limit): at the
# limit the pads sink into a banana in the solver, it turns in the grip and slips out in the lift
BOUNDED_SQUEEZE = ("banana", "lemon")
LOCAL_SLAB = 0.01  # m either side of the grasp along the pads: the points that give the local width
LOCAL_LOW_SHARE = 0.25  # and above this share of its height: the outline's mixed depth pixels lie lower
ROUND_FROM_ABOVE = ("apple", "orange", "pear")  # any jaw direction holds these alike
JAW_TURNS_DEG = (0.0, 30.0, 60.0, 90.0, 120.0, 150.0)  # the jaw directions tried for them
JAW_TURN_TIE = 0.003  # m: a turn must find the fingers' path this much lower to be taken
CUTLERY_LAYER = 0.02  # points this far below the top still belong to a lying utensil
CUTLERY_FINGERTIP_DEPTH = 0.008  # fingertips this far below a utensil's top
CUTLERY_OPENING = 0.06


def top_down_centre(view: GraspView) -> list[GraspCandidate]:
    """The measured top-down grasp; GraspError for an object wider than the jaws open."""
    category = view.category
    # fruit and bread fill the middle of their box; cutlery runs corner to corner
    round_object = category not in CUTLERY
    measure, radial = measured_object(view, ellipse=round_object)
    table_height = view.table_z
    low_tcp = table_height + TABLE_CLEARANCE + PAD_HALF_LENGTH
    height = measure.top - table_height
    if category in CUTLERY:
        # cutlery often lies on a bowl or a plate, whose points share the box: keep
        # only its own thin layer, and let the fingertips reach just under its top
        layer = measure.points[measure.points[:, 2] > measure.top - CUTLERY_LAYER]
        if len(layer) >= 10:
            top_layer = measure_object(layer, table_height)
            # a utensil is long and thin; a top layer that is not (the rim of a cup it leans on) is not it
            if top_layer.length > 2.5 * max(top_layer.width, 1e-3):
                measure = top_layer
        z = max(low_tcp, measure.top - CUTLERY_FINGERTIP_DEPTH + PAD_HALF_LENGTH)
    else:
        z = max(low_tcp, measure.top - min(height / 2, PAD_HALF_LENGTH)) + LYING_BODY_RAISE.get(category, 0.0)
        # the camera sees a fruit's near side only, so the visible points' extents lie towards the
        # camera; the top of a round object is straight above its middle
        cap = measure.points[measure.points[:, 2] > measure.top - TOP_CAP]
        if len(cap) >= 10:
            centre_xy = np.median(cap[:, :2], axis=0)
            measure = ObjectMeasure(points=measure.points, centre=np.array([centre_xy[0], centre_xy[1], measure.centre[2]]),
                                    top=measure.top, major_axis=measure.major_axis, length=measure.length,
                                    width=measure.width)
    # close across the principal axis; for round fruit that is the narrower way
    minor = np.array([-measure.major_axis[1], measure.major_axis[0]])
    width = measure.width
    position = np.array([measure.centre[0], measure.centre[1], z])
    closing = np.array([minor[0], minor[1], 0.0])
    opening = min(MAX_STROKE, width + 2 * JAW_MARGIN)
    if category in ROUND_FROM_ABOVE and cut_off(view):
        # the image shows part of the fruit: its width is unknown, and jaws opened to the part
        # come down on it, push it and wedge it against a finger's outside (a longer body, whose
        # axis the part does not tell either, keeps the part's width: jaws wide open come down on
        # its neighbours)
        opening = MAX_STROKE
    if round_object:
        around = _surroundings(view, measure)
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
    rotation = frame(np.array([0.0, 0.0, -1.0]), closing)
    if float(np.dot(rotation[:2, 0], radial)) < 0:  # same grasp turned 180 deg: keeps the wrist near its rest turn
        rotation = frame(np.array([0.0, 0.0, -1.0]), -closing)
    if not width + 0.01 <= MAX_STROKE:
        raise GraspError(f"the object is {1000 * float(width):.0f} mm wide, more than the jaws open")
    squeeze = (_local_width(measure, max(table_height + LOCAL_LOW_SHARE * height, position[2] - PAD_HALF_LENGTH),
                            position, closing) if category in BOUNDED_SQUEEZE else None)
    return measured_candidates(position, rotation, opening, "top_down", measure,
                               object_width=None if category in CUTLERY else float(width), squeeze_width=squeeze)


def _local_width(measure: ObjectMeasure, low_z: float, position, closing) -> float | None:
    """The body's extent along ``closing`` in a slab across the grasp, over ``low_z`` (None: too few points).

    ``low_z``: the fingertips, whose pads meet the widest part above them, but no lower than the
    body's lowest quarter, where the depth image's mixed pixels at its outline fall, between the
    body and the table far beside it.
    """
    jaw = np.asarray(closing[:2], dtype=float)
    jaw = jaw / max(float(np.linalg.norm(jaw)), 1e-9)
    points = measure.points[measure.points[:, 2] > low_z]
    rel = points[:, :2] - np.asarray(position[:2])
    slab = rel[np.abs(rel @ np.array([-jaw[1], jaw[0]])) < LOCAL_SLAB]
    if len(slab) < 10:
        return None
    lo, hi = np.percentile(slab @ jaw, [2, 98])
    return float(hi - lo)


def _surroundings(view: GraspView, measure: ObjectMeasure) -> np.ndarray:
    """World points of the depth image around the box, up to the tallest tableware above the object."""
    x1, y1, x2, y2 = (float(v) for v in view.bbox)
    grow = 0.6 * max(x2 - x1, y2 - y1)
    around = backproject_box(np.asarray(view.depth), np.asarray(view.intrinsics, dtype=np.float64), view.camera_pose,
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
    fingertips = z - PAD_HALF_LENGTH
    if obstacle + SURROUNDINGS_CLEARANCE <= fingertips:
        return z
    fingertips = min(obstacle + SURROUNDINGS_CLEARANCE, measure.top - min_depth)
    return max(z, fingertips + PAD_HALF_LENGTH)


def top_down_grip(view: GraspView) -> list[GraspCandidate]:
    """Jaws across the short axis of what is visible from above."""
    obj = supported_object(view)
    xy, support_z, top_z = obj.xy, obj.support_z, obj.top_z
    category = view.category
    down = np.array([0.0, 0.0, -1.0])
    centre_xy = obj.centre_xy
    centred = xy - centre_xy
    cov = centred.T @ centred / max(len(centred) - 1, 1)
    eigvals, eigvecs = np.linalg.eigh(cov)
    long_axis = np.append(eigvecs[:, 1], 0.0)
    short = np.array([-long_axis[1], long_axis[0], 0.0])
    width = float(np.percentile(centred @ short[:2], 97) - np.percentile(centred @ short[:2], 3))
    height = top_z - support_z
    # the box centre of the visible points, not their median: the near side of a round fruit
    # shows more points than the far side
    extent = np.array([np.percentile(centred @ long_axis[:2], q) for q in (2, 98)])
    side = np.array([np.percentile(centred @ short[:2], q) for q in (2, 98)])
    centre_xy = centre_xy + long_axis[:2] * extent.mean() + short[:2] * side.mean()
    if category in CUTLERY:
        grip = utensil_grip(view.bbox, view.depth, view.intrinsics, view.camera_pose, support_z)
        if grip is not None:
            grip_xy, long_axis, fingertip_z = grip
            short = np.array([-long_axis[1], long_axis[0], 0.0])
            position = np.array([grip_xy[0], grip_xy[1], fingertip_z + PAD_HALF_LENGTH])
            return [GraspCandidate(position, frame(down, sign * short), down, CUTLERY_OPENING, "top_down", support_z, top_z)
                    for sign in (1.0, -1.0)]
        # a utensil pivots out of a grip far from its centre of mass: take it at the visible
        # volume's centroid along the long axis (each point weighted by its height above the
        # support), which lies towards the heavier handle of a knife or the bowl of a spoon
        above = obj.above
        lift = np.clip(above[:, 2] - support_z, 0.0, None)
        if lift.sum() > 0:
            along = (above[:, :2] - centre_xy) @ long_axis[:2]
            centre_xy = centre_xy + long_axis[:2] * float(np.sum(lift * along) / lift.sum())
        # the pads' lower ends at the support
        z = support_z + PAD_HALF_LENGTH + CUTLERY_FINGERTIP_CLEARANCE
        opening = CUTLERY_OPENING
    else:
        z = max(support_z + PAD_HALF_LENGTH + 0.003, top_z - 0.5 * height)
        opening = MAX_STROKE if category in ROUND_FROM_ABOVE and cut_off(view) else min(MAX_STROKE, width + 0.04)
    position = np.array([centre_xy[0], centre_xy[1], z])
    return [GraspCandidate(position, frame(down, sign * short), down, opening, "top_down", support_z, top_z,
                           object_width=None if category in CUTLERY else width)
            for sign in (1.0, -1.0)]
