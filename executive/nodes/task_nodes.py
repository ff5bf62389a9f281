"""Task-level nodes that need no plugin: which objects are targets, is the plan done.

Targets are given by the user once, as perception numbered the objects in the first scene, or
by category name, or ``all``.  Perception numbers objects afresh in every frame, so
:class:`UpdateTargets` remembers each target by category and box and finds it again in the next
scene; a target that cannot be found any more has left the table.  It remembers the other
objects on the table the same way, so that a fetched target that fell back onto the table (off
the object it was carried on) is told from an object that was there all along.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

from py_trees.common import Status

from ..messages import Plan, SceneGraph
from ..tree import Condition, InoutPort, InputPort, OutputPort, SyncAction
from .presence import confused_with, is_lost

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


MAX_SHIFT = 0.75  # box diagonals an object's box centre may move between frames and stay the same object
MAX_PUSH = 3.0  # box diagonals a target may be pushed (by a failed grasp) and still be found


def _distance(entry: dict, obj) -> float:
    """Centre distance of ``obj``'s box from a remembered ``entry``'s box, in the entry's box diagonals."""
    if entry.get("bbox") is None or obj.bbox is None:
        return 0.0
    (tx, ty), (ox, oy) = _centre(entry["bbox"]), _centre(obj.bbox)
    return math.hypot(tx - ox, ty - oy) / max(_diagonal(entry["bbox"]), 1.0)


def _size_change(entry: dict, obj) -> float:
    """How much ``obj``'s box diagonal differs from a remembered ``entry``'s, in the entry's diagonals."""
    if entry.get("bbox") is None or obj.bbox is None:
        return 0.0
    return abs(_diagonal(entry["bbox"]) - _diagonal(obj.bbox)) / max(_diagonal(entry["bbox"]), 1.0)


STACK_LEVEL_WEIGHT = 0.1  # box diagonals one level of stack height weighs in the closest-pair order
# box diagonals an object under another name than the entry's weighs in the closest-pair order:
# an object of the entry's own name as near is taken first
OTHER_NAME_COST = 0.5
# a target's box this much inside the box of an object of its category is a second box of it
DUPLICATE_INSIDE = 0.8


def stack_levels(scene: SceneGraph) -> dict[int, int]:
    """Per object, how many objects lie under it: the longest chain of supporters in the scene's
    relations (cycles, which a noisy most-likely SRT can hold, are cut)."""
    parents: dict[int, list[int]] = {}
    for r in scene.relations:
        parents.setdefault(r.child, []).append(r.parent)
    levels: dict[int, int] = {}

    def level(obj_id: int, path: frozenset) -> int:
        if obj_id in levels:
            return levels[obj_id]
        below = [level(p, path | {obj_id}) + 1 for p in parents.get(obj_id, ()) if p not in path]
        levels[obj_id] = max(below, default=0)
        return levels[obj_id]

    for obj in scene.objects:
        level(obj.id, frozenset())
    return levels


def _level_change(entry: dict, obj, levels: dict[int, int] | None) -> float:
    if levels is None or entry.get("level") is None or obj.id not in levels:
        return 0.0
    return STACK_LEVEL_WEIGHT * abs(entry["level"] - levels[obj.id])


def _pair(entries: list[dict], objects, limits, levels: dict[int, int] | None = None,
          confused: dict[str, frozenset[str]] | None = None) -> list[int | None]:
    """One-to-one: per entry the id of an object of its category, closest pairs first, pass per limit.

    ``confused`` (category -> the other names the detector gives its objects, measured): an
    entry may also take an object under one of those names, at :data:`OTHER_NAME_COST`.

    Closest counts the change of box size too: nested bowls share a centre, and only their
    sizes tell the inner from the outer.  It counts the change of stack level as well
    (``levels``: objects under each object in this scene; entries remember theirs): plates of
    one stack have nearly the same box, and a failed grasp that drags the top one off its place
    leaves the boxes no help, but the middle plate still lies on one plate and the top one on
    two.  The limit applies to the centre distance alone (a detector's box of one object can
    grow or shrink between frames).
    """
    found: list[int | None] = [None] * len(entries)
    taken: set[int] = set()
    for limit in limits:
        candidates = []
        for index, entry in enumerate(entries):
            if found[index] is not None:
                continue
            other_names = (confused or {}).get(entry["category"], frozenset())
            for obj in objects:
                if obj.id in taken or (obj.category != entry["category"] and obj.category not in other_names):
                    continue
                d = _distance(entry, obj)
                cost = d + _size_change(entry, obj) + _level_change(entry, obj, levels)
                candidates.append((cost + (OTHER_NAME_COST if obj.category != entry["category"] else 0.0), d, index, obj.id))
        for _, d, index, obj_id in sorted(candidates):
            if d > limit or found[index] is not None or obj_id in taken:
                continue
            found[index] = obj_id
            taken.add(obj_id)
    return found


def match_targets(memory: list[dict], scene: SceneGraph, max_shift: float = MAX_SHIFT,
                  max_push: float = MAX_PUSH, others: Sequence[dict] = (),
                  levels: dict[int, int] | None = None,
                  confused: dict[str, frozenset[str]] | None = None) -> list[int | None]:
    """Find remembered targets in a new scene; returns the matched object id per target (or None).

    First pass: same category (or a name ``confused`` allows), box centre moved by at most
    ``max_shift`` of the target's box diagonal, closest pairs first.  Second pass: a target still unmatched takes the nearest
    unclaimed object of its category within ``max_push`` diagonals (a failed grasp can push a
    target out of its old box, not across the table: a target that left with another object
    must not turn into some other object of its category far away).  ``others``: remembered
    objects that are not targets (category, box); they take part in the first pass, so that an
    object still where one of them was is that one, not a target that left its box nearby (a
    target that left with another object must not turn into the neighbour that was there all
    along), and the second pass leaves them too.  Each object matches at most one target.
    ``levels``: :func:`stack_levels` of ``scene``, when the caller has them already.
    ``confused``: the detector's measured other names per category (:func:`_pair`); the first
    pass only, so that a target under another name is one still in its box.
    """
    if levels is None:
        levels = stack_levels(scene)
    paired = _pair(list(memory) + list(others), scene.objects, (max_shift,), levels, confused)
    found, stayed = paired[:len(memory)], {obj_id for obj_id in paired[len(memory):] if obj_id is not None}
    if all(obj_id is not None for obj_id in found):
        return found
    free = [obj for obj in scene.objects if obj.id not in found and obj.id not in stayed]
    missing = [index for index, obj_id in enumerate(found) if obj_id is None]
    pushed = _pair([memory[index] for index in missing], free, (max_push,), levels)
    for index, obj_id in zip(missing, pushed):
        found[index] = obj_id
    return found


def find_returned(fetched: list[dict], table: list[dict], objects, room: dict[str, int],
                  max_shift: float = MAX_SHIFT) -> list[int | None]:
    """Which fetched targets are back on the table; returns the object id per fetched target (or None).

    ``table``: the objects known to be on the table before (category, box), the fetched ones
    not among them; ``objects``: this scene's objects not claimed by a remaining target;
    ``room``: per category, how many more objects this scene shows than were left on the table
    (none came back where there is no room: a box perception misplaced is no new object).  An
    object that matches no known object (same category, box centre within ``max_shift`` of the
    known object's box diagonal, one to one) is new on the table; each fetched target takes the
    new object of its category nearest to where it was last seen (a carried object falls off
    anywhere), at most one each and at most ``room`` per category.
    """
    objects = list(objects)
    known = {obj_id for obj_id in _pair(table, objects, (max_shift,)) if obj_id is not None}
    new = [obj for obj in objects if obj.id not in known]
    found: list[int | None] = [None] * len(fetched)
    left = dict(room)
    for d, index, obj_id, category in sorted(
            (_distance(entry, obj), index, obj.id, obj.category)
            for index, entry in enumerate(fetched) for obj in new if obj.category == entry["category"]):
        if found[index] is not None or obj_id in found or left.get(category, 0) <= 0:
            continue
        found[index] = obj_id
        left[category] -= 1
    return found


class UpdateTargets(SyncAction):
    """Resolve the user's targets in the current scene.

    Reads ``targets`` (ids, category names or ``all``) and ``scene``; keeps in ``memory`` the
    targets (category, box, id in the last scene, frames missed), the objects seen on the table
    in the last frames and the targets fetched lately, and writes the ids of the targets visible
    in this scene to ``target_ids``.  ``removed`` (from ExecuteGrasp) names what the last grasp
    took off the table (ids in the scene the plan was made for, the last one this node saw):
    those targets are fetched.  A target that vanished without being grasped is looked for again
    in the next frames; FAILURE (so that the tree can observe again) when no remaining target is
    visible in this frame, and FAILURE with "lost" once one has been missing for ``max_missing``
    frames.  FAILURE too when the first scene lacks a requested target.

    A fetched target can come back: a carried object falls off the lifted one onto the table, a
    grasped one slips back.  For ``max_missing`` frames after its grasp, an object of a fetched
    target's category that is new on the table is that target again (its memory entry restored
    with the new box and id; the nearest to where it was, if several fetched targets share the
    category).  New on the table: no remaining target claims it, it matches none of the objects
    seen there before the grasp other than those the grasp took away (same category, box centre
    within ``MAX_SHIFT`` box diagonals; an object missed in a frame or two still counts as
    seen), and the scene shows more objects of its category than the last ``max_missing``
    frames did once the grasps' objects are taken off (so a box that perception misplaced, or
    an object it missed and sees again, is not taken for it).  Perception only: an object that
    was on the table all along is not taken for a fetched target.  With ``all`` every object in
    sight is a target anyway.

    ``memory`` is the node's own state (opaque to the tree): a dict, or a plain list of targets as
    earlier versions wrote it (then comebacks are looked for from the next frame on).

    With ``recall`` (per-category detection recall, ``{"default": r, "categories": {name: r}}``;
    default: the run's perception's measured recall, ``PerceptionPlugin.RECALL_FILE``), a target
    of a category the detector often misses is looked for longer: it is lost only once
    :func:`.presence.present_probability` of its misses falls below ``LOST_BELOW`` (and not before
    ``max_missing`` frames): a category at recall 0.9 or more after 3 frames, at 0.8 after 4, at
    0.6 after 7.  The same mapping's ``confusion`` (true category -> the other names the detector
    gave its objects) lets a target be followed under such a name while it stays in its box (a
    spoon the detector calls a fork in one frame is still the target spoon).

    A target that vanished in the first frame after a grasp into the target area, its box
    overlapping the grasped object's, went with that grasp (a nest's other bowl): fetched.  So
    did one already out of sight before that grasp whose box lay within the grasped object's and
    named its category (or one the detector confuses it with): a detector's second box of it.

    With ``all`` every object in sight is a target; once the table looked empty, FAILURE (look
    again) until ``max_missing`` frames in a row showed it so: a missed detection of the last
    object must not end the task.
    """

    description = "targets (ids / names / all) + scene -> target_ids, tracked across frames"
    ports = [
        InputPort("targets", object, required=True, description="ids, category names (comma-separated) or 'all'"),
        InputPort("scene", SceneGraph, required=True, description="the current scene"),
        InoutPort("memory", object, default=None,
                  description="targets, objects on the table and fetched targets remembered from earlier frames"),
        InoutPort("removed", object, default=None,
                  description="ids (in the previous scene) the last grasp took away; emptied once applied"),
        InputPort("max_missing", int, default=3,
                  description="frames a target may stay out of sight; frames a fetched target may come back in"),
        InputPort("recall", object, default=None,
                  description="per-category detection recall (default: the run's perception's measured recall)"),
        OutputPort("target_ids", list[int], description="ids of the remaining targets in this scene"),
        OutputPort("error", str, default="{error}", description="why the node failed"),
    ]

    def on_tick(self) -> Status:
        scene: SceneGraph = self.get_input("scene")
        try:
            spec = parse_target_spec(self.get_input("targets"))
        except ValueError as exc:
            return self.fail(str(exc))
        max_missing = self.get_input("max_missing")
        if spec == ALL_TARGETS:
            return self._everything(scene, max_missing)
        memory = self.get_input("memory")
        levels = stack_levels(scene)
        table: list[dict] | None
        counts: list[dict[str, int]]  # objects per category in each of the last frames, less those taken since
        grasped = None  # (box, went to the target area, category) of the object the last grasp took
        if memory is None:
            targets: list[dict] = []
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
                    if all(t["id"] != obj.id for t in targets):
                        targets.append(_entry(obj, levels))
            table, fetched, counts = None, [], []
        else:
            if isinstance(memory, dict):
                targets = [dict(t) for t in memory.get("targets", ())]
                table = None if memory.get("table") is None else [dict(o) for o in memory["table"]]
                fetched = [dict(f) for f in memory.get("fetched", ())]
                counts = [dict(c) for c in memory.get("counts", ())]
            else:  # a list of targets, as earlier versions kept it
                targets, table, fetched, counts = [dict(t) for t in memory], None, [], []
            removed_ids = list(self.get_input("removed") or ())
            removed = set(removed_ids)
            # the grasped object (the first id) and where the grasp took it: a target goes to the
            # target area, anything else to the non-target area
            if removed_ids and table is not None:
                entry = next((o for o in table if o.get("id") == removed_ids[0]), {})
                grasped = (entry.get("bbox"), any(t.get("id") == removed_ids[0] for t in targets), entry.get("category"))
            if removed:
                fetched += [{"category": t["category"], "bbox": t.get("bbox"), "age": 0}
                            for t in targets if t.get("id") in removed]
                targets = [t for t in targets if t.get("id") not in removed]
                if table is not None:  # what the grasp took away is no longer on the table
                    table, counts = _taken_off(table, counts, removed)
            self.set_output("removed", [])  # ids of the previous scene: apply them once
        previous_ids = [t.get("id") for t in targets]
        previous_boxes = [t.get("bbox") for t in targets]
        # the other objects seen on the table before: a target is none of them
        others = [o for o in table or () if o.get("id") is not None and o["id"] not in previous_ids]
        recall = self.get_input("recall")
        if recall is None:
            recall = getattr(self.context.get("plugins"), "perception_recall", None)
        matched = match_targets(targets, scene, others=others, levels=levels, confused=confused_with(recall))
        for target, obj_id in zip(targets, matched):
            if obj_id is None:
                target["missing"] = target.get("missing", 0) + 1
                target["id"] = None
            else:
                target.update(bbox=_box(scene.object(obj_id)), id=obj_id, missing=0, level=levels.get(obj_id))
        if grasped is not None and grasped[0] is not None and grasped[1]:
            # A target gone in the first frame after a grasp into the target area of an object
            # its box overlapped went with that grasp (a nest's other bowl, a cup under its
            # spoon): it is fetched, and found again like any fetched target if it was only
            # missed.  One gone already before that grasp, its box lying within the grasped
            # object's and of its category, was a second box of that object (a detector's
            # duplicate): fetched with it.  (Gone with a grasp into the other area, it is looked
            # for and then lost.)
            confused = confused_with(recall)
            taken = [k for k, (t, old, box) in enumerate(zip(targets, previous_ids, previous_boxes))
                     if t["id"] is None and (
                         (old is not None and t["missing"] == 1 and _overlap(box, grasped[0]))
                         or (old is None and _inside(box, grasped[0], DUPLICATE_INSIDE)
                             and (grasped[2] == t["category"] or grasped[2] in confused.get(t["category"], ()))))]
            fetched += [{"category": targets[k]["category"], "bbox": previous_boxes[k], "age": 0} for k in taken]
            if table is not None:
                table, counts = _taken_off(table, counts, {previous_ids[k] for k in taken} - {None})
            targets = [t for k, t in enumerate(targets) if k not in taken]
            previous_ids = [old for k, old in enumerate(previous_ids) if k not in taken]  # still one per target
        if fetched and table is not None and counts:
            claimed = {t["id"] for t in targets if t["id"] is not None}
            # a remaining target seen again explains its own old entry on the table
            followed = {old for old, t in zip(previous_ids, targets) if old is not None and t["id"] is not None}
            known = [o for o in table if o.get("id") is None or o["id"] not in followed]
            seen = _count(scene)
            room = {c: n - max(frame.get(c, 0) for frame in counts) for c, n in seen.items()}
            returned = find_returned(fetched, known, [o for o in scene.objects if o.id not in claimed], room)
            for obj_id in returned:
                if obj_id is not None:
                    targets.append(_entry(scene.object(obj_id), levels))
            fetched = [f for f, obj_id in zip(fetched, returned) if obj_id is None]
        fetched = [dict(f, age=f.get("age", 0) + 1) for f in fetched if f.get("age", 0) + 1 < max_missing]
        table = _follow_table(table or [], scene, max_missing, levels)
        counts = (counts + [_count(scene)])[-max(max_missing, 1):]
        self.set_output("memory", {"targets": targets, "table": table, "counts": counts, "fetched": fetched})
        lost = [t for t in targets if is_lost(t, max_missing, recall)]
        if lost:
            return self.fail(f"lost target {lost[0]['category']}: out of sight for {lost[0]['missing']} frames "
                             f"without being grasped")
        ids = sorted(t["id"] for t in targets if t["id"] is not None)
        self.set_output("target_ids", ids)
        if targets and not ids:
            return self.fail(f"no remaining target visible in this frame ({', '.join(t['category'] for t in targets)})")
        return Status.SUCCESS

    def _everything(self, scene: SceneGraph, max_missing: int) -> Status:
        """``all``: every object in sight is a target.  A frame that shows nothing after one that
        showed something may have missed the last objects (detections flicker): the table is
        clear only once ``max_missing`` frames in a row have shown it empty."""
        memory = self.get_input("memory")
        empty = memory.get("empty_frames", 0) if isinstance(memory, dict) else 0
        seen = bool(memory.get("seen")) if isinstance(memory, dict) else False
        ids = sorted(scene.ids)
        self.set_output("target_ids", ids)
        if ids:
            self.set_output("memory", {"seen": True, "empty_frames": 0})
            return Status.SUCCESS
        empty += 1
        self.set_output("memory", {"seen": seen, "empty_frames": empty})
        if seen and empty < max_missing:
            return self.fail(f"nothing in sight in this frame ({empty} of {max_missing} looks before the table "
                             "counts as clear)")
        return Status.SUCCESS


def _taken_off(table: list[dict], counts: list[dict[str, int]], ids) -> tuple[list[dict], list[dict[str, int]]]:
    """The table without the objects ``ids`` (of the last frame) a grasp took away, and the
    per-frame counts of each category less them."""
    taken = [o["category"] for o in table if o.get("id") in ids]
    return ([o for o in table if o.get("id") not in ids],
            [{c: max(0, n - taken.count(c)) for c, n in frame.items()} for frame in counts])


def _overlap(a, b) -> bool:
    """Whether two boxes (x1 y1 x2 y2) share any area."""
    if a is None or b is None:
        return False
    return min(a[2], b[2]) > max(a[0], b[0]) and min(a[3], b[3]) > max(a[1], b[1])


def _inside(a, b, share: float) -> bool:
    """Whether at least ``share`` of box ``a``'s area lies inside box ``b``."""
    if a is None or b is None:
        return False
    w, h = min(a[2], b[2]) - max(a[0], b[0]), min(a[3], b[3]) - max(a[1], b[1])
    area = (a[2] - a[0]) * (a[3] - a[1])
    return w > 0 and h > 0 and area > 0 and w * h >= share * area


def _entry(obj, levels: dict[int, int]) -> dict:
    return {"category": obj.category, "bbox": _box(obj), "id": obj.id, "missing": 0, "level": levels.get(obj.id)}


def _count(scene: SceneGraph) -> dict[str, int]:
    counts: dict[str, int] = {}
    for obj in scene.objects:
        counts[obj.category] = counts.get(obj.category, 0) + 1
    return counts


def _follow_table(table: list[dict], scene: SceneGraph, max_missing: int, levels: dict[int, int]) -> list[dict]:
    """The objects on the table after this frame: every object in sight, and those known before
    that this frame missed, for fewer than ``max_missing`` frames in a row (detections flicker);
    ``levels``: :func:`stack_levels` of ``scene``."""
    seen = _pair(table, scene.objects, (MAX_SHIFT,), levels)
    kept = [dict(o, id=None, missing=o.get("missing", 0) + 1)
            for o, obj_id in zip(table, seen) if obj_id is None and o.get("missing", 0) + 1 < max_missing]
    return [_entry(obj, levels) for obj in scene.objects] + kept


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


TASK_NODES = (UpdateTargets, PlanIsDone, CheckTargetCount)
