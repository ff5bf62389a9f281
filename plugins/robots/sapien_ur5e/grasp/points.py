"""The object in a detection box as world points, from the depth image and the camera.

Two ways to read an object off the depth, used by different strategies:

* :func:`measured_object`: the points above the table plane (no smoothing), cleaned of
  background and measured -- footprint centre, top, principal axis and extents
  (:class:`ObjectMeasure`);
* :func:`supported_object`: the median-smoothed points of the box shrunk a little, with the
  **support level** under the object (a low percentile of the heights: the table, or the plate
  it lies on) and the object's points clearly above it (:class:`SupportedObject`).

:func:`refine_box` shrinks a loose detector box to the one thing standing in it first;
:func:`cut_off` says whether the image shows only part of the object (its box at the image's
border or at the robot's own fingers), where a measurement of the visible part is not the object's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import cv2
import numpy as np

from ..rotations import matrix_to_quat, quat_to_matrix
from ..world.tableware import MAX_OBJECT_HEIGHT
from .candidate import GraspCandidate, GraspError, GraspView

__all__ = ["ObjectMeasure", "SupportedObject", "backproject_box", "body_top", "cut_off", "measure_object", "measured_object",
           "measured_candidates", "object_points", "pixels_and_points", "refine_box", "supported_object"]

MIN_POINTS = 20  # a supported object needs this many depth points
SIDE_BODY_BAND_SHARE = 0.5  # body_top: a slice narrower than this share of the widest is no body
EDGE_PX = 2  # a box this close to the image border is cut off by it
# the robot's own fingers show in the wrist camera's image this near (the table lies 0.4-0.8 m
# away); a box with such pixels in this margin just outside it is cut off by them
HAND_DEPTH_MM = 300
HAND_MARGIN_PX = 4


def cut_off(view: GraspView) -> bool:
    """Whether the image shows only part of the object: its box touches the image border, or
    the robot's own fingers just outside it, which hide what lies beyond them."""
    depth = np.asarray(view.depth)
    h, w = depth.shape
    x1, y1, x2, y2 = (float(c) for c in view.bbox)
    if x1 <= EDGE_PX or y1 <= EDGE_PX or x2 >= w - EDGE_PX or y2 >= h - EDGE_PX:
        return True
    u0, v0 = max(0, int(x1) - HAND_MARGIN_PX), max(0, int(y1) - HAND_MARGIN_PX)
    u1, v1 = min(w, int(math.ceil(x2)) + HAND_MARGIN_PX), min(h, int(math.ceil(y2)) + HAND_MARGIN_PX)
    near = (depth[v0:v1, u0:u1] > 0) & (depth[v0:v1, u0:u1] < HAND_DEPTH_MM)
    near[int(y1) - v0:int(math.ceil(y2)) - v0, int(x1) - u0:int(math.ceil(x2)) - u0] = False  # the box itself
    return bool(near.any())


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


def pixels_and_points(bbox, depth_mm, intrinsics, camera_pose, grow: float = 0.0):
    """(u, v, world points) of the valid, median-smoothed depth pixels of ``bbox`` grown by ``grow`` px."""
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


# ---------------------------------------------------------------------- measured objects


@dataclass(frozen=True, eq=False)
class ObjectMeasure:
    """What the depth points say about the object (world frame, metres)."""

    points: np.ndarray  # (n, 3) object points, table and background removed
    centre: np.ndarray  # (3,) footprint centre, z = the table height
    top: float  # height of the top above the table plane's z
    major_axis: np.ndarray  # (2,) unit, principal axis in the table plane
    length: float  # extent along the major axis
    width: float  # extent across it


def measure_object(points: np.ndarray, table_height: float = 0.0, table_margin: float = 0.004) -> ObjectMeasure:
    """Drop table and background points; the object's footprint, top and principal axis.

    Points higher than ``MAX_OBJECT_HEIGHT`` are no tableware: at the bottom of the wrist
    camera's image the robot sees its own gripper, and a box reaching there holds its points.
    """
    pts = points[(points[:, 2] > table_height + table_margin) & (points[:, 2] < table_height + MAX_OBJECT_HEIGHT)]
    if len(pts) < 10:
        raise GraspError(f"only {len(pts)} depth points above the table inside the box")
    # background and neighbours: keep the points near the dominant cluster in the table plane
    xy = pts[:, :2]
    med = np.median(xy, axis=0)
    dist = np.linalg.norm(xy - med, axis=1)
    scale = max(np.percentile(dist, 80) * 2.0, 0.02)
    pts = pts[dist < scale]
    if len(pts) < 10:
        raise GraspError("no compact object among the depth points in the box")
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


def measured_object(view: GraspView, ellipse: bool = False) -> tuple[ObjectMeasure, np.ndarray]:
    """The measured object in ``view``'s box and the unit direction (2,) from the robot to it."""
    points = backproject_box(np.asarray(view.depth), np.asarray(view.intrinsics, dtype=np.float64), view.camera_pose,
                             view.bbox, ellipse=ellipse)
    measure = measure_object(points, view.table_z)
    radial = measure.centre[:2] - np.asarray(view.robot_xy, dtype=np.float64)
    return measure, radial / max(np.linalg.norm(radial), 1e-9)


def measured_candidates(position, rotation, opening: float, kind: str, measure: ObjectMeasure,
                        object_width: float | None = None, path_clear: bool = True,
                        squeeze_width: float | None = None, grip_force: float | None = None) -> list[GraspCandidate]:
    """A grasp on a measured object and the same grasp with the jaws swapped.

    The rotation is re-orthonormalised through its unit quaternion first.
    """
    rotation = quat_to_matrix(matrix_to_quat(rotation))
    flipped = rotation @ np.diag([-1.0, -1.0, 1.0])
    return [GraspCandidate(np.asarray(position, float), r, rotation[:, 2], float(opening), kind, float(measure.centre[2]),
                           float(measure.top), object_width=object_width, path_clear=path_clear,
                           squeeze_width=squeeze_width, grip_force=grip_force)
            for r in (rotation, flipped)]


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


# ---------------------------------------------------------------------- supported objects


def _horizontal(v: np.ndarray) -> np.ndarray:
    v = np.array([v[0], v[1], 0.0])
    n = np.linalg.norm(v)
    return v / n if n > 1e-9 else np.array([1.0, 0.0, 0.0])


@dataclass(frozen=True, eq=False)
class SupportedObject:
    """The object in a box, above the surface it stands on (the table, or the plate under it)."""

    support_z: float
    above: np.ndarray  # (n, 3) the object's points, clearly above the support
    top_z: float
    centre_xy: np.ndarray  # (2,) median of the object's points in the table plane
    to_object: np.ndarray  # (3,) unit, horizontal, from the robot towards the object

    @property
    def xy(self) -> np.ndarray:
        return self.above[:, :2]


def supported_object(view: GraspView) -> SupportedObject:
    """The object in ``view``'s box and the support level under it; GraspError without one."""
    points = object_points(view.bbox, view.depth, view.intrinsics, view.camera_pose)
    # the robot's own gripper shows at the bottom of the wrist camera's image: no tableware is that high
    points = points[points[:, 2] < view.table_z + MAX_OBJECT_HEIGHT]
    if len(points) < MIN_POINTS:
        raise GraspError(f"only {len(points)} depth points inside the box {list(map(round, view.bbox))}")
    heights = points[:, 2]
    support_z = max(view.table_z, float(np.percentile(heights, 3)))
    above = points[heights > support_z + 0.004]
    if len(above) < MIN_POINTS:
        # thin things (cutlery flat on the table) barely rise above their support
        above = points[heights > support_z + 0.0015]
    if len(above) < MIN_POINTS:
        raise GraspError("no object above the support surface inside the box")
    top_z = float(np.percentile(above[:, 2], 97))
    centre_xy = np.median(above[:, :2], axis=0)
    to_object = _horizontal(np.append(centre_xy - np.asarray(view.robot_xy, dtype=float), 0.0))
    return SupportedObject(support_z, above, top_z, centre_xy, to_object)


def refine_box(bbox, depth_mm: np.ndarray, intrinsics: np.ndarray, camera_pose: np.ndarray, table_z: float = 0.0,
               min_height: float = 0.003, min_pixels: int = 30) -> tuple[float, float, float, float]:
    """The box shrunk to the one thing standing on the table inside it.

    A detector's box can be loose (the perception noise model grows a mislocalised box until
    its IoU with the object falls below 0.5), and grasping from every depth point in a loose box
    aims between objects.  The pixels clearly above the table form connected blobs; the blob
    that is large and near the box centre is taken as the object (a stack stays one blob) and
    its box returned.  When nothing stands out the box comes back unchanged.
    """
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
