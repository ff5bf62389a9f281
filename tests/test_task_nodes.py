"""Task nodes without plugins: target tracking across frames, the plan-done check, guards."""

from __future__ import annotations

import json

import pytest
from py_trees.common import Status

from executive.messages import Relation, SceneGraph, SceneObject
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


def test_a_target_that_left_with_another_object_is_not_taken_for_the_neighbour_of_its_category(tracker):
    """The grasp of the spoon took the target bowl along; the other bowl beside it was there all along."""
    tracker(scene((0, "bowl", 100), (1, "bowl", 150), (2, "spoon", 100)), targets="0")
    status, ids, error = tracker(scene((5, "bowl", 150)), targets="0", removed=[2])
    assert status is Status.FAILURE and ids == [] and "no remaining target visible" in error


def test_a_neighbour_close_to_a_target_that_left_stays_the_neighbour(tracker):
    """Nested bowls side by side: the target's pair went; the other pair's outer bowl is near its old box."""
    tracker(scene((2, "bowl", 120), (4, "bowl", 100), (5, "bowl", 98)), targets="4")
    # bowl 2 is where it was, 0.7 box diagonals from the target's old box (within a frame's shift)
    status, ids, _ = tracker(scene((7, "bowl", 120)), targets="4", removed=[5])
    assert status is Status.FAILURE and ids == []


def test_nested_bowls_sharing_a_centre_are_told_apart_by_their_size(tracker):
    """The inner bowl (target) and the outer one have the same box centre; the plate beside them left."""
    def frame(*objects, removed=None):
        return tracker(SceneGraph.from_dict({"version": 1, "relations": [], "objects": [
            {"id": i, "category": c, "bbox": b} for i, c, b in objects]}), targets="3", removed=removed)

    frame((1, "plate", [400, 200, 600, 400]), (2, "bowl", [245, 43, 380, 161]), (3, "bowl", [258, 53, 368, 151]))
    status, ids, _ = frame((5, "bowl", [257, 53, 368, 151]), (6, "bowl", [245, 42, 380, 161]), removed=[1])
    assert status is Status.SUCCESS and ids == [5]


def test_plates_of_one_stack_are_told_apart_by_their_level_in_the_stack(tracker):
    """Target: the middle plate of a three-plate stack.  A failed grasp dragged the top plate
    partly off; the boxes of the middle and the top plate now fit either entry about equally
    (the top plate's old box is even nearer the middle plate's new one), but the middle plate
    still lies on one plate and the top one on two (an episode fetched the top plate instead)."""
    def frame(boxes):
        return tracker(SceneGraph.from_dict({"version": 1, "objects": [
            {"id": i, "category": "plate", "bbox": b} for i, b in enumerate(boxes)], "relations": [
            {"parent": 0, "child": 1, "kind": "stable"}, {"parent": 2, "child": 3, "kind": "stable"},
            {"parent": 3, "child": 4, "kind": "stable"}]}), targets="3")

    frame([[279, 172, 556, 438], [120, 17, 717, 589], [75, 257, 257, 453], [6, 209, 256, 452], [7, 210, 251, 447]])
    status, ids, _ = frame([[279, 172, 556, 438], [283, 173, 553, 433], [10, 210, 249, 324], [7, 213, 255, 408],
                            [25, 257, 277, 480]])
    assert status is Status.SUCCESS and ids == [3]


def test_stack_levels_count_the_objects_underneath_and_survive_cycles():
    from executive.nodes.task_nodes import stack_levels

    def graph(relations):
        return SceneGraph(objects=tuple(SceneObject(i, "plate") for i in range(4)),
                          relations=tuple(Relation(p, c, "stable") for p, c in relations), pair_probs=None)

    assert stack_levels(graph([(0, 1), (1, 2), (0, 2)])) == {0: 0, 1: 1, 2: 2, 3: 0}
    # a noisy most-likely SRT may hold a cycle: every level stays finite
    levels = stack_levels(graph([(0, 1), (1, 2), (2, 0)]))
    assert set(levels) == {0, 1, 2, 3} and max(levels.values()) <= 3


def test_a_target_pushed_where_no_object_of_its_category_was_is_still_found(tracker):
    tracker(scene((0, "bowl", 100), (1, "apple", 150)), targets="0")
    assert tracker(scene((3, "bowl", 150), (4, "apple", 200)), targets="0")[:2] == (Status.SUCCESS, [3])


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


TRACK_WITH_RECALL = TRACK.replace('target_ids="{ids}"', 'target_ids="{ids}" recall="{recall}"')


def test_a_target_the_detector_often_misses_is_looked_for_longer_while_the_others_are_fetched():
    tree = load_tree(TRACK_WITH_RECALL, executive_registry(), inputs={"scene": None, "targets": "lemon,apple",
                                                                      "recall": None})
    tree.set("recall", {"default": 0.9, "categories": {"lemon": 0.6}})
    tree.set("scene", scene((0, "lemon", 100), (1, "apple", 200)))
    assert tree.tick() is Status.SUCCESS
    # the lemon, at recall 0.6, is missed six frames in a row: still looked for, the apple served
    for k in range(6):
        tree.set("scene", scene((5, "apple", 200)))
        assert tree.tick() is Status.SUCCESS, tree.get("error", None)
        assert tree.get("ids", None) == [5]
    tree.set("scene", scene((5, "apple", 200)))
    assert tree.tick() is Status.FAILURE
    assert tree.get("error", None) == "lost target lemon: out of sight for 7 frames without being grasped"


def test_recall_never_shortens_the_frames_a_target_is_looked_for():
    tree = load_tree(TRACK_WITH_RECALL, executive_registry(), inputs={"scene": None, "targets": "bowl,apple",
                                                                      "recall": None})
    tree.set("recall", {"default": 0.99})
    tree.set("scene", scene((0, "bowl", 100), (1, "apple", 200)))
    assert tree.tick() is Status.SUCCESS
    for _ in range(2):
        tree.set("scene", scene((5, "apple", 200)))
        assert tree.tick() is Status.SUCCESS
    tree.set("scene", scene((5, "apple", 200)))
    assert tree.tick() is Status.FAILURE and tree.get("error", None).startswith("lost target bowl: out of sight for 3")


def test_presence_after_misses_follows_the_recall():
    from executive.nodes.presence import LOST_BELOW, present_probability

    assert present_probability(0, 0.9) == pytest.approx(0.95)
    # a miss says more about an object the detector seldom misses
    assert present_probability(1, 0.95) < present_probability(1, 0.6)
    frames = {r: next(k for k in range(3, 30) if present_probability(k, r) < LOST_BELOW) for r in (0.9, 0.8, 0.6)}
    assert frames == {0.9: 3, 0.8: 4, 0.6: 7}


def test_a_recall_file_with_confusions_is_checked_and_read(tmp_path):
    from executive.nodes.presence import category_recall
    from executive.plugins import PluginError, read_recall_file

    path = tmp_path / "recall.json"
    path.write_text(json.dumps({"default": 0.9, "categories": {"spoon": 0.9}, "confusion": {"spoon": {"fork": 0.05}}}))
    recall = read_recall_file(path)
    assert category_recall(recall, "spoon") == pytest.approx(0.95)
    assert category_recall(recall, "bowl") == pytest.approx(0.9)  # the default: no confusions of its own
    for bad in ({"spoon": {"fork": 1.5}}, {"spoon": 0.05}, {"spoon": {"fork": "often"}}):
        path.write_text(json.dumps({"default": 0.9, "categories": {"spoon": 0.9}, "confusion": bad}))
        with pytest.raises(PluginError, match="'confusion'"):
            read_recall_file(path)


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


# --- fetched targets that come back onto the table ------------------------------------------------

def test_a_carried_target_that_fell_off_is_a_target_again(tracker):
    # the apple (a target) lies on the plate (a target); the bowl is no target
    assert tracker(scene((0, "plate", 100), (1, "apple", 105), (2, "bowl", 300)),
                   targets="plate,apple")[:2] == (Status.SUCCESS, [0, 1])
    # the plate was lifted with the apple, but the apple rolled off onto the table
    assert tracker(scene((5, "bowl", 300), (6, "apple", 160)), targets="plate,apple",
                   removed=[0, 1])[:2] == (Status.SUCCESS, [6])
    assert tracker(scene((7, "bowl", 301), (8, "apple", 161)), targets="plate,apple")[:2] == (Status.SUCCESS, [8])
    # fetched for good this time
    assert tracker(scene((9, "bowl", 300)), targets="plate,apple", removed=[8])[:2] == (Status.SUCCESS, [])


def test_a_non_target_of_the_category_that_stayed_is_not_taken_for_the_fallen_target(tracker):
    # apple 1 on the plate is the target, apple 2 elsewhere is not
    assert tracker(scene((0, "plate", 100), (1, "apple", 105), (2, "apple", 300)),
                   targets="0,1")[:2] == (Status.SUCCESS, [0, 1])
    # the plate left with its apple, which fell back far away: the apple that stayed is no target
    assert tracker(scene((5, "apple", 302), (6, "apple", 450)), targets="0,1",
                   removed=[0, 1])[:2] == (Status.SUCCESS, [6])


def test_a_non_target_that_only_stayed_is_no_target(tracker):
    tracker(scene((0, "plate", 100), (1, "apple", 105), (2, "apple", 300)), targets="0,1")
    for frame in range(4):
        assert tracker(scene((5, "apple", 300 + frame)), targets="0,1",
                       removed=[0, 1] if frame == 0 else None)[:2] == (Status.SUCCESS, [])


def test_a_non_target_missed_in_the_planned_scene_is_not_taken_for_the_fallen_target(tracker):
    tracker(scene((0, "plate", 100), (1, "apple", 105), (2, "apple", 300)), targets="0,1")
    # the detector missed the other apple in the frame the grasp was planned for
    assert tracker(scene((3, "plate", 100), (4, "apple", 105)), targets="0,1")[:2] == (Status.SUCCESS, [3, 4])
    # seen again after the grasp: it was on the table before; the apple far off is the one that fell
    assert tracker(scene((5, "apple", 300), (6, "apple", 450)), targets="0,1",
                   removed=[3, 4])[:2] == (Status.SUCCESS, [6])


def test_a_misplaced_box_of_a_non_target_is_not_taken_for_the_fetched_target(tracker):
    tracker(scene((0, "plate", 100), (1, "plate", 300), (2, "bowl", 400)), targets="0")
    # the target plate was fetched; perception puts the other plate's box far from where it was
    for frame in range(3):
        assert tracker(scene((1, "plate", 520 + frame), (2, "bowl", 400)), targets="0",
                       removed=[0] if frame == 0 else None)[:2] == (Status.SUCCESS, [])


def test_of_several_fetched_targets_of_a_category_only_those_back_are_targets(tracker):
    # a target bowl with two target apples in it, lifted in one go; one apple fell out
    tracker(scene((0, "bowl", 100), (1, "apple", 102), (2, "apple", 108), (3, "plate", 300)))
    assert tracker(scene((4, "plate", 300), (5, "apple", 60)), removed=[0, 1, 2])[:2] == (Status.SUCCESS, [5])
    assert tracker(scene((6, "plate", 300)), removed=[5])[:2] == (Status.SUCCESS, [])
    # the other apple and the bowl stay fetched
    for x in (300, 302, 299):
        assert tracker(scene((7, "plate", x)))[:2] == (Status.SUCCESS, [])


def test_a_fetched_target_that_slipped_back_into_its_place_is_a_target_again(tracker):
    tracker(scene((0, "bowl", 100), (1, "apple", 200)))
    # reported as taken, yet the bowl is back where it was
    assert tracker(scene((2, "bowl", 101), (3, "apple", 200)), removed=[0])[:2] == (Status.SUCCESS, [2, 3])


def test_a_fallen_target_missed_in_the_first_frame_after_the_grasp_is_found_in_the_next(tracker):
    tracker(scene((0, "plate", 100), (1, "apple", 105), (2, "bowl", 300)), targets="plate,apple,bowl")
    assert tracker(scene((3, "bowl", 300)), targets="plate,apple,bowl", removed=[0, 1])[:2] == (Status.SUCCESS, [3])
    assert tracker(scene((4, "bowl", 300), (5, "apple", 170)),
                   targets="plate,apple,bowl")[:2] == (Status.SUCCESS, [4, 5])


def test_all_targets_include_an_object_that_fell_back(tracker):
    tracker(scene((0, "plate", 100), (1, "apple", 105), (2, "bowl", 300)), targets="all")
    assert tracker(scene((3, "bowl", 300), (4, "apple", 170)), targets="all",
                   removed=[0, 1])[:2] == (Status.SUCCESS, [3, 4])


def test_a_target_memory_kept_as_a_list_is_still_read():
    tree = load_tree(TRACK, executive_registry(), inputs={"scene": None, "targets": "bowl"})
    tree.set("scene", scene((4, "bowl", 102)))
    tree.set("memory", [{"category": "bowl", "bbox": [100, 10, 120, 30], "id": 0, "missing": 0}])
    assert tree.tick() is Status.SUCCESS and tree.get("ids") == [4]


def test_all_targets_look_again_before_the_table_counts_as_clear(tracker):
    # the last bowl is missed in one frame: the task must not end there
    tracker(scene((0, "plate", 100), (1, "bowl", 300)), targets="all")
    status, ids, error = tracker(scene(), targets="all", removed=[0])
    assert status is Status.FAILURE and ids == [] and "1 of 3 looks" in error
    assert tracker(scene((2, "bowl", 300)), targets="all")[:2] == (Status.SUCCESS, [2])
    # really clear: three empty frames in a row
    assert tracker(scene(), targets="all", removed=[2])[0] is Status.FAILURE
    assert tracker(scene(), targets="all")[0] is Status.FAILURE
    assert tracker(scene(), targets="all")[:2] == (Status.SUCCESS, [])


def test_all_targets_on_a_table_that_was_empty_from_the_start_succeed_at_once(tracker):
    assert tracker(scene(), targets="all")[:2] == (Status.SUCCESS, [])


def test_a_target_gone_with_a_grasp_into_the_target_area_is_fetched(tracker):
    # the knife (a target) leant on the target bowl; its grasp took the bowl along
    tracker(scene((0, "bowl", 100), (1, "knife", 105), (2, "plate", 300)), targets="0,1")
    assert tracker(scene((3, "plate", 300)), targets="0,1", removed=[1])[:2] == (Status.SUCCESS, [])


def test_a_duplicate_box_on_a_target_that_vanished_before_its_grasp_went_with_it(tracker):
    # the first look boxed the saucer twice (a second, smaller box on it); the second box was gone
    # by the next look, and the saucer's grasp into the target area fetched the one saucer there was
    first = scene((2, "saucer", 100), (4, "banana", 300))
    first = SceneGraph.from_dict({**first.to_dict(), "objects": [*first.to_dict()["objects"],
                                                                 {"id": 5, "category": "saucer", "bbox": [104, 14, 120, 24]}]})
    assert tracker(first, targets="saucer")[:2] == (Status.SUCCESS, [2, 5])
    assert tracker(scene((2, "saucer", 100)), targets="saucer", removed=[4])[:2] == (Status.SUCCESS, [2])
    assert tracker(scene(), targets="saucer", removed=[2])[:2] == (Status.SUCCESS, [])


def test_a_target_under_a_name_the_detector_is_measured_to_confuse_it_with_is_still_followed():
    tree = load_tree(TRACK.replace('target_ids="{ids}"', 'target_ids="{ids}" recall="{recall}"'),
                     executive_registry(), inputs={"scene": None, "targets": "spoon", "recall": None})

    def frame(scene_graph, recall):
        tree.set("scene", scene_graph)
        tree.set("recall", recall)
        return tree.tick(), tree.get("ids", None)

    measured = {"default": 0.9, "categories": {"spoon": 0.94}, "confusion": {"spoon": {"fork": 0.037}}}
    assert frame(scene((0, "spoon", 100), (1, "knife", 300)), measured) == (Status.SUCCESS, [0])
    # the next look calls the spoon a fork, where it lay: still the target spoon
    assert frame(scene((4, "fork", 103), (5, "knife", 300)), measured) == (Status.SUCCESS, [4])
    # a knife where the spoon lay is no spoon: the detector was never seen to call spoons knives
    status, ids = frame(scene((6, "knife", 103)), measured)
    assert status is Status.FAILURE and ids == []
    # without the measured confusion the fork is no spoon
    tree.set("memory", None)
    frame(scene((0, "spoon", 100), (1, "knife", 300)), {"default": 0.9})
    status, ids = frame(scene((4, "fork", 103), (5, "knife", 300)), {"default": 0.9})
    assert status is Status.FAILURE and ids == []


def test_a_target_missed_before_and_after_a_neighbours_grasp_is_still_a_target(tracker):
    # the knife leant on the bowl; missed in the frame before the bowl's grasp and in the one
    # after, it lay there all along: it is no second box of the bowl, and it is found again
    tracker(scene((0, "bowl", 100), (1, "knife", 110)), targets="0,1")
    assert tracker(scene((2, "bowl", 100)), targets="0,1")[:2] == (Status.SUCCESS, [2])
    status, ids, error = tracker(scene(), targets="0,1", removed=[2])
    assert status is Status.FAILURE and "no remaining target visible" in error
    assert tracker(scene((5, "knife", 110)), targets="0,1")[:2] == (Status.SUCCESS, [5])


def test_a_target_taken_for_gone_with_a_grasp_that_was_only_missed_is_found_again(tracker):
    tracker(scene((0, "bowl", 100), (1, "knife", 105), (2, "plate", 300)), targets="0,1")
    tracker(scene((3, "plate", 300)), targets="0,1", removed=[1])
    assert tracker(scene((4, "bowl", 100), (3, "plate", 300)), targets="0,1")[:2] == (Status.SUCCESS, [4])


def test_a_target_that_vanished_away_from_the_grasp_is_still_looked_for(tracker):
    tracker(scene((0, "bowl", 100), (1, "knife", 300)), targets="0,1")
    status, ids, error = tracker(scene(), targets="0,1", removed=[1])
    assert status is Status.FAILURE and "no remaining target visible" in error
