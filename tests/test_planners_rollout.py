"""The closed-loop protocol (paper V-B): execute the first grasp, look again, re-decide."""

import numpy as np

from executive.messages import GraspStep, Plan, SceneGraph
from experiments.planner_table import tasks_for_scene
from plugins.planners.hsrn_greedy import HsrnGreedyPlanner
from plugins.planners.hsrn_pomdp import HsrnPomdpPlanner
from plugins.perception.noise import NOISE_LEVELS
from plugins.planners.principle import StackingRelationTree, whole_chain_rational
from experiments.rollout import closed_loop, restrict
from experiments.scene_generator import generate_scenes
from plugins.planners.traversal import TraversalPlanner
from plugins.robots.sapien_ur5e import CAPABILITIES_FILE as UR5E_CAPABILITIES


def scene(objects, relations):
    return SceneGraph.from_dict({
        "version": 1,
        "objects": [{"id": i, "category": c} for i, c in objects],
        "relations": [{"parent": p, "child": c, "kind": k} for p, c, k in relations],
        "pair_probs": None,
    })


class Scripted:
    """Grasps the given objects in order (one per call), whatever it sees; then reports done."""

    def __init__(self, steps):
        self.steps = list(steps)
        self.seen = []

    def plan(self, observed, targets):
        self.seen.append(tuple(observed.ids))
        chain = tuple(GraspStep(o, d) for o, d in self.steps)
        self.steps = self.steps[1:]
        return Plan("scripted", tuple(targets), chain)


def truth_observer(scene_, rng):
    return scene_


# bowl 0 <-stable- spoon 1; knife 2 lies across the bowl (weak) -- bowl 0 <-weak- knife 2
BOWL = scene([(0, "bowl"), (1, "spoon"), (2, "knife")], [(0, 1, "stable"), (0, 2, "weak")])


def test_without_noise_the_executed_chain_is_the_planned_chain():
    planners = [TraversalPlanner(), HsrnGreedyPlanner(), HsrnPomdpPlanner(success_rates_file=UR5E_CAPABILITIES)]
    for k, truth in enumerate(generate_scenes(25, seed=11)):
        srt = StackingRelationTree.from_scene(truth)
        for task in tasks_for_scene(truth, np.random.default_rng(k)):
            for planner in planners:
                planned = planner.plan(truth, task.targets).chain
                loop = closed_loop(planner, truth, task.targets, NOISE_LEVELS["none"], np.random.default_rng(k))
                assert {s.object: s.destination for s in loop.executed} == {s.object: s.destination for s in planned}
                assert loop.aos_ok == whole_chain_rational(srt, task.targets, planned)
                assert not loop.gave_up


def test_what_rests_on_the_grasped_object_comes_along_and_is_judged():
    # the knife first, then the bowl to the target area: the spoon (a non-target) rides along
    loop = closed_loop(Scripted([(2, "non_target"), (0, "target")]), BOWL, (0,), truth_observer, np.random.default_rng(0))
    assert loop.valid and loop.complete and loop.misplaced == {1} and not loop.task_ok
    assert not loop.aos_ok  # the reference grasps the spoon away first
    # spoon, knife, bowl: the principle's chain
    loop = closed_loop(Scripted([(1, "non_target"), (2, "non_target"), (0, "target")]), BOWL, (0,), truth_observer,
                       np.random.default_rng(0))
    assert loop.aos_ok and loop.task_ok and loop.looks == 4


def test_grasping_under_a_weakly_supported_object_is_invalid():
    loop = closed_loop(Scripted([(0, "target")]), BOWL, (0, 1, 2), truth_observer, np.random.default_rng(0))
    assert not loop.valid and not loop.task_ok  # the knife across the bowl was not carried


def test_every_decision_after_the_first_sees_a_fresh_observation_of_what_is_left():
    planner = Scripted([(2, "non_target"), (1, "non_target"), (0, "target")])
    loop = closed_loop(planner, BOWL, (0,), truth_observer, np.random.default_rng(0))
    assert planner.seen == [(0, 1, 2), (0, 1), (0,), ()] or planner.seen[:3] == [(0, 1, 2), (0, 1), (0,)]
    assert loop.aos_ok


def test_a_target_out_of_sight_is_looked_for_again_a_bounded_number_of_times():
    looks = []

    def blind_twice(scene_, rng):
        looks.append(len(looks))
        return restrict(scene_, set()) if len(looks) <= 2 else scene_

    first = restrict(BOWL, set())  # the first image shows nothing
    planner = Scripted([(1, "non_target"), (2, "non_target"), (0, "target")])
    loop = closed_loop(planner, BOWL, (0,), blind_twice, np.random.default_rng(0), first_observation=first)
    assert loop.task_ok and loop.looks >= 4
    never = closed_loop(Scripted([]), BOWL, (0,), lambda s, r: restrict(s, set()), np.random.default_rng(0),
                        max_blind_looks=3)
    assert never.executed == [] and never.looks == 4 and not never.complete


def test_closed_loop_recovers_what_one_shot_planning_loses_under_noise():
    # the same observations: re-deciding after each grasp never does worse on average
    planner = HsrnPomdpPlanner(success_rates_file=UR5E_CAPABILITIES)
    from plugins.perception.noise import observe

    one_shot = closed = 0
    for k, truth in enumerate(generate_scenes(40, seed=5)):
        srt = StackingRelationTree.from_scene(truth)
        first = observe(truth, NOISE_LEVELS["moderate_table1"], np.random.default_rng([5, k]))
        for task in tasks_for_scene(truth, np.random.default_rng(k)):
            if not set(task.targets) <= set(first.ids):
                continue
            one_shot += whole_chain_rational(srt, task.targets, planner.plan(first, task.targets).chain)
            closed += closed_loop(planner, truth, task.targets, NOISE_LEVELS["moderate_table1"],
                                  np.random.default_rng([6, k]), first_observation=first).aos_ok
    assert closed > one_shot
