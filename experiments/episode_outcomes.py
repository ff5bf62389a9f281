"""What Table III's episodes came to: per-look perception scores, failure causes, the table and its savings.

A look is scored against the simulator's truth of the same frame (:func:`score_look`); a failed
episode is put down to one cause (:func:`failure_class`); episodes are summarised per task and
system and the time one system saves against another is computed over every episode and over
the scenes both completed; the table's files, plot and web page (:func:`write_table3`,
:func:`write_index`).
"""

from __future__ import annotations

import html
import json
import re
from pathlib import Path

import numpy as np

from executive.report import embedded_image
from plugins.perception.noise import NONE, true_pair_classes

from .noise_calibration import match_detections

__all__ = ["FAILURE_CLASSES", "failure_cause", "failure_class", "perception_errors", "score_look", "write_index",
           "write_table3"]

HELD_HEIGHT = 0.25  # m above the table: no tableware stands this high, a held one is


def score_look(truth, scene) -> dict:
    """Perception errors of one look: missed true objects, unmatched detections, wrong pair classes."""
    match = match_detections(truth, scene)
    matched = {scene.objects[a].id: truth.objects[k].id for a, k in enumerate(match) if k is not None}
    true_classes, seen = true_pair_classes(truth), true_pair_classes(scene)
    index = {o.id: k for k, o in enumerate(truth.objects)}
    wrong = []
    for a in range(len(scene.objects)):
        for b in range(a + 1, len(scene.objects)):
            ia, ib = matched.get(scene.objects[a].id), matched.get(scene.objects[b].id)
            if ia is not None and ib is not None and int(seen[a, b]) != int(true_classes[index[ia], index[ib]]):
                wrong.append([ia, ib])
    return {
        "visible": sorted(o.id for o in truth.objects),  # the true objects in this frame
        "missed": sorted(o.id for o in truth.objects if o.id not in matched.values()),
        "phantom": sorted(o.id for o in scene.objects if o.id not in matched),
        "wrong_relations": wrong,
        "matched": {str(k): v for k, v in matched.items()},
        "related_pairs": int(np.sum(np.triu(true_classes != NONE, 1))),
    }


def summarise(episodes: list[dict], tasks, planners) -> dict:
    table: dict = {}
    for task in tasks:
        for planner in planners:
            rows = [e for e in episodes if e["task"] == task and e["planner"] == planner]
            if not rows:
                continue
            table.setdefault(task, {})[planner] = {
                "episodes": len(rows),
                "successes": sum(e["success"] for e in rows),
                "success_rate": round(sum(e["success"] for e in rows) / len(rows), 3),
                # the targets delivered and nothing else put with them (a non-target carried along
                # into the target area, say the outer bowl of a nest, spoils the task for a person)
                "clean_successes": sum(e["success"] and not e.get("non_targets_in_target_area") for e in rows),
                "mean_grasps": round(float(np.mean([e["grasps"] or 0 for e in rows])), 2),
                "mean_ideal_grasps": round(float(np.mean([e.get("ideal_grasps", 0) for e in rows])), 2),
                "mean_sim_s": round(float(np.mean([e["sim_s"] for e in rows])), 1),
                "mean_wall_s": round(float(np.mean([e["wall_s"] for e in rows])), 1),
            }
    return table


def percent_saved(ours_s: float, baseline_s: float) -> float:
    return round(100 * (1 - ours_s / baseline_s), 2)


def time_saving(table: dict, ours: str, baseline: str, key: str = "mean_sim_s") -> dict:
    out = {}
    for task, by_planner in table.items():
        if ours in by_planner and baseline in by_planner and by_planner[baseline][key] > 0:
            out[task] = percent_saved(by_planner[ours][key], by_planner[baseline][key])
    if out:
        out["mean"] = round(float(np.mean(list(out.values()))), 2)
    return out


def failure_cause(episode: dict) -> str:
    """One line for a failed episode: which, and why (the tree's last failure, or what was not delivered)."""
    head = f"scene {episode['seed']} {episode['task']} {episode['planner']} ({episode['grasps']} grasps)"
    if episode["status"] != "SUCCESS":
        reason = episode["failures"][-1] if episode["failures"] else "no failure recorded"
        # the guard's message repeats up the tree; the grasp or tracking failure before it says why
        specific = [f for f in episode["failures"] if not f.startswith("GraspBudgetLeft")]
        if specific and reason.startswith("GraspBudgetLeft"):
            reason = f"grasp budget used up; before: {specific[-1]}"
        # name the object a grasp failure is about (ids are the scene's, names say the category)
        match = re.search(r"object (\d+)", reason)
        name = episode.get("objects", {}).get(match.group(1)) if match else None
        return f"{head}: {reason}" + (f" [{name}]" if name else "")
    names = {k: v for k, v in episode["placements"].items() if v != "target"}
    left = [f"{name} at height {xyz[2]:.2f} m" + (" (hanging in the gripper)" if xyz[2] > HELD_HEIGHT else "")
            for name, xyz in episode.get("targets_left_at", {}).items()]
    return (f"{head}: the tree finished, but not every target is in the target area (placed elsewhere: "
            f"{names or 'nothing'}; not placed: {', '.join(left) or 'none'})")


FAILURE_CLASSES = ("grasping", "perception: missed object", "perception: phantom object",
                   "perception: wrong relation", "out of the camera's view", "planning")


# tree failures that end a run on a grasp: a failed or given-up grasp, or a plan left with only
# what the robot gave up on (the Plan node's two reasons)
GRASP_FAILURES = ("ExecuteGrasp", "GraspNotAbandoned", "Plan: the robot gave up", "Plan: the plan begins with")


def failure_class(episode: dict) -> str:
    """What a failed episode failed on, from its tree failures and its looks' errors, in this order:

    - a grasp of a detection that matches no true object: perception, phantom object;
    - the run stopped on a grasp (failed, given up, only given-up objects left to plan, or the
      budget spent on failed grasps): grasping;
    - a target was lost by the target tracking, or missed by a look (never found, or the table
      reported clear with it on it): perception, missed object;
    - a look got a relation wrong between true objects: perception, wrong relation;
    - a target left undelivered was not in the camera's frame at the last look (pushed or
      knocked out of view): out of the camera's view;
    - else: planning (the plan, right perception given, did not fetch the targets).
    """
    looks = episode.get("looks", [])
    failures = episode.get("failures", [])
    for grasp in episode.get("grasp_log", []):
        if not grasp["success"] and 0 <= grasp["look"] < len(looks) and grasp["object"] in looks[grasp["look"]]["phantom"]:
            return FAILURE_CLASSES[2]
    last = [f for f in failures if not f.startswith("GraspBudgetLeft")]
    if episode["status"] != "SUCCESS" and last and last[-1].startswith(GRASP_FAILURES):
        return FAILURE_CLASSES[0]
    targets = set(episode.get("target_ids", []))
    lost = episode["status"] != "SUCCESS" and last and last[-1].startswith("UpdateTargets")
    if lost or any(targets & set(look["missed"]) for look in looks):
        return FAILURE_CLASSES[1]
    if any(look["wrong_relations"] for look in looks):
        return FAILURE_CLASSES[3]
    delivered = {int(k) for k, v in episode.get("placements_by_id", {}).items() if v == "target"}
    if looks and "visible" in looks[-1] and (targets - delivered) - set(looks[-1]["visible"]):
        return FAILURE_CLASSES[4]
    return FAILURE_CLASSES[5]


def perception_errors(episodes: list[dict]) -> dict:
    """Per system: looks, and the share of looks that missed an object, saw a phantom, or got a relation wrong."""
    out: dict = {}
    for system in dict.fromkeys(e["planner"] for e in episodes):
        looks = [look for e in episodes if e["planner"] == system for look in e.get("looks", [])]
        if not looks:
            continue
        related = sum(look["related_pairs"] for look in looks)
        out[system] = {
            "looks": len(looks),
            "looks_with_a_missed_object": round(sum(bool(look["missed"]) for look in looks) / len(looks), 3),
            "looks_with_a_phantom": round(sum(bool(look["phantom"]) for look in looks) / len(looks), 3),
            "looks_with_a_wrong_relation": round(sum(bool(look["wrong_relations"]) for look in looks) / len(looks), 3),
            "wrong_pairs_per_true_relation": round(sum(len(look["wrong_relations"]) for look in looks) / max(related, 1), 3),
        }
    return out


def paired_saving(episodes: list[dict], tasks, ours: str, baseline: str) -> dict:
    """Time saved on the scenes where both planners succeeded: the same task done both ways.

    The plain saving compares means over every episode, so a failed episode (the grasp budget
    used up) weighs in with whatever time it spent; this one compares completed tasks only.
    """
    out: dict = {}
    for task in tasks:
        done = {(e["planner"], e["seed"]): e["sim_s"] for e in episodes if e["task"] == task and e["success"]}
        seeds = sorted(seed for planner, seed in done if planner == ours and (baseline, seed) in done)
        if not seeds:
            continue
        a = float(np.mean([done[(ours, s)] for s in seeds]))
        b = float(np.mean([done[(baseline, s)] for s in seeds]))
        out[task] = {"scenes": len(seeds), "percent": percent_saved(a, b) if b > 0 else None,
                     "mean_sim_s": {ours: round(a, 1), baseline: round(b, 1)}}
    values = [v["percent"] for v in out.values() if v["percent"] is not None]
    if values:
        out["mean"] = round(float(np.mean(values)), 2)
    return out


SPREAD_PARTS = 3  # disjoint scene subsets a large run's spread is shown over
SPREAD_MIN_SCENES = 8  # per subset; smaller runs show no spread


def subset_spread(episodes: list[dict], seeds, tasks, planners, ours: str, baselines) -> dict:
    """The table over :data:`SPREAD_PARTS` disjoint runs of consecutive scenes (e.g. 48 -> 3 x 16):
    per task and system the successes and mean simulated time of each part, and the time ``ours``
    saves against each of ``baselines`` in each. Empty when a part would hold fewer than
    SPREAD_MIN_SCENES scenes."""
    baselines = [baselines] if isinstance(baselines, str) else list(baselines)
    seeds = sorted(seeds)
    size = len(seeds) // SPREAD_PARTS
    if size < SPREAD_MIN_SCENES:
        return {}
    parts = [seeds[k * size:(k + 1) * size] for k in range(SPREAD_PARTS)]
    tables = [summarise([e for e in episodes if e["seed"] in set(part)], tasks, planners) for part in parts]
    cells = {task: {planner: {"successes": [t.get(task, {}).get(planner, {}).get("successes") for t in tables],
                              "mean_sim_s": [t.get(task, {}).get(planner, {}).get("mean_sim_s") for t in tables]}
                    for planner in planners} for task in tasks}
    return {"scenes": [[part[0], part[-1]] for part in parts], "per_part": size, "cells": cells,
            "time_saving_percent": {base: [time_saving(t, ours, base) for t in tables] for base in baselines}}


def plot_table(path: Path, table: dict, planners, perception: str = "oracle") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = list(table)
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4))
    width = 0.8 / max(len(planners), 1)
    for ax, (key, label) in zip(axes, (("success_rate", "success rate"), ("mean_grasps", "mean grasps"),
                                       ("mean_sim_s", "mean time (sim s)"))):
        for k, planner in enumerate(planners):
            values = [table[t].get(planner, {}).get(key, 0) for t in tasks]
            ax.bar(np.arange(len(tasks)) + k * width, values, width, label=planner)
        ax.set_xticks(np.arange(len(tasks)) + width * (len(planners) - 1) / 2)
        ax.set_xticklabels(tasks)
        ax.set_title(label)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"Closed-loop episodes, simulated UR5e; perception: {perception}", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_index(out: Path, markdown: list[str], episodes: list[dict]) -> None:
    """``OUT/index.html``: the table, its plot, and every episode with a link to its own page."""
    rows = []
    for e in episodes:
        name = f"scene{e['seed']:02d}_{e['task']}_{e['planner']}"
        page = out / "episodes" / name / "index.html"
        link = f'<a href="episodes/{html.escape(name)}/index.html">{html.escape(name)}</a>' if page.is_file() else html.escape(name)
        verdict = "success" if e["success"] else f"FAILED ({failure_class(e)})"
        rows.append(f"<tr><td>{link}</td><td>{verdict}</td><td>{e['grasps']}</td><td>{e['sim_s']}</td></tr>")
    plot = out / "table3.png"
    image = embedded_image(plot) if plot.is_file() else ""
    text = "\n".join(markdown)
    page = ("<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>Table III</title><style>"
            "body{font-family:sans-serif;margin:1.5em}td,th{border:1px solid #ccc;padding:2px 8px}"
            "table{border-collapse:collapse}pre{white-space:pre-wrap}</style></head><body>"
            f"<pre>{html.escape(text)}</pre>{image}<h2>Episodes</h2><table><tr><th>episode</th><th>result</th>"
            f"<th>grasps</th><th>sim s</th></tr>{''.join(rows)}</table></body></html>\n")
    (out / "index.html").write_text(page)


def write_table3(args, episodes, tasks, planners, wall: float, privileged=("oracle",), systems=None,
                 peak_mb: float | None = None, merged_from=None, fleet=None, selected_from=None) -> None:
    """``table3.json``, ``table3.md``, ``table3.png`` and ``index.html`` under ``args.out`` from ``episodes``.

    ``args``: the run's settings (noise, scenes, seed, scene_seeds, shard, objects, scene_set,
    success_rates, max_grasps, image_size); a merge passes its runs' summed wall time, largest
    peak memory and folders, and how many scenes they held where it kept fewer.
    """
    import resource

    systems = systems or {p: ("oracle", p) for p in planners}
    ours = next((s for s in reversed(planners) if systems[s][1] == "hsrn_pomdp"), planners[-1])
    baselines = [s for s in planners if s != ours]
    table = summarise(episodes, tasks, planners)
    base = baselines[0] if baselines else ours
    saving = time_saving(table, ours, base)
    ideal_saving = time_saving(table, ours, base, "mean_ideal_grasps")
    paired = paired_saving(episodes, tasks, ours, base)
    against = {b: {"time_saving_percent": time_saving(table, ours, b),
                   "time_saving_on_scenes_both_completed": paired_saving(episodes, tasks, ours, b)} for b in baselines}
    causes = {s: {c: sum(1 for e in episodes if e["planner"] == s and not e["success"] and failure_class(e) == c)
                  for c in FAILURE_CLASSES} for s in planners}
    errors = perception_errors(episodes)
    if peak_mb is None:
        peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    perception_note = ", ".join(f"{p}{' (PRIVILEGED: simulator ground truth through the noise model)' if p in privileged else ''}"
                                for p in dict.fromkeys(v[0] for v in systems.values()))
    result = {"perception": perception_note, "systems": {k: list(v) for k, v in systems.items()},
              "ours": ours, "against": against, "failure_causes": causes, "perception_errors": errors,
              "noise": args.noise,
              "scenes": args.scenes, "first_seed": args.seed, "scene_seeds": list(args.scene_seeds),
              "shard": args.shard, "tasks": list(tasks), "max_grasps": args.max_grasps,
              "image_size": args.image_size, "privileged": sorted(privileged),
              "success_rates": str(args.success_rates),
              "objects": args.objects, "scene_set": args.scene_set, "table": table, "time_saving_percent_vs_traversal": saving,
              "time_saving_on_scenes_both_completed": paired,
              "grasps_saved_with_an_ideal_robot_percent": ideal_saving,
              "wall_s": round(wall, 1), "episodes": len(episodes),
              "wall_s_per_episode": round(wall / max(len(episodes), 1), 1), "peak_rss_mb": round(peak_mb, 1)}
    if merged_from:
        result["merged_from"] = list(merged_from)
    if selected_from:
        result["selected_from_scenes"] = selected_from
    spread = subset_spread(episodes, args.scene_seeds, tasks, planners, ours, baselines) if baselines else {}
    if spread:
        result["subsets"] = spread
    if fleet:
        result["fleet"] = fleet
    (args.out / "table3.json").write_text(json.dumps(result, indent=2))
    seeds = list(args.scene_seeds)
    if args.shard:
        scenes = (f"scenes {', '.join(map(str, seeds))} of {args.objects} objects (shard {args.shard} of "
                  f"{args.scenes} from seed {args.seed})")
    elif seeds == list(range(args.seed, args.seed + len(seeds))):
        scenes = f"{args.scenes} scenes of {args.objects} objects from seed {args.seed}"
    else:
        scenes = f"scenes {', '.join(map(str, seeds))} of {args.objects} objects"
    if selected_from:
        scenes += (f" (taken from {'a run' if len(merged_from or ()) < 2 else 'runs'} of {selected_from} scenes; "
                   f"wall time its share)")
    elif merged_from:
        scenes += f" (merged from {len(merged_from)} runs)"
    lines = ["# Table III: closed-loop episodes (simulated UR5e)", "",
             f"Perception: **{perception_note}**" + (f", oracle noise {args.noise}. " if privileged else ". ") +
             f"{scenes}, scene set "
             f"`{args.scene_set}`; HSRN success rates: "
             f"{result['success_rates']}; detection recall (hsrn_pomdp's observation model, the target "
             f"tracking): the perception's measured one where it has one, else the planner's packaged one; "
             f"wall time {wall:.0f} s ({result['wall_s_per_episode']} s per episode), "
             f"peak RSS {peak_mb:.0f} MB.", "",
             "| task | planner | success | clean success | mean grasps | mean time (sim s) | mean wall s "
             "| grasps, ideal robot |",
             "|---|---|---|---|---|---|---|---|"]
    for task, by_planner in table.items():
        for planner, row in by_planner.items():
            lines.append(f"| {task} | {planner} | {row['successes']}/{row['episodes']} | "
                         f"{row['clean_successes']}/{row['episodes']} | {row['mean_grasps']} | "
                         f"{row['mean_sim_s']} | {row['mean_wall_s']} | {row['mean_ideal_grasps']} |")
    lines += ["", "Success: every target in the target area and the tree reports success; clean success: and no "
              "non-target in the target area. Grasps, ideal robot: what the same planner needs on the same "
              "scene when every grasp holds and exactly what rests stably on the grasped object comes along."]
    for b in baselines:
        if against[b]["time_saving_percent"]:
            lines += ["", f"Time saved by {ours} vs {b} (%): "
                      + ", ".join(f"{k} {v}" for k, v in against[b]["time_saving_percent"].items())]
    if ideal_saving:
        lines += ["", f"Grasps {ours} saves vs {base} with an ideal robot (%, the plans alone): "
                  + ", ".join(f"{k} {v}" for k, v in ideal_saving.items())]
    if paired:
        cells = [f"{k} {v['percent']} ({v['scenes']} scenes)" for k, v in paired.items() if k != "mean"]
        lines += ["", "On the scenes both completed (%): " + ", ".join(cells)
                  + (f", mean {paired['mean']}" if "mean" in paired else "")]
    if spread:
        names = [f"scenes {a}-{b}" for a, b in spread["scenes"]]
        lines += ["", f"## Spread over {SPREAD_PARTS} disjoint runs of {spread['per_part']} scenes", "",
                  "| task | planner | " + " | ".join(f"success, {n}" for n in names) + " | "
                  + " | ".join(f"sim s, {n}" for n in names) + " |", "|---|---|" + "---|" * (2 * len(names))]
        for task, by_planner in spread["cells"].items():
            for planner, cell in by_planner.items():
                lines.append(f"| {task} | {planner} | " + " | ".join(f"{v}/{spread['per_part']}" for v in cell["successes"])
                             + " | " + " | ".join(str(v) for v in cell["mean_sim_s"]) + " |")
        for against_base, savings in spread["time_saving_percent"].items():
            lines += ["", f"Time saved by {ours} vs {against_base} (%), per run: "
                      + "; ".join(f"{n}: " + ", ".join(f"{k} {v}" for k, v in saving.items())
                                  for n, saving in zip(names, savings))]
    lines += ["", "## Failure causes (failed episodes)", "", "| system | " + " | ".join(FAILURE_CLASSES) + " |",
              "|---|" + "---|" * len(FAILURE_CLASSES)]
    lines += [f"| {s} | " + " | ".join(str(causes[s][c]) for c in FAILURE_CLASSES) + " |" for s in planners]
    if errors:
        lines += ["", "## Perception errors per look (against the simulator's truth)", "",
                  "| system | looks | missed an object | a phantom | a wrong relation | wrong pairs per true relation |",
                  "|---|---|---|---|---|---|"]
        lines += [f"| {s} | {v['looks']} | {v['looks_with_a_missed_object']:.1%} | {v['looks_with_a_phantom']:.1%} | "
                  f"{v['looks_with_a_wrong_relation']:.1%} | {v['wrong_pairs_per_true_relation']:.3f} |"
                  for s, v in errors.items()]
    failed = [e for e in episodes if not e["success"]]
    if failed:
        lines += ["", "## Failed episodes", ""] + [f"- {failure_cause(e)} ({failure_class(e)})" for e in failed]
    (args.out / "table3.md").write_text("\n".join(lines) + "\n")
    if table:
        plot_table(args.out / "table3.png", table, planners, perception_note)
    write_index(args.out, lines, episodes)
    print(json.dumps({"out": str(args.out), "table": table, "saving": saving, "wall_s": round(wall, 1)}))
