"""Side grasps: the gripper horizontal, coming from the robot's side, the jaws closing around the body.

* :func:`side_band` (bowls, mugs, cups, glasses, measured): at the highest height band whose
  measured width fits between the jaws -- a bowl wider than the 140 mm stroke is taken low,
  where it narrows towards its foot -- and it reports whether the fingers' way in is clear;
* :func:`side_half_height` (mugs, cups, glasses): at half the body's height around its axis,
  found from its near surface and visible width.
"""

from __future__ import annotations

import numpy as np

from ..world.tableware import MAX_OBJECT_HEIGHT
from .candidate import MAX_STROKE, PAD_HALF_LENGTH, GraspCandidate, GraspError, GraspView, frame
from .points import ObjectMeasure, backproject_box, body_top, measured_candidates, measured_object, supported_object

__all__ = ["side_band", "side_half_height"]

JAW_MARGIN = 0.015  # opened this much wider than the object on each side
SIDE_BODY_CLEARANCE = 0.045  # the gripper housing reaches 35 mm below the TCP, plus room
PATH_LENGTH = 0.12  # the fingers' way in that must be clear, back from the grasp along the approach
SIDE_FINGER_HALF_HEIGHT = 0.015  # the fingers reach this far below the TCP (pad width and room)
SIDE_PATH_MIN_POINTS = 15  # this many depth points in the fingers' corridor block the approach
FINGER_WIDTH = 0.024  # pad and finger, outward from the pad's gripping face


def side_band(view: GraspView) -> list[GraspCandidate]:
    """The measured side grasp; GraspError for an object wider than the jaws open."""
    measure, radial = measured_object(view)
    pts = measure.points
    tangent = np.array([-radial[1], radial[0]])
    lowest = view.table_z + SIDE_BODY_CLEARANCE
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
        fitting = [b for b in bands if b[1] + 0.01 <= MAX_STROKE]
        # the highest band that fits holds the object above its centre of mass; else the narrowest
        z, width = max(fitting) if fitting else min(bands, key=lambda b: b[1])
    if not width + 0.01 <= MAX_STROKE:
        raise GraspError(f"the object is {1000 * float(width):.0f} mm wide, more than the jaws open")
    position = np.array([measure.centre[0], measure.centre[1], z])
    rotation = frame(np.array([radial[0], radial[1], 0.0]), np.array([tangent[0], tangent[1], 0.0]))
    opening = min(MAX_STROKE, width + 2 * JAW_MARGIN)
    clear = _path_clear(view, measure, position, opening, float(width), radial)
    return measured_candidates(position, rotation, opening, "side", measure, object_width=float(width), path_clear=clear,
                               squeeze_width=float(width))


def _path_clear(view: GraspView, measure: ObjectMeasure, position, opening: float, object_width: float,
                radial: np.ndarray) -> bool:
    """Whether the fingers of a side grasp sweep free space from the pre-grasp to the grasp.

    The fingers travel along the approach beside the object, at the jaws' opening on either
    side of the TCP and at the TCP's height.  A surface in that corridor higher than the fingers'
    lower edge, outside the object's own width, is something else (the wall of the bowl a
    nested bowl sits in): the horizontal approach would push it or take it along.
    """
    depth_mm = view.depth
    points = backproject_box(np.asarray(depth_mm), np.asarray(view.intrinsics, dtype=np.float64), view.camera_pose,
                             (0, 0, depth_mm.shape[1], depth_mm.shape[0]))
    points = points[points[:, 2] < view.table_z + MAX_OBJECT_HEIGHT]
    rel = points[:, :2] - position[:2]
    tangent = np.array([-radial[1], radial[0]])
    along = rel @ radial
    across = np.abs(rel @ tangent)
    corridor = ((along > -PATH_LENGTH - PAD_HALF_LENGTH) & (along < PAD_HALF_LENGTH)
                & (across > max(opening / 2, object_width / 2 + 0.004))
                & (across < opening / 2 + FINGER_WIDTH))
    # within the fingers' height, with room above: the object's own wider rim stays higher
    z = points[corridor, 2]
    lower_edge = position[2] - SIDE_FINGER_HALF_HEIGHT
    upper_edge = position[2] + 2 * SIDE_FINGER_HALF_HEIGHT
    return int(np.sum((z > lower_edge) & (z < upper_edge))) < SIDE_PATH_MIN_POINTS


def side_half_height(view: GraspView) -> list[GraspCandidate]:
    """Around the body's axis at half its height: the body's far half is hidden, so its near
    surface plus the visible width give the axis."""
    obj = supported_object(view)
    xy, centre_xy, to_object = obj.xy, obj.centre_xy, obj.to_object
    across = np.array([-to_object[1], to_object[0], 0.0])
    spread = (xy - centre_xy) @ across[:2]
    radius = float(np.clip((np.percentile(spread, 97) - np.percentile(spread, 3)) / 2, 0.02, 0.065))
    near = float(np.percentile((xy - centre_xy) @ to_object[:2], 3))
    axis_xy = centre_xy + to_object[:2] * (near + radius)
    z = max(obj.support_z + 0.045, obj.support_z + 0.5 * (obj.top_z - obj.support_z))
    position = np.array([axis_xy[0], axis_xy[1], z])
    opening = min(MAX_STROKE, 2 * radius + 0.035)
    return [GraspCandidate(position, frame(to_object, sign * across), to_object, opening, "side", obj.support_z, obj.top_z,
                           object_width=2 * radius, squeeze_width=2 * radius)
            for sign in (1.0, -1.0)]
