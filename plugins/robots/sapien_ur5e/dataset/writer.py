"""Generate REGRAD-v2-like scenes and write them as a COCO-compatible split.

Layout of one split directory::

    DIR/
      images/s000012_v0.png      RGB
      depth/s000012_v0.png       16-bit depth, millimetres (0 = no reading)
      segmentation/s000012_v0.png  8-bit, object index + 1 (0 = table, floor)
      scenes/s000012.json        one finished scene (written last, atomically)
      annotations.json           COCO file assembled from scenes/*.json
      generation_stats.json      throughput and per-stage times of the last run

A scene's record is written only after all its images, through a temporary
file and a rename, so an interrupted run resumes by skipping every scene that
has a record.  ``annotations.json`` is plain COCO (images, categories,
annotations with boxes and RLE masks) that pycocotools reads unchanged; each
image also carries its SceneGraph v1 (object ids = scene object indices,
listed in ``annotation_ids`` order), the 5-class ``pair_matrix`` in that order
(entries index ``pair_classes``), camera intrinsics and extrinsics, and each
annotation the object's 6D pose and visible fraction.
"""

from __future__ import annotations

import json
import os
import resource
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import cv2
import gymnasium as gym
import numpy as np
from pycocotools import mask as mask_utils
from scipy.spatial.transform import Rotation

from executive.messages import PAIR_CLASSES

from ..world import dining_table_env
from ..world.physics_labels import LabelConfig, SupportLabels, label_scene
from ..world.rendering import object_views, render_view, sample_view_poses, wrist_view_poses
from ..world.tableware import CATEGORIES
from ..world.wrist_view import CAMERA_INTRINSICS

__all__ = [
    "GenerationConfig",
    "SceneGenerator",
    "scene_seed",
    "scene_record_path",
    "finished_scenes",
    "assemble_coco",
    "write_json_atomic",
    "settle_checks",
    "CAMERA_PROFILES",
]

CAMERA_PROFILES = ("dataset", "wrist")
# COCO category ids: 1-based, in tableware.CATEGORIES order; trained detector weights depend on them
CATEGORY_IDS = {name: k + 1 for k, name in enumerate(CATEGORIES)}


@dataclass(frozen=True)
class GenerationConfig:
    objects: tuple[int, int] = (8, 12)
    views: int = 3
    width: int = 320
    height: int = 240
    seed: int = 0
    clutter_probability: float = 0.15
    # "dataset": the REGRAD-like views around the observation pose, fovy 1 rad at width x height;
    # "wrist": the robot's own wrist camera (its intrinsics and 640 x 480), at its observation
    # pose and its wide look, so that a detector trained on it sees what the closed loop sees
    camera: str = "dataset"
    min_visible_pixels: int = 30  # smaller visible parts are left out of an image's annotations
    max_attempts: int = 30  # re-sample a scene whose settling check fails (next attempt seed)
    label: LabelConfig = field(default_factory=LabelConfig)

    def to_dict(self) -> dict:
        out = asdict(self)
        out["objects"] = list(self.objects)
        out["label"]["stable_heights"] = list(self.label.stable_heights)
        return out

    @classmethod
    def from_dict(cls, data: dict) -> "GenerationConfig":
        data = dict(data)
        data["objects"] = tuple(data["objects"])
        label = dict(data.get("label", {}))
        if "stable_heights" in label:
            label["stable_heights"] = tuple(label["stable_heights"])
        data["label"] = LabelConfig(**label)
        return cls(**data)


def scene_seed(base_seed: int, index: int, attempt: int = 0) -> int:
    """The episode seed of scene ``index``: reproducible and independent of worker order."""
    return int((base_seed * 1_000_003 + index * 7_919 + attempt * 104_729 + 12_345) % (2**31 - 1))


def scene_record_path(split_dir: Path, index: int) -> Path:
    return Path(split_dir) / "scenes" / f"s{index:06d}.json"


def finished_scenes(split_dir: Path) -> set[int]:
    folder = Path(split_dir) / "scenes"
    if not folder.is_dir():
        return set()
    return {int(p.stem[1:]) for p in folder.glob("s*.json")}


def write_json_atomic(path: Path, data) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, separators=(",", ":")))
    os.replace(tmp, path)


def _write_png_atomic(path: Path, image: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.png")
    if not cv2.imwrite(str(tmp), image):
        raise OSError(f"cannot write {path}")
    os.replace(tmp, path)


def _pose7(matrix: np.ndarray) -> list[float]:
    """[x, y, z, qw, qx, qy, qz] of a 4x4 transform."""
    x, y, z, w = Rotation.from_matrix(matrix[:3, :3]).as_quat()
    return [float(v) for v in (*matrix[:3, 3], w, x, y, z)]


def settle_checks(env, penetration: float = 0.003, rest_speed: float = 0.02) -> dict:
    """Interpenetration, floating and below-table checks of the settled scene."""
    components = {id(env.rigid_component(env.objects[k])): k for k in env.present}
    touching: set[int] = set()
    deepest = 0.0
    for contact in env.scene.px.get_contacts():
        if not contact.points:
            continue
        sep = min(p.separation for p in contact.points)
        ids = [components.get(id(b)) for b in contact.bodies]
        for k in ids:
            if k is not None:
                touching.add(k)
        if any(k is not None for k in ids):
            deepest = min(deepest, sep)
    lowest = min((float(env.rigid_component(env.objects[k]).compute_global_aabb_tight()[0][2]) for k in env.present), default=0.0)
    return {
        "max_penetration_m": float(-deepest),
        "interpenetrating": bool(-deepest > penetration),
        "not_touching": sorted(set(env.present) - touching),
        "lowest_z_m": lowest,
        "below_table": bool(lowest < -0.005),
        "max_speed": float(env.max_speed()),
        "moving": bool(env.max_speed() > rest_speed),
    }


class SceneGenerator:
    """One env, reused for every scene a worker generates."""

    def __init__(self, config: GenerationConfig):
        if config.camera not in CAMERA_PROFILES:
            raise ValueError(f"unknown camera profile {config.camera!r} (one of {', '.join(CAMERA_PROFILES)})")
        self.config = config
        lens = {"camera_intrinsics": CAMERA_INTRINSICS} if config.camera == "wrist" else {}
        self.env = gym.make(
            dining_table_env.ENV_ID, sim_backend="cpu", render_backend="cpu", obs_mode="none",
            num_objects=tuple(config.objects), clutter_probability=config.clutter_probability,
            camera_width=config.width, camera_height=config.height, **lens,
        )
        self.world = self.env.unwrapped

    def close(self) -> None:
        self.env.close()

    def settle_scene(self, index: int) -> tuple[int, dict, int]:
        """Reset to scene ``index``; resample (next attempt seed) until the settled scene passes its checks."""
        checks: dict = {}
        # whether the scene is cluttered is decided once per scene, so that
        # re-sampling a pile that did not settle cleanly keeps the share of
        # negative samples at clutter_probability
        clutter = bool(np.random.default_rng(scene_seed(self.config.seed, index)).random() < self.config.clutter_probability)
        for attempt in range(self.config.max_attempts):
            seed = scene_seed(self.config.seed, index, attempt)
            self.world.reset(seed=seed, options={"reconfigure": True, "clutter": clutter})
            checks = settle_checks(self.world)
            ok = not (checks["interpenetrating"] or checks["below_table"] or checks["not_touching"] or checks["moving"])
            ok = ok and len(self.world.present) >= 2
            if ok:
                return seed, checks, attempt
        raise RuntimeError(f"scene {index}: no attempt settled cleanly ({checks})")

    def generate(self, index: int) -> tuple[dict, list]:
        """Settle, label and render scene ``index``; returns its record and its images."""
        env = self.world
        t0 = time.perf_counter()
        seed, checks, attempt = self.settle_scene(index)
        t1 = time.perf_counter()
        labels = label_scene(env, self.config.label)
        t2 = time.perf_counter()
        rng = np.random.default_rng(seed)
        categories = {k: env.plan.objects[k].category for k in env.present}
        poses = {k: env.objects[k]._objs[0].get_pose().to_transformation_matrix() for k in env.present}
        views, images = [], []
        view_poses = wrist_view_poses if self.config.camera == "wrist" else sample_view_poses
        for v, pose in enumerate(view_poses(rng, self.config.views)):
            view = render_view(env, pose)
            visible = object_views(env, view, self.config.min_visible_pixels)
            subset = [ov.index for ov in visible]
            boxes = {ov.index: ov.bbox for ov in visible}
            objs = []
            for ov in visible:
                rle = mask_utils.encode(np.asfortranarray(ov.mask.astype(np.uint8)))
                x1, y1, x2, y2 = ov.bbox
                objs.append({
                    "index": ov.index,
                    "category": categories[ov.index],
                    "bbox": [x1, y1, x2 - x1, y2 - y1],
                    "area": ov.area,
                    "amodal_area": ov.amodal_area,
                    "visible_fraction": round(ov.visible_fraction, 4),
                    "segmentation": {"size": rle["size"], "counts": rle["counts"].decode("ascii")},
                    "pose_world": _pose7(poses[ov.index]),
                    "pose_camera": _pose7(view.extrinsics @ poses[ov.index]),
                })
            name = f"s{index:06d}_v{v}.png"
            seg = (view.segmentation + 1).clip(0, 255).astype(np.uint8)
            views.append({
                "file_name": f"images/{name}",
                "depth_file": f"depth/{name}",
                "segmentation_file": f"segmentation/{name}",
                "width": int(view.rgb.shape[1]),
                "height": int(view.rgb.shape[0]),
                "view": v,
                "camera": self.config.camera,
                "intrinsics": view.intrinsics.tolist(),
                "extrinsics": view.extrinsics.tolist(),
                "camera_pose": view.camera_pose.tolist(),
                "objects": objs,
                "scene_graph": labels.scene_graph(categories, boxes, subset).to_dict(),
                "pair_matrix": labels.pair_matrix(subset).tolist(),
            })
            images.append((name, view.rgb[..., ::-1].copy(), view.depth_mm, seg))
        t3 = time.perf_counter()
        record = {
            "scene_index": index,
            "seed": seed,
            "attempt": attempt,
            "mode": env.plan.mode,
            "patterns": list(env.plan.patterns),
            "planned_objects": len(env.plan.objects),
            "objects": [
                {"index": k, "category": categories[k], "pose_world": _pose7(poses[k]), "dims": {d: float(x) for d, x in env.plan.objects[k].model.dims.items()}}
                for k in env.present
            ],
            "lost": list(env.settle_report.get("lost", [])),
            "labels": labels.to_dict(),
            "checks": checks,
            "views": views,
            "timings": {"settle_s": t1 - t0, "label_s": t2 - t1, "render_s": t3 - t2, **labels.timings},
        }
        return record, images

    def write(self, split_dir: Path, index: int) -> dict:
        """Generate scene ``index`` into ``split_dir``; its record goes last, so a crash leaves no half scene."""
        split_dir = Path(split_dir)
        t0 = time.perf_counter()
        record, images = self.generate(index)
        t1 = time.perf_counter()
        for name, rgb, depth, seg in images:
            _write_png_atomic(split_dir / "images" / name, rgb)
            _write_png_atomic(split_dir / "depth" / name, depth)
            _write_png_atomic(split_dir / "segmentation" / name, seg)
        record["timings"]["write_s"] = time.perf_counter() - t1
        record["timings"]["total_s"] = time.perf_counter() - t0
        record["timings"]["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        write_json_atomic(scene_record_path(split_dir, index), record)
        return record


def labels_of_record(record: dict) -> SupportLabels:
    return SupportLabels.from_relations(record["labels"]["indices"], [tuple(r) for r in record["labels"]["relations"]])


def assemble_coco(split_dir: Path, out_name: str = "annotations.json") -> dict:
    """Assemble ``annotations.json`` from every finished scene record, in scene order."""
    split_dir = Path(split_dir)
    images, annotations = [], []
    for index in sorted(finished_scenes(split_dir)):
        record = json.loads(scene_record_path(split_dir, index).read_text())
        for view in record["views"]:
            image_id = len(images) + 1
            ann_ids = []
            for obj in view["objects"]:
                ann_id = len(annotations) + 1
                ann_ids.append(ann_id)
                annotations.append({
                    "id": ann_id,
                    "image_id": image_id,
                    "category_id": CATEGORY_IDS[obj["category"]],
                    "bbox": obj["bbox"],
                    "area": obj["area"],
                    "segmentation": obj["segmentation"],
                    "iscrowd": 0,
                    "object_index": obj["index"],
                    "visible_fraction": obj["visible_fraction"],
                    "amodal_area": obj["amodal_area"],
                    "pose_world": obj["pose_world"],
                    "pose_camera": obj["pose_camera"],
                })
            images.append({
                "id": image_id,
                "file_name": view["file_name"],
                "width": view["width"],
                "height": view["height"],
                "depth_file": view["depth_file"],
                "depth_scale": 0.001,
                "segmentation_file": view["segmentation_file"],
                "scene_index": record["scene_index"],
                "scene_seed": record["seed"],
                "scene_mode": record["mode"],
                "view": view["view"],
                "camera": view.get("camera", "dataset"),
                "intrinsics": view["intrinsics"],
                "extrinsics": view["extrinsics"],
                "camera_pose": view["camera_pose"],
                "annotation_ids": ann_ids,
                "scene_graph": view["scene_graph"],
                "pair_matrix": view["pair_matrix"],
            })
    coco = {
        "info": {"description": "REGRAD-v2-like dining-table scenes with physics-derived stable/weak support labels", "version": "1.0"},
        "licenses": [],
        "categories": [{"id": CATEGORY_IDS[c], "name": c, "supercategory": "tableware"} for c in CATEGORIES],
        "pair_classes": list(PAIR_CLASSES),
        "images": images,
        "annotations": annotations,
    }
    write_json_atomic(split_dir / out_name, coco)
    return coco
