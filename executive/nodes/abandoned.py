"""The objects the robot gave up on, remembered across the looks of a task so that plans leave them be.

A robot that gives up on an object (out of reach, too many failed tries) says so in its
GraspResult (``gave_up``).  :class:`RememberAbandoned` keeps those objects by category and box;
:func:`abandoned_ids` finds them in a later scene, and the Plan node plans without them.
"""

from __future__ import annotations

from typing import Sequence

from py_trees.common import Status

from ..messages import Plan, SceneGraph
from ..tree import InoutPort, InputPort, SyncAction
from .task_nodes import _box, _centre, _distance, _size_change

__all__ = ["ABANDONED_NODES", "RememberAbandoned", "abandoned_ids"]

SAME_SHIFT = 0.5  # box diagonals a given-up object's box centre may move and stay that object ...
SAME_SIZE = 0.3  # ... when its diagonal changed by at most this share of it


def abandoned_ids(abandoned: Sequence[dict] | None, scene: SceneGraph) -> dict[int, dict]:
    """The objects of ``scene`` that are ones the robot gave up on (:class:`RememberAbandoned`'s
    entries), with their entry: per entry the same-category object whose box centre moved at
    most ``SAME_SHIFT`` of the entry's box diagonal and whose diagonal changed at most
    ``SAME_SIZE`` of it, the least changed first, one object per entry.  The size counts: the
    sliver of a plate under another is not that plate."""
    found: dict[int, dict] = {}
    candidates = []
    for index, entry in enumerate(abandoned or ()):
        for obj in scene.objects:
            if obj.category == entry.get("category") and obj.bbox is not None and entry.get("bbox") is not None:
                shift, size = _distance(entry, obj), _size_change(entry, obj)
                if shift <= SAME_SHIFT and size <= SAME_SIZE:
                    candidates.append((shift + size, index, obj.id))
    used: set[int] = set()
    for _, index, obj_id in sorted(candidates):
        if index in used or obj_id in found:
            continue
        used.add(index)
        found[obj_id] = abandoned[index]
    return found


def _inside(point: tuple[float, float], bbox) -> bool:
    return bool(bbox is not None and bbox[0] <= point[0] <= bbox[2] and bbox[1] <= point[1] <= bbox[3])


class RememberAbandoned(SyncAction):
    """Keep in ``abandoned`` the objects the robot gave up on, so that the next plans leave them be.

    After a step's grasp: when the robot's GraspResult says it gave up on the plan's first
    object (out of reach, too many failed tries), that object's category, box and the robot's
    reason are added; when the grasp succeeded, the objects whose box centre lay inside the
    grasped or carried objects' boxes are forgotten (what lay on or under them is in a new
    situation, and the robot tries it afresh).  :class:`Plan` reads the list: it plans without
    those objects and fails, with the robot's reason, when only they are left.  Always SUCCESS.
    """

    description = "remember the objects the robot gave up on (category, box, reason)"
    ports = [
        InputPort("result", object, default=None, description="the last GraspResult (none yet: nothing to do)"),
        InputPort("plan", Plan, required=True, description="the plan whose first grasp gave the result"),
        InputPort("scene", SceneGraph, required=True, description="the scene that plan was made for"),
        InoutPort("abandoned", object, default=None, description="the objects given up on: category, bbox, reason"),
    ]

    def on_tick(self) -> Status:
        result, plan, scene = self.get_input("result"), self.get_input("plan"), self.get_input("scene")
        entries = [dict(e) for e in self.get_input("abandoned") or ()]
        step = plan.first
        if result is not None and step is not None and step.object in scene.ids:
            if result.success:
                boxes = [scene.object(i).bbox for i in (step.object, *step.carries) if i in scene.ids]
                entries = [e for e in entries if not any(_inside(_centre(e["bbox"]), box) for box in boxes)]
            elif getattr(result, "gave_up", False) and step.object not in abandoned_ids(entries, scene):
                obj = scene.object(step.object)
                entries.append({"category": obj.category, "bbox": _box(obj),
                                "reason": result.failure_reason or "the robot gave up on it"})
        self.set_output("abandoned", entries)
        return Status.SUCCESS


ABANDONED_NODES = (RememberAbandoned,)
