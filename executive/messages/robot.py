"""The robot's messages: camera observation, scene spec, grasp action and its result."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from .plan import GraspStep
from .scene import SceneGraph, SceneObject
from .validation import (
    DESTINATIONS,
    MessageError,
    _check_keys,
    _check_version,
    _require_array,
    _require_bool,
    _require_choice,
    _require_int,
    _require_list,
    _require_mapping,
    _require_number,
    _require_str,
)


@dataclass(frozen=True, eq=False)
class Observation:
    """One RGB-D frame from the robot's camera.

    ``depth`` is in millimetres (uint16, 0 = no reading), as a D435i delivers it.
    ``camera_pose`` is the world-from-camera transform, OpenCV axes (x right,
    y down, z forward).  ``robot_mask`` (optional, (H, W) bool) marks the pixels that show the
    robot itself (a wrist camera sees the gripper's fingers): perception ignores what it finds
    there, since a robot's own body is never an object on the table.
    """

    VERSION = 1
    TYPE = "Observation"

    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) uint16, millimetres
    intrinsics: np.ndarray  # (3, 3) float64
    camera_pose: np.ndarray  # (4, 4) float64
    stamp: float = 0.0  # simulated seconds
    frame_id: str = "wrist_camera"
    robot_mask: np.ndarray | None = None  # (H, W) bool, the robot's own pixels

    def to_dict(self) -> dict:
        data = {
            "version": self.VERSION,
            "rgb": self.rgb,
            "depth": self.depth,
            "intrinsics": self.intrinsics,
            "camera_pose": self.camera_pose,
            "stamp": self.stamp,
            "frame_id": self.frame_id,
        }
        if self.robot_mask is not None:
            data["robot_mask"] = self.robot_mask
        return data

    @classmethod
    def from_dict(cls, data: Any) -> "Observation":
        data = _require_mapping(data, "")
        _check_version(data, cls.VERSION, "Observation")
        rgb = _require_array(data.get("rgb"), "rgb", dtype=np.uint8, ndim=3, shape_tail=(3,))
        depth = _require_array(data.get("depth"), "depth", dtype=np.uint16, ndim=2)
        if depth.shape != rgb.shape[:2]:
            raise MessageError("depth", f"shape {depth.shape} does not match rgb {rgb.shape[:2]}")
        intrinsics = _require_array(data.get("intrinsics"), "intrinsics", ndim=2)
        if intrinsics.shape != (3, 3):
            raise MessageError("intrinsics", f"expected shape (3, 3), got {intrinsics.shape}")
        pose = _require_array(data.get("camera_pose"), "camera_pose", ndim=2)
        if pose.shape != (4, 4):
            raise MessageError("camera_pose", f"expected shape (4, 4), got {pose.shape}")
        mask = data.get("robot_mask")
        if mask is not None:
            mask = _require_array(mask, "robot_mask", dtype=np.bool_, ndim=2)
            if mask.shape != rgb.shape[:2]:
                raise MessageError("robot_mask", f"shape {mask.shape} does not match rgb {rgb.shape[:2]}")
        return cls(
            rgb=rgb,
            depth=depth,
            intrinsics=intrinsics.astype(np.float64, copy=False),
            camera_pose=pose.astype(np.float64, copy=False),
            stamp=_require_number(data.get("stamp", 0.0), "stamp"),
            frame_id=_require_str(data.get("frame_id", "wrist_camera"), "frame_id"),
            robot_mask=mask,
        )


@dataclass(frozen=True)
class SceneSpec:
    """What the robot's ``reset`` builds: a scene from a seed plus world options."""

    VERSION = 1
    TYPE = "SceneSpec"

    seed: int
    options: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"version": self.VERSION, "seed": self.seed, "options": dict(self.options)}

    @classmethod
    def from_dict(cls, data: Any) -> "SceneSpec":
        data = _require_mapping(data, "")
        _check_version(data, cls.VERSION, "SceneSpec")
        _check_keys(data, ("version", "seed", "options"), "")
        return cls(
            seed=_require_int(data.get("seed"), "seed"),
            options=dict(_require_mapping(data.get("options", {}), "options")),
        )


@dataclass(frozen=True)
class GraspAction:
    """Grasp one perceived object and put it (with what it carries) in an area.

    The robot computes the grasp from ``bbox`` and its own depth image, not
    from ground truth; ``object`` is the id perception gave the object.
    """

    VERSION = 1
    TYPE = "GraspAction"

    object: int
    category: str
    bbox: tuple[float, float, float, float]
    destination: str
    carries: tuple[int, ...] = ()

    def to_dict(self) -> dict:
        return {
            "version": self.VERSION,
            "object": self.object,
            "category": self.category,
            "bbox": list(self.bbox),
            "destination": self.destination,
            "carries": list(self.carries),
        }

    @classmethod
    def from_dict(cls, data: Any) -> "GraspAction":
        data = _require_mapping(data, "")
        _check_version(data, cls.VERSION, "GraspAction")
        _check_keys(data, ("version", "object", "category", "bbox", "destination", "carries"), "")
        obj = SceneObject.from_dict(
            {"id": data.get("object"), "category": data.get("category"), "bbox": data.get("bbox")}, "action"
        )
        if obj.bbox is None:
            raise MessageError("bbox", "missing; the robot grasps from the detection box")
        return cls(
            object=obj.id,
            category=obj.category,
            bbox=obj.bbox,
            destination=_require_choice(data.get("destination"), DESTINATIONS, "destination"),
            carries=tuple(_require_int(c, f"carries[{k}]") for k, c in enumerate(_require_list(data.get("carries", []), "carries"))),
        )

    @classmethod
    def from_step(cls, step: GraspStep, scene: SceneGraph) -> "GraspAction":
        """The action for a plan step, with the category and box perception reported."""
        try:
            obj = scene.object(step.object)
        except KeyError:
            raise MessageError("object", f"plan step names object {step.object}, which the scene does not contain") from None
        if obj.bbox is None:
            raise MessageError("bbox", f"object {obj.id} has no detection box to grasp from")
        return cls(object=obj.id, category=obj.category, bbox=obj.bbox, destination=step.destination, carries=step.carries)


@dataclass(frozen=True)
class GraspResult:
    """What happened when the robot executed a GraspAction."""

    VERSION = 1
    TYPE = "GraspResult"

    success: bool
    duration_s: float = 0.0  # simulated execution time
    moved: tuple[str, ...] = ()  # names of the objects that left the table
    failure_reason: str | None = None
    gave_up: bool = False  # the robot will not try this object again (out of reach, too many failed tries)

    def to_dict(self) -> dict:
        return {
            "version": self.VERSION,
            "success": self.success,
            "duration_s": self.duration_s,
            "moved": list(self.moved),
            "failure_reason": self.failure_reason,
            "gave_up": self.gave_up,
        }

    @classmethod
    def from_dict(cls, data: Any) -> "GraspResult":
        data = _require_mapping(data, "")
        _check_version(data, cls.VERSION, "GraspResult")
        _check_keys(data, ("version", "success", "duration_s", "moved", "failure_reason", "gave_up"), "")
        success = data.get("success")
        if not isinstance(success, bool):
            raise MessageError("success", f"expected true or false, got {success!r}")
        reason = data.get("failure_reason")
        if reason is not None:
            reason = _require_str(reason, "failure_reason")
        return cls(
            success=success,
            duration_s=_require_number(data.get("duration_s", 0.0), "duration_s"),
            moved=tuple(_require_str(m, f"moved[{k}]") for k, m in enumerate(_require_list(data.get("moved", []), "moved"))),
            failure_reason=reason,
            gave_up=_require_bool(data.get("gave_up", False), "gave_up"),
        )
