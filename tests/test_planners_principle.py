"""The reference principle (docs/design.md 5.2) on hand-made scenes, one clause at a time."""

import pytest

from executive.messages import GraspStep, MessageError, SceneGraph
from plugins.planners.principle import (
    StackingRelationTree,
    action_object_set,
    carried_relation,
    check_chain,
    first_action_rational,
    normalize_targets,
    rationality,
    reference_chain,
    relevant_set,
    whole_chain_rational,
)


def tree(objects, relations):
    scene = SceneGraph.from_dict({
        "version": 1,
        "objects": [{"id": i, "category": c} for i, c in objects],
        "relations": [{"parent": p, "child": c, "kind": k} for p, c, k in relations],
        "pair_probs": None,
    })
    return scene, StackingRelationTree.from_scene(scene)


# plate 0 <-s- bowl 1 <-s- spoon 2
_, NESTED = tree([(0, "plate"), (1, "bowl"), (2, "spoon")], [(0, 1, "stable"), (1, 2, "stable")])


def test_relevant_set_is_targets_and_everything_above():
    assert relevant_set(NESTED, {1}) == {1, 2}
    assert relevant_set(NESTED, {0}) == {0, 1, 2}
    assert relevant_set(NESTED, {2}) == {2}


def test_stable_chain_of_targets_is_carried_by_the_bottom():
    assert action_object_set(NESTED, {0, 1, 2}) == {0: "target"}
    assert carried_relation(NESTED, {0, 1, 2}) == {1: 0, 2: 1}
    (step,) = reference_chain(NESTED, {0, 1, 2})
    assert step == GraspStep(0, "target", (1, 2))


def test_target_non_target_boundary_counts_as_weak():
    # bowl is the target, the spoon in it is not: remove the spoon first
    assert action_object_set(NESTED, {1}) == {2: "non_target", 1: "target"}
    # pile of non-targets (bowl + spoon) on a target plate: removed in one go
    assert action_object_set(NESTED, {0}) == {1: "non_target", 0: "target"}
    assert reference_chain(NESTED, {0})[0] == GraspStep(1, "non_target", (2,))


def test_target_inside_non_target_is_grasped_alone():
    assert action_object_set(NESTED, {2}) == {2: "target"}
    # target spoon in a non-target bowl on a target plate
    assert action_object_set(NESTED, {0, 2}) == {2: "target", 1: "non_target", 0: "target"}


def test_weak_child_on_a_target_is_not_carried():
    _, srt = tree([(0, "plate"), (1, "knife")], [(0, 1, "weak")])
    assert action_object_set(srt, {0, 1}) == {0: "target", 1: "target"}
    assert action_object_set(srt, {0}) == {0: "target", 1: "non_target"}
    assert [s.object for s in reference_chain(srt, {0, 1})] == [1, 0]


def test_two_supporters_are_never_carried():
    _, srt = tree([(0, "plate"), (1, "bowl"), (2, "knife")], [(0, 2, "stable"), (1, 2, "weak")])
    assert carried_relation(srt, {0, 1, 2}) == {}
    assert action_object_set(srt, {0}) == {0: "target", 2: "non_target"}
    assert action_object_set(srt, {0, 1, 2}) == {0: "target", 1: "target", 2: "target"}


def test_carried_needs_the_parent_in_u():
    # a target fork in a non-target mug: the mug is below, not in U
    _, srt = tree([(0, "mug"), (1, "fork")], [(0, 1, "stable")])
    assert action_object_set(srt, {1}) == {1: "target"}


def test_pile_of_non_targets_on_a_target():
    # plate 0 <- plate 1 <- plate 2 <- apple 3; target the bottom plate
    _, srt = tree([(0, "plate"), (1, "plate"), (2, "plate"), (3, "apple")], [(0, 1, "stable"), (1, 2, "stable"), (2, 3, "stable")])
    assert action_object_set(srt, {0}) == {1: "non_target", 0: "target"}
    assert reference_chain(srt, {0})[0] == GraspStep(1, "non_target", (2, 3))


def test_checker_accepts_the_reference_and_rejects_blocked_grasps():
    for targets in ({0}, {1}, {2}, {0, 2}, {0, 1, 2}):
        report = check_chain(NESTED, reference_chain(NESTED, targets), targets)
        assert report.ok, report.problems
    _, across = tree([(0, "plate"), (1, "bowl"), (2, "knife")], [(0, 2, "weak"), (1, 2, "weak")])
    blocked = check_chain(across, [GraspStep(0, "target")], {0})
    assert not blocked.valid and "2 still above" in blocked.problems[0]
    # lifting the bowl lifts the spoon in it (physics ignores target-ness); not declaring it is flagged
    undeclared = check_chain(NESTED, [GraspStep(1, "target")], {1})
    assert undeclared.valid and not undeclared.carries_match and undeclared.misplaced == [2]
    wrong_carry = check_chain(NESTED, [GraspStep(1, "target", ())], {1, 2})
    assert wrong_carry.valid and not wrong_carry.carries_match
    twice = check_chain(NESTED, [GraspStep(2, "target"), GraspStep(2, "target")], {2})
    assert not twice.valid


def test_checker_sees_weak_children_fall_and_misplaced_objects():
    _, srt = tree([(0, "plate"), (1, "knife")], [(0, 1, "weak")])
    assert not check_chain(srt, [GraspStep(0, "target")], {0}).valid
    greedy_like = check_chain(NESTED, [GraspStep(1, "target", (2,))], {1})
    assert greedy_like.valid and greedy_like.misplaced == [2] and not greedy_like.ok


def test_ar_f_and_ar_w_per_task():
    assert whole_chain_rational(NESTED, {0, 1, 2}, [GraspStep(0, "target", (1, 2))])
    assert not whole_chain_rational(NESTED, {0, 1, 2}, [GraspStep(2, "target"), GraspStep(1, "target"), GraspStep(0, "target")])
    # spoon first is graspable and in the reference AOS for {0, 2}
    assert first_action_rational(NESTED, {0, 2}, GraspStep(2, "target"))
    # the bowl is in the AOS for {0} but not graspable first when targets are {0, 2}
    assert not first_action_rational(NESTED, {0, 2}, GraspStep(1, "non_target"))
    # the wrong destination is not rational
    assert not first_action_rational(NESTED, {1}, GraspStep(2, "target"))
    assert not first_action_rational(NESTED, {1}, None)
    r = rationality([(True, True), (True, False), (False, False), (True, True)])
    assert (r.tasks, r.ar_f, r.ar_w) == (4, 75.0, 50.0)


def test_target_validation_errors_name_the_problem():
    scene, _ = tree([(0, "plate"), (1, "bowl")], [])
    with pytest.raises(MessageError, match="unknown target id 7"):
        normalize_targets(scene, [0, 7])
    with pytest.raises(MessageError, match="no targets"):
        normalize_targets(scene, [])
    assert normalize_targets(scene, [1, 1, 0]) == (1, 0)


def test_cyclic_noisy_trees_terminate():
    srt = StackingRelationTree([0, 1, 2], {(0, 1): "stable", (1, 2): "stable", (2, 0): "stable"})
    chain = reference_chain(srt, {0, 1, 2})
    assert chain  # a loop of carries is cut somewhere, so something is grasped
