"""Scene generator, noise model and the Table II evaluation (small runs)."""

import argparse
import json

import numpy as np

from executive.messages import SceneGraph
from executive.plugins import Command
from experiments.planner_table import EvalPlannersCommand, load_pairs, run_evaluation, tasks_for_scene
from experiments.noise_calibration import corruption_rates
from plugins.perception.noise import NOISE_LEVELS, observe
from plugins.planners.principle import StackingRelationTree
from experiments.scene_generator import CATEGORIES, generate_scenes


def test_generated_scenes_are_valid_dining_tables():
    scenes = generate_scenes(80, seed=2)
    assert scenes[0].to_json() == generate_scenes(1, seed=2)[0].to_json()  # scene k independent of count
    kinds = set()
    for scene in scenes:
        assert 3 <= len(scene.objects) <= 12
        SceneGraph.from_dict(scene.to_dict())  # acyclic, ids known
        srt = StackingRelationTree.from_scene(scene)
        for obj in scene.ids:
            parents = srt.parents(obj)
            if len(parents) > 1:
                assert set(parents.values()) == {"weak"}  # two supporters is weak support
                kinds.add("across")
        for r in scene.relations:
            kinds.add((scene.object(r.parent).category, scene.object(r.child).category, r.kind))
        assert {o.category for o in scene.objects} <= set(CATEGORIES)
    assert "across" in kinds and ("bowl", "bowl", "stable") in kinds and ("plate", "bowl", "stable") in kinds


def test_task_protocol_two_st_two_mt_one_tc():
    scene = generate_scenes(1, seed=0)[0]
    tasks = tasks_for_scene(scene, np.random.default_rng(0))
    assert [t.kind for t in tasks] == ["ST", "ST", "MT", "MT", "TC"]
    assert tasks[-1].targets == tuple(scene.ids)
    assert all(len(t.targets) >= 2 for t in tasks[2:4])


def test_noise_levels_order_and_valid_wire_form():
    scenes = generate_scenes(60, seed=4)
    accuracy = [corruption_rates(scenes, NOISE_LEVELS[n])["image_accuracy"] for n in ("none", "light", "moderate", "heavy")]
    assert accuracy == sorted(accuracy, reverse=True) and accuracy[0] == 1.0
    observed = observe(scenes[0], NOISE_LEVELS["moderate"], np.random.default_rng(0))
    again = SceneGraph.from_json(observed.to_json())  # probabilities sum to 1, ids known
    assert again.pair_probs is not None and set(again.ids) <= set(scenes[0].ids)
    assert observe(scenes[0], NOISE_LEVELS["none"], np.random.default_rng(0)) is scenes[0]


def test_evaluation_writes_table_markdown_and_plot(tmp_path):
    result = run_evaluation(tmp_path, seed=1, scenes=8, noise=["none", "moderate"])
    for name in ("table2.json", "table2.md", "ar_w_vs_noise.svg"):
        assert (tmp_path / name).exists()
    none = result["levels"]["none"]
    assert none["pomdp_mismatches"] == []
    for planner in ("traversal", "hsrn_greedy", "hsrn_pomdp"):
        for kind in ("ST", "MT", "TC"):
            cell = none["table"][planner][kind]
            assert cell["AR_w"] == cell["AR_w_one_shot"]  # re-deciding on the truth changes nothing
            assert cell["valid_complete"] == 100.0
    # on the truth, hsrn_pomdp departs from the principle only in the deviation tasks
    for kind in ("ST", "MT", "TC"):
        cell = none["table"]["hsrn_pomdp"][kind]
        assert cell["AR_w_excl_deviation_tasks"] == 100.0, kind
    assert result["levels"]["moderate"]["protocol"] == "closed_loop"
    assert "| hsrn_pomdp |" in (tmp_path / "table2.md").read_text()


def test_each_task_is_judged_for_deviation_on_its_own(tmp_path):
    # the tracking planner's last task (its looks, its last planned grasp, which would count as a
    # failed one) must not leak into the next task's deviation check: on these 20 scenes it made
    # MT 95.24 and TC 50.00 excluding deviations
    result = run_evaluation(tmp_path, seed=0, scenes=20, noise=["none"])
    table = result["levels"]["none"]["table"]["hsrn_pomdp"]
    assert [table[k]["AR_w_excl_deviation_tasks"] for k in ("ST", "MT", "TC")] == [100.0, 100.0, 100.0]


def test_evaluation_accepts_true_observed_pairs(tmp_path):
    scenes = generate_scenes(3, seed=9)
    pairs = [{"true": s.to_dict(), "observed": observe(s, NOISE_LEVELS["light"], np.random.default_rng(k)).to_dict()} for k, s in enumerate(scenes)]
    (tmp_path / "pairs").mkdir()
    (tmp_path / "pairs" / "a.json").write_text(json.dumps(pairs[:2]))
    (tmp_path / "pairs" / "b.json").write_text(json.dumps(pairs[2]))
    assert len(load_pairs(tmp_path / "pairs")) == 3
    result = run_evaluation(tmp_path / "out", seed=0, scenes=2, noise=["none"], pairs=str(tmp_path / "pairs"))
    assert result["levels"]["external"]["scenes"] == 3


def test_command_parses_and_runs(tmp_path, capsys):
    command = EvalPlannersCommand()
    assert isinstance(command, Command)
    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    args = parser.parse_args(["--out", str(tmp_path), "--scenes", "3", "--noise", "none,light", "--seed", "5", "--quiet"])
    assert command.run(args) == 0
    assert "Table II" in capsys.readouterr().out
    bad = parser.parse_args(["--out", str(tmp_path), "--noise", "loud"])
    assert command.run(bad) == 2
    assert "unknown noise level" in capsys.readouterr().err


def test_moderate_and_heavy_noise_match_the_paper_on_the_calibration_set():
    from experiments.noise_calibration import PAPER_HSRN_TC_AR_W, PAPER_TABLE_I, greedy_tc_rationality, measured_metrics

    tolerance = 1.5  # points, the calibration criterion in noise.py
    for name, row in (("moderate", "HSRN"), ("moderate_table1", "HSRN"), ("heavy", "VMRN")):
        measured = {k: 100 * v for k, v in measured_metrics(NOISE_LEVELS[name], scenes=400, seed=123).items()}
        for metric, paper in PAPER_TABLE_I[row].items():
            assert abs(measured[metric] - paper) <= tolerance, (name, metric, measured[metric], paper)
    # moderate also reproduces the paper's perception-only decision number (HSRN row, TC AR_w);
    # the Table-I-only calibration does not come near it
    assert abs(greedy_tc_rationality(NOISE_LEVELS["moderate"]) - PAPER_HSRN_TC_AR_W) <= tolerance
    assert greedy_tc_rationality(NOISE_LEVELS["moderate_table1"], scenes=100) < PAPER_HSRN_TC_AR_W - 30
    # the independent model is farther from the paper on every metric; light is better than the paper
    moderate = {k: 100 * v for k, v in measured_metrics(NOISE_LEVELS["moderate"], scenes=400, seed=123).items()}
    independent = {k: 100 * v for k, v in measured_metrics(NOISE_LEVELS["independent_moderate"], scenes=100, seed=123).items()}
    light = {k: 100 * v for k, v in measured_metrics(NOISE_LEVELS["light"], scenes=100, seed=123).items()}
    for metric, paper in PAPER_TABLE_I["HSRN"].items():
        assert abs(independent[metric] - paper) > abs(moderate[metric] - paper)
        assert light[metric] > paper + 10


def test_perception_metrics_count_none_pairs_and_unmatched_boxes():
    from executive.messages import Relation, SceneObject
    from experiments.noise_calibration import perception_metrics

    truth = SceneGraph(objects=(SceneObject(0, "plate", 1.0, (0, 0, 100, 100)), SceneObject(1, "bowl", 1.0, (20, 20, 80, 80)),
                                SceneObject(2, "apple", 1.0, (300, 300, 320, 320))),
                       relations=(Relation(0, 1, "stable"),))
    assert perception_metrics([(truth, truth)]) == {"OR": 1.0, "OP": 1.0, "IA": 1.0}
    # the apple's box is off (IoU < 0.5): its two 'none' pairs are false positives, the plate-bowl pair is right
    moved = SceneGraph(objects=truth.objects[:2] + (SceneObject(2, "apple", 1.0, (330, 330, 350, 350)),), relations=truth.relations)
    assert perception_metrics([(truth, moved)]) == {"OR": 1 / 3, "OP": 1 / 3, "IA": 0.0}
    # a missed apple: one prediction, right, out of three ground-truth pairs
    missed = SceneGraph(objects=truth.objects[:2], relations=truth.relations)
    assert perception_metrics([(truth, missed)]) == {"OR": 1 / 3, "OP": 1.0, "IA": 0.0}


def test_independent_levels_reproduce_the_former_observations():
    from plugins.perception.noise import NoiseLevel

    former = NoiseLevel("moderate", sep_direction=4.6, sep_relation=2.2, sep_kind=2.0, missed_detection=0.02)
    scene = generate_scenes(1, seed=4, min_objects=8, max_objects=12)[0]
    a = observe(scene, former, np.random.default_rng(9))
    b = observe(scene, NOISE_LEVELS["independent_moderate"], np.random.default_rng(9))
    assert a.to_json() == b.to_json()
    assert NOISE_LEVELS["independent_moderate"].stream == NOISE_LEVELS["moderate_table1"].stream == 2
