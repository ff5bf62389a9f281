"""Grasp candidates from a detection box and the depth image (no ground truth).

The robot is told *which box* to grasp and *what category* perception thinks it is; everything
else comes from the depth pixels inside that box, back-projected into the world with the
camera's intrinsics and pose:

* the **support level** under the object is a low percentile of the heights in the box (the
  table, or the plate the object lies on), and the object's points are those clearly above it;
* the **top** is a high percentile of the object's heights, the **centre** and the long axis
  come from the object's points in the table plane.

The approach follows the paper: fruit and cutlery top-down with the jaws across the object's
short axis; mugs, cups and glasses from the side with the gripper horizontal, jaws around the
body; bowls, plates and saucers, wider than the 140 mm stroke, by pinching the wall at the rim
nearest the robot.  Plates are hard this way (a 2 cm rim), and that is meant to show in the
calibration rather than be hidden by a privileged grasp.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .world.tableware import CATEGORIES, CUTLERY, MAX_OBJECT_HEIGHT

__all__ = ["GraspCandidate", "GraspError", "object_points", "grasp_candidates", "refine_box", "SIDE_GRASP", "RIM_GRASP"]

SIDE_GRASP = ("mug", "cup", "glass")
RIM_GRASP = ("bowl", "plate", "saucer")
PAD_HALF_LENGTH = 0.025  # the pads reach this far past the TCP along the approach axis
MAX_STROKE = 0.140
MIN_POINTS = 20
# a box this close to the image border is cut off by it; a round rim's ring is the points this
# far under its top, and its radius lies in this range (a cup's to a large bowl's)
EDGE_PX = 2
RIM_RING_DEPTH = 0.006
RIM_RADIUS_RANGE = (0.025, 0.11)
# fingertips half a millimetre into the support under a utensil: pads that stop above the table
# ride up over a 4 mm handle's edge and close on nothing (calibration: 0/20 at +6 mm, ~9/10 here)
CUTLERY_FINGERTIP_CLEARANCE = -0.0005


class GraspError(ValueError):
    """The box and depth image give no usable grasp; the message says why."""


@dataclass(frozen=True)
class GraspCandidate:
    """A TCP pose for the closed grasp, how to get there and how wide to open."""

    position: np.ndarray  # (3,) world, TCP between the pads
    rotation: np.ndarray  # (3, 3) world-from-TCP: z = approach direction, y = jaw closing axis
    approach: np.ndarray  # (3,) unit, the direction the TCP moves in the last stretch
    opening: float  # metres between the pads before closing
    kind: str  # "top_down", "side", "rim" or "handle_end"
    support_z: float
    top_z: float
    # the object's width between the jaws from the depth points (None where the jaws do not
    # close on its body: rim pinch, cutlery); a body grasp that closes far tighter holds a wall
    object_width: float | None = None

    def quaternion(self) -> np.ndarray:
        from .rotations import matrix_to_quat

        return matrix_to_quat(self.rotation)

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        return self.position.copy(), self.quaternion()

    def offset(self, distance: float) -> tuple[np.ndarray, np.ndarray]:
        """The pose ``distance`` metres back along the approach (pre-grasp, retreat)."""
        return self.position - distance * self.approach, self.quaternion()


def object_points(bbox, depth_mm: np.ndarray, intrinsics: np.ndarray, camera_pose: np.ndarray,
                  shrink: float = 0.1) -> np.ndarray:
    """World points (n, 3) of the valid depth pixels inside ``bbox`` (shrunk by ``shrink`` per side)."""
    h, w = depth_mm.shape
    x1, y1, x2, y2 = (float(v) for v in bbox)
    dx, dy = (x2 - x1) * shrink, (y2 - y1) * shrink
    u0, u1 = int(max(0, math.floor(x1 + dx))), int(min(w, math.ceil(x2 - dx)))
    v0, v1 = int(max(0, math.floor(y1 + dy))), int(min(h, math.ceil(y2 - dy)))
    if u1 <= u0 or v1 <= v0:
        return np.zeros((0, 3))
    import cv2

    # a 5x5 median takes out most of the sensor noise and keeps the edges where they are: thin
    # cutlery rises only 4 mm above the table, about twice the raw noise at this range
    pad = 3
    a0, a1, b0, b1 = max(0, v0 - pad), min(h, v1 + pad), max(0, u0 - pad), min(w, u1 + pad)
    smooth = cv2.medianBlur(np.ascontiguousarray(depth_mm[a0:a1, b0:b1]), 5)
    patch = smooth[v0 - a0:v1 - a0, u0 - b0:u1 - b0].astype(np.float64) / 1000.0
    vs, us = np.nonzero(patch > 0)
    if len(vs) == 0:
        return np.zeros((0, 3))
    z = patch[vs, us]
    u = us + u0 + 0.5
    v = vs + v0 + 0.5
    fx, fy, cx, cy = intrinsics[0, 0], intrinsics[1, 1], intrinsics[0, 2], intrinsics[1, 2]
    cam = np.stack([(u - cx) / fx * z, (v - cy) / fy * z, z], axis=1)
    return cam @ camera_pose[:3, :3].T + camera_pose[:3, 3]


def _frame(approach: np.ndarray, jaw: np.ndarray) -> np.ndarray:
    z = approach / np.linalg.norm(approach)
    y = jaw - np.dot(jaw, z) * z
    y = y / np.linalg.norm(y)
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=1)


def _horizontal(v: np.ndarray) -> np.ndarray:
    v = np.array([v[0], v[1], 0.0])
    n = np.linalg.norm(v)
    return v / n if n > 1e-9 else np.array([1.0, 0.0, 0.0])


def grasp_candidates(category: str, bbox, depth_mm: np.ndarray, intrinsics: np.ndarray, camera_pose: np.ndarray,
                     robot_xy=(-0.62, 0.0), table_z: float = 0.0, strategy: str | None = None) -> list[GraspCandidate]:
    """Grasp candidates for the object in ``bbox``, best first (the two jaw orders of one grasp).

    ``strategy`` (``side``, ``rim``, ``top_down`` or, for cutlery, ``handle_end``) overrides the
    category's own approach: a mug too close to the robot for a horizontal approach can still be
    pinched at its rim from above.  ``handle_end`` may give no candidate (the utensil lies low).
    """
    if category not in CATEGORIES:
        raise GraspError(f"unknown category {category!r}: no grasp strategy (known: {', '.join(CATEGORIES)})")
    points = object_points(bbox, depth_mm, intrinsics, camera_pose)
    # the robot's own gripper shows at the bottom of the wrist camera's image: no tableware is that high
    points = points[points[:, 2] < table_z + MAX_OBJECT_HEIGHT]
    if len(points) < MIN_POINTS:
        raise GraspError(f"only {len(points)} depth points inside the box {list(map(round, bbox))}")
    heights = points[:, 2]
    support_z = max(table_z, float(np.percentile(heights, 3)))
    above = points[heights > support_z + 0.004]
    if len(above) < MIN_POINTS:
        # thin things (cutlery flat on the table) barely rise above their support
        above = points[heights > support_z + 0.0015]
    if len(above) < MIN_POINTS:
        raise GraspError("no object above the support surface inside the box")
    top_z = float(np.percentile(above[:, 2], 97))
    xy = above[:, :2]
    centre_xy = np.median(xy, axis=0)
    to_object = _horizontal(np.append(centre_xy - np.asarray(robot_xy, dtype=float), 0.0))
    candidates: list[GraspCandidate] = []
    if strategy is None:
        strategy = "side" if category in SIDE_GRASP else "rim" if category in RIM_GRASP else "top_down"
    if strategy == "side":
        # the body's far half is hidden; its near surface plus the visible width give the axis
        across = np.array([-to_object[1], to_object[0], 0.0])
        spread = (xy - centre_xy) @ across[:2]
        radius = float(np.clip((np.percentile(spread, 97) - np.percentile(spread, 3)) / 2, 0.02, 0.065))
        near = float(np.percentile((xy - centre_xy) @ to_object[:2], 3))
        axis_xy = centre_xy + to_object[:2] * (near + radius)
        z = max(support_z + 0.045, support_z + 0.5 * (top_z - support_z))
        position = np.array([axis_xy[0], axis_xy[1], z])
        opening = min(MAX_STROKE, 2 * radius + 0.035)
        for sign in (1.0, -1.0):
            candidates.append(GraspCandidate(position, _frame(to_object, sign * across), to_object, opening, "side", support_z, top_z,
                                             object_width=2 * radius))
        return candidates
    if strategy == "handle_end":
        if category not in CUTLERY:
            raise GraspError(f"a handle-end grasp is for cutlery, not a {category}")
        return handle_end_candidates(bbox, depth_mm, intrinsics, camera_pose, support_z)
    down = np.array([0.0, 0.0, -1.0])
    if strategy == "rim":
        # pinch the wall nearest the robot: one pad inside, one outside, jaws along the radius
        vessel = category not in ("plate", "saucer")  # a bowl, mug or cup: a high, round rim
        if vessel:
            from .grasp_pose import body_top

            # the rim's own height, under a spoon's handle standing up out of the mug
            top_z = body_top(above, np.array([-to_object[1], to_object[0]]), top_z)
        along = (xy - centre_xy) @ to_object[:2]
        across = (xy - centre_xy) @ np.array([-to_object[1], to_object[0]])
        near_edge = float(np.percentile(along, 1))
        lateral = float(np.percentile(across, 98) + np.percentile(across, 2)) / 2
        # the rim is the outermost part of a bowl or plate, so the nearest visible point is the
        # outer rim edge on the line to the robot; aim a few millimetres inside it, at the wall
        rim_xy = centre_xy + np.array([-to_object[1], to_object[0]]) * lateral + to_object[:2] * (near_edge + 0.004)
        h, w = depth_mm.shape
        x1, y1, x2, y2 = (float(c) for c in bbox)
        cut = x1 <= EDGE_PX or y1 <= EDGE_PX or x2 >= w - EDGE_PX or y2 >= h - EDGE_PX
        if cut and vessel:
            # the image cuts the object off (a bowl close to the robot shows no near rim): the
            # nearest visible point is inside it; the circle through the rim's visible arc says
            # where the near rim is
            circle = _rim_circle(above, top_z)
            if circle is not None:
                rim_centre, rim_radius = circle
                rim_xy = rim_centre - to_object[:2] * rim_radius
        if vessel:
            z = top_z - 0.02
        else:
            # low rim: keep the outer pad off the table and the inner one off the plate's floor
            z = max(top_z + 0.01, support_z + PAD_HALF_LENGTH + 0.008)
        position = np.array([rim_xy[0], rim_xy[1], z])
        for sign in (1.0, -1.0):
            candidates.append(GraspCandidate(position, _frame(down, sign * to_object), down, 0.05, "rim", support_z, top_z))
        return candidates
    # top-down: jaws across the short axis of what is visible from above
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
        utensil = _utensil_grip(bbox, depth_mm, intrinsics, camera_pose, support_z)
        if utensil is not None:
            grip_xy, long_axis, fingertip_z = utensil
            short = np.array([-long_axis[1], long_axis[0], 0.0])
            position = np.array([grip_xy[0], grip_xy[1], fingertip_z + PAD_HALF_LENGTH])
            for sign in (1.0, -1.0):
                candidates.append(GraspCandidate(position, _frame(down, sign * short), down, 0.06, "top_down",
                                                 support_z, top_z))
            return candidates
        # a utensil pivots out of a grip far from its centre of mass: take it at the visible
        # volume's centroid along the long axis (each point weighted by its height above the
        # support), which lies towards the heavier handle of a knife or the bowl of a spoon
        lift = np.clip(above[:, 2] - support_z, 0.0, None)
        if lift.sum() > 0:
            along = (above[:, :2] - centre_xy) @ long_axis[:2]
            centre_xy = centre_xy + long_axis[:2] * float(np.sum(lift * along) / lift.sum())
        # the pads' lower ends at the table: a fork is only 4 mm thick
        z = support_z + PAD_HALF_LENGTH + CUTLERY_FINGERTIP_CLEARANCE
        opening = 0.06
    else:
        z = max(support_z + PAD_HALF_LENGTH + 0.003, top_z - 0.5 * height)
        opening = min(MAX_STROKE, width + 0.04)
    position = np.array([centre_xy[0], centre_xy[1], z])
    for sign in (1.0, -1.0):
        candidates.append(GraspCandidate(position, _frame(down, sign * short), down, opening, "top_down", support_z, top_z,
                                         object_width=None if category in CUTLERY else width))
    return candidates



# cutlery: the pads come down beside the utensil; the pads' own width along it, the fingers' width
# outside the pad faces, and the half opening of a cutlery grasp
PAD_HALF_WIDTH = 0.011
FINGER_THICKNESS = 0.022
CUTLERY_HALF_OPENING = 0.03
# a utensil higher than this above the surface the pads would land on is gripped in the air
# (a knife standing in a mug, a spoon across a bowl) with the fingertips this far under its top
CUTLERY_AIR_GAP = 0.035
CUTLERY_FLAT = 0.02  # a utensil no higher than this above the support lies flat on it
CUTLERY_AIR_FINGERTIPS = 0.012
# a raised utensil end pinched across its thickness: the pads' centre this far in from the end
# (the pads reach 25 mm either side of it), half the handle's 4.5 mm, the jaws' opening, and
# the length of handle next to the end whose upper surface gives its slope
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


def _rim_circle(points: np.ndarray, top_z: float):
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


def _pixels_and_points(bbox, depth_mm, intrinsics, camera_pose, grow: float = 0.0):
    """(u, v, world points) of the valid, median-smoothed depth pixels of ``bbox`` grown by ``grow`` px."""
    import cv2

    h, w = depth_mm.shape
    x1, y1, x2, y2 = (float(v) for v in bbox)
    u0, u1 = int(max(0, math.floor(x1 - grow))), int(min(w, math.ceil(x2 + grow)))
    v0, v1 = int(max(0, math.floor(y1 - grow))), int(min(h, math.ceil(y2 + grow)))
    if u1 <= u0 or v1 <= v0:
        return np.zeros(0), np.zeros(0), np.zeros((0, 3))
    pad = 3
    a0, a1, b0, b1 = max(0, v0 - pad), min(h, v1 + pad), max(0, u0 - pad), min(w, u1 + pad)
    smooth = cv2.medianBlur(np.ascontiguousarray(depth_mm[a0:a1, b0:b1]), 5)
    patch = smooth[v0 - a0:v1 - a0, u0 - b0:u1 - b0].astype(np.float64) / 1000.0
    vs, us = np.nonzero(patch > 0)
    z = patch[vs, us]
    u = us + u0 + 0.5
    v = vs + v0 + 0.5
    fx, fy, cx, cy = intrinsics[0, 0], intrinsics[1, 1], intrinsics[0, 2], intrinsics[1, 2]
    cam = np.stack([(u - cx) / fx * z, (v - cy) / fy * z, z], axis=1)
    return u, v, cam @ camera_pose[:3, :3].T + camera_pose[:3, 3]


def _utensil_band(bbox, depth_mm, intrinsics, camera_pose, support_z: float):
    """A raised utensil's own depth points: (points, centre xy, axis xy, normal xy), or None.

    A utensil runs from corner to corner of its box; its points are those above the support
    near the box diagonal with the most of them.  None for too few points, a utensil lying flat
    (no point higher than :data:`CUTLERY_FLAT`) or one shorter than 3 cm along its axis.
    """
    u, v, pts = _pixels_and_points(bbox, depth_mm, intrinsics, camera_pose)
    raised = (pts[:, 2] > support_z + 0.0015) & (pts[:, 2] < support_z + MAX_OBJECT_HEIGHT)
    if raised.sum() < MIN_POINTS:
        return None
    x1, y1, x2, y2 = (float(c) for c in bbox)
    band_px = max(3.0, 0.12 * min(x2 - x1, y2 - y1))
    best = None
    for (a, b) in (((x1, y1), (x2, y2)), ((x1, y2), (x2, y1))):
        d = np.array(b) - np.array(a)
        n = np.array([-d[1], d[0]]) / max(np.linalg.norm(d), 1e-9)
        dist = np.abs((u - a[0]) * n[0] + (v - a[1]) * n[1])
        on_line = raised & (dist <= band_px)
        if best is None or on_line.sum() > best.sum():
            best = on_line
    band = pts[best]
    if len(band) < MIN_POINTS or float(np.percentile(band[:, 2], 98)) - support_z < CUTLERY_FLAT:
        return None
    centre = np.median(band[:, :2], axis=0)
    eigvals, eigvecs = np.linalg.eigh(np.cov((band[:, :2] - centre).T))
    axis = eigvecs[:, 1]
    normal = np.array([-axis[1], axis[0]])
    centre = centre + normal * float(np.median((band[:, :2] - centre) @ normal))
    lo, hi = np.percentile((band[:, :2] - centre) @ axis, [3, 97])
    if hi - lo < 0.03:
        return None
    return band, centre, axis, normal


def handle_end_candidates(bbox, depth_mm, intrinsics, camera_pose, support_z: float) -> list[GraspCandidate]:
    """Pinch a utensil's raised end across its flat faces, coming in along it from that end.

    A utensil leaning in a bowl or a mug, or over a rim, pivots out of a top-down grip: the
    pads close on the handle's narrow edges, and the line between them is the very axis about
    which its weight turns it.  Closing across the handle's thickness instead (the jaws along
    the normal of its flat faces) puts both faces flat on the pads, which resist that turn.
    The gripper comes in along the handle from its higher end, which stands in the air beyond
    the rim it leans on, so nothing lies under the lower finger.  Empty when the utensil's
    higher end is not in the air (more than :data:`CUTLERY_AIR_GAP` above the support) or rests
    on something (a knife across a rim: the lower finger would stop on it).
    """
    found = _utensil_band(bbox, depth_mm, intrinsics, camera_pose, support_z)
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
    _, _, around = _pixels_and_points(bbox, depth_mm, intrinsics, camera_pose, grow=20.0)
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
                candidates.append(GraspCandidate(position, _frame(approach, jaw_sign * face), approach, HANDLE_OPENING,
                                                 "handle_end", support_z, end_top))
    return candidates


def _utensil_grip(bbox, depth_mm, intrinsics, camera_pose, support_z: float):
    """Where and how low to grip a raised utensil: (grip xy, long axis (3,), fingertip height), or None.

    None for a utensil that lies flat on its support (the volume-centroid grip of
    :func:`grasp_candidates` takes those).

    A utensil runs from corner to corner of its box; the box also holds whatever it lies on or
    leans into (a bowl's rim, a mug).  The utensil's own pixels are those above the support near
    the box diagonal with the most of them.  Along the utensil, each grip point is judged by what
    the pads would come down on beside it: where the utensil lies on a surface the fingertips go
    to that surface (half a millimetre into it), where it rises well above it they stay just under
    the utensil.  Grip points whose pads would land on something higher than the table (a rim the
    utensil leans on, the wall of the mug it stands in) cost more: closing there pinches that
    object too and carries it off.  The cheapest point near the utensil's centre of mass wins.
    """
    found = _utensil_band(bbox, depth_mm, intrinsics, camera_pose, support_z)
    if found is None:
        return None  # too few points, or a utensil lying flat: the volume-centroid grip takes it
    band, centre, axis, normal = found
    along = (band[:, :2] - centre) @ axis
    across = (band[:, :2] - centre) @ normal
    half_width = float(min(np.percentile(np.abs(across), 95), 0.015))
    lo, hi = np.percentile(along, [3, 97])
    # centre of mass: the utensil's volume above whatever is under it, along the axis
    _, _, around_pts = _pixels_and_points(bbox, depth_mm, intrinsics, camera_pose, grow=40.0)
    around_pts = around_pts[around_pts[:, 2] < support_z + MAX_OBJECT_HEIGHT]
    ar_along = (around_pts[:, :2] - centre) @ axis
    ar_across = (around_pts[:, :2] - centre) @ normal
    pad_zone = (np.abs(ar_across) > half_width + 0.003) & (np.abs(ar_across) < CUTLERY_HALF_OPENING + FINGER_THICKNESS)
    options = []
    for t in np.linspace(lo + 0.15 * (hi - lo), hi - 0.15 * (hi - lo), 11):
        near = np.abs(along - t) < 0.01
        if near.sum() < 3:
            continue
        top = float(np.percentile(band[near, 2], 90))
        under_pads = pad_zone & (np.abs(ar_along - t) < PAD_HALF_WIDTH + 0.004)
        floor = float(np.percentile(around_pts[under_pads, 2], 95)) if under_pads.sum() >= 3 else support_z
        floor = max(floor, support_z)
        if top - floor > CUTLERY_AIR_GAP:
            fingertips, landing = top - CUTLERY_AIR_FINGERTIPS, support_z
        else:
            fingertips, landing = floor + CUTLERY_FINGERTIP_CLEARANCE, floor
            if top - fingertips < 0.002:
                continue  # the pads would stop on something as high as the utensil itself
        options.append((t, fingertips, landing, top))
    if not options:
        return None
    # (in the air only a typical thickness counts: its height is not its mass)
    weights = np.array([min(max(o[3] - o[2], 0.0), CUTLERY_AIR_FINGERTIPS) for o in options])
    ts = np.array([o[0] for o in options])
    t_mass = float(np.sum(weights * ts) / weights.sum()) if weights.sum() > 0 else float(np.mean(ts))
    # first choice: the pads come down on the table (or whatever the box's lowest support is)
    # right beside the utensil; then pads on a raised surface; a grip in the air last
    def rank(option):
        t, fingertips, landing, top = option
        on_support = landing - support_z < 0.005 and fingertips < top - 0.002 and top - landing <= CUTLERY_AIR_GAP
        in_air = landing == support_z and top - landing > CUTLERY_AIR_GAP
        return (0 if on_support else 2 if in_air else 1, abs(t - t_mass))

    t, fingertips, _, _ = min(options, key=rank)
    grip = centre + axis * t
    return grip, np.array([axis[0], axis[1], 0.0]), fingertips


def refine_box(bbox, depth_mm: np.ndarray, intrinsics: np.ndarray, camera_pose: np.ndarray, table_z: float = 0.0,
               min_height: float = 0.003, min_pixels: int = 30) -> tuple[float, float, float, float]:
    """The box shrunk to the one thing standing on the table inside it.

    A detector's box can be loose (the perception noise model grows a mislocalised box until
    its IoU with the object falls below 0.5), and grasping from every depth point in a loose box
    aims between objects.  The pixels clearly above the table form connected blobs; the blob
    that is large and near the box centre is taken as the object (a stack stays one blob) and
    its box returned.  When nothing stands out the box comes back unchanged.
    """
    import cv2

    h, w = depth_mm.shape
    x1, y1, x2, y2 = (float(v) for v in bbox)
    u0, u1 = int(max(0, math.floor(x1))), int(min(w, math.ceil(x2)))
    v0, v1 = int(max(0, math.floor(y1))), int(min(h, math.ceil(y2)))
    if u1 - u0 < 4 or v1 - v0 < 4:
        return tuple(bbox)
    patch = cv2.medianBlur(np.ascontiguousarray(depth_mm[v0:v1, u0:u1]), 5).astype(np.float64) / 1000.0
    vs, us = np.mgrid[v0:v1, u0:u1]
    fx, fy, cx, cy = intrinsics[0, 0], intrinsics[1, 1], intrinsics[0, 2], intrinsics[1, 2]
    cam = np.stack([(us + 0.5 - cx) / fx * patch, (vs + 0.5 - cy) / fy * patch, patch], axis=-1)
    height = cam @ camera_pose[2, :3] + camera_pose[2, 3]
    mask = ((patch > 0) & (height > table_z + min_height) & (height < table_z + MAX_OBJECT_HEIGHT)).astype(np.uint8)
    count, labels, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if count <= 1:
        return tuple(bbox)
    centre = np.array([(u1 - u0) / 2, (v1 - v0) / 2])
    diagonal = math.hypot(u1 - u0, v1 - v0)
    best, best_score = None, 0.0
    for k in range(1, count):
        area = stats[k, cv2.CC_STAT_AREA]
        if area < min_pixels:
            continue
        score = area / (1.0 + 2.0 * np.linalg.norm(centroids[k] - centre) / diagonal)
        if score > best_score:
            best, best_score = k, score
    if best is None:
        return tuple(bbox)
    left, top = stats[best, cv2.CC_STAT_LEFT], stats[best, cv2.CC_STAT_TOP]
    width, tall = stats[best, cv2.CC_STAT_WIDTH], stats[best, cv2.CC_STAT_HEIGHT]
    pad = 2
    return (float(max(0, u0 + left - pad)), float(max(0, v0 + top - pad)),
            float(min(w, u0 + left + width + pad)), float(min(h, v0 + top + tall + pad)))
