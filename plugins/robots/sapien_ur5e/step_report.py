"""Per-step records of an episode (the paper's Fig. 7): image with detections, SRT, grasp, chain.

:func:`draw_step` composes one panel: the camera image with every object's box and id, the
stacking relation tree drawn as arrows from parent to child (solid = stable, dashed = weak), the
grasped box highlighted, and a side column with the chosen grasp, the remaining decision chain
and the result.  The robot plugin calls it with what it knows (its observation, its ground-truth
SRT and the action it was sent, :func:`write_robot_step`); the executive, which also holds the
perceived scene and the planner's whole chain, can call it with those.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Sequence

import cv2
import numpy as np

from executive.messages import MessageError, Plan, SceneGraph

__all__ = ["draw_step", "chain_lines", "write_robot_step"]

_GREEN = (40, 200, 60)
_ORANGE = (255, 150, 0)
_WHITE = (255, 255, 255)
_GREY = (170, 170, 170)
_RED = (230, 50, 50)


def _centre(bbox) -> tuple[int, int]:
    return int((bbox[0] + bbox[2]) / 2), int((bbox[1] + bbox[3]) / 2)


def _dashed(image, p0, p1, colour, thickness=2, dash=8) -> None:
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    length = float(np.linalg.norm(p1 - p0))
    n = max(1, int(length // dash))
    for k in range(0, n, 2):
        a = p0 + (p1 - p0) * k / n
        b = p0 + (p1 - p0) * min(k + 1, n) / n
        cv2.line(image, tuple(map(int, a)), tuple(map(int, b)), colour, thickness, cv2.LINE_AA)


def chain_lines(chain: Sequence[Any], categories: dict[int, str] | None = None) -> list[str]:
    """Plan steps (GraspStep or dicts) as short lines: ``1. bowl#3 -> target (+ spoon#4)``."""
    categories = categories or {}
    lines = []
    for k, step in enumerate(chain, 1):
        data = step.to_dict() if hasattr(step, "to_dict") else dict(step)
        name = f"{categories.get(data['object'], 'obj')}#{data['object']}"
        carried = ", ".join(f"{categories.get(c, 'obj')}#{c}" for c in data.get("carries", []))
        lines.append(f"{k}. {name} -> {data['destination']}" + (f" (+ {carried})" if carried else ""))
    return lines


def draw_step(rgb: np.ndarray, scene: Any = None, *, highlight=None, title: str = "", lines: Sequence[str] = (),
              panel_width: int = 340) -> np.ndarray:
    """One Fig. 7 panel as an RGB uint8 image (the camera image plus a text column on its right)."""
    image = np.ascontiguousarray(rgb.copy())
    scale = max(0.35, image.shape[0] / 900)
    if scene is not None:
        boxes = {o.id: o.bbox for o in scene.objects if o.bbox is not None}
        for o in scene.objects:
            if o.bbox is None:
                continue
            x1, y1, x2, y2 = map(int, o.bbox)
            cv2.rectangle(image, (x1, y1), (x2, y2), _GREY, 1)
            label = f"{o.id}:{o.category}" + ("" if o.score >= 1.0 else f" {o.score:.2f}")
            cv2.putText(image, label, (x1 + 2, max(10, y1 + 12)), cv2.FONT_HERSHEY_SIMPLEX, scale, _WHITE, 1, cv2.LINE_AA)
        for r in scene.relations:
            if r.parent in boxes and r.child in boxes:
                a, b = _centre(boxes[r.parent]), _centre(boxes[r.child])
                if r.kind == "stable":
                    cv2.arrowedLine(image, a, b, _GREEN, 2, cv2.LINE_AA, tipLength=0.15)
                else:
                    _dashed(image, a, b, _ORANGE)
                    cv2.circle(image, b, 4, _ORANGE, -1)
    if highlight is not None:
        x1, y1, x2, y2 = map(int, highlight)
        cv2.rectangle(image, (x1, y1), (x2, y2), _RED, 2)
    panel = np.full((image.shape[0], panel_width, 3), 30, dtype=np.uint8)
    y = 18
    for text in ([title] if title else []) + list(lines):
        for chunk in [text[i:i + 40] for i in range(0, max(len(text), 1), 40)]:
            cv2.putText(panel, chunk, (6, y), cv2.FONT_HERSHEY_SIMPLEX, 0.42, _WHITE, 1, cv2.LINE_AA)
            y += 16
    return np.concatenate([image, panel], axis=1)


PERCEIVED_SCENE_FILE = "current_scene.json"  # written by the executive when a Plan node succeeds
PLAN_FILE = "current_plan.json"


def _read_perceived(steps: Path):
    """The executive's latest perceived SceneGraph and Plan in ``steps/``, when it writes them."""
    try:
        scene = SceneGraph.load(steps / PERCEIVED_SCENE_FILE)
        plan = Plan.from_dict(json.loads((steps / PLAN_FILE).read_text()))
    except (MessageError, OSError, ValueError):
        return None, None
    return scene, plan


def write_robot_step(report_dir: Path, step: int, observation, truth, action, result, detail: dict, seed=None) -> Path:
    """The robot's record of one executed grasp: ``steps/step_NNN.png`` + a JSON line.

    The panel shows the perceived detections, SRT and the planner's chain when the executive
    left them in ``steps/current_scene.json`` / ``current_plan.json`` for this grasp; otherwise
    the simulator's ground-truth SRT (marked privileged) and the action alone.
    """
    steps = Path(report_dir) / "steps"
    steps.mkdir(parents=True, exist_ok=True)
    scene, plan = _read_perceived(steps)
    if plan is not None and (plan.first is None or plan.first.object != action.object):
        scene, plan = None, None  # stale: not the plan this grasp came from
    record = {"step": step, "seed": seed, "observation_stamp": None if observation is None else observation.stamp,
              "ground_truth_srt": None if truth is None else truth.to_dict(), "result": result.to_dict(),
              "perceived_scene": None if scene is None else scene.to_dict(),
              "plan": None if plan is None else plan.to_dict(), **detail}
    with (steps / "robot_steps.jsonl").open("a") as log:
        log.write(json.dumps(record, default=str) + "\n")
    path = steps / f"step_{step:03d}.png"
    if observation is not None:
        shown = scene if scene is not None else truth
        categories = {} if shown is None else {o.id: o.category for o in shown.objects}
        grasp = detail.get("grasp", {})
        lines = [f"grasp: {action.category} (perception id {action.object}) -> {action.destination}",
                 f"carries: {list(action.carries) or 'nothing'}",
                 f"approach: {grasp.get('kind', '-')}",
                 f"result: {'success' if result.success else 'FAILED'} in {result.duration_s:.1f} s sim",
                 f"moved: {', '.join(result.moved) or 'nothing'}"]
        if result.failure_reason:
            lines.append(f"why: {result.failure_reason}")
        if plan is not None:
            lines.append(f"chain ({plan.planner}):")
            lines += ["  " + line for line in chain_lines(plan.chain, categories)]
            lines.append("SRT, perceived (most likely):")
        else:
            lines.append("SRT, simulator truth (privileged):")
        for r in shown.relations if shown is not None else ():
            p = shown.relation_probability(r)
            lines.append(f"  {categories.get(r.parent, r.parent)}#{r.parent} supports {categories.get(r.child, r.child)}#{r.child} "
                         f"({r.kind}" + ("" if p is None else f" {p:.2f}") + ")")
        panel = draw_step(observation.rgb, shown, highlight=action.bbox, title=f"step {step}", lines=lines)
        cv2.imwrite(str(path), cv2.cvtColor(panel, cv2.COLOR_RGB2BGR))
    return path
