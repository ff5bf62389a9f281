"""Rim grasps: straight down onto the rim nearest the robot, one pad inside the wall, one outside.

* :func:`plate_rim` (plates, saucers, measured): the fingertips low at the rim, where a lone
  plate's rim is held best and a stack's bottom plate is held under the others (the action
  carries them); an action that carries nothing off a stack pinches only the top plate's rim;
* :func:`rim_pinch` (bowls, mugs, cups and glasses; plates and saucers too): a pinch of the
  wall just under a vessel's rim (its near rim from the visible arc when the image cuts the
  vessel off), or of a plate's low rim with the pads off the table and the plate's floor.
"""

from __future__ import annotations

import numpy as np

from .candidate import MAX_STROKE, PAD_HALF_LENGTH, GraspCandidate, GraspView, frame
from .points import MIN_POINTS, body_top, cut_off, measured_candidates, measured_object, supported_object

__all__ = ["plate_rim", "rim_pinch", "rim_circle"]

TABLE_CLEARANCE = 0.006  # fingertips stay this far above the table
RIM_INSET = 0.012  # the pads straddle the rim this far in from the plate's edge
# how wide the jaws open for the rim grasp: a plate's wall is 35-65 mm wide (its foot 55-70 % of
# its radius), and the inner pad must come down inside the foot, where pressing on the floor
# cannot tip the plate (on the wall outside the foot it tips it, and the jaws close on nothing);
# a saucer's foot is small and what it carries stands on it, so its inner pad stays near the rim
RIM_OPENING = {"plate": 0.09}
RIM_OPENING_DEFAULT = 0.06
# a top-rim pinch (nothing to carry): fingertips this far under the measured top, less than the
# 6 mm a nested plate sits above the one under it plus its rim, so only the top plate is held
RIM_TOP_FINGERTIPS = 0.005
STACKED_FLOOR = 0.011  # a plate floor this high above the table lies on another plate
RIM_TOP_LAYER = 0.004  # points this far under the top belong to the top plate's rim
# the top-rim pinch holds the top plate's sloped wall near its edge: a squeeze at the gripper's
# default force pushes the wall down and out between the pads during the lift
TOP_RIM_GRIP_FORCE = 35.0
# a round rim's ring is the points this far under its top, and its radius lies in this range
# (a cup's to a large bowl's)
RIM_RING_DEPTH = 0.006
RIM_RADIUS_RANGE = (0.025, 0.11)


def plate_rim(view: GraspView) -> list[GraspCandidate]:
    """The measured rim grasp of a plate or saucer, at the rim point nearest the robot."""
    measure, radial = measured_object(view)
    table_height = view.table_z
    low_tcp = table_height + TABLE_CLEARANCE + PAD_HALF_LENGTH
    radius = max(measure.length, measure.width) / 2
    to_robot = -radial
    point = measure.centre[:2] + to_robot * max(radius - RIM_INSET, 0.0)
    # the top plate of a stack: its floor lies well above a lone plate's (a plate's floor is 6 mm)
    central = measure.points[np.linalg.norm(measure.points[:, :2] - measure.centre[:2], axis=1) < 0.35 * radius]
    on_plate = len(central) >= 10 and float(np.percentile(central[:, 2], 30)) > table_height + STACKED_FLOOR
    top_only = on_plate and not view.carries
    if top_only:
        # the top plate of a stack can be smaller than the one under it: its own rim is the
        # ring of points just under the top, and the pinch goes in from that ring's near edge
        layer = measure.points[measure.points[:, 2] > measure.top - RIM_TOP_LAYER]
        if len(layer) >= 10:
            edge = float(np.percentile((layer[:, :2] - measure.centre[:2]) @ to_robot, 99))
            point = measure.centre[:2] + to_robot * max(edge - RIM_INSET, 0.0)
    # otherwise the fingertips go to the bottom plate's rim: a lone plate's rim is held best low,
    # and a grasp of a stack's lowest plate means to carry the stack (GraspAction.carries)
    z = max(low_tcp, measure.top - RIM_TOP_FINGERTIPS + PAD_HALF_LENGTH) if top_only else low_tcp
    position = np.array([point[0], point[1], z])
    rotation = frame(np.array([0.0, 0.0, -1.0]), np.array([radial[0], radial[1], 0.0]))
    # a plate on another keeps the narrow opening: the wide one lands its inner pad on the plate
    # above the rim it pinches
    opening = RIM_OPENING_DEFAULT if on_plate else RIM_OPENING.get(view.category, RIM_OPENING_DEFAULT)
    return measured_candidates(position, rotation, min(MAX_STROKE, opening), "rim", measure,
                               grip_force=TOP_RIM_GRIP_FORCE if top_only else None)


def rim_pinch(view: GraspView) -> list[GraspCandidate]:
    """Pinch the wall nearest the robot, the jaws along the radius."""
    obj = supported_object(view)
    xy, centre_xy, to_object, top_z = obj.xy, obj.centre_xy, obj.to_object, obj.top_z
    down = np.array([0.0, 0.0, -1.0])
    vessel = view.category not in ("plate", "saucer")  # a bowl, mug or cup: a high, round rim
    if vessel:
        # the rim's own height, under a spoon's handle standing up out of the mug
        top_z = body_top(obj.above, np.array([-to_object[1], to_object[0]]), top_z)
    along = (xy - centre_xy) @ to_object[:2]
    across = (xy - centre_xy) @ np.array([-to_object[1], to_object[0]])
    near_edge = float(np.percentile(along, 1))
    lateral = float(np.percentile(across, 98) + np.percentile(across, 2)) / 2
    # the rim is the outermost part of a bowl or plate, so the nearest visible point is the
    # outer rim edge on the line to the robot; aim a few millimetres inside it, at the wall
    rim_xy = centre_xy + np.array([-to_object[1], to_object[0]]) * lateral + to_object[:2] * (near_edge + 0.004)
    if cut_off(view) and vessel:
        # the image cuts the object off (a bowl close to the robot shows no near rim): the
        # nearest visible point is inside it; the circle through the rim's visible arc says
        # where the near rim is
        circle = rim_circle(obj.above, top_z)
        if circle is not None:
            rim_centre, rim_radius = circle
            rim_xy = rim_centre - to_object[:2] * rim_radius
    if vessel:
        z = top_z - 0.02
    else:
        # low rim: keep the outer pad off the table and the inner one off the plate's floor
        z = max(top_z + 0.01, obj.support_z + PAD_HALF_LENGTH + 0.008)
    position = np.array([rim_xy[0], rim_xy[1], z])
    return [GraspCandidate(position, frame(down, sign * to_object), down, 0.05, "rim", obj.support_z, top_z)
            for sign in (1.0, -1.0)]


def rim_circle(points: np.ndarray, top_z: float):
    """(centre xy, radius) of the circle through a round rim's points (those near ``top_z``), or None."""
    ring = points[points[:, 2] > top_z - RIM_RING_DEPTH]
    if len(ring) < MIN_POINTS:
        return None
    # algebraic least squares: x^2 + y^2 + D x + E y + F = 0 holds on a circle, and on an arc
    x, y = ring[:, 0], ring[:, 1]
    a = np.stack([x, y, np.ones_like(x)], axis=1)
    (d, e, f), *_ = np.linalg.lstsq(a, -(x * x + y * y), rcond=None)
    centre = np.array([-d / 2, -e / 2])
    radius_sq = float(centre @ centre - f)
    if radius_sq <= 0:
        return None
    radius = float(np.sqrt(radius_sq))
    return (centre, radius) if RIM_RADIUS_RANGE[0] <= radius <= RIM_RADIUS_RANGE[1] else None
