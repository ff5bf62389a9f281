"""hsrn_pomdp learns from the grasps a task already tried: a step whose object is still on the
table at the next look failed, and that action's success is tempered (outcomes.py)."""

import json

import pytest

from executive.messages import Relation, SceneGraph, SceneObject
from plugins.planners.hsrn_pomdp import HsrnPomdpPlanner
from plugins.planners.hsrn_pomdp.outcomes import GraspOutcomes


def _rates(tmp_path):
    data = {
        "default": {"grasp": 0.9, "carry": 0.9},
        "categories": {
            "bowl": {"grasp": 0.95, "carry": 0.95,
                     "child_alone": {"orange": {"grasp": 0.9, "drag": 0.0, "kind": "fruit"}}},
            "orange": {"grasp": 0.95},
        },
    }
    path = tmp_path / "rates.json"
    path.write_text(json.dumps(data))
    return path


def _orange_in_bowl(bowl_box=(100, 100, 200, 180)) -> SceneGraph:
    objects = (SceneObject(0, "bowl", 1.0, bowl_box), SceneObject(1, "orange", 1.0, (130, 110, 170, 150)))
    return SceneGraph(objects=objects, relations=(Relation(0, 1, "stable"),), pair_probs=None)


def _steps(plan):
    return [(s.object, s.destination, tuple(s.carries)) for s in plan.chain]


def test_a_carry_that_keeps_failing_gives_way_to_taking_the_load_off_first(tmp_path):
    planner = HsrnPomdpPlanner(success_rates_file=_rates(tmp_path))
    planner.begin_task()
    scene = _orange_in_bowl()
    first = _steps(planner.plan(scene, [0, 1]))
    assert first == [(0, "target", (1,))]  # both are targets: the bowl carries the orange
    # the bowl and the orange are still where they were at the next looks: the carry failed
    plans = [_steps(planner.plan(scene, [0, 1])) for _ in range(2)]
    assert plans[0] == first  # one failed step (of an otherwise reliable carry) is not enough
    assert plans[1] == [(1, "target", ()), (0, "target", ())]  # two are: the orange comes out first
    assert planner.outcomes.failures == {(0, frozenset({1})): 2}


def test_a_step_whose_object_left_or_went_unseen_is_no_failure(tmp_path):
    planner = HsrnPomdpPlanner(success_rates_file=_rates(tmp_path))
    planner.begin_task()
    planner.plan(_orange_in_bowl(), [0, 1])
    # the look missed the bowl: nothing can be said about the grasp
    orange = SceneGraph(objects=(SceneObject(1, "orange", 1.0, (130, 110, 170, 150)),), relations=())
    planner.plan(orange, [1])
    assert planner.outcomes.failures == {}
    # the orange's grasp took it away: nothing failed
    planner.plan(SceneGraph(objects=(SceneObject(2, "bowl", 1.0, (300, 100, 380, 160)),), relations=()), [2])
    assert planner.outcomes.failures == {}
    # the bowl still there, wherever the look shows it (a wider look, a noisy box): it failed
    planner.plan(_orange_in_bowl(), [0, 1])
    planner.plan(_orange_in_bowl(bowl_box=(260, 40, 420, 200)), [0, 1])
    assert planner.outcomes.failures == {(0, frozenset({1})): 1}


def test_without_a_task_every_plan_stands_alone(tmp_path):
    planner = HsrnPomdpPlanner(success_rates_file=_rates(tmp_path))
    scene = _orange_in_bowl()
    plans = [_steps(planner.plan(scene, [0, 1])) for _ in range(4)]
    assert plans == [[(0, "target", (1,))]] * 4
    # and a new task forgets the last one's failures
    planner.begin_task()
    for _ in range(3):
        planner.plan(scene, [0, 1])
    planner.begin_task()
    assert _steps(planner.plan(scene, [0, 1])) == [(0, "target", (1,))]


def test_the_posterior_factor_and_its_prior_strength():
    outcomes = GraspOutcomes(prior_strength=1.0)
    outcomes.failures[(3, frozenset())] = 2
    assert outcomes.factor(3, ()) == pytest.approx(1.0 / 3.0)
    assert outcomes.factor(3, (4,)) == 1.0  # another action: the same object carrying something
    with pytest.raises(ValueError, match="prior_strength"):
        GraspOutcomes(prior_strength=0.0)
