"""The three planner plugins: valid chains, the principle on certain scenes, hedging, errors."""

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from executive.messages import MessageError, Plan, SceneGraph
from executive.plugins import PlannerPlugin
from experiments.planner_table import tasks_for_scene
from plugins.planners.hsrn_greedy import HsrnGreedyPlanner
from plugins.planners.hsrn_pomdp import HsrnPomdpPlanner
from plugins.perception.noise import NOISE_LEVELS, observe
from plugins.planners.principle import (
    StackingRelationTree,
    action_object_set,
    check_chain,
    reference_chain,
    whole_chain_rational,
)
from experiments.scene_generator import generate_scene, generate_scenes
from plugins.planners.traversal import TraversalPlanner
from plugins.robots.sapien_ur5e import CAPABILITIES_FILE as UR5E_CAPABILITIES

EXAMPLES = Path(__file__).resolve().parents[1] / "plugins" / "planners" / "examples"
SCENES = generate_scenes(60, seed=11)
PLANNERS = (TraversalPlanner(), HsrnGreedyPlanner(), HsrnPomdpPlanner(success_rates_file=UR5E_CAPABILITIES), HsrnPomdpPlanner(ideal_robot=True))


def all_tasks(scenes):
    for k, scene in enumerate(scenes):
        for task in tasks_for_scene(scene, np.random.default_rng([5, k])):
            yield scene, task.targets


def test_planners_are_planner_plugins_with_names():
    for planner in PLANNERS:
        assert isinstance(planner, PlannerPlugin)
    assert [p.NAME for p in PLANNERS[:3]] == ["traversal", "hsrn_greedy", "hsrn_pomdp"]


def test_every_chain_is_valid_and_complete_on_certain_generated_scenes():
    for scene, targets in all_tasks(SCENES):
        srt = StackingRelationTree.from_scene(scene)
        for planner in PLANNERS:
            plan = planner.plan(scene, targets)
            report = check_chain(srt, plan.chain, targets)
            assert report.valid and report.carries_match and report.complete, (planner.NAME, targets, report.problems)
            assert Plan.from_dict(json.loads(plan.to_json())).chain == plan.chain


def test_pomdp_with_an_ideal_robot_equals_the_principle_on_certain_scenes():
    ideal = HsrnPomdpPlanner(ideal_robot=True)
    for scene, targets in all_tasks(SCENES):
        srt = StackingRelationTree.from_scene(scene)
        assert ideal.plan(scene, targets).chain == reference_chain(srt, targets) or whole_chain_rational(
            srt, targets, ideal.plan(scene, targets).chain
        ), targets


def test_pomdp_deviations_on_certain_scenes_come_only_from_the_measured_capabilities():
    pomdp = HsrnPomdpPlanner(success_rates_file=UR5E_CAPABILITIES)
    caps = pomdp.capabilities
    deviations, kinds = 0, set()
    for scene, targets in all_tasks(SCENES):
        srt = StackingRelationTree.from_scene(scene)
        decision = pomdp.decide(scene, targets)
        if not whole_chain_rational(srt, targets, decision.chain):
            deviations += 1
            # a principle carry cut, its carrier a plate (the paper's plate case: what lies on
            # a lifted plate falls off), or a non-target carried with the target it rests on
            # because the robot takes it alone less often there (a spoon in a bowl: 0/9) or drags
            # the target with it (the inner bowl of a nest)
            cuts = {c: p for c, p in decision.cut.items() if (c in targets) == (p in targets)}
            cross = {c: p for c, p in decision.carried.items() if c not in targets and p in targets}
            assert cuts or cross, targets
            # (or a carrier that itself goes along with a target, directly or in a nest carried
            # whole: what lies on it is taken off first)
            def goes_with_a_target(x):
                while x in decision.carried:
                    x = decision.carried[x]
                    if x in targets:
                        return True
                return False

            assert all(scene.object(p).category == "plate" or goes_with_a_target(p) for p in cuts.values()), cuts
            for c, p in cross.items():
                # only a measured grasp of that child alone on that carrier lets the look-ahead
                # weigh carrying it along (no such measurement: the principle's cut)
                parent, child = scene.object(p).category, scene.object(c).category
                assert caps.grasp_alone(parent, child) < caps.grasp(child) or caps.drag(parent, child) > 0, (parent, child)
            kinds |= {"cut"} if cuts else set()
            kinds |= {"carried along"} if cross else set()
    assert kinds == {"cut", "carried along"}  # the capability model does deviate, both ways


def test_traversal_grasps_one_object_at_a_time_and_greedy_ignores_target_grouping():
    scene = SceneGraph.load(EXAMPLES / "dinner_set.json")
    trav = TraversalPlanner().plan(scene, [0])
    assert [s.object for s in trav.chain] == [2, 1, 0] and all(not s.carries for s in trav.chain)
    greedy = HsrnGreedyPlanner().plan(scene, [0, 2])
    assert [(s.object, s.carries) for s in greedy.chain] == [(0, (1, 2))]  # non-target bowl goes to the target area
    pomdp = HsrnPomdpPlanner(success_rates_file=UR5E_CAPABILITIES).plan(scene, [0, 2])
    assert [(s.object, s.destination) for s in pomdp.chain] == [(2, "target"), (1, "non_target"), (0, "target")]
    assert HsrnPomdpPlanner(success_rates_file=UR5E_CAPABILITIES).plan(scene, [1, 2]).chain[0].carries == (2,)


def test_hedging_beats_greedy_when_the_stable_edge_is_doubtful():
    """The spoon truly lies across the bowl and the plate (weak on both).  HSRN's argmax says the
    bowl stably holds it and misses the plate, but the probabilities put 45% on the plate."""
    observed = SceneGraph.load(EXAMPLES / "uncertain_spoon.json")
    truth = SceneGraph.from_dict({
        "version": 1,
        "objects": [o.to_dict() for o in observed.objects],
        "relations": [{"parent": 0, "child": 1, "kind": "weak"}, {"parent": 2, "child": 1, "kind": "weak"}],
        "pair_probs": None,
    })
    srt = StackingRelationTree.from_scene(truth)
    greedy = HsrnGreedyPlanner().plan(observed, [0, 1])
    pomdp = HsrnPomdpPlanner(success_rates_file=UR5E_CAPABILITIES).plan(observed, [0, 1])
    assert not whole_chain_rational(srt, [0, 1], greedy.chain)
    assert not check_chain(srt, greedy.chain, [0, 1]).valid  # lifting the bowl would drop the spoon
    assert whole_chain_rational(srt, [0, 1], pomdp.chain)
    assert check_chain(srt, pomdp.chain, [0, 1]).ok


def test_hedging_pays_off_on_average_under_moderate_noise():
    scenes = generate_scenes(40, seed=3)
    wins = {"hsrn_greedy": 0, "hsrn_pomdp": 0}
    planners = {"hsrn_greedy": HsrnGreedyPlanner(), "hsrn_pomdp": HsrnPomdpPlanner(success_rates_file=UR5E_CAPABILITIES)}
    for k, scene in enumerate(scenes):
        observed = observe(scene, NOISE_LEVELS["moderate"], np.random.default_rng([3, k]))
        srt = StackingRelationTree.from_scene(scene)
        for task in tasks_for_scene(scene, np.random.default_rng([4, k])):
            if task.kind == "TC" or not set(task.targets) <= set(observed.ids):
                continue
            for name, planner in planners.items():
                wins[name] += whole_chain_rational(srt, task.targets, planner.plan(observed, task.targets).chain)
    assert wins["hsrn_pomdp"] > wins["hsrn_greedy"]


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31), level=st.sampled_from(["light", "moderate", "heavy"]))
def test_noisy_observations_always_give_well_formed_plans(seed, level):
    rng = np.random.default_rng(seed)
    scene = generate_scene(rng)
    observed = SceneGraph.from_dict(json.loads(observe(scene, NOISE_LEVELS[level], rng).to_json()))
    targets = observed.ids[:2] or None
    if targets is None:
        return
    for planner in PLANNERS:
        plan = planner.plan(observed, targets)
        grasped = [s.object for s in plan.chain]
        assert len(grasped) == len(set(grasped))
        assert set(grasped) <= set(observed.ids)
        assert all(t in grasped or any(t in s.carries for s in plan.chain) for t in targets)


def test_plans_are_deterministic():
    observed = observe(SCENES[0], NOISE_LEVELS["moderate"], np.random.default_rng(1))
    targets = observed.ids[:3]
    for planner in PLANNERS:
        assert planner.plan(observed, targets).to_json() == planner.plan(observed, targets).to_json()


@pytest.mark.parametrize("planner", PLANNERS, ids=lambda p: p.NAME)
def test_bad_targets_raise_clear_errors(planner):
    scene = SceneGraph.load(EXAMPLES / "dinner_set.json")
    with pytest.raises(MessageError, match="unknown target id 42"):
        planner.plan(scene, [42])
    with pytest.raises(MessageError, match="no targets"):
        planner.plan(scene, [])


def test_pomdp_options_and_capability_files(tmp_path):
    # the planners' packaged default is a provisional stand-in; the robot's own file is measured in
    # simulation (executive calibrate grasps --install), every grasp rate with its trials; the
    # recalls stay provisional until perception measures them
    default = json.loads((EXAMPLES.parent / "grasp_success_rates.json").read_text())
    assert default["provisional"] is True and default["categories"] == {}
    assert HsrnPomdpPlanner().capabilities.provisional
    rates = json.loads(Path(UR5E_CAPABILITIES).read_text())
    assert rates["provisional"] is False
    assert all(entry["trials"] > 0 for entry in rates["categories"].values())
    assert json.loads((EXAMPLES.parent / "category_recall.json").read_text())["provisional"] is True
    rates["categories"]["plate"]["carry"] = 1.0  # a plate that keeps whatever lies on it
    rates["categories"]["plate"].pop("carry_by_child", None)
    path = tmp_path / "rates.json"
    path.write_text(json.dumps(rates))
    planner = HsrnPomdpPlanner(success_rates_file=str(path))
    scene = SceneGraph.load(EXAMPLES / "dinner_set.json")
    assert planner.plan(scene, list(range(6))).chain == reference_chain(StackingRelationTree.from_scene(scene), range(6))
    with pytest.raises(MessageError, match="cannot read"):
        HsrnPomdpPlanner(success_rates_file=str(tmp_path / "missing.json"))
    with pytest.raises(TypeError):
        HsrnPomdpPlanner(no_such_option=1)
    with pytest.raises(Exception):
        TraversalPlanner(no_such_option=1)


def test_the_recall_the_planner_models_counts_objects_seen_under_a_confused_name(tmp_path):
    from plugins.planners.capabilities import Capabilities

    path = tmp_path / "recall.json"
    path.write_text(json.dumps({"default": 0.9, "categories": {"spoon": 0.9, "fork": 0.8},
                                "confusion": {"spoon": {"fork": 0.04, "knife": 0.02}}}))
    caps = Capabilities.load(recall_file=path)
    assert caps.recall("spoon") == pytest.approx(0.96)
    assert caps.recall("fork") == pytest.approx(0.8)
    path.write_text(json.dumps({"default": 0.9, "categories": {"spoon": 0.9}, "confusion": {"spoon": {"fork": -1}}}))
    with pytest.raises(MessageError, match="confusion.spoon.fork"):
        Capabilities.load(recall_file=path)


def test_example_scenes_load_and_plan():
    for path in EXAMPLES.glob("*.json"):
        scene = SceneGraph.load(path)
        for planner in PLANNERS:
            planner.plan(scene, scene.ids[:1])


def _cup_spoon(p_np: float, rest_class: int) -> SceneGraph:
    """Cup 0 and spoon 1 (plus a far pear): P(cup natural parent of spoon) = p_np, the rest on
    ``rest_class`` (0 = ordinary parent: the spoon leans on the cup; 4 = unrelated)."""
    from executive.messages import PairProbs, Relation, SceneObject

    swap = [1, 0, 3, 2, 4]
    probs = np.zeros((3, 3, 5))
    probs[:, :, 4] = 1.0
    row = np.zeros(5)
    row[2] = p_np
    row[rest_class] += 1.0 - p_np
    probs[0, 1], probs[1, 0] = row, row[swap]
    objects = (SceneObject(0, "cup", 1.0), SceneObject(1, "spoon", 1.0), SceneObject(2, "pear", 1.0))
    return SceneGraph(objects=objects, relations=(Relation(0, 1, "stable"),), pair_probs=PairProbs(probs=probs))


def test_pomdp_charges_a_fall_only_when_the_child_lies_on_its_carrier():
    # Fault fixed: the accident term was charged on 1 - P(stays), so a spoon that is most likely
    # not on the cup at all (P(none) = 0.56) counted as a likely fall and was grasped apart.
    # Lifting the cup then disturbs nothing; trying to carry costs no extra grasp in expectation.
    planner = HsrnPomdpPlanner(success_rates_file=UR5E_CAPABILITIES)
    unrelated = planner.decide(_cup_spoon(0.4, 4), [0, 1, 2])
    assert unrelated.carried == {1: 0}
    assert unrelated.chain[0].object == 0 and unrelated.chain[0].carries == (1,)
    # The same P(stable) with the rest on weak support (the spoon leans on the cup): lifting the
    # cup would make it fall, so it is grasped apart first.
    leaning = planner.decide(_cup_spoon(0.4, 0), [0, 1, 2])
    assert leaning.cut == {1: 0}
    assert leaning.chain[0].object == 1


def _uncertain_pair(p_on: float) -> SceneGraph:
    """Target 0 (a plate) and an apple that lies weakly on it with probability ``p_on``."""
    probs = np.zeros((2, 2, 5))
    probs[0, 0, 4] = probs[1, 1, 4] = 1.0
    probs[0, 1] = [p_on, 0.0, 0.0, 0.0, 1.0 - p_on]  # plate ordinary parent of apple, or unrelated
    probs[1, 0] = [0.0, p_on, 0.0, 0.0, 1.0 - p_on]
    return SceneGraph.from_dict({"version": 1, "objects": [{"id": 0, "category": "plate"}, {"id": 1, "category": "apple"}],
                                 "relations": [], "pair_probs": {"classes": ["op", "oc", "np", "nc", "none"], "probs": probs.tolist()}})


def test_sampled_srt_choice_takes_the_more_likely_aos():
    scene = _uncertain_pair(0.40)
    # Marginal rule: 0.40 * (accident + ordinary child) is worth a grasp, so the apple goes first.
    marginal = HsrnPomdpPlanner(ideal_robot=True).decide(scene, (0,))
    assert [s.object for s in marginal.chain] == [1, 0] and marginal.structure is None
    # Under belief samples the apple is off the plate 60 % of the time: AOS {plate} is likelier.
    planner = HsrnPomdpPlanner(ideal_robot=True, samples=256, seed=0)
    sampled = planner.decide(scene, (0,))
    assert [s.object for s in sampled.chain] == [0] and sampled.structure == "sampled"
    assert sampled.match_sampled > 0.5 > sampled.match_marginal
    assert planner.decide(scene, (0,)).chain == sampled.chain  # deterministic given the seed
    # When the apple is most likely on the plate the marginal decision already is the likeliest.
    kept = planner.decide(_uncertain_pair(0.8), (0,))
    assert [s.object for s in kept.chain] == [1, 0] and kept.structure == "marginal"


def test_sampled_structures_of_a_certain_belief_are_the_principle():
    from plugins.planners.hsrn_pomdp.sampling import sample_structures

    # 0 plate -np-> 1 bowl -np-> 2 spoon; 3 knife weakly on the bowl; targets: plate and bowl and spoon
    probs = np.zeros((4, 4, 5))
    probs[:, :, 4] = 1.0
    for p, c, cls in ((0, 1, 2), (1, 2, 2), (1, 3, 0)):
        probs[p, c] = np.eye(5)[cls]
        probs[c, p] = np.eye(5)[[1, 0, 3, 2, 4][cls]]
    st = sample_structures(probs, np.array([True, True, True, False]), 16, np.random.default_rng(0))
    assert st.relevant == {0, 1, 2, 3} and st.carrier == {1: 0, 2: 1} and st.aos == {0, 3} and st.frequency == 1.0


def test_carry_rates_may_depend_on_the_child(tmp_path):
    # a plate keeps a bowl but not an apple: the POMDP lifts the plate with the bowl on it and
    # takes the apple off first
    from executive.messages import Relation, SceneObject
    from plugins.planners.capabilities import Capabilities

    rates = {"provisional": False, "default": {"grasp": 0.9, "carry": 0.9},
             "categories": {"plate": {"grasp": 0.9, "carry": 0.05, "carry_by_child": {"bowl": 0.95}},
                            "bowl": {"grasp": 0.9}, "apple": {"grasp": 0.95}}}
    path = tmp_path / "rates.json"
    path.write_text(json.dumps(rates))
    caps = Capabilities.load(path)
    assert caps.carry("plate", "bowl") == 0.95 and caps.carry("plate", "apple") == 0.05 and caps.carry("plate") == 0.05
    assert caps.carry("bowl", "apple") == 0.9  # no entry: the default
    planner = HsrnPomdpPlanner(success_rates_file=str(path))
    for child, grasps in (("bowl", [0]), ("apple", [1, 0])):
        scene = SceneGraph(objects=(SceneObject(0, "plate", 1.0, None), SceneObject(1, child, 1.0, None)),
                           relations=(Relation(0, 1, "stable"),))
        assert [s.object for s in planner.plan(scene, [0, 1]).chain] == grasps, child
    bad = dict(rates, categories={"plate": {"grasp": 0.9, "carry_by_child": {"bowl": 2.0}}})
    path.write_text(json.dumps(bad))
    with pytest.raises(MessageError, match="carry_by_child.bowl"):
        Capabilities.load(path)


def test_unlisted_fruit_and_cutlery_fall_back_on_their_kind(tmp_path):
    # the world has no peach: a peach on a plate falls off like the measured apple and pear do,
    # not at the plate's pooled rate, and its grasp rate is the measured fruit's mean
    from executive.messages import Relation, SceneObject
    from plugins.planners.capabilities import Capabilities

    rates = {"provisional": False, "default": {"grasp": 0.5, "carry": 0.9},
             "categories": {"plate": {"grasp": 0.9, "carry": 0.6, "carry_by_child": {"apple": 0.05, "pear": 0.15, "bowl": 0.4}},
                            "apple": {"grasp": 1.0}, "pear": {"grasp": 0.8}, "spoon": {"grasp": 0.7}}}
    path = tmp_path / "rates.json"
    path.write_text(json.dumps(rates))
    caps = Capabilities.load(path)
    assert caps.grasp("peach") == pytest.approx(0.9) and caps.grasp("chopsticks") == pytest.approx(0.7)
    assert caps.grasp("teapot") == 0.5  # no kind: the default
    assert caps.carry("plate", "peach") == pytest.approx(0.1)
    assert caps.carry("plate", "chopsticks") == 0.6  # no cutlery measured on plates: the plate's rate
    assert caps.carry("plate", "bowl") == 0.4
    scene = SceneGraph(objects=(SceneObject(0, "plate", 1.0, None), SceneObject(1, "peach", 1.0, None)),
                       relations=(Relation(0, 1, "stable"),))
    assert [s.object for s in HsrnPomdpPlanner(success_rates_file=str(path)).plan(scene, [0, 1]).chain] == [1, 0]
