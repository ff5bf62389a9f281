"""What Table III's episodes came to: per-look perception scores, failure causes, the table and its savings.

A look is scored against the simulator's truth of the same frame (:func:`score_look`); a failed
episode is put down to one cause (:func:`failure_class`); episodes are summarised per task and
system and the time one system saves against another is computed over every episode and over
the scenes both completed; the table's plot and its web page (:func:`write_index`).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from plugins.perception.noise import NONE, true_pair_classes

from .noise_calibration import match_detections

__all__ = ["FAILURE_CLASSES", "failure_cause", "failure_class", "perception_errors", "score_look", "write_index"]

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


def failure_class(episode: dict) -> str:
    """What a failed episode failed on, from its tree failures and its looks' errors, in this order:

    - a grasp of a detection that matches no true object: perception, phantom object;
    - the run stopped on a grasp (failed, given up, or the budget spent on failed grasps):
      grasping;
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
    if episode["status"] != "SUCCESS" and last and last[-1].startswith(("ExecuteGrasp", "GraspNotAbandoned")):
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
    import base64
    import html

    rows = []
    for e in episodes:
        name = f"scene{e['seed']:02d}_{e['task']}_{e['planner']}"
        page = out / "episodes" / name / "index.html"
        link = f'<a href="episodes/{html.escape(name)}/index.html">{html.escape(name)}</a>' if page.is_file() else html.escape(name)
        verdict = "success" if e["success"] else f"FAILED ({failure_class(e)})"
        rows.append(f"<tr><td>{link}</td><td>{verdict}</td><td>{e['grasps']}</td><td>{e['sim_s']}</td></tr>")
    plot = out / "table3.png"
    image = (f'<img src="data:image/png;base64,{base64.b64encode(plot.read_bytes()).decode()}" alt="table3">'
             if plot.is_file() else "")
    text = "\n".join(markdown)
    page = ("<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>Table III</title><style>"
            "body{font-family:sans-serif;margin:1.5em}td,th{border:1px solid #ccc;padding:2px 8px}"
            "table{border-collapse:collapse}pre{white-space:pre-wrap}</style></head><body>"
            f"<pre>{html.escape(text)}</pre>{image}<h2>Episodes</h2><table><tr><th>episode</th><th>result</th>"
            f"<th>grasps</th><th>sim s</th></tr>{''.join(rows)}</table></body></html>\n")
    (out / "index.html").write_text(page)
