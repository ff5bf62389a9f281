"""Camera views of the dining table: RGB, depth in millimetres, per-object segmentation.

View 0 of a scene is the observation pose (the wrist camera above the table,
looking down obliquely from the robot's side); further views vary it: the eye
swings around the table centre, rises or drops and moves closer or further,
and the look-at point shifts a few centimetres.

The *wrist* profile (:func:`wrist_view_poses`) gives the views the robot's own
closed loop sees instead: the wrist camera at the arm's observation pose, its
wide second look (``WIDE_LOOK_BACK`` further back along the view), then small
variations of those two (the arm never stops at exactly the same place).

Per object and view we also compute the *amodal* silhouette (the projected
visual mesh, occluders ignored, on a canvas that extends past the image
border) so the visible fraction = visible pixels / amodal pixels counts both
occlusion and leaving the frame.
"""

from __future__ import annotations

from . import lean_imports  # noqa: F401  (first: ManiSkill loads without its task zoo)

from dataclasses import dataclass

import cv2
import numpy as np
import sapien
from mani_skill.utils import sapien_utils

from .dining_table_env import OBSERVATION_EYE, OBSERVATION_TARGET
from .wrist_view import REST_CAMERA_EYE, REST_CAMERA_TARGET, WIDE_LOOK_BACK

__all__ = ["View", "ObjectView", "observation_pose", "sample_view_poses", "wrist_view_poses", "render_view", "capture_view", "object_views"]


@dataclass
class View:
    rgb: np.ndarray  # (H, W, 3) uint8
    depth_mm: np.ndarray  # (H, W) uint16, 0 = no reading
    segmentation: np.ndarray  # (H, W) int32: env object index, -1 for table/floor/background
    intrinsics: np.ndarray  # (3, 3)
    extrinsics: np.ndarray  # (4, 4) world -> camera, OpenCV axes
    camera_pose: np.ndarray  # (4, 4) camera -> world, OpenCV axes
    segment_ids: np.ndarray | None = None  # (H, W) int32: the renderer's per-scene entity id of each pixel


@dataclass
class ObjectView:
    index: int
    mask: np.ndarray  # (H, W) bool, visible pixels
    bbox: tuple[int, int, int, int]  # x1 y1 x2 y2 of the visible mask, pixels (x2, y2 exclusive)
    area: int
    amodal_area: int
    visible_fraction: float


def observation_pose() -> sapien.Pose:
    return sapien_utils.look_at(eye=list(OBSERVATION_EYE), target=list(OBSERVATION_TARGET)).sp


def sample_view_poses(rng: np.random.Generator, count: int) -> list[sapien.Pose]:
    """``count`` camera poses: the observation pose first, then variations of it."""
    poses = [observation_pose()]
    eye0 = np.asarray(OBSERVATION_EYE)
    target0 = np.asarray(OBSERVATION_TARGET)
    rel = eye0 - target0
    dist0 = np.linalg.norm(rel)
    elev0 = np.arcsin(rel[2] / dist0)
    azim0 = np.arctan2(rel[1], rel[0])
    for _ in range(count - 1):
        azim = azim0 + rng.uniform(-0.7, 0.7)
        elev = np.clip(elev0 + rng.uniform(-0.2, 0.3), 0.6, 1.45)
        dist = dist0 * rng.uniform(0.85, 1.12)
        target = target0 + np.array([rng.uniform(-0.06, 0.06), rng.uniform(-0.06, 0.06), 0.0])
        eye = target + dist * np.array([np.cos(elev) * np.cos(azim), np.cos(elev) * np.sin(azim), np.sin(elev)])
        poses.append(sapien_utils.look_at(eye=eye.tolist(), target=target.tolist()).sp)
    return poses


def wrist_view_poses(rng: np.random.Generator, count: int) -> list[sapien.Pose]:
    """``count`` wrist-camera poses: the usual observation look, the wide look, then jittered copies."""
    eye = np.asarray(REST_CAMERA_EYE, dtype=float)
    target = np.asarray(REST_CAMERA_TARGET, dtype=float)
    axis = (target - eye) / np.linalg.norm(target - eye)
    looks = [(eye, target), (eye - WIDE_LOOK_BACK * axis, target)]
    poses = [sapien_utils.look_at(eye=e.tolist(), target=t.tolist()).sp for e, t in looks[:count]]
    for k in range(2, count):
        e, t = looks[k % 2]
        e = e + rng.uniform(-0.03, 0.03, 3)
        t = t + np.array([rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03), 0.0])
        poses.append(sapien_utils.look_at(eye=e.tolist(), target=t.tolist()).sp)
    return poses


def _numpy(x) -> np.ndarray:
    return x.cpu().numpy() if hasattr(x, "cpu") else np.asarray(x)


def render_view(env, pose: sapien.Pose) -> View:
    """Move the env's observation camera to ``pose`` and take one picture."""
    env.camera.camera.set_local_pose(pose)
    return capture_view(env, env.camera)


def capture_view(env, camera) -> View:
    """One RGB, depth (mm) and segmentation (env object index) picture from a ManiSkill camera."""
    env.scene.update_render()
    camera.capture()
    obs = camera.get_obs(rgb=True, depth=True, segmentation=True, position=False)
    rgb = _numpy(obs["rgb"][0]).astype(np.uint8)
    depth = np.clip(_numpy(obs["depth"][0])[..., 0].astype(np.int32), 0, 65535).astype(np.uint16)
    seg_ids = _numpy(obs["segmentation"][0])[..., 0].astype(np.int32)
    lookup = np.full(int(seg_ids.max()) + 2, -1, dtype=np.int32)
    for k in env.present:
        sid = int(_numpy(env.objects[k].per_scene_id)[0])
        if sid < len(lookup):
            lookup[sid] = k
    segmentation = lookup[np.clip(seg_ids, 0, len(lookup) - 1)]
    params = camera.get_params()
    intrinsics = _numpy(params["intrinsic_cv"][0]).astype(np.float64)
    extr = np.eye(4)
    extr[:3, :] = _numpy(params["extrinsic_cv"][0])
    return View(rgb, depth, segmentation, intrinsics, extr, np.linalg.inv(extr), seg_ids)


def _amodal_area(vertices: np.ndarray, triangles: np.ndarray, world_from_object: np.ndarray, view: View) -> int:
    h, w = view.depth_mm.shape
    pts = vertices @ world_from_object[:3, :3].T + world_from_object[:3, 3]
    cam = pts @ view.extrinsics[:3, :3].T + view.extrinsics[:3, 3]
    if np.any(cam[:, 2] < 0.01):
        cam = cam[cam[:, 2] >= 0.01]
        if len(cam) < 3:
            return 0
        # partly behind the camera: use the hull of what is in front
        uv = cam[:, :2] / cam[:, 2:3] * [view.intrinsics[0, 0], view.intrinsics[1, 1]] + view.intrinsics[:2, 2]
        hull = cv2.convexHull(np.round(uv + [w, h]).astype(np.int32))
        canvas = np.zeros((3 * h, 3 * w), dtype=np.uint8)
        cv2.fillConvexPoly(canvas, hull, 1)
        return int(canvas.sum())
    uv = cam[:, :2] / cam[:, 2:3] * [view.intrinsics[0, 0], view.intrinsics[1, 1]] + view.intrinsics[:2, 2]
    # a canvas three times the image, so parts outside the frame still count
    uv = np.clip(np.round(uv + [w, h]), -1e5, 1e5).astype(np.int32)
    canvas = np.zeros((3 * h, 3 * w), dtype=np.uint8)
    cv2.fillPoly(canvas, list(uv[triangles]), 1)
    return int(canvas.sum())


def object_views(env, view: View, min_pixels: int = 1) -> list[ObjectView]:
    """Visible mask, box and fraction of every present object with at least ``min_pixels`` visible."""
    out = []
    for k in env.present:
        mask = view.segmentation == k
        area = int(mask.sum())
        model = env.plan.objects[k].model
        pose = env.objects[k]._objs[0].get_pose().to_transformation_matrix()
        amodal = _amodal_area(model.vertices, model.triangles, pose, view)
        if area < min_pixels:
            continue
        ys, xs = np.nonzero(mask)
        bbox = (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)
        out.append(ObjectView(k, mask, bbox, area, max(amodal, area), float(min(1.0, area / max(amodal, 1)))))
    return out
