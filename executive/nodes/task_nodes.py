"""Task-level nodes that need no plugin: which objects are targets, is the plan done.

Targets are given by the user once, as perception numbered the objects in the first scene, or
by category name, or ``all``.  Perception numbers objects afresh in every frame, so
:class:`UpdateTargets` remembers each target by category and box and finds it again in the next
scene; a target that cannot be found any more has left the table.
"""

from __future__ import annotations

import math
from typing import Any

from py_trees.common import Status

from ..messages import Plan, SceneGraph
from ..tree import Condition, InoutPort, InputPort, OutputPort, SyncAction

ALL_TARGETS = "all"


def parse_target_spec(spec: Any) -> list[int | str] | str:
    """``"1,2"`` / ``"bowl;apple"`` / ``[1, "bowl"]`` / ``"all"`` -> a list of ids and names, or ``"all"``."""
    if isinstance(spec, str):
        text = spec.strip()
        if text.lower() == ALL_TARGETS:
            return ALL_TARGETS
        items: list[Any] = [t.strip() for t in text.replace(";", ",").split(",") if t.strip()]
    elif isinstance(spec, (list, tuple)):
        items = list(spec)
    else:
        raise ValueError(f"targets must be ids, category names or 'all', got {spec!r}")
    if not items:
        raise ValueError("no targets given")
    parsed: list[int | str] = []
    for item in items:
        if isinstance(item, bool):
            raise ValueError(f"bad target {item!r}")
        if isinstance(item, int) or (isinstance(item, str) and item.lstrip("-").isdigit()):
            parsed.append(int(item))
        elif isinstance(item, str):
            parsed.append(item)
        else:
            raise ValueError(f"bad target {item!r}")
    return parsed


def _centre(bbox: Any) -> tuple[float, float]:
    return ((bbox[0] + bbox[2]) / 2.0, (bbox[1] + bbox[3]) / 2.0)


def _diagonal(bbox: Any) -> float:
    return math.hypot(bbox[2] - bbox[0], bbox[3] - bbox[1])


def match_targets(memory: list[dict], scene: SceneGraph, max_shift: float = 0.75,
                  max_push: float = 3.0) -> list[int | None]:
    """Find remembered targets in a new scene; returns the matched object id per target (or None).

    First pass: same category, box centre moved by at most ``max_shift`` of the target's box
    diagonal, closest pairs first.  Second pass: a target still unmatched takes the nearest
    unclaimed object of its category within ``max_push`` diagonals (a failed grasp can push a
    target out of its old box, not across the table: a target that left with another object
    must not turn into some other object of its category far away).  Each object matches at
    most one target.
    """
    found: list[int | None] = [None] * len(memory)
    taken: set[int] = set()

    def distance(target: dict, obj) -> float:
        if target.get("bbox") is None or obj.bbox is None:
            return 0.0
        (tx, ty), (ox, oy) = _centre(target["bbox"]), _centre(obj.bbox)
        return math.hypot(tx - ox, ty - oy) / max(_diagonal(target["bbox"]), 1.0)

    for limit in (max_shift, max_push):
        candidates = sorted(
            (distance(target, obj), t_index, obj.id)
            for t_index, target in enumerate(memory) if found[t_index] is None
            for obj in scene.objects if obj.category == target["category"] and obj.id not in taken
        )
        for d, t_index, obj_id in candidates:
            if d > limit or found[t_index] is not None or obj_id in taken:
                continue
            found[t_index] = obj_id
            taken.add(obj_id)
    return found


class UpdateTargets(SyncAction):
    """Resolve the user's targets in the current scene.

    Reads ``targets`` (ids, category names or ``all``) and ``scene``; keeps the targets in
    ``memory`` (category, box, id in the last scene, frames missed) and writes the ids of the
    targets visible in this scene to ``target_ids``.  ``removed`` (from ExecuteGrasp) names
    what the last grasp took off the table: those targets are fetched.  A target that vanished
    without being grasped is looked for again in the next frames; FAILURE (so that the tree can
    observe again) when no remaining target is visible in this frame, and FAILURE with "lost"
    once one has been missing for ``max_missing`` frames.  FAILURE too when the first scene
    lacks a requested target.
    """

    description = "targets (ids / names / all) + scene -> target_ids, tracked across frames"
    ports = [
        InputPort("targets", object, required=True, description="ids, category names (comma-separated) or 'all'"),
        InputPort("scene", SceneGraph, required=True, description="the current scene"),
        InoutPort("memory", object, default=None, description="targets remembered from earlier frames"),
        InoutPort("removed", object, default=None,
                  description="ids (in the previous scene) the last grasp took away; emptied once applied"),
        InputPort("max_missing", int, default=3, description="frames a target may stay out of sight"),
        OutputPort("target_ids", list[int], description="ids of the remaining targets in this scene"),
        OutputPort("error", str, default="{error}", description="why the node failed"),
    ]

    def on_tick(self) -> Status:
        scene: SceneGraph = self.get_input("scene")
        try:
            spec = parse_target_spec(self.get_input("targets"))
        except ValueError as exc:
            return self.fail(str(exc))
        if spec == ALL_TARGETS:
            self.set_output("memory", [])
            self.set_output("target_ids", sorted(scene.ids))
            return Status.SUCCESS
        memory = self.get_input("memory")
        if memory is None:
            memory = []
            for item in spec:
                if isinstance(item, int):
                    if item not in scene.ids:
                        return self.fail(f"unknown target id {item}; perception sees ids {scene.ids}")
                    matched = [scene.object(item)]
                else:
                    matched = [o for o in scene.objects if o.category == item]
                    if not matched:
                        seen = sorted({o.category for o in scene.objects})
                        return self.fail(f"no {item!r} on the table; perception sees {', '.join(seen) or 'nothing'}")
                for obj in matched:
                    if all(t["id"] != obj.id for t in memory):
                        memory.append({"category": obj.category, "bbox": _box(obj), "id": obj.id, "missing": 0})
        else:
            removed = set(self.get_input("removed") or ())
            memory = [dict(t) for t in memory if t.get("id") not in removed]
            self.set_output("removed", [])  # ids of the previous scene: apply them once
        for target, obj_id in zip(memory, match_targets(memory, scene)):
            if obj_id is None:
                target["missing"] = target.get("missing", 0) + 1
                target["id"] = None
            else:
                target.update(bbox=_box(scene.object(obj_id)), id=obj_id, missing=0)
        self.set_output("memory", memory)
        lost = [t for t in memory if t["missing"] >= self.get_input("max_missing")]
        if lost:
            return self.fail(f"lost target {lost[0]['category']}: out of sight for {lost[0]['missing']} frames "
                             f"without being grasped")
        ids = sorted(t["id"] for t in memory if t["id"] is not None)
        self.set_output("target_ids", ids)
        if memory and not ids:
            return self.fail(f"no remaining target visible in this frame ({', '.join(t['category'] for t in memory)})")
        return Status.SUCCESS


def _box(obj) -> list | None:
    return None if obj.bbox is None else list(obj.bbox)


class PlanIsDone(Condition):
    """SUCCESS when the plan's chain is empty: the planner reported that nothing is left."""

    description = "plan.chain is empty (the report action)"
    ports = [InputPort("plan", Plan, required=True, description="the current plan")]

    def check(self) -> bool:
        return self.get_input("plan").done


class CheckTargetCount(Condition):
    """SUCCESS when the user named between ``min`` and ``max`` targets (``all`` counts as many)."""

    description = "guard a task tree's target count"
    ports = [
        InputPort("targets", object, required=True, description="the user's targets"),
        InputPort("min", int, default=1),
        InputPort("max", int, default=1000),
    ]

    def check(self) -> bool:
        low, high = self.get_input("min"), self.get_input("max")
        try:
            spec = parse_target_spec(self.get_input("targets"))
        except ValueError as exc:
            self.fail(str(exc))
            return False
        count = high if spec == ALL_TARGETS else len(spec)
        if spec == ALL_TARGETS and high < 1000:
            self.fail(f"this task takes at most {high} targets, not 'all'")
            return False
        if not low <= count <= high:
            self.fail(f"this task takes {low}..{high} targets, got {count}")
            return False
        return True


class GraspBudgetLeft(Condition):
    """SUCCESS while fewer than ``limit`` grasps were tried; FAILURE (with the reason) after."""

    description = "the grasp guard of a task tree"
    ports = [
        InputPort("used", int, required=True, description="grasps tried so far"),
        InputPort("limit", int, required=True, description="most grasps a task may take"),
    ]

    def check(self) -> bool:
        used, limit = self.get_input("used"), self.get_input("limit")
        if used < limit:
            return True
        self.fail(f"grasp guard: {used} of at most {limit} grasps used and the task is not done")
        return False


TASK_NODES = (UpdateTargets, PlanIsDone, CheckTargetCount, GraspBudgetLeft)
