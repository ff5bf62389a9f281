"""hsrn_pomdp's belief tracking across the looks of a task (paper eq. 5)."""

import json

import numpy as np
import pytest

from executive.messages import PAIR_CLASSES, PairProbs, Relation, SceneGraph, SceneObject
from executive.plugins import VERBS
from plugins.planners.capabilities import DEFAULT_SUCCESS_RATES
from plugins.planners.hsrn_pomdp import HsrnPomdpPlanner
from plugins.planners.hsrn_pomdp.tracking import RelationTracker

OP, OC, NP, NC, NONE = (PAIR_CLASSES.index(c) for c in ("op", "oc", "np", "nc", "none"))
SWAP = [OC, OP, NC, NP, NONE]


def _look(rows: dict, objects, boxes=None) -> SceneGraph:
    """A noisy look: ``rows[(i, j)]`` is the 5-class distribution of object i relative to j
    (ids); every other pair is unrelated.  ``objects``: (id, category) in the look's order."""
    index = {oid: k for k, (oid, _) in enumerate(objects)}
    n = len(objects)
    probs = np.zeros((n, n, 5))
    probs[:, :, NONE] = 1.0
    for (i, j), row in rows.items():
        row = np.asarray(row, dtype=np.float64)
        probs[index[i], index[j]] = row
        probs[index[j], index[i]] = row[SWAP]
    objs = tuple(
        SceneObject(oid, cat, 1.0, None if boxes is None else boxes[oid]) for oid, cat in objects
    )
    relations = []
    for (i, j), row in rows.items():
        best = int(np.argmax(row))
        if best in (OP, NP):
            relations.append(Relation(i, j, "stable" if best == NP else "weak"))
    return SceneGraph(objects=objs, relations=tuple(relations), pair_probs=PairProbs(probs=probs))


def _row(p_np: float, rest: int = OP) -> list[float]:
    row = [0.0] * 5
    row[NP] = p_np
    row[rest] += 1.0 - p_np
    return row


CUP_SPOON = ((0, "cup"), (1, "spoon"), (2, "pear"))


def _p(scene: SceneGraph, i: int, j: int, cls: int) -> float:
    return float(scene.pair_probs.probs[scene.index_of(i), scene.index_of(j), cls])


def test_confident_looks_outweigh_one_ambiguous_look():
    tracker = RelationTracker()
    for _ in range(3):
        tracker.update(_look({(0, 1): _row(0.97)}, CUP_SPOON))
    fused = tracker.update(_look({(0, 1): _row(0.58)}, CUP_SPOON))
    assert _p(fused, 0, 1, NP) > 0.97
    # the mirrored entry stays the class-swapped distribution
    assert _p(fused, 1, 0, NC) == pytest.approx(_p(fused, 0, 1, NP))
    assert fused.pair_probs.probs.sum(axis=2) == pytest.approx(np.ones((3, 3)))


def test_first_look_is_passed_through_and_reset_forgets():
    tracker = RelationTracker()
    look = _look({(0, 1): _row(0.58)}, CUP_SPOON)
    assert np.allclose(tracker.update(look).pair_probs.probs, look.pair_probs.probs)
    tracker.update(_look({(0, 1): _row(0.97)}, CUP_SPOON))
    tracker.reset()
    assert np.allclose(tracker.update(look).pair_probs.probs, look.pair_probs.probs)


def test_object_order_may_change_between_looks():
    tracker = RelationTracker()
    tracker.update(_look({(0, 1): _row(0.9)}, CUP_SPOON))
    reordered = ((2, "pear"), (1, "spoon"), (0, "cup"))
    fused = tracker.update(_look({(0, 1): _row(0.9)}, reordered))
    assert _p(fused, 0, 1, NP) > 0.95
    assert _p(fused, 1, 0, NC) == pytest.approx(_p(fused, 0, 1, NP))


def test_a_moved_or_renamed_object_starts_afresh():
    boxes = {0: (100, 100, 200, 200), 1: (120, 120, 180, 180), 2: (400, 100, 450, 150)}
    tracker = RelationTracker()
    tracker.update(_look({(0, 1): _row(0.97)}, CUP_SPOON, boxes))
    moved = {**boxes, 1: (300, 300, 360, 360)}  # the spoon fell off the cup
    fused = tracker.update(_look({(0, 1): _row(0.1, NONE)}, CUP_SPOON, moved))
    assert _p(fused, 0, 1, NP) == pytest.approx(0.1)
    # an id that now names another category is another object
    tracker = RelationTracker()
    tracker.update(_look({(0, 1): _row(0.97)}, CUP_SPOON))
    fused = tracker.update(_look({(0, 1): _row(0.3, NONE)}, ((0, "cup"), (1, "fork"), (2, "pear"))))
    assert _p(fused, 0, 1, NP) == pytest.approx(0.3)


def test_persistence_bounds_what_old_looks_are_worth():
    sticky, forgetful = RelationTracker(persistence=1.0), RelationTracker(persistence=0.5)
    for tracker in (sticky, forgetful):
        for _ in range(4):
            tracker.update(_look({(0, 1): _row(0.9)}, CUP_SPOON))
    last = _look({(0, 1): _row(0.02, NONE)}, CUP_SPOON)  # the spoon is gone from the cup
    assert _p(forgetful.update(last), 0, 1, NP) < _p(sticky.update(last), 0, 1, NP)


def test_certain_scenes_pass_through_and_bad_options_are_refused():
    tracker = RelationTracker()
    certain = SceneGraph(objects=(SceneObject(0, "cup"), SceneObject(1, "spoon")), relations=(Relation(0, 1, "stable"),))
    assert tracker.update(certain) is certain
    assert tracker.looks == 0
    with pytest.raises(ValueError):
        RelationTracker(persistence=1.5)
    with pytest.raises(ValueError):
        RelationTracker(evidence_weight=0.0)
    with pytest.raises(ValueError):
        HsrnPomdpPlanner(track_belief="maybe")


@pytest.fixture
def isolated_rates(tmp_path):
    """The packaged capability file without the child-alone rates: the spoon is as easy to take
    out of the cup as off the table, so only the relation belief decides whether to carry it."""
    data = json.loads(DEFAULT_SUCCESS_RATES.read_text())
    for entry in data["categories"].values():
        entry.pop("child_alone", None)
    path = tmp_path / "rates.json"
    path.write_text(json.dumps(data))
    return path


def test_tracking_planner_carries_what_earlier_looks_saw_stable(isolated_rates):
    """The table-clearing case that the memoryless planner lost: cup -> spoon seen stable in
    every look but the last, which is ambiguous (P(np) 0.58, the rest weak)."""
    confident, ambiguous = _look({(0, 1): _row(0.97)}, CUP_SPOON), _look({(0, 1): _row(0.58)}, CUP_SPOON)
    memoryless = HsrnPomdpPlanner(success_rates_file=isolated_rates)
    assert memoryless.plan(ambiguous, [0, 1, 2]).first.object == 1  # spoon grasped apart
    # the looks come without grasps in between (not the task trees' loop): no failed steps
    tracking = HsrnPomdpPlanner(success_rates_file=isolated_rates, learn_outcomes=False)
    tracking.begin_task()
    tracking.plan(confident, [0, 1, 2])
    tracking.plan(confident, [0, 1, 2])
    step = tracking.plan(ambiguous, [0, 1, 2]).first
    assert step.object == 0 and step.carries == (1,)
    # a new task forgets the looks of the last one; switched off, the planner never tracks
    tracking.begin_task()
    assert tracking.plan(ambiguous, [0, 1, 2]).first.object == 1
    off = HsrnPomdpPlanner(success_rates_file=isolated_rates, track_belief="false")
    off.begin_task()
    off.plan(confident, [0, 1, 2])
    assert off.plan(ambiguous, [0, 1, 2]).first.object == 1


def test_without_begin_task_the_planner_is_memoryless(isolated_rates):
    planner = HsrnPomdpPlanner(success_rates_file=isolated_rates)
    confident, ambiguous = _look({(0, 1): _row(0.97)}, CUP_SPOON), _look({(0, 1): _row(0.58)}, CUP_SPOON)
    planner.plan(confident, [0, 1, 2])
    assert planner.plan(ambiguous, [0, 1, 2]).first.object == 1


def test_begin_task_is_a_planner_verb_without_arguments():
    verb = VERBS["planner"]["begin_task"]
    assert verb.arguments == () and verb.reply is None
    assert verb.encode_request() == {}
