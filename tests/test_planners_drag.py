"""A child grasped alone where it rests: its own grasp rate there, and the drag (the inner bowl of
a nest lifts the outer one), and what hsrn_pomdp does about them."""

import json

import pytest

from executive.messages import MessageError, Relation, SceneGraph, SceneObject
from plugins.planners.capabilities import Capabilities
from plugins.planners.hsrn_pomdp import HsrnPomdpPlanner
from plugins.robots.sapien_ur5e import CAPABILITIES_FILE as UR5E_CAPABILITIES


def _rates(tmp_path, drag_bowl: float, drag_fruit: float = 0.0, spoon_alone: float = 0.9):
    data = {
        "default": {"grasp": 0.9, "carry": 0.9},
        "categories": {
            "bowl": {"grasp": 0.95, "carry": 0.95,
                     "child_alone": {"bowl": {"grasp": 0.95, "drag": drag_bowl},
                                     "apple": {"grasp": 0.6, "drag": drag_fruit, "kind": "fruit"},
                                     "spoon": {"grasp": spoon_alone, "drag": 0.0, "kind": "cutlery"}}},
            "apple": {"grasp": 0.95},
            "spoon": {"grasp": 0.9},
        },
    }
    path = tmp_path / "rates.json"
    path.write_text(json.dumps(data))
    return path


def _nest(child: str = "bowl") -> SceneGraph:
    """Outer bowl 0 with ``child`` 1 resting in it, and an unrelated apple 2."""
    objects = (SceneObject(0, "bowl", 1.0, None), SceneObject(1, child, 1.0, None), SceneObject(2, "apple", 1.0, None))
    return SceneGraph(objects=objects, relations=(Relation(0, 1, "stable"),), pair_probs=None)


def _steps(plan):
    return [(s.object, s.destination, tuple(s.carries)) for s in plan.chain]


def test_capabilities_read_drag_and_default_to_none(tmp_path):
    caps = Capabilities.load(_rates(tmp_path, 0.9, 0.1))
    assert caps.drag("bowl", "bowl") == pytest.approx(0.9)
    assert caps.drag("bowl", "apple") == pytest.approx(0.1)
    assert caps.drag("bowl", "peach") == pytest.approx(0.1)  # the fruit kind's rate
    assert caps.drag("plate", "bowl") == 0.0  # not measured: not dragged
    assert Capabilities.ideal().drag("bowl", "bowl") == 0.0
    assert caps.grasp_alone("bowl", "apple") == pytest.approx(0.6)
    assert caps.grasp_alone("bowl", "fork") == pytest.approx(0.9)  # the cutlery kind's rate in a bowl
    assert caps.grasp_alone("plate", "apple") == caps.grasp("apple")  # not measured: its own rate


def test_a_drag_rate_outside_zero_one_is_a_clear_error(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"categories": {"bowl": {"grasp": 0.9, "child_alone": {"bowl": {"grasp": 0.9, "drag": 1.5}}}}}))
    with pytest.raises(MessageError, match="child_alone.bowl.drag"):
        Capabilities.load(path)


def test_without_drag_the_inner_bowl_is_taken_off_the_target_first(tmp_path):
    planner = HsrnPomdpPlanner(success_rates_file=_rates(tmp_path, 0.0))
    assert _steps(planner.plan(_nest(), [0])) == [(1, "non_target", ()), (0, "target", ())]


def test_a_nest_that_drags_is_carried_into_the_target_area_whole(tmp_path):
    # grasping the inner bowl alone would take the target with it into the non-target area
    planner = HsrnPomdpPlanner(success_rates_file=_rates(tmp_path, 0.9))
    assert _steps(planner.plan(_nest(), [0])) == [(0, "target", (1,))]


def test_a_rare_drag_still_leaves_the_non_target_out_of_the_target_area(tmp_path):
    planner = HsrnPomdpPlanner(success_rates_file=_rates(tmp_path, 0.9, drag_fruit=0.1))
    assert _steps(planner.plan(_nest("apple"), [0])) == [(1, "non_target", ()), (0, "target", ())]


def test_drag_does_not_change_a_task_where_both_are_targets(tmp_path):
    dragging = HsrnPomdpPlanner(success_rates_file=_rates(tmp_path, 0.9))
    still = HsrnPomdpPlanner(success_rates_file=_rates(tmp_path, 0.0))
    assert _steps(dragging.plan(_nest(), [0, 1])) == _steps(still.plan(_nest(), [0, 1])) == [(0, "target", (1,))]


def _spoon_in_bowl() -> SceneGraph:
    objects = (SceneObject(0, "bowl", 1.0, None), SceneObject(1, "spoon", 1.0, None))
    return SceneGraph(objects=objects, relations=(Relation(0, 1, "stable"),), pair_probs=None)


def test_a_spoon_that_cannot_be_pinched_in_its_bowl_is_brought_with_the_bowl(tmp_path):
    pinchable = HsrnPomdpPlanner(success_rates_file=_rates(tmp_path, 0.0, spoon_alone=0.9))
    assert _steps(pinchable.plan(_spoon_in_bowl(), [0])) == [(1, "non_target", ()), (0, "target", ())]
    stuck = HsrnPomdpPlanner(success_rates_file=_rates(tmp_path, 0.0, spoon_alone=0.05))
    assert _steps(stuck.plan(_spoon_in_bowl(), [0])) == [(0, "target", (1,))]


def _three_nest() -> SceneGraph:
    """Bowl 0 with bowl 1 in it and bowl 2 in that."""
    objects = tuple(SceneObject(i, "bowl", 1.0, None) for i in range(3))
    return SceneGraph(objects=objects, relations=(Relation(0, 1, "stable"), Relation(1, 2, "stable")), pair_probs=None)


def test_the_top_bowl_of_a_three_bowl_nest_drags_the_target_at_the_bottom_through_the_middle_one(tmp_path):
    # taking the top bowl off lifts the middle one, which lifts the target under it: all three
    # would go to the non-target area, so the nest goes whole into the target area
    planner = HsrnPomdpPlanner(success_rates_file=_rates(tmp_path, 0.9))
    assert _steps(planner.plan(_three_nest(), [0])) == [(0, "target", (1, 2))]
    # a robot that never drags takes the two off first (the middle one carrying the top one)
    still = HsrnPomdpPlanner(success_rates_file=_rates(tmp_path, 0.0))
    assert _steps(still.plan(_three_nest(), [0])) == [(1, "non_target", (2,)), (0, "target", ())]


def test_with_the_measured_robot_a_three_bowl_nest_is_brought_whole_for_its_bottom_bowl():
    # the robot's capability file: a bowl in a bowl lifts the one under it 9 times in 10; taking
    # the middle bowl off (the top one in it) would lose the target, which costs more than two
    # non-targets delivered with it
    planner = HsrnPomdpPlanner(success_rates_file=UR5E_CAPABILITIES)
    assert planner.capabilities.drag("bowl", "bowl") > 0.5
    assert _steps(planner.plan(_three_nest(), [0])) == [(0, "target", (1, 2))]
