"""The shipped learned perception: weights load, stored test frames give their recorded objects and
relations, the plugins answer over the bus and inside a task tree."""

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from executive.hosting import PluginSet
from executive.messages import PAIR_CLASSES
from executive.plugins import load_plugin
from plugins.perception.learned.metrics import ImagePrediction, ImageTruth, match_detections
from plugins.perception.learned.plugin import LEARNED_PLUGINS

FRAMES = Path(__file__).resolve().parent / "data" / "perception"
CASES = json.loads((FRAMES / "cases.json").read_text())["cases"]
THREE = np.array([0, 1, 0, 1, 2])


@pytest.fixture(scope="module")
def plugins():
    return {name: cls() for name, cls in LEARNED_PLUGINS.items()}


def _frame(case):
    bgr = cv2.imread(str(FRAMES / case["image"]), cv2.IMREAD_COLOR)
    return np.ascontiguousarray(bgr[..., ::-1])


def _truth(case):
    objs = case["truth"]["objects"]
    return ImageTruth(np.array([o["bbox"] for o in objs], dtype=float), [o["category"] for o in objs],
                      np.array(case["truth"]["pair_matrix"]))


def _agreement(graph, truth, reading):
    """Found share of the true objects, and the share of pairs among found objects whose relation is right."""
    n = len(graph.objects)
    pred = ImagePrediction(np.array([o.bbox for o in graph.objects], dtype=float).reshape(n, 4),
                           [o.category for o in graph.objects], np.array([o.score for o in graph.objects]),
                           graph.pair_probs.probs.argmax(axis=2) if n else np.zeros((0, 0), int))
    match = match_detections(pred, truth)
    found = [k for k in range(n) if match[k] >= 0]
    right = total = 0
    for a in found:
        for b in found:
            if a < b:
                p, t = pred.pair_labels[a, b], truth.pair_matrix[match[a], match[b]]
                if reading == "three":
                    p, t = THREE[p], THREE[t]
                right += int(p == t)
                total += 1
    return len(set(match[match >= 0])) / len(truth.categories), right / max(total, 1)


@pytest.mark.parametrize("name", list(LEARNED_PLUGINS))
def test_shipped_weights_find_the_recorded_objects_and_relations(plugins, name):
    found, right = [], []
    for case in CASES:
        graph = plugins[name].perceive_image(_frame(case))
        f, r = _agreement(graph, _truth(case), "five" if name == "hsrn" else "three")
        found.append(f)
        right.append(r)
    # measured on these frames with the shipped weights: see docs/results.md (Table I)
    assert min(found) >= 0.75 and np.mean(found) >= 0.9, found
    assert np.mean(right) >= 0.85, right


def test_hsrn_tells_stable_from_weak_support_on_the_stored_frames(plugins):
    hits = total = 0
    for case in CASES:
        graph = plugins["hsrn"].perceive_image(_frame(case))
        truth = _truth(case)
        n = len(graph.objects)
        pred = ImagePrediction(np.array([o.bbox for o in graph.objects], dtype=float).reshape(n, 4),
                               [o.category for o in graph.objects], np.array([o.score for o in graph.objects]),
                               graph.pair_probs.probs.argmax(axis=2))
        match = match_detections(pred, truth)
        for a in range(n):
            for b in range(n):
                if a != b and match[a] >= 0 and match[b] >= 0:
                    t = truth.pair_matrix[match[a], match[b]]
                    if PAIR_CLASSES[t] in ("np", "op"):  # a true supporter: is its kind read right?
                        total += 1
                        hits += int(pred.pair_labels[a, b] == t)
    assert total >= 5 and hits / total >= 0.7, (hits, total)


def test_three_class_plugins_fill_only_ordinary_support(plugins):
    graph = plugins["vmrn"].perceive_image(_frame(CASES[0]))
    probs = graph.pair_probs.probs
    assert probs.shape[2] == 5
    assert np.allclose(probs[..., [PAIR_CLASSES.index("np"), PAIR_CLASSES.index("nc")]], 0.0)
    assert all(r.kind == "weak" for r in graph.relations)
    assert not plugins["vmrn"].READS_STABILITY and plugins["hsrn"].READS_STABILITY


def test_the_plugins_are_found_by_name_and_answer_over_the_bus():
    from tests.doubles.image_robot import ImageRobot

    assert type(load_plugin("perception", "hsrn")).__name__ == "HsrnPerception"
    robot = ImageRobot("test_s000000_v0.png")
    with PluginSet.start({"robot": "ImageRobot", "perception": "hsrn"}, instances={"robot": robot}) as calls:
        observation = calls.call("robot", "observe")
        scene = calls.call("perception", "perceive", observation)
    categories = sorted(o.category for o in scene.objects)
    truth = sorted(o["category"] for o in CASES[0]["truth"]["objects"])
    assert scene.pair_probs is not None and len(categories) >= len(truth) - 2
    assert set(categories) <= set(truth) | {"cup", "mug", "glass"}


def test_a_task_tree_fetches_a_target_on_learned_perception(run_cli, tmp_path):
    result = run_cli("run", "trees/single_target.xml", "--targets", "apple", "--robot",
                     "tests.doubles.image_robot:ImageRobot", "--perception", "hsrn", "--planner", "hsrn_pomdp",
                     "--out", str(tmp_path), timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "SUCCESS"
    assert summary.get("privileged_plugins", []) == []
    plan = json.loads(sorted((tmp_path / "steps").glob("plan_*.json"))[0].read_text())
    assert "apple" in {o["category"] for o in plan["scene"]["objects"]}


def test_the_learned_perceptions_hand_their_measured_recall_to_the_planner():
    from executive.plugins import with_perception_recall
    from plugins.planners.capabilities import Capabilities

    files = {cls.RECALL_FILE for cls in LEARNED_PLUGINS.values()}
    assert len(files) == 1  # one detector, one recall
    recall_file = files.pop()
    data = json.loads(recall_file.read_text())
    assert data["measured"] is True and all(0.0 < r <= 1.0 for r in data["categories"].values())
    options = with_perception_recall({"perception": "hsrn", "planner": "hsrn_pomdp", "robot": "sapien_ur5e"}, {})
    assert options["planner"]["recall_file"] == str(recall_file)
    capabilities = Capabilities.load(None, options["planner"]["recall_file"])
    assert capabilities.recall("bowl") == data["categories"]["bowl"] < 0.9  # the detector's weakest
    # the oracle measured nothing: the planner keeps its packaged default
    assert "recall_file" not in with_perception_recall({"perception": "oracle", "planner": "hsrn_pomdp"}, {}).get(
        "planner", {})
