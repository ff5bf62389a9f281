"""Task nodes without plugins: target tracking across frames, the plan-done check, guards."""

from __future__ import annotations

import pytest
from py_trees.common import Status

from executive.messages import SceneGraph
from executive.nodes import parse_target_spec
from executive.runner import executive_registry
from executive.tree import load_tree

TRACK = """<root BTCPP_format="4" main_tree_to_execute="M"><BehaviorTree ID="M">
  <UpdateTargets scene="{scene}" targets="{targets}" memory="{memory}" removed="{removed}" target_ids="{ids}"/>
</BehaviorTree></root>"""


def scene(*objects) -> SceneGraph:
    """objects: (id, category, x) with a 20-pixel box at x."""
    return SceneGraph.from_dict({"version": 1, "objects": [
        {"id": i, "category": c, "bbox": [x, 10, x + 20, 30]} for i, c, x in objects], "relations": []})


@pytest.fixture
def tracker():
    tree = load_tree(TRACK, executive_registry(), inputs={"scene": None, "targets": None})

    def frame(scene_graph, targets="bowl,apple", removed=None):
        tree.set("scene", scene_graph)
        tree.set("targets", targets)
        if removed is not None:
            tree.set("removed", removed)
        status = tree.tick()
        return status, tree.get("ids", None), tree.get("error", None)

    return frame


def test_targets_by_name_are_followed_across_renumbered_frames(tracker):
    assert tracker(scene((0, "plate", 0), (1, "bowl", 100), (2, "apple", 200)))[:2] == (Status.SUCCESS, [1, 2])
    # perception renumbers; the bowl moved a little
    assert tracker(scene((5, "apple", 201), (6, "bowl", 104), (7, "plate", 0)))[:2] == (Status.SUCCESS, [5, 6])


def test_a_pushed_target_is_found_beyond_its_old_box_but_not_across_the_table(tracker):
    tracker(scene((0, "bowl", 100), (1, "apple", 200)))
    # pushed by two box diagonals: still the same bowl
    assert tracker(scene((3, "bowl", 155), (4, "apple", 200)))[:2] == (Status.SUCCESS, [3, 4])
    # the bowl left (carried off with another object); a bowl ten diagonals away is another one
    status, ids, _ = tracker(scene((5, "bowl", 450), (6, "apple", 200)))
    assert status is Status.SUCCESS and ids == [6]


def test_fetched_targets_leave_the_list_and_the_task_ends(tracker):
    tracker(scene((0, "bowl", 100), (1, "apple", 200), (2, "spoon", 105)))
    # the bowl was lifted with the spoon in it
    assert tracker(scene((7, "apple", 200)), removed=[0, 2])[:2] == (Status.SUCCESS, [7])
    assert tracker(scene(), removed=[7])[:2] == (Status.SUCCESS, [])


def test_removed_ids_are_applied_once(tracker):
    tracker(scene((0, "bowl", 100), (1, "apple", 200)))
    assert tracker(scene((1, "bowl", 100)), removed=[1])[:2] == (Status.SUCCESS, [1])  # the apple went
    # a stale 'removed' must not drop the bowl, which now has the apple's old id
    assert tracker(scene((1, "bowl", 100)))[:2] == (Status.SUCCESS, [1])


def test_a_target_that_vanished_without_a_grasp_is_lost_after_three_frames(tracker):
    tracker(scene((0, "bowl", 100)), targets="bowl")
    status, ids, error = tracker(scene((1, "plate", 0)), targets="bowl")
    assert status is Status.FAILURE and "no remaining target visible" in error
    tracker(scene((1, "plate", 0)), targets="bowl")
    status, ids, error = tracker(scene((1, "plate", 0)), targets="bowl")
    assert status is Status.FAILURE and error == "lost target bowl: out of sight for 3 frames without being grasped"


def test_a_target_missed_for_one_frame_comes_back(tracker):
    tracker(scene((0, "bowl", 100), (1, "apple", 200)))
    assert tracker(scene((4, "apple", 200)))[:2] == (Status.SUCCESS, [4])  # bowl missed by the detector
    assert tracker(scene((8, "bowl", 100), (9, "apple", 200)))[:2] == (Status.SUCCESS, [8, 9])


def test_unknown_targets_in_the_first_frame_fail_with_what_is_seen(tracker):
    status, _, error = tracker(scene((0, "plate", 0)), targets="bowl")
    assert status is Status.FAILURE and error == "no 'bowl' on the table; perception sees plate"
    status, _, error = tracker(scene((0, "plate", 0)), targets="7")
    assert status is Status.FAILURE and error == "unknown target id 7; perception sees ids [0]"


def test_all_means_every_object_of_each_frame(tracker):
    assert tracker(scene((3, "plate", 0), (4, "bowl", 50)), targets="all")[:2] == (Status.SUCCESS, [3, 4])


def test_target_spec_parsing():
    assert parse_target_spec("1, 2") == [1, 2]
    assert parse_target_spec("bowl;3") == ["bowl", 3]
    assert parse_target_spec("ALL") == "all"
    with pytest.raises(ValueError, match="no targets given"):
        parse_target_spec(" , ")
