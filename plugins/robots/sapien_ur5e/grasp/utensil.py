"""A utensil's own depth points in its box, and where along it a top-down grip holds it.

A utensil runs from corner to corner of its box; the box also holds whatever it lies on or
leans into (a bowl's rim, a mug).  Used by :func:`.top_down.top_down_grip` and
:func:`.handle_end.handle_end`.
"""

from __future__ import annotations

import numpy as np

from ..world.tableware import MAX_OBJECT_HEIGHT
from .points import MIN_POINTS, pixels_and_points

__all__ = ["CUTLERY_AIR_GAP", "CUTLERY_FINGERTIP_CLEARANCE", "PAD_HALF_WIDTH", "utensil_band", "utensil_grip"]

# fingertips half a millimetre into the support under a utensil: pads that stop above the table
# ride up over a 4 mm handle's edge and close on nothing
CUTLERY_FINGERTIP_CLEARANCE = -0.0005
# the pads come down beside the utensil; the pads' own width along it, the fingers' width
# outside the pad faces, and the half opening of a cutlery grasp
PAD_HALF_WIDTH = 0.011
FINGER_THICKNESS = 0.022
CUTLERY_HALF_OPENING = 0.03
# a utensil higher than this above the surface the pads would land on is gripped in the air
# (a knife standing in a mug, a spoon across a bowl) with the fingertips this far under its top
CUTLERY_AIR_GAP = 0.035
CUTLERY_FLAT = 0.02  # a utensil no higher than this above the support lies flat on it
CUTLERY_AIR_FINGERTIPS = 0.012


def utensil_band(bbox, depth_mm, intrinsics, camera_pose, support_z: float):
    """A raised utensil's own depth points: (points, centre xy, axis xy, normal xy), or None.

    Its points are those above the support near the box diagonal with the most of them.  None
    for too few points, a utensil lying flat (no point higher than :data:`CUTLERY_FLAT`) or one
    shorter than 3 cm along its axis.
    """
    u, v, pts = pixels_and_points(bbox, depth_mm, intrinsics, camera_pose)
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


def utensil_grip(bbox, depth_mm, intrinsics, camera_pose, support_z: float):
    """Where and how low to grip a raised utensil: (grip xy, long axis (3,), fingertip height), or None.

    None for a utensil that lies flat on its support (the volume-centroid grip of
    :func:`.top_down.top_down_grip` takes those).

    Along the utensil, each grip point is judged by what the pads would come down on beside it:
    where the utensil lies on a surface the fingertips go to that surface (half a millimetre into
    it), where it rises well above it they stay just under the utensil.  Grip points whose pads
    would land on something higher than the table (a rim the utensil leans on, the wall of the
    mug it stands in) cost more: closing there pinches that object too and carries it off.  The
    cheapest point near the utensil's centre of mass wins.
    """
    found = utensil_band(bbox, depth_mm, intrinsics, camera_pose, support_z)
    if found is None:
        return None  # too few points, or a utensil lying flat: the volume-centroid grip takes it
    band, centre, axis, normal = found
    along = (band[:, :2] - centre) @ axis
    across = (band[:, :2] - centre) @ normal
    half_width = float(min(np.percentile(np.abs(across), 95), 0.015))
    lo, hi = np.percentile(along, [3, 97])
    # centre of mass: the utensil's volume above whatever is under it, along the axis
    _, _, around_pts = pixels_and_points(bbox, depth_mm, intrinsics, camera_pose, grow=40.0)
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
