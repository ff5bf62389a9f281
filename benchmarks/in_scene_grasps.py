"""Grasp success in the episode scenes, per object (a measurement, not a test).

    .venv/bin/python benchmarks/in_scene_grasps.py --categories bowl --seeds 0-11 [--scene-set paper] [--out FILE.json]

The calibration (`executive calibrate grasps`) grasps isolated objects; the episodes grasp them
among others: a bowl in a nest, a knife leaning on a rim, an apple in a bowl.  For each scene of
Table III's generator (3-6 objects, seeds as given) and each object of the given categories, the
scene is reset and that object grasped into the target area, carrying what stably rests on it
(directly or on something that does, as the planners' ``carries``; the robot's
perception-based grasp; the box is the object's visible box).  Prints one line per
grasp (what it lies on and what lies on it, the result, what left the table) and
the successes the robot reported per category, and how many of them took exactly the object and
what rests on it (not more, as the outer bowl of a nest, and not less, as the bowl alone off the
plate that was grasped);
``--out`` writes the same as JSON.
"""

from __future__ import annotations

import argparse
import functools
import json
import sys
import time
from pathlib import Path

from executive.messages import GraspAction, SceneSpec
from plugins.robots.sapien_ur5e.dataset.commands import parse_range
from plugins.robots.sapien_ur5e.robot_plugin import SapienUR5eRobot
from plugins.robots.sapien_ur5e.world.scene_sampler import SCENE_SETS


def _stable_load(truth, obj_id: int) -> set[int]:
    """What rests stably on ``obj_id``, directly or on something that does (a nest's upper bowls),
    as the planners' ``carries`` says: it comes along when the object is lifted."""
    load: set[int] = set()
    stack = [obj_id]
    while stack:
        parent = stack.pop()
        for r in truth.relations:
            if r.parent == parent and r.kind == "stable" and r.child not in load and r.child != obj_id:
                load.add(r.child)
                stack.append(r.child)
    return load


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--categories", required=True, help="comma-separated categories, e.g. bowl,knife")
    parser.add_argument("--seeds", type=functools.partial(parse_range, minimum=0), default=(0, 11),
                        help="scene seeds FIRST-LAST (default: 0-11, Table III's)")
    parser.add_argument("--scene-set", default="random", choices=tuple(SCENE_SETS),
                        help="the scenes of `executive eval episodes --scene-set` (default: random)")
    parser.add_argument("--out", type=Path, default=None, help="JSON file for the per-grasp records")
    args = parser.parse_args()
    categories = {c.strip() for c in args.categories.split(",") if c.strip()}
    first, last = args.seeds
    robot = SapienUR5eRobot(objects="3-6", seed=0, scene_set=args.scene_set)
    records, totals, started = [], {}, time.monotonic()
    try:
        for seed in range(first, last + 1):
            robot.reset(SceneSpec(seed=seed))
            robot.observe()
            ids = [o.id for o in robot.ground_truth().objects if o.category in categories]
            for obj_id in ids:
                robot.reset(SceneSpec(seed=seed))  # every grasp on the untouched scene
                robot.observe()
                truth = robot.ground_truth()
                obj = truth.object(obj_id)
                carries = tuple(sorted(_stable_load(truth, obj_id)))
                result = robot.execute(GraspAction(object=obj_id, category=obj.category, bbox=obj.bbox,
                                                   destination="target", carries=carries))
                record = {
                    "seed": seed, "object": obj_id, "category": obj.category,
                    "on": [(truth.object(r.parent).category, r.kind) for r in truth.relations if r.child == obj_id],
                    "under": [(truth.object(r.child).category, r.kind) for r in truth.relations if r.parent == obj_id],
                    "success": result.success, "failure": result.failure_reason, "moved": list(result.moved),
                }
                # a success that took more than the object and its load (the outer bowl of a nest)
                asked = {robot.object_name(k) for k in (obj_id, *carries)}
                # a reported success can still be the wrong thing: the outer bowl of a nest taken
                # along, or only the bowl lifted off the plate that was to be grasped
                record["took_more"] = sorted(set(result.moved) - asked)
                record["left_behind"] = sorted(asked - set(result.moved))
                records.append(record)
                total = totals.setdefault(obj.category, [0, 0, 0])
                total[0] += int(result.success)
                total[1] += int(result.success and not record["took_more"] and not record["left_behind"])
                total[2] += 1
                print(f"[{time.monotonic() - started:6.1f} s] scene {seed} {obj.category}#{obj_id} on {record['on']} "
                      f"under {record['under']}: {'ok' if result.success else result.failure_reason}; "
                      f"moved {record['moved']}", file=sys.stderr, flush=True)
    finally:
        robot.close()
    summary = {c: f"{s}/{n} reported ({clean} took exactly the object and its load)" for c, (s, clean, n) in sorted(totals.items())}
    print(json.dumps({"seeds": f"{first}-{last}", "successes": summary}))
    if args.out is not None:
        args.out.write_text(json.dumps({"seeds": f"{first}-{last}", "successes": summary, "grasps": records}, indent=1)
                            + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
