"""``executive calibrate grasps``: each category's grasp success rate, measured the way the paper did.

Paper Fig. 5: 20 grasps per category of an isolated object.  Here each trial builds a scene with
one instance of the category (a new instance, place and heading per trial, from the seed), takes
the wrist camera's frame at the observation pose, and grasps with the *perception-based* grasp:
the box is the object's visible box in that frame (what a perfect detector reports; the
detector's own misses are the recall file's business) and the grasp pose comes from the box and
the depth image.  A trial succeeds when the robot reports success: the jaws held the object
through the lift and it left the table into the target area.

**Carry rates** (``carry``: the probability that an object stably supported by one of this
category stays on it while the supporter is carried) are measured the same way, per supporter
and kind of child, since they differ (an apple rolls off a lifted plate, a bowl need not):
each trial builds one setup of :data:`CARRY_SETUPS` (fruit, a bowl or a plate on a plate;
cutlery, fruit or a bowl in a bowl; cutlery in a mug or cup; a cup on a saucer; the child
drawn among the group's categories) at a seeded place and heading, lets it settle, checks in
the physics labels that the child really rests stably on the supporter, and grasps the
supporter (the perception-based grasp, the action carrying the child) into the target area.
A group's rate = share of the successful lifts after which the supporter and the child both lie
in the target area (a grasp the robot reports successful that lifted only the child, the pads
having caught its wall, is a lift whose carry failed: the stack did not arrive together); it is
written as ``carry_by_child`` for each category of the group, the supporter's
``carry`` is its share pooled over its groups (used for children of other categories), and the
default carry is the share pooled over everything.  Categories that support nothing in the
scenes carry no ``carry`` entry and fall back to that default.

**The child alone** (``child_alone``): the same setups again, but the child is grasped by itself
where it lies, to the non-target area.  Its grasp rate there (grasps that held / setups) can be
far below its isolated rate (a spoon leaning in a bowl), and its *drag* is the share of those
grasps that lifted the supporter too (the inner bowl of a nest takes the outer one).  The
planners use both for the objects they believe rest on a supporter.

``--carry-only FILE`` measures the carry and child-alone rates and keeps the grasp rates of an
earlier calibration's file.

Writes ``grasp_success_rates.json`` in the planners' capability format with
``"provisional": false``, the number of trials and the seed (``--install`` also replaces the
robot's capability file, which ``executive run`` hands to the planner), ``calibration.md`` and a bar plot ``grasp_success_rates.png``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from executive.plugins import Command
from executive.vocabulary import categories_of_kind
from plugins.robots.sapien_ur5e import SIMULATED_CATEGORIES

__all__ = ["CalibrateGrasps", "CARRY_SETUPS", "carry_plan", "measure_carry", "measure_child_alone", "measure_grasps", "write_rates_file"]

# the robot's fruit and cutlery, the children the carry setups draw from (bread is food, not fruit)
FRUIT = categories_of_kind("fruit", among=SIMULATED_CATEGORIES)
CUTLERY = categories_of_kind("cutlery", among=SIMULATED_CATEGORIES)

# (supporter, kind of child) -> (scene pattern, the child categories it draws from)
CARRY_SETUPS = {
    ("plate", "fruit"): ("fruit_on_plate", FRUIT),
    ("plate", "bowl"): ("bowl_on_plate", ("bowl",)),
    ("plate", "plate"): ("plate_stack", ("plate",)),
    ("bowl", "cutlery"): ("cutlery_in_container", CUTLERY),
    ("bowl", "fruit"): ("fruit_in_bowl", FRUIT),
    ("bowl", "bowl"): ("nested_bowls", ("bowl",)),
    ("mug", "cutlery"): ("cutlery_in_container", CUTLERY),
    ("cup", "cutlery"): ("cutlery_in_container", CUTLERY),
    ("saucer", "cup"): ("cup_on_saucer", ("cup",)),
}


def measure_grasps(categories, trials: int, seed: int, image_size=(640, 480), progress=sys.stderr) -> dict:
    """Per category: trials, successes, durations and failure reasons."""
    from executive.messages import GraspAction, SceneSpec

    from plugins.robots.sapien_ur5e.robot_plugin import SapienUR5eRobot

    robot = SapienUR5eRobot(objects=1, image_width=image_size[0], image_height=image_size[1], seed=seed)
    results: dict = {}
    started = time.monotonic()
    try:
        for c_index, category in enumerate(categories):
            entry = {"trials": 0, "successes": 0, "durations_s": [], "failures": {}}
            for trial in range(trials):
                trial_seed = seed * 100_000 + c_index * 1000 + trial
                robot.reset(SceneSpec(seed=trial_seed, options={"isolated": category}))
                robot.observe()
                truth = robot.ground_truth()
                entry["trials"] += 1
                if not truth.objects:
                    reason = "the object is not visible from the observation pose"
                    entry["failures"][reason] = entry["failures"].get(reason, 0) + 1
                    continue
                obj = truth.objects[0]
                result = robot.execute(GraspAction(object=obj.id, category=obj.category, bbox=obj.bbox, destination="target"))
                if result.success:
                    entry["successes"] += 1
                    entry["durations_s"].append(result.duration_s)
                else:
                    reason = (result.failure_reason or "unknown").split(":")[0]
                    entry["failures"][reason] = entry["failures"].get(reason, 0) + 1
            results[category] = entry
            if progress is not None:
                print(f"[{time.monotonic() - started:7.1f} s] {category}: {entry['successes']}/{entry['trials']}",
                      file=progress, flush=True)
    finally:
        robot.close()
    return results


def carry_plan(supporter: str, kind: str, seed: int, x_range=(-0.15, 0.1), y_range=(-0.2, 0.2)):
    """The setup ``(supporter, kind)`` of :data:`CARRY_SETUPS` at a seeded place and heading."""
    import numpy as np

    from plugins.robots.sapien_ur5e.world.scene_sampler import pattern_plan

    pattern, children = CARRY_SETUPS[(supporter, kind)]
    rng = np.random.default_rng(seed)
    centre = (float(rng.uniform(*x_range)), float(rng.uniform(*y_range)))
    plan = pattern_plan(pattern, rng, categories=(supporter, *children), budget=2, centre=centre,
                        yaw=float(rng.uniform(-np.pi, np.pi)))
    if plan is None or plan.objects[0].model.category != supporter:
        raise ValueError(f"pattern {pattern} gave no {supporter} with a child")
    return plan


def _stack_trial(robot, supporter: str, kind: str, trial_seed: int):
    """Set up one trial of a carry setup and look at it: (ground truth, the supporter or None).

    The supporter is the bottom object of its category: a plate stack has two plates."""
    from executive.messages import SceneSpec

    robot.reset(SceneSpec(seed=trial_seed, options={"plan": carry_plan(supporter, kind, trial_seed)}))
    robot.observe()
    truth = robot.ground_truth()
    base = next((o for o in truth.objects if o.category == supporter
                 and not any(r.child == o.id for r in truth.relations)), None)
    return truth, base


def measure_carry(setups, trials: int, seed: int, image_size=(640, 480), progress=sys.stderr) -> dict:
    """Per supporter: trials, lifts (the supporter left the table), stays (its child came along),
    outcomes, and the same per kind of child (``kinds``: ``{kind: {..., "children": categories}}``)."""
    from executive.messages import GraspAction

    from plugins.robots.sapien_ur5e.outcome import ONLY_LOAD_LIFTED
    from plugins.robots.sapien_ur5e.robot_plugin import SapienUR5eRobot

    robot = SapienUR5eRobot(objects=2, image_width=image_size[0], image_height=image_size[1], seed=seed)
    results: dict = {}
    started = time.monotonic()
    try:
        for s_index, (supporter, kind) in enumerate(setups):
            entry = {"trials": 0, "lifts": 0, "stays": 0, "outcomes": {}, "children": list(CARRY_SETUPS[(supporter, kind)][1])}

            def count(outcome: str) -> None:
                entry["outcomes"][outcome] = entry["outcomes"].get(outcome, 0) + 1

            for trial in range(trials):
                truth, base = _stack_trial(robot, supporter, kind, seed * 100_000 + 50_000 + s_index * 1000 + trial)
                entry["trials"] += 1
                children = [] if base is None else [r.child for r in truth.relations if r.parent == base.id and r.kind == "stable"]
                if base is None or not children:
                    count("the child did not settle stably on the supporter")
                    continue
                result = robot.execute(GraspAction(object=base.id, category=supporter, bbox=base.bbox,
                                                   destination="target", carries=tuple(children)))
                if not result.success and result.failure_reason != ONLY_LOAD_LIFTED:
                    count("grasp failed: " + (result.failure_reason or "unknown").split(":")[0])
                    continue
                entry["lifts"] += 1
                # the robot says so itself (its depth check), or it did not notice
                if not result.success or base.id not in robot.placements:
                    # a reported success that lifted only the child (the pads held the top
                    # plate's wall, or the bowl's): the stack did not arrive together, which is
                    # what the carry rate stands for, so it counts as a carry that failed
                    count("the supporter stayed: only its child was lifted")
                    continue
                if all(robot.placements.get(c) == "target" for c in children):
                    entry["stays"] += 1
                    count("the child stayed on")
                else:
                    count("the child fell off")
            pooled = results.setdefault(supporter, {"trials": 0, "lifts": 0, "stays": 0, "outcomes": {}, "kinds": {}})
            pooled["kinds"][kind] = entry
            for key in ("trials", "lifts", "stays"):
                pooled[key] += entry[key]
            for outcome, n in entry["outcomes"].items():
                pooled["outcomes"][outcome] = pooled["outcomes"].get(outcome, 0) + n
            if progress is not None:
                print(f"[{time.monotonic() - started:7.1f} s] carry of {kind} on {supporter}: {entry['stays']}/{entry['lifts']} "
                      f"lifts ({entry['trials']} trials)", file=progress, flush=True)
    finally:
        robot.close()
    return results


def measure_child_alone(setups, trials: int, seed: int, image_size=(640, 480), progress=sys.stderr) -> dict:
    """Per supporter and kind of child: a grasp of the *child* alone, where it lies on the supporter.

    The same setups as :func:`measure_carry` (the same trial seeds), but the action grasps the
    child to the non-target area carrying nothing.  ``setups``: trials whose child settled
    stably on the supporter; ``grasps``: of those, the robot reported the grasp successful (a
    spoon leaning in a bowl is much harder to pinch than one lying on the table);
    ``dragged``: of the grasps, the supporter left the table with the child (an inner bowl of a
    nest cannot be pinched without the outer one: the rim gap is narrower than a finger).
    """
    from executive.messages import GraspAction

    from plugins.robots.sapien_ur5e.robot_plugin import SapienUR5eRobot

    robot = SapienUR5eRobot(objects=2, image_width=image_size[0], image_height=image_size[1], seed=seed)
    results: dict = {}
    started = time.monotonic()
    try:
        for s_index, (supporter, kind) in enumerate(setups):
            entry = {"trials": 0, "setups": 0, "grasps": 0, "dragged": 0, "outcomes": {},
                     "children": list(CARRY_SETUPS[(supporter, kind)][1])}

            def count(outcome: str) -> None:
                entry["outcomes"][outcome] = entry["outcomes"].get(outcome, 0) + 1

            for trial in range(trials):
                # the same trial seeds as measure_carry: the same setups
                truth, base = _stack_trial(robot, supporter, kind, seed * 100_000 + 50_000 + s_index * 1000 + trial)
                entry["trials"] += 1
                child = None if base is None else next(
                    (o for r in truth.relations if r.parent == base.id and r.kind == "stable"
                     for o in truth.objects if o.id == r.child and not truth.children(o.id)), None)
                if child is None:
                    count("no child with nothing on it settled stably on the supporter")
                    continue
                entry["setups"] += 1
                result = robot.execute(GraspAction(object=child.id, category=child.category, bbox=child.bbox,
                                                   destination="non_target", carries=()))
                if not result.success:
                    count("grasp failed: " + (result.failure_reason or "unknown").split(":")[0])
                    continue
                entry["grasps"] += 1
                if base.id in robot.placements:
                    entry["dragged"] += 1
                    count("the supporter came along")
                else:
                    count("the child came alone")
            results.setdefault(supporter, {})[kind] = entry
            if progress is not None:
                print(f"[{time.monotonic() - started:7.1f} s] {kind} alone on {supporter}: {entry['grasps']}/{entry['setups']} "
                      f"grasps held, {entry['dragged']} lifted the {supporter} too", file=progress, flush=True)
    finally:
        robot.close()
    return results


def _pooled_default(hits: int, total: int, stays: int, lifts: int) -> dict:
    """The rates of a category with no measurement of its own: the grasps and carries pooled over
    all, floored like every rate (no lift kept its child: a lift of the child alone fails the carry)."""
    return {"grasp": round(max(hits / total, 0.5 / total), 4) if total else 0.85,
            "carry": round(max(stays / lifts, 0.5 / lifts), 4) if lifts else 0.5,
            "carry_lifts": lifts, "carry_stays": stays}


def write_rates_file(path: Path, results: dict, trials: int, seed: int, wall_s: float, carry: dict | None = None,
                     carry_trials: int = 0, alone: dict | None = None) -> dict:
    """The capability file: grasp = measured rate (floored so that 0/N stays a valid probability), carry = measured share."""
    carry = carry or {}
    categories = {}
    for name, entry in results.items():
        n = max(entry["trials"], 1)
        rate = entry["successes"] / n
        categories[name] = {"grasp": round(max(rate, 0.5 / n), 4), "successes": entry["successes"], "trials": entry["trials"]}
    total = sum(e["trials"] for e in results.values())
    hits = sum(e["successes"] for e in results.values())
    lifts = sum(e["lifts"] for e in carry.values())
    stays = sum(e["stays"] for e in carry.values())
    default = _pooled_default(hits, total, stays, lifts)
    default_carry = default["carry"]
    for name, entry in carry.items():
        row = categories.setdefault(name, {})
        # no successful lift says nothing about carrying: the pooled share stands in
        lifted = max(entry["lifts"], 1)
        row["carry"] = round(max(entry["stays"] / lifted, 0.5 / lifted), 4) if entry["lifts"] else default_carry
        row.update(carry_trials=entry["trials"], carry_lifts=entry["lifts"], carry_stays=entry["stays"])
        by_child = {}
        for kind, part in entry.get("kinds", {}).items():
            if not part["lifts"]:
                continue  # no lift of this kind: the supporter's pooled share stands in
            rate = round(max(part["stays"] / part["lifts"], 0.5 / part["lifts"]), 4)
            for child in part["children"]:
                by_child[child] = {"carry": rate, "kind": kind, "lifts": part["lifts"], "stays": part["stays"]}
        if by_child:
            row["carry_by_child"] = by_child
    for name, kinds in (alone or {}).items():
        by_child = {}
        for kind, part in kinds.items():
            if not part["setups"]:
                continue  # no child settled on the supporter: nothing measured
            n = part["setups"]
            grasp = round(max(part["grasps"] / n, 0.5 / n), 4)
            # no grasp held, so none could lift the supporter: nothing says it would
            drag = round(part["dragged"] / part["grasps"], 4) if part["grasps"] else 0.0
            for child in part["children"]:
                by_child[child] = {"grasp": grasp, "drag": drag, "kind": kind, "setups": n,
                                   "grasps": part["grasps"], "dragged": part["dragged"]}
        if by_child:
            categories.setdefault(name, {})["child_alone"] = by_child
    data = {
        "provisional": False,
        "note": ("Measured in simulation by `executive calibrate grasps`: grasp = isolated object, perception-based "
                 "grasp from the visible box and the depth image (paper Fig. 5); carry = the supporter with a typical "
                 "child, grasped the same way carrying the child. Categories without 'carry' support nothing in the "
                 "scenes and use the default carry, the pooled measured share."),
        "trials": trials,
        "carry_trials": carry_trials,
        "seed": seed,
        "wall_s": round(wall_s, 1),
        "fields": {
            "grasp": "measured successes / trials (at least 0.5 / trials, so a probability stays positive)",
            "carry": ("probability that an object stably supported by one of this category stays on it while carried: "
                      "carry_stays / carry_lifts (reported successful grasps of the supporter with a child on it, "
                      "including those that lifted only the child; stays: both arrived; at least "
                      "0.5 / carry_lifts; the default's pooled share where no lift succeeded)"),
            "carry_by_child": ("the same per category of the carried object, measured per kind of child (fruit, "
                               "cutlery, a bowl, a plate, a cup); other children use 'carry'"),
            "child_alone": ("a grasp of an object of that child category stably supported by one of this "
                            "category, alone: grasp = successes / setups (at least 0.5 / setups), drag = share of "
                            "those grasps that lifted the supporter with it (0 where none held); measured per kind "
                            "of child; a pair not listed uses the child's own grasp rate and is not dragged"),
        },
        "default": default,
        "categories": categories,
    }
    path.write_text(json.dumps(data, indent=2) + "\n")
    return data


def merged_rates(installed: dict, measured: dict) -> dict:
    """``installed`` (a capability file) with the categories of ``measured`` (a calibration of some
    categories) in place of its own; the pooled defaults are recounted over the merged categories."""
    categories = {**installed.get("categories", {}), **measured["categories"]}
    total = sum(e.get("trials", 0) for e in categories.values())
    hits = sum(e.get("successes", 0) for e in categories.values())
    lifts = sum(e.get("carry_lifts", 0) for e in categories.values())
    stays = sum(e.get("carry_stays", 0) for e in categories.values())
    default = _pooled_default(hits, total, stays, lifts)
    updated = sorted(measured["categories"])
    return {**installed, "default": default, "categories": categories,
            "updated": [*installed.get("updated", []),
                        {"categories": updated, "trials": measured["trials"], "carry_trials": measured["carry_trials"],
                         "seed": measured["seed"], "wall_s": measured["wall_s"]}]}


def _plot(path: Path, results: dict, trials: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(results)
    rates = [results[n]["successes"] / max(results[n]["trials"], 1) for n in names]
    fig, ax = plt.subplots(figsize=(max(6, 0.6 * len(names)), 3.6))
    bars = ax.bar(names, [100 * r for r in rates], color="#4c72b0")
    for bar, name in zip(bars, names):
        ax.text(bar.get_x() + bar.get_width() / 2, bar.get_height() + 1,
                f"{results[name]['successes']}/{results[name]['trials']}", ha="center", fontsize=8)
    ax.set_ylim(0, 110)
    ax.set_ylabel("grasp success rate (%)")
    ax.set_title(f"Grasp success per category, {trials} trials each (simulated UR5e, perception-based grasp)")
    ax.tick_params(axis="x", rotation=45)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _carry_table(carry: dict, data: dict) -> str:
    if not carry:
        return ""
    rows = []
    for name, pooled in carry.items():
        for kind, e in pooled.get("kinds", {name: pooled}).items():
            rate = f"{e['stays'] / e['lifts']:.2f}" if e["lifts"] else "-"
            rows.append(f"| {name} | {kind} | {e['stays']}/{e['lifts']} | {rate} | {e['trials']} | "
                        f"{'; '.join(f'{k} x{v}' for k, v in e['outcomes'].items()) or '-'} |")
        rows.append(f"| {name} | **pooled** | {pooled['stays']}/{pooled['lifts']} | {data['categories'][name]['carry']:.2f} | "
                    f"{pooled['trials']} | |")
    return ("\n## Carry rates\n\nThe supporter grasped with a child on it; carry = share of the successful lifts "
            "(a lift of the child alone included) after which supporter and child arrived together "
            f"(default, pooled over everything: {data['default']['carry']:.2f}).\n\n"
            "| supporter | child | child stayed / lifts | carry | trials | outcomes |\n|---|---|---|---|---|---|\n"
            + "\n".join(rows) + "\n")


def _alone_table(alone: dict) -> str:
    if not alone:
        return ""
    rows = [f"| {name} | {kind} | {e['grasps']}/{e['setups']} | {e['dragged']}/{e['grasps']} | "
            f"{'; '.join(f'{k} x{v}' for k, v in e['outcomes'].items()) or '-'} |"
            for name, kinds in alone.items() for kind, e in kinds.items()]
    return ("\n## The child grasped alone\n\nThe child of each setup grasped by itself where it lies: grasps that "
            "held / setups with the child stably on the supporter, and how many of those lifted the supporter too "
            "(drag).\n\n| supporter | child | grasps held / setups | supporter came along / grasps | outcomes |\n"
            "|---|---|---|---|---|\n" + "\n".join(rows) + "\n")


def _earlier_grasps(path: Path, categories) -> dict:
    """The grasp results of an earlier calibration's rates file (``--carry-only``)."""
    data = json.loads(Path(path).read_text())
    out = {}
    for name, entry in data["categories"].items():
        if name in categories and "trials" in entry and "successes" in entry:
            out[name] = {"trials": entry["trials"], "successes": entry["successes"], "durations_s": [], "failures": {}}
    return out


class CalibrateGrasps(Command):
    help = "measure each category's grasp success rate in simulation (paper Fig. 5)"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--trials", type=int, default=20, help="grasps per category (default: 20, as the paper)")
        parser.add_argument("--categories", default=None, help="comma-separated categories (default: all of the world's)")
        parser.add_argument("--seed", type=int, default=0, help="seed of instances, places and camera noise")
        parser.add_argument("--image-size", default="640x480", help="camera image WxH (default: 640x480)")
        parser.add_argument("--out", type=Path, default=Path("out/calibration"), help="output directory")
        parser.add_argument("--carry-trials", type=int, default=10,
                            help="lifts of each supporter with each kind of child on it (default: 10; 0 skips)")
        parser.add_argument("--alone-trials", type=int, default=10,
                            help="grasps of each kind of child alone on its supporter, counting the grasps that hold "
                                 "and those that lift the supporter too (default: 10; 0 skips)")
        parser.add_argument("--carry-only", type=Path, metavar="RATES_FILE", default=None,
                            help="measure the carry and drag rates only; the grasp rates come from this earlier "
                                 "calibration's file")
        parser.add_argument("--install", action="store_true",
                            help="also replace the robot's capability file (SapienUR5eRobot.CAPABILITIES_FILE), "
                                 "which `executive run` hands to the planner; with --categories, only those "
                                 "categories' entries (the pooled defaults are recounted)")

    def run(self, args: argparse.Namespace) -> int:
        from plugins.robots.sapien_ur5e.world.tableware import CATEGORIES

        categories = CATEGORIES if not args.categories else tuple(c.strip() for c in args.categories.split(",") if c.strip())
        unknown = [c for c in categories if c not in CATEGORIES]
        if unknown or args.trials < 1:
            print(f"error: {'unknown categories ' + ', '.join(unknown) if unknown else '--trials must be at least 1'}",
                  file=sys.stderr)
            return 2
        negative = [name for name, n in (("--carry-trials", args.carry_trials), ("--alone-trials", args.alone_trials)) if n < 0]
        if negative:
            print(f"error: {negative[0]} must not be negative (0 skips that measurement)", file=sys.stderr)
            return 2
        width, _, height = args.image_size.partition("x")
        started = time.monotonic()
        if args.carry_only is not None:
            try:
                results = _earlier_grasps(args.carry_only, categories)
            except (OSError, ValueError, KeyError) as exc:
                print(f"error: cannot read grasp rates from {args.carry_only}: {exc}", file=sys.stderr)
                return 2
            if not results or args.carry_trials < 1:
                print(f"error: {args.carry_only} holds no measured grasp rates" if not results else
                      "error: --carry-only needs --carry-trials >= 1", file=sys.stderr)
                return 2
            args.trials = max(e["trials"] for e in results.values())
        else:
            results = measure_grasps(categories, args.trials, args.seed, (int(width), int(height)))
        setups = [pair for pair in CARRY_SETUPS if pair[0] in categories]
        carry = measure_carry(setups, args.carry_trials, args.seed, (int(width), int(height))) if args.carry_trials > 0 else {}
        alone = (measure_child_alone(setups, args.alone_trials, args.seed, (int(width), int(height)))
                 if args.alone_trials > 0 else {})
        wall = time.monotonic() - started
        args.out.mkdir(parents=True, exist_ok=True)
        data = write_rates_file(args.out / "grasp_success_rates.json", results, args.trials, args.seed, wall, carry,
                                args.carry_trials, alone)
        (args.out / "calibration_trials.json").write_text(json.dumps({**results, "carry": carry, "child_alone": alone},
                                                                     indent=2) + "\n")
        _plot(args.out / "grasp_success_rates.png", results, args.trials)
        rows = []
        for name, entry in results.items():
            durations = entry["durations_s"]
            mean = sum(durations) / len(durations) if durations else float("nan")
            failures = "; ".join(f"{k} x{v}" for k, v in entry["failures"].items()) or "-"
            rows.append(f"| {name} | {entry['successes']}/{entry['trials']} | {data['categories'][name]['grasp']:.2f} | "
                        f"{mean:.1f} | {failures} |")
        (args.out / "calibration.md").write_text(
            "# Grasp calibration (simulated UR5e)\n\n"
            f"{args.trials} trials per category, seed {args.seed}, wall time {wall:.0f} s.\n\n"
            "| category | successes | rate | mean sim s per successful grasp-and-place | failures |\n"
            "|---|---|---|---|---|\n" + "\n".join(rows) + "\n" + _carry_table(carry, data) + _alone_table(alone))
        if args.install:
            from plugins.robots.sapien_ur5e.robot_plugin import SapienUR5eRobot

            installed = SapienUR5eRobot.CAPABILITIES_FILE
            if set(categories) >= set(CATEGORIES) or not installed.is_file():
                installed.write_text((args.out / "grasp_success_rates.json").read_text())
            else:  # some categories re-measured: they replace their own entries, the others stay
                merged = merged_rates(json.loads(installed.read_text()), data)
                installed.write_text(json.dumps(merged, indent=2) + "\n")
        print(json.dumps({"out": str(args.out), "wall_s": round(wall, 1),
                          "rates": {k: v["grasp"] for k, v in data["categories"].items()},
                          "carry": {k: v["carry"] for k, v in data["categories"].items() if "carry" in v}}))
        return 0
