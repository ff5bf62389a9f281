"""Handle-end grasps: a utensil's raised end pinched across its flat faces, coming in along it.

A utensil leaning in a bowl or a mug, or over a rim, pivots out of a top-down grip: the pads
close on the handle's narrow edges, and the line between them is the very axis about which its
weight turns it.  Closing across the handle's thickness instead (the jaws along the normal of its
flat faces) puts both faces flat on the pads, which resist that turn.  The gripper comes in along
the handle from its higher end, which stands in the air beyond the rim it leans on, so nothing
lies under the lower finger.
"""

from __future__ import annotations

import numpy as np

from ..world.tableware import CUTLERY
from .candidate import PAD_HALF_LENGTH, GraspCandidate, GraspError, GraspView, frame
from .points import pixels_and_points, supported_object
from .utensil import CUTLERY_AIR_GAP, PAD_HALF_WIDTH, utensil_band

__all__ = ["handle_end", "HANDLE_END_INSET"]

# the pads' centre this far in from the end (the pads reach 25 mm either side of it), half the
# handle's 4.5 mm, the jaws' opening, and the length of handle next to the end whose upper
# surface gives its slope
HANDLE_END_INSET = 0.024
HANDLE_HALF_THICKNESS = 0.0025
HANDLE_OPENING = 0.045
HANDLE_FIT_LENGTH = 0.06
HANDLE_APPROACH_ANGLES = (0.0, 45.0, 90.0)  # degrees from straight along the handle, either side
# what shows beside the grip lies at least this far under the TCP, or the end rests on it (the
# rim a utensil lies across: 0-12 mm; beyond a bowl's or a mug's rim: 16-107 mm); depth points
# less than this under the handle's upper surface are the handle itself
HANDLE_FINGER_DROP = 0.015
HANDLE_OWN_DEPTH = 0.003


def handle_end(view: GraspView) -> list[GraspCandidate]:
    """The handle-end pinch of a utensil; empty when its higher end is not in the air (more than
    :data:`.utensil.CUTLERY_AIR_GAP` above the support) or rests on something (a knife across a
    rim: the lower finger would stop on it)."""
    support_z = supported_object(view).support_z
    if view.category not in CUTLERY:
        raise GraspError(f"a handle-end grasp is for cutlery, not a {view.category}")
    bbox, depth_mm, intrinsics, camera_pose = view.bbox, view.depth, view.intrinsics, view.camera_pose
    found = utensil_band(bbox, depth_mm, intrinsics, camera_pose, support_z)
    if found is None:
        return []
    band, centre, axis, normal = found
    along = (band[:, :2] - centre) @ axis
    lo, hi = np.percentile(along, [2, 98])
    # the upper surface along the utensil, in 1 cm bins: which end is higher, and its slope
    edges = np.arange(lo, hi + 0.01, 0.01)
    bins = [(0.5 * (a + b), float(np.percentile(band[(along >= a) & (along < b), 2], 90)))
            for a, b in zip(edges[:-1], edges[1:]) if ((along >= a) & (along < b)).sum() >= 3]
    if len(bins) < 4:
        return []
    ts, tops = np.array([b[0] for b in bins]), np.array([b[1] for b in bins])
    # the higher end is the highest bin (past it the box shows the table again); its own points
    # give where the handle ends
    k = int(np.argmax(tops))
    end_top = float(tops[k])
    if end_top - support_z < CUTLERY_AIR_GAP:
        return []
    sign = 1.0 if ts[k] >= float(np.median(ts)) else -1.0
    high = band[:, 2] > end_top - 0.01
    end_t = float(np.percentile(along[high], 98) if sign > 0 else np.percentile(along[high], 2))
    # the slope of the upper surface over the handle next to the end
    inner = (sign * (end_t - ts) >= 0) & (sign * (end_t - ts) <= HANDLE_FIT_LENGTH)
    if inner.sum() < 3:
        return []
    slope = float(np.polyfit(ts[inner], tops[inner], 1)[0])
    outward = np.array([sign * axis[0], sign * axis[1], slope * sign])
    outward /= np.linalg.norm(outward)
    across = np.array([normal[0], normal[1], 0.0])
    face = np.cross(outward, across)
    face = face if face[2] > 0 else -face  # the upper face's normal
    surface_end = np.array([*(centre + axis * end_t), end_top])
    # the pads' centre on the handle's mid-plane, far enough in that the pads cover its end
    position = surface_end - outward * HANDLE_END_INSET - face * HANDLE_HALF_THICKNESS
    # the lower finger goes under the handle: what shows beside the handle around the grip (a
    # rim the end rests on) must lie lower than the finger reaches, or it blocks the closing
    _, _, around = pixels_and_points(bbox, depth_mm, intrinsics, camera_pose, grow=20.0)
    grip_t = end_t - sign * HANDLE_END_INSET
    rel = around[:, :2] - centre
    t_around = rel @ axis
    surface = end_top + slope * (t_around - end_t)  # the handle's upper surface along its axis
    beside = ((np.abs(t_around - grip_t) < PAD_HALF_LENGTH) & (np.abs(rel @ normal) < PAD_HALF_WIDTH + 0.01)
              & (around[:, 2] < surface - HANDLE_OWN_DEPTH))
    floor = float(np.percentile(around[beside, 2], 95)) if beside.sum() >= 3 else support_z
    if position[2] - max(floor, support_z) < HANDLE_FINGER_DROP:
        return []
    # in along the handle from its end first; where the arm cannot turn that way (an end that
    # points away from the robot), from the side across it: any approach square to the faces
    candidates = []
    for angle in HANDLE_APPROACH_ANGLES:
        for side in ((1.0,) if angle == 0 else (1.0, -1.0)):
            a = np.radians(angle)
            approach = -outward * np.cos(a) + side * across * np.sin(a)
            approach /= np.linalg.norm(approach)
            for jaw_sign in (1.0, -1.0):
                candidates.append(GraspCandidate(position, frame(approach, jaw_sign * face), approach, HANDLE_OPENING,
                                                 "handle_end", support_z, end_top))
    return candidates
