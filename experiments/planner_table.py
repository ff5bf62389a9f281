"""``executive eval planners``: the paper's Table II on generated dining-table scenes.

Protocol (paper V-B): per scene 2 single-target (ST), 2 multi-target (MT: 2-4 targets) and 1
table-clearing (TC: every object) task.  As in the paper ("we update the scene and redecision
after each action"), each planner plans from the observation, its first grasp is executed on the
true scene (ideal robot; what rests on the grasped object alone by stable support comes along),
the rest is observed afresh and the planner re-decides, until it reports done
(:mod:`.rollout`).  Against the reference AOS of the principle on the initial true scene:

- AR_f: the first action is a reference-AOS member that is graspable in the true scene now;
- AR_w: the executed grasps' AOS (objects and destinations) equals the reference AOS, and every
  grasp was executable (a grasp under an object it does not carry knocks that object over).

Also reported: the one-shot AR_w (the AOS of the chain planned from the first observation
alone, no re-observation), and whether the task itself succeeded (every grasp executable,
targets and only targets in the target area).

Observations come from the noise model (:mod:`.noise`, levels none to heavy) or, with
``--pairs``, from (true SceneGraph, observed SceneGraph) pairs, e.g. real HSRN/VMRN outputs on
the dataset: a JSON file ``[{"true": {...}, "observed": {...}}, ...]`` or a directory of such
files (one pair or a list per file).  Observed ids must be the ids of the matched true objects;
a target the detector missed is not given to the planner (the human designates targets among
detections), and a task whose targets were all missed counts as irrational.

At the noise level ``none`` hsrn_pomdp is also run with an ideal robot; where only the
capability model makes it differ from the principle (the paper's plate case) the task is a
*deviation*: counted and listed separately, and still counted as irrational in AR_w.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np

from executive.messages import GraspStep, MessageError, SceneGraph
from executive.plugins import Command
from plugins.perception.noise import NOISE_LEVELS, observe
from plugins.planners.hsrn_greedy import HsrnGreedyPlanner
from plugins.planners.hsrn_pomdp import HsrnPomdpPlanner
from plugins.planners.principle import (
    StackingRelationTree,
    action_object_set,
    chain_aos,
    check_chain,
    first_action_rational,
    whole_chain_rational,
)
from plugins.planners.traversal import TraversalPlanner
from plugins.robots.sapien_ur5e import CAPABILITIES_FILE as UR5E_CAPABILITIES

from .noise_calibration import corruption_rates
from .rollout import closed_loop
from .scene_generator import generate_scenes

__all__ = ["Task", "tasks_for_scene", "evaluate", "run_evaluation", "markdown_report", "svg_plot", "load_pairs", "EvalPlannersCommand", "PAPER_TABLE_II"]

TASK_KINDS = ("ST", "MT", "TC")
PLANNERS = ("traversal", "hsrn_greedy", "hsrn_pomdp")
PAPER_TABLE_II = {  # paper Table II, percent: (AR_f, AR_w)
    "traversal": {"ST": (97.65, 96.54), "MT": (62.40, 47.36), "TC": (76.42, 24.88)},
    "hsrn_greedy": {"ST": (92.30, 87.55), "MT": (75.02, 58.59), "TC": (96.46, 90.81)},
    "hsrn_pomdp": {"ST": (98.64, 97.37), "MT": (98.25, 95.63), "TC": (97.31, 86.52)},
}
PAPER_ROW_NAMES = {"traversal": "VMRN", "hsrn_greedy": "HSRN", "hsrn_pomdp": "HSRN-POMDP"}


@dataclass(frozen=True)
class Task:
    kind: str  # ST, MT or TC
    targets: tuple[int, ...]


def tasks_for_scene(scene: SceneGraph, rng: np.random.Generator) -> list[Task]:
    """2 ST, 2 MT and 1 TC task (paper V-B), targets drawn uniformly among the objects."""
    ids = list(scene.ids)
    n = len(ids)
    tasks = []
    singles = rng.choice(n, size=min(2, n), replace=False)
    for k in range(2):
        tasks.append(Task("ST", (ids[int(singles[k % len(singles)])],)))
    for _ in range(2):
        size = int(rng.integers(2, min(4, n) + 1)) if n >= 2 else 1
        chosen = sorted(int(x) for x in rng.choice(n, size=size, replace=False))
        tasks.append(Task("MT", tuple(ids[c] for c in chosen)))
    tasks.append(Task("TC", tuple(ids)))
    return tasks


def load_pairs(path: str | Path) -> list[tuple[SceneGraph, SceneGraph]]:
    """(true, observed) SceneGraph pairs from a JSON file or a directory of JSON files."""
    path = Path(path)
    files = sorted(path.glob("*.json")) if path.is_dir() else [path]
    if not files:
        raise MessageError("pairs", f"no *.json files in {path}")
    pairs = []
    for f in files:
        try:
            data = json.loads(f.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise MessageError("pairs", f"cannot read {f}: {exc}") from None
        entries = data if isinstance(data, list) else [data]
        for k, entry in enumerate(entries):
            where = f"{f.name}[{k}]"
            if not isinstance(entry, dict) or "true" not in entry or "observed" not in entry:
                raise MessageError(where, "expected an object with 'true' and 'observed' SceneGraphs")
            try:
                truth = SceneGraph.from_dict(entry["true"])
                observed = SceneGraph.from_dict(entry["observed"])
            except MessageError as exc:
                raise MessageError(f"{where}.{exc.field}" if exc.field else where, exc.problem) from None
            if truth.pair_probs is not None:
                raise MessageError(f"{where}.true", "the true scene must be certain (pair_probs null)")
            pairs.append((truth, observed))
    return pairs


def _step_list(chain: Sequence[GraspStep]) -> list[dict]:
    return [s.to_dict() for s in chain]


def _progress(enabled: bool) -> Callable[[str, int, int], None]:
    tty = sys.stderr.isatty()

    def report(label: str, done: int, total: int) -> None:
        if not enabled:
            return
        if tty:
            end = "\n" if done == total else ""
            sys.stderr.write(f"\r{label}: {done}/{total} scenes" + end)
            sys.stderr.flush()
        elif done == total or done % max(1, total // 4) == 0:
            sys.stderr.write(f"{label}: {done}/{total} scenes\n")

    return report


IDEAL_ROBOT_ROW = "hsrn_pomdp_ideal_robot"


def evaluate(
    sources: dict[str, list[tuple[SceneGraph, SceneGraph]]],
    seed: int,
    success_rates_file: str | None = None,
    recall_file: str | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> dict:
    """Table II for each observation source: ``{level: [(true, observed), ...]}``; an entry
    ``(true, observed, make_observer)`` is run in the closed loop, its later looks from
    ``make_observer()`` (called once per task: ``(remaining true scene, rng) -> observation``)."""
    success_rates_file = success_rates_file or str(UR5E_CAPABILITIES)  # the robot the tables are about
    planners = {
        "traversal": TraversalPlanner(),
        "hsrn_greedy": HsrnGreedyPlanner(),
        "hsrn_pomdp": HsrnPomdpPlanner(success_rates_file=success_rates_file, recall_file=recall_file),
        # the same planner with the robot the principle assumes (every grasp succeeds, whatever
        # stably rests on the grasped object stays, the detector never misses): what is left of
        # its misses is perception, the comparison the paper's principle-annotated chains allow
        IDEAL_ROBOT_ROW: HsrnPomdpPlanner(ideal_robot=True),
    }
    ideal = HsrnPomdpPlanner(ideal_robot=True)
    levels = {}
    for level, pairs in sources.items():
        noise_level = NOISE_LEVELS.get(level)
        stats = {p: {k: {"first": 0, "whole": 0, "one_shot": 0, "tasks": 0, "grasps": 0, "reference": 0, "valid": 0, "success": 0,
                         "nondev_tasks": 0, "nondev_whole": 0}
                     for k in TASK_KINDS} for p in planners}
        latency = {p: [] for p in planners}
        deviations, mismatches = [], []
        targets_missed = 0
        for scene_index, entry in enumerate(pairs):
            # (truth, observed), or (truth, observed, make_observer): a source of later looks, so the
            # planner re-decides after each grasp as with a noise level (make_observer() per task)
            truth, observed = entry[0], entry[1]
            make_observer = entry[2] if len(entry) > 2 else None
            srt = StackingRelationTree.from_scene(truth)
            rng = np.random.default_rng([seed, scene_index, 1])
            detected = set(observed.ids)
            for task_index, task in enumerate(tasks_for_scene(truth, rng)):
                reference = action_object_set(srt, task.targets)
                given = tuple(t for t in task.targets if t in detected)
                targets_missed += len(given) < len(task.targets)
                # A deliberate deviation task: with the true scene the POMDP differs from the
                # principle and an ideal robot does not (the plate case); same subset for all.
                # (a task of its own for the tracking planner: the last task's looks and grasps
                # would otherwise count as this one's, its last step as a failed grasp here)
                planners["hsrn_pomdp"].begin_task()
                deviation = (
                    chain_aos(planners["hsrn_pomdp"].plan(truth, task.targets).chain) != reference
                    and chain_aos(ideal.plan(truth, task.targets).chain) == reference
                )
                for name, planner in planners.items():
                    planner.begin_task()  # a belief-tracking planner forgets the last task's looks
                    if given:
                        start = time.perf_counter()
                        chain = planner.plan(observed, given).chain
                        latency[name].append(time.perf_counter() - start)
                    else:
                        chain = ()
                    report = check_chain(srt, [s for s in chain if s.object in srt.ids], task.targets)
                    # a chain that grasps under an object it does not carry knocks it over: not rational
                    one_shot = whole_chain_rational(srt, task.targets, chain) and report.valid
                    if noise_level is not None or make_observer is not None:
                        # the paper's protocol: re-observe and re-decide after every grasp
                        looks = noise_level if make_observer is None else make_observer()
                        loop = closed_loop(planner, truth, task.targets, looks,
                                           np.random.default_rng([seed, scene_index, task_index, 3]),
                                           first_observation=observed, first_chain=chain if given else None)
                        whole, executed, first = loop.aos_ok, loop.executed, loop.first
                        valid, success = loop.valid and loop.complete, loop.task_ok
                    else:  # a fixed (true, observed) pair: one observation, the planned chain
                        whole, executed, first = one_shot, list(chain), chain[0] if chain else None
                        valid = report.valid and report.complete
                        success = valid and not report.misplaced
                    cell = stats[name][task.kind]
                    cell["tasks"] += 1
                    cell["first"] += first_action_rational(srt, task.targets, first)
                    cell["whole"] += whole
                    cell["one_shot"] += one_shot
                    if not deviation:
                        cell["nondev_tasks"] += 1
                        cell["nondev_whole"] += whole
                    cell["grasps"] += len(executed)
                    cell["reference"] += len(reference)
                    cell["valid"] += valid
                    cell["success"] += success
                    if name == "hsrn_pomdp" and observed is truth and not whole:
                        ideal_chain = ideal.plan(observed, given).chain
                        entry = {
                            "scene": scene_index,
                            "task": task_index,
                            "kind": task.kind,
                            "targets": list(task.targets),
                            "chain": _step_list(executed),
                            "reference": [{"object": o, "destination": d} for o, d in sorted(reference.items())],
                            "categories": {o.id: o.category for o in truth.objects},
                        }
                        (deviations if whole_chain_rational(srt, task.targets, ideal_chain) else mismatches).append(entry)
            if progress:
                progress(level, scene_index + 1, len(pairs))
        table = {}
        for name in planners:
            table[name] = {}
            for kind in TASK_KINDS:
                cell = stats[name][kind]
                n = max(cell["tasks"], 1)
                table[name][kind] = {
                    "tasks": cell["tasks"],
                    "AR_f": 100.0 * cell["first"] / n,
                    "AR_w": 100.0 * cell["whole"] / n,
                    "AR_w_excl_deviation_tasks": 100.0 * cell["nondev_whole"] / max(cell["nondev_tasks"], 1),
                    "deviation_tasks": cell["tasks"] - cell["nondev_tasks"],
                    "AR_w_one_shot": 100.0 * cell["one_shot"] / n,
                    "mean_grasps": cell["grasps"] / n,
                    "mean_reference_aos": cell["reference"] / n,
                    "valid_complete": 100.0 * cell["valid"] / n,
                    "task_success": 100.0 * cell["success"] / n,
                }
        levels[level] = {
            "scenes": len(pairs),
            "protocol": "closed_loop" if noise_level is not None or any(len(e) > 2 for e in pairs) else "one_shot",
            "table": table,
            "tasks_with_missed_targets": targets_missed,
            "latency_ms": {
                p: {"p50": 1e3 * float(np.median(v)), "p95": 1e3 * float(np.percentile(v, 95)), "max": 1e3 * float(np.max(v))}
                if v else None
                for p, v in latency.items()
            },
            "pomdp_deviations": deviations,
            "pomdp_mismatches": mismatches,
        }
    return levels


# --------------------------------------------------------------------------- reports


def _fmt(x: float) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.2f}"


def markdown_report(result: dict) -> str:
    lines = ["# Table II: rationality (%) of planning actions", ""]
    lines.append(f"Scenes per level: {result['config']['scenes']}, seed {result['config']['seed']}, "
                 f"objects {result['config']['min_objects']}-{result['config']['max_objects']}; "
                 f"capability files provisional (grasp success rates or the category recalls beside them): "
                 f"{result['config']['capabilities_provisional']}.")
    lines.append("")
    for level, data in result["levels"].items():
        lines.append(f"## Observation: {level}")
        if level in result.get("noise", {}):
            rates = result["noise"][level]["measured"]
            lines.append("Measured argmax corruption: " + ", ".join(f"{k} {100 * v:.1f}%" for k, v in rates.items()))
        lines.append("")
        lines.append("| Planner | ST AR_f | ST AR_w | MT AR_f | MT AR_w | TC AR_f | TC AR_w |")
        lines.append("|---|---|---|---|---|---|---|")
        for name, row in data["table"].items():
            cells = [f"{_fmt(row[k]['AR_f'])} | {_fmt(row[k]['AR_w'])}" for k in TASK_KINDS]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        lines.append("")
        lines.append("| Planner | ST grasps / ref | MT grasps / ref | TC grasps / ref | p50 latency (ms) |")
        lines.append("|---|---|---|---|---|")
        for name, row in data["table"].items():
            grasps = [f"{row[k]['mean_grasps']:.2f} / {row[k]['mean_reference_aos']:.2f}" for k in TASK_KINDS]
            lat = data["latency_ms"][name]
            lines.append(f"| {name} | " + " | ".join(grasps) + f" | {_fmt(lat['p50']) if lat else '-'} |")
        lines.append("")
        protocol = data.get("protocol", "closed_loop")
        lines.append("AR_w above: " + ("closed loop (paper V-B: the first grasp of each plan executed on the true scene, "
                     "the rest observed afresh, re-decided until done)" if protocol == "closed_loop" else
                     "one observation per task, the planned chain") + ". Below: AR_w excluding deliberate deviation "
                     "tasks (the POMDP on the true scene deviates from the principle and an ideal robot does not; same "
                     "task subset for every planner), the one-shot AR_w (chain planned from the first observation alone) "
                     "and task success (every grasp executable, targets and only targets delivered).")
        lines.append("")
        lines.append("| Planner | ST AR_w / excl. dev. | MT AR_w / excl. dev. | TC AR_w / excl. dev. | deviation tasks ST/MT/TC | one-shot AR_w ST/MT/TC | task success ST/MT/TC |")
        lines.append("|---|---|---|---|---|---|---|")
        for name, row in data["table"].items():
            excl = [f"{_fmt(row[k]['AR_w'])} / {_fmt(row[k]['AR_w_excl_deviation_tasks'])}" for k in TASK_KINDS]
            devs = "/".join(str(row[k]["deviation_tasks"]) for k in TASK_KINDS)
            one = "/".join(_fmt(row[k]["AR_w_one_shot"]) for k in TASK_KINDS)
            ok = "/".join(_fmt(row[k]["task_success"]) for k in TASK_KINDS)
            lines.append(f"| {name} | " + " | ".join(excl) + f" | {devs} | {one} | {ok} |")
        lines.append("")
        lines.append(f"{IDEAL_ROBOT_ROW}: hsrn_pomdp with the robot the principle assumes (every grasp succeeds, "
                     "what stably rests on the grasped object stays, no missed detections), so it has no deviation "
                     "tasks; its AR_w is the planner under perception noise alone.")
        lines.append("")
        if data["tasks_with_missed_targets"]:
            lines.append(f"Tasks with a target the detector missed: {data['tasks_with_missed_targets']}.")
        if level == "none":
            lines.append(f"hsrn_pomdp deviations from the principle caused by the grasp-success model: "
                         f"{len(data['pomdp_deviations'])} tasks (listed in table2.json); other mismatches: "
                         f"{len(data['pomdp_mismatches'])}.")
            for d in data["pomdp_deviations"][:10]:
                steps = ", ".join(
                    f"{s['object']}({d['categories'][s['object']]})" + (f"+{s['carries']}" if s["carries"] else "")
                    for s in d["chain"]
                )
                lines.append(f"- scene {d['scene']} {d['kind']} targets {d['targets']}: chain {steps}")
        lines.append("")
    lines.append("## Paper Table II (REGRAD-v2, real HSRN/VMRN perception)")
    lines.append("")
    lines.append("| Row | ST AR_f | ST AR_w | MT AR_f | MT AR_w | TC AR_f | TC AR_w |")
    lines.append("|---|---|---|---|---|---|---|")
    for name, row in PAPER_TABLE_II.items():
        lines.append(f"| {PAPER_ROW_NAMES[name]} ({name}) | " + " | ".join(f"{row[k][0]:.2f} | {row[k][1]:.2f}" for k in TASK_KINDS) + " |")
    lines.append("")
    return "\n".join(lines)


def svg_plot(result: dict, width: int = 720, height: int = 420) -> str:
    """AR_w against noise level, one line per planner and task type (no plotting dependency)."""
    levels = [lv for lv in result["levels"] if lv in NOISE_LEVELS]
    colors = {"traversal": "#d62728", "hsrn_greedy": "#1f77b4", "hsrn_pomdp": "#2ca02c", IDEAL_ROBOT_ROW: "#9467bd"}
    dashes = {"ST": "", "MT": "6,3", "TC": "2,3"}
    left, right, top, bottom = 60, 170, 30, 50
    pw, ph = width - left - right, height - top - bottom

    def x(i: int) -> float:
        return left + (pw * i / max(len(levels) - 1, 1))

    def y(v: float) -> float:
        return top + ph * (1.0 - v / 100.0)

    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" font-family="sans-serif" font-size="12">',
           f'<rect width="{width}" height="{height}" fill="white"/>',
           f'<text x="{left}" y="18" font-size="14">AR_w (%) against perception noise</text>']
    for v in range(0, 101, 20):
        out.append(f'<line x1="{left}" y1="{y(v):.1f}" x2="{left + pw}" y2="{y(v):.1f}" stroke="#ddd"/>')
        out.append(f'<text x="{left - 8}" y="{y(v) + 4:.1f}" text-anchor="end">{v}</text>')
    for i, lv in enumerate(levels):
        out.append(f'<text x="{x(i):.1f}" y="{top + ph + 20}" text-anchor="middle">{lv}</text>')
    row = 0
    for name in PLANNERS:
        for kind in TASK_KINDS:
            pts = [(x(i), y(result["levels"][lv]["table"][name][kind]["AR_w"])) for i, lv in enumerate(levels)]
            path = " ".join(f"{px:.1f},{py:.1f}" for px, py in pts)
            dash = f' stroke-dasharray="{dashes[kind]}"' if dashes[kind] else ""
            out.append(f'<polyline points="{path}" fill="none" stroke="{colors[name]}" stroke-width="2"{dash}/>')
            ly = top + 10 + 18 * row
            out.append(f'<line x1="{left + pw + 15}" y1="{ly}" x2="{left + pw + 45}" y2="{ly}" stroke="{colors[name]}" stroke-width="2"{dash}/>')
            out.append(f'<text x="{left + pw + 50}" y="{ly + 4}">{name} {kind}</text>')
            row += 1
    out.append("</svg>")
    return "\n".join(out)


# --------------------------------------------------------------------------- command


class EvalPlannersCommand(Command):
    """``executive eval planners``: regenerate Table II under ``--out``."""

    help = "reproduce the paper's Table II (AR_f / AR_w of traversal, hsrn_greedy, hsrn_pomdp)"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--out", required=True, help="directory for table2.json, table2.md and ar_w_vs_noise.svg")
        parser.add_argument("--seed", type=int, default=0, help="seed of scenes, tasks and noise (default 0)")
        parser.add_argument("--scenes", type=int, default=300, help="generated scenes per noise level (default 300)")
        parser.add_argument("--noise", default="none,light,moderate,moderate_table1,heavy",
                            help=f"comma-separated noise levels (of {', '.join(NOISE_LEVELS)})")
        parser.add_argument("--min-objects", type=int, default=3)
        parser.add_argument("--max-objects", type=int, default=12)
        parser.add_argument("--pairs", help="JSON file or directory of (true, observed) SceneGraph pairs to evaluate as well")
        parser.add_argument("--success-rates", help="capability file for hsrn_pomdp (default: the simulated UR5e's, "
                                                                  "plugins/robots/sapien_ur5e/grasp_success_rates.json)")
        parser.add_argument("--recall", help="category_recall.json for hsrn_pomdp (default: the packaged one)")
        parser.add_argument("--quiet", action="store_true", help="no progress display")

    def run(self, args: argparse.Namespace) -> int:
        names = [n.strip() for n in args.noise.split(",") if n.strip()]
        unknown = [n for n in names if n not in NOISE_LEVELS]
        if unknown:
            print(f"error: unknown noise level {unknown[0]!r} (levels: {', '.join(NOISE_LEVELS)})", file=sys.stderr)
            return 2
        if args.scenes < 1 or not 1 <= args.min_objects <= args.max_objects:
            print("error: need --scenes >= 1 and 1 <= --min-objects <= --max-objects", file=sys.stderr)
            return 2
        try:
            result = run_evaluation(
                out=Path(args.out), seed=args.seed, scenes=args.scenes, noise=names,
                min_objects=args.min_objects, max_objects=args.max_objects, pairs=args.pairs,
                success_rates_file=args.success_rates, recall_file=args.recall, show_progress=not args.quiet,
            )
        except MessageError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        print(markdown_report(result))
        return 0


def run_evaluation(
    out: Path,
    seed: int = 0,
    scenes: int = 300,
    noise: Iterable[str] = ("none", "light", "moderate", "moderate_table1", "heavy"),
    min_objects: int = 3,
    max_objects: int = 12,
    pairs: str | None = None,
    success_rates_file: str | None = None,
    recall_file: str | None = None,
    show_progress: bool = False,
) -> dict:
    """Run the evaluation and write ``table2.json``, ``table2.md`` and ``ar_w_vs_noise.svg``."""
    generated = generate_scenes(scenes, seed, min_objects, max_objects)
    sources: dict[str, list[tuple[SceneGraph, SceneGraph]]] = {}
    noise_info = {}
    for level_index, name in enumerate(noise):
        level = NOISE_LEVELS[name]
        sources[name] = [(s, observe(s, level, np.random.default_rng([seed, k, 2, level_index if level.stream is None else level.stream]))) for k, s in enumerate(generated)]
        noise_info[name] = {"parameters": level.to_dict(), "measured": corruption_rates(generated, level, seed)}
    if pairs:
        sources["external"] = load_pairs(pairs)
    success_rates_file = success_rates_file or str(UR5E_CAPABILITIES)
    planner = HsrnPomdpPlanner(success_rates_file=success_rates_file, recall_file=recall_file)
    result = {
        "config": {
            "seed": seed, "scenes": scenes, "min_objects": min_objects, "max_objects": max_objects,
            "pairs": str(pairs) if pairs else None,
            "capabilities_provisional": planner.capabilities.provisional,
        },
        "noise": noise_info,
        "levels": evaluate(sources, seed, success_rates_file, recall_file, _progress(show_progress)),
        "paper": PAPER_TABLE_II,
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / "table2.json").write_text(json.dumps(result, indent=2))
    (out / "table2.md").write_text(markdown_report(result))
    (out / "ar_w_vs_noise.svg").write_text(svg_plot(result))
    return result
