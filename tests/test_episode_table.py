"""Table III on whole systems: ``executive eval episodes --systems PERCEPTION+PLANNER,...``."""

from __future__ import annotations

import argparse
import json

import pytest

from executive.messages import Relation, SceneGraph, SceneObject
from experiments.episode_outcomes import FAILURE_CLASSES, failure_class, score_look
from experiments.episode_run import choose_targets, parse_systems, target_names
from experiments.episode_table import EvalEpisodes

TRUTH = SceneGraph(
    objects=(SceneObject(10, "plate", bbox=(0, 0, 100, 100)), SceneObject(11, "bowl", bbox=(20, 20, 80, 80)),
             SceneObject(12, "spoon", bbox=(30, 30, 50, 70)), SceneObject(13, "plate", bbox=(200, 0, 300, 100))),
    relations=(Relation(10, 11, "stable"), Relation(11, 12, "stable")),
)


def test_systems_are_perception_plus_planner():
    assert parse_systems("ggnn_vmrn+traversal, hsrn+hsrn_pomdp") == [("ggnn_vmrn", "traversal"), ("hsrn", "hsrn_pomdp")]
    for bad in ("hsrn", "hsrn+", "+traversal", "hsrn+hsrn_pomdp,,"):
        with pytest.raises(ValueError, match="PERCEPTION\\+PLANNER"):
            parse_systems(bad)


def test_a_bad_system_is_a_one_line_usage_error(run_cli, tmp_path):
    result = run_cli("eval", "episodes", "--systems", "hsrn", "--out", str(tmp_path))
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == ["error: --systems: system 'hsrn' is not PERCEPTION+PLANNER "
                                                  "(e.g. hsrn+hsrn_pomdp)"]


def test_a_look_is_scored_against_the_truth():
    # perception numbers objects its own way: 0 is the bowl, 1 the plate, 2 a cup that is not there;
    # the spoon and the far plate are missed, and the bowl is seen as weakly on the plate
    seen = SceneGraph(objects=(SceneObject(0, "bowl", bbox=(21, 20, 80, 81)), SceneObject(1, "plate", bbox=(0, 0, 99, 100)),
                               SceneObject(2, "cup", bbox=(400, 0, 450, 40))),
                      relations=(Relation(1, 0, "weak"),))
    look = score_look(TRUTH, seen)
    assert look["matched"] == {"0": 11, "1": 10} and look["visible"] == [10, 11, 12, 13]
    assert look["missed"] == [12, 13] and look["phantom"] == [2]
    assert look["wrong_relations"] == [[11, 10]] and look["related_pairs"] == 2
    assert score_look(TRUTH, TRUTH)["missed"] == [] and score_look(TRUTH, TRUTH)["wrong_relations"] == []


def test_targets_by_name_are_unique_categories():
    for seed in range(20):
        chosen = choose_targets(TRUTH, seed, by_name=True)
        for task in ("ST", "MT"):
            assert not set(chosen[task]) & {10, 13}  # two plates: a name would not say which
        assert target_names(TRUTH, chosen["MT"]) == ",".join({11: "bowl", 12: "spoon"}[t] for t in chosen["MT"])
    assert target_names(TRUTH, "all") == "all"


def _episode(**fields):
    base = {"status": "FAILURE", "success": False, "failures": [], "looks": [], "grasp_log": [], "target_ids": [11]}
    return {**base, **fields}


def _look(missed=(), phantom=(), wrong=()):
    return {"missed": list(missed), "phantom": list(phantom), "wrong_relations": [list(p) for p in wrong],
            "matched": {}, "related_pairs": 2}


def test_each_failure_is_put_down_to_one_cause():
    grasp = "ExecuteGrasp: grasp of object 2 failed: the gripper closed on nothing"
    # a failed grasp of a detection that matches nothing: perception made the object up
    phantom = _episode(failures=[grasp], looks=[_look(phantom=[2])], grasp_log=[{"object": 2, "look": 0, "success": False}])
    assert failure_class(phantom) == "perception: phantom object"
    # the same failure on a real object: grasping (the budget guard's repeats do not hide it)
    real = _episode(failures=[grasp, "GraspBudgetLeft: 15 of 15 grasps used"], looks=[_look(phantom=[5])],
                    grasp_log=[{"object": 2, "look": 0, "success": False}])
    assert failure_class(real) == "grasping"
    lost = _episode(failures=["UpdateTargets: lost target bowl: out of sight for 3 frames without being grasped"])
    assert failure_class(lost) == "perception: missed object"
    missed = _episode(status="SUCCESS", looks=[_look(), _look(missed=[11])])
    assert failure_class(missed) == "perception: missed object"
    wrong = _episode(status="SUCCESS", looks=[_look(wrong=[(10, 11)])])
    assert failure_class(wrong) == "perception: wrong relation"
    # a target knocked out of the frame: the camera cannot see it any more
    gone = _episode(status="SUCCESS", looks=[{**_look(), "visible": [10, 11]}, {**_look(), "visible": [10]}],
                    placements_by_id={"10": "target"})
    assert failure_class(gone) == "out of the camera's view"
    assert failure_class(_episode(status="SUCCESS", looks=[{**_look(), "visible": [11]}])) == "planning"
    assert {failure_class(e) for e in (phantom, real, lost, wrong)} <= set(FAILURE_CLASSES)


def test_a_learned_system_runs_an_episode_and_its_looks_are_scored(tmp_path):
    command = EvalEpisodes()
    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    args = parser.parse_args(["--scenes", "1", "--tasks", "MT", "--objects", "3", "--image-size", "320x240",
                              "--max-grasps", "4", "--systems", "ggnn_vmrn+traversal,hsrn+hsrn_pomdp",
                              "--out", str(tmp_path)])
    assert command.run(args) == 0
    table = json.loads((tmp_path / "table3.json").read_text())
    assert set(table["table"]["MT"]) == {"ggnn_vmrn+traversal", "hsrn+hsrn_pomdp"}
    assert table["ours"] == "hsrn+hsrn_pomdp" and set(table["against"]) == {"ggnn_vmrn+traversal"}
    assert "PRIVILEGED" not in table["perception"]  # no oracle among these systems
    for episode in json.loads((tmp_path / "episodes.json").read_text()):
        # the tree got category names, the success check the true ids
        assert isinstance(episode["targets"], str) and len(episode["target_ids"]) == 2
        assert len(episode["looks"]) >= 1 and all(g["look"] >= 0 for g in episode["grasp_log"])
    markdown = (tmp_path / "table3.md").read_text()
    assert "## Failure causes" in markdown and "## Perception errors per look" in markdown


def test_an_unknown_plugin_in_a_system_is_refused_before_the_simulator_starts(run_cli, tmp_path):
    result = run_cli("eval", "episodes", "--systems", "yolo+traversal", "--out", str(tmp_path), timeout=60)
    assert result.returncode == 2
    assert result.stderr.startswith("error: unknown perception 'yolo' (perception: ") and result.stderr.count("\n") == 1


def test_a_large_run_shows_its_spread_over_three_disjoint_runs_of_scenes():
    from experiments.episode_outcomes import subset_spread

    def episode(seed, planner):
        # ours ("b") is 2 s faster on scenes 0-15, 1 s on 16-31, level on 32-47; one failure in 16-31
        sim = 20.0 - (planner == "b") * (2 - seed // 16)
        return {"seed": seed, "task": "ST", "planner": planner, "success": not (planner == "a" and seed == 20),
                "grasps": 2, "sim_s": sim, "wall_s": 1.0, "ideal_grasps": 2, "placements_by_id": {},
                "target_ids": [], "non_targets_in_target_area": 0}

    episodes = [episode(seed, planner) for seed in range(48) for planner in ("a", "b")]
    spread = subset_spread(episodes, range(48), ["ST"], ["a", "b"], "b", "a")
    assert spread["scenes"] == [[0, 15], [16, 31], [32, 47]] and spread["per_part"] == 16
    assert spread["cells"]["ST"]["a"]["successes"] == [16, 15, 16]
    assert spread["cells"]["ST"]["b"]["mean_sim_s"] == [18.0, 19.0, 20.0]
    assert [s["ST"] for s in spread["time_saving_percent"]["a"]] == [10.0, 5.0, 0.0]
    # 12 scenes split three ways is too few to read a spread from
    assert subset_spread([e for e in episodes if e["seed"] < 12], range(12), ["ST"], ["a", "b"], "b", "a") == {}
