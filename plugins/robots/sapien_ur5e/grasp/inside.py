"""The inside grasp of a bowl: the closed fingers go down into it and spread against its wall.

A bowl nested in another leaves no room between the two walls for a pad (the gap is 2-18 mm,
a finger with its pads 19 mm thick), so a rim pinch takes the outer bowl along, and a side grasp
runs into it.  From inside, the fingers' backs press outwards on the bowl's own wall only.  The
wall flares outwards, so the press pushes the bowl down and holds only with friction to spare
over the wall's slope (20-25 degrees near a bowl's rim): the fingers' backs carry a rubber strip
(`assets/ur5e/make_urdf.py`; plastic backs let the bowl slide off in the lift).

:func:`inside_spread` is for an empty bowl within another's wall (depth points around its rim
rise above its fingertips; a bowl standing free keeps its side and rim grasps, measured in
isolation), and needs the bowl empty: a grasp that is to carry something
(``GraspView.carries``) gets none, and where the depth shows something in the bowl in the
fingers' way down or across it raises :class:`GraspError`.  The depth alone cannot tell a nest's
outer bowl from its inner one (the inner bowl's rim is the ring the outer box shows), so what
the planner believes rests on the bowl decides.
"""

from __future__ import annotations

import numpy as np

from .candidate import PAD_HALF_LENGTH, GraspCandidate, GraspError, GraspView, frame
from .points import backproject_box, measure_object
from .rim import rim_circle

__all__ = ["inside_spread", "FINGER_BACK", "INSIDE_DEPTH"]

# the fingertips go this far under the rim: the backs press on the wall's top 25 mm, the part
# of an inner bowl that rises out of the outer one or lies nearest to it
INSIDE_DEPTH = 0.025
FINGER_BACK = 0.019  # from a pad's gripping face to the rubber strip on its finger's back
FINGER_HALF_WIDTH = 0.011
# the fingers' way down and out: nothing in the bowl higher than this under the fingertips,
# within this share of the rim's radius (beyond it the wall itself rises)
INSIDE_CLEARANCE = 0.006
INSIDE_FREE_SHARE = 0.55
INSIDE_BLOCKING_POINTS = 10
# the bowl's inner radius at the rim's top: rim radius less the wall (a bowl's wall is 6 mm)
WALL = 0.006
# a wall around the bowl: depth points in the ring this far outside its rim circle (beyond its
# own wall), higher than its fingertips (an outer bowl's rim top lies 5-30 mm outside the inner's
# rim circle, and never lower than the inner bowl's fingertips)
SURROUND_FROM = WALL + 0.001
SURROUND_REACH = 0.035
# ... all around it: in this many of 8 sectors about its centre (a knife leaning on a lone
# bowl's rim rises on one side only), each with this many points
SURROUND_SECTORS = 6
SURROUND_SECTOR_POINTS = 3


def inside_spread(view: GraspView) -> list[GraspCandidate]:
    """The closed fingers at the rim's centre, their tips :data:`INSIDE_DEPTH` under the rim."""
    if view.category != "bowl" or view.carries:
        return []
    depth = np.asarray(view.depth)
    intrinsics = np.asarray(view.intrinsics, dtype=np.float64)
    # the ellipse in the box: its corners show the rim of the bowl a nested one sits in
    points = backproject_box(depth, intrinsics, view.camera_pose, view.bbox, ellipse=True)
    measure = measure_object(points, view.table_z)
    top = measure.top
    circle = rim_circle(measure.points, top)
    if circle is None:
        raise GraspError("no round rim in the box for an inside grasp")
    centre, radius = circle
    tip_z = top - INSIDE_DEPTH
    robot = np.asarray(view.robot_xy, dtype=np.float64)
    radial = centre - robot
    radial = radial / max(float(np.linalg.norm(radial)), 1e-9)
    tangent = np.array([-radial[1], radial[0]])
    # what the fingers sweep: a band along the jaw axis (the radial) under the fingertips
    rel = measure.points[:, :2] - centre
    along, across = rel @ radial, rel @ tangent
    sweep = (np.abs(across) < FINGER_HALF_WIDTH + 0.01) & (np.abs(along) < INSIDE_FREE_SHARE * radius)
    blocking = int(np.sum(measure.points[sweep, 2] > tip_z - INSIDE_CLEARANCE))
    if blocking >= INSIDE_BLOCKING_POINTS:
        raise GraspError(f"something in the bowl stands in the fingers' way ({blocking} depth points "
                         "above the fingertips)")
    if radius - WALL < FINGER_BACK + 0.01:
        raise GraspError(f"the bowl's opening ({1000 * radius:.0f} mm radius) is too small for the closed fingers")
    if _sectors_walled(view, centre, radius, tip_z) < SURROUND_SECTORS:
        return []  # a bowl standing free
    position = np.array([centre[0], centre[1], tip_z + PAD_HALF_LENGTH])
    down = np.array([0.0, 0.0, -1.0])
    inner_width = 2 * (radius - WALL)
    return [GraspCandidate(position, frame(down, sign * np.array([radial[0], radial[1], 0.0])), down, 0.0, "inside",
                           view.table_z, top, object_width=inner_width)
            for sign in (1.0, -1.0)]


def _sectors_walled(view: GraspView, centre: np.ndarray, radius: float, above_z: float) -> int:
    """Of 8 sectors about ``centre``, those whose part of the ring just outside the rim (the box
    grown to hold it) has depth points higher than ``above_z``."""
    x1, y1, x2, y2 = view.bbox
    grow_x, grow_y = 0.3 * (x2 - x1), 0.3 * (y2 - y1)
    points = backproject_box(np.asarray(view.depth), np.asarray(view.intrinsics, dtype=np.float64), view.camera_pose,
                             (x1 - grow_x, y1 - grow_y, x2 + grow_x, y2 + grow_y))
    distance = np.linalg.norm(points[:, :2] - centre, axis=1)
    wall = (distance > radius + SURROUND_FROM) & (distance < radius + SURROUND_REACH) & (points[:, 2] > above_z)
    rel = points[wall, :2] - centre
    sectors = ((np.arctan2(rel[:, 1], rel[:, 0]) + np.pi) / (2 * np.pi) * 8).astype(int) % 8
    return int(np.sum(np.bincount(sectors, minlength=8) >= SURROUND_SECTOR_POINTS))
