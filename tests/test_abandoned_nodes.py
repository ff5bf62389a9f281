"""Objects the robot gave up on: remembered by RememberAbandoned, planned around by the Plan node."""

from __future__ import annotations

from types import SimpleNamespace

from py_trees.common import Status

from executive.messages import GraspResult, GraspStep, Plan, SceneGraph
from executive.nodes import abandoned_ids
from executive.runner import executive_registry
from executive.tree import load_tree

REMEMBER = """<root BTCPP_format="4" main_tree_to_execute="M"><BehaviorTree ID="M">
  <RememberAbandoned result="{result}" plan="{plan}" scene="{scene}" abandoned="{abandoned}"/>
</BehaviorTree></root>"""

PLAN = """<root BTCPP_format="4" main_tree_to_execute="M"><BehaviorTree ID="M">
  <Plan scene="{scene}" targets="{targets}" abandoned="{abandoned}" plan="{plan}"/>
</BehaviorTree></root>"""

PLATE = [188, 75, 401, 250]
SLIVER = [201, 181, 390, 250]  # the strip of that plate's box a second, partial detection gives


def scene(*objects) -> SceneGraph:
    """objects: (id, category, box)."""
    return SceneGraph.from_dict({"version": 1, "objects": [
        {"id": i, "category": c, "bbox": list(b)} for i, c, b in objects], "relations": []})


def plan(first: int, carries=()) -> Plan:
    return Plan(planner="p", targets=(first,), chain=(GraspStep(object=first, destination="target", carries=tuple(carries)),))


def remember(tree, scene_graph, plan_message, result):
    tree.set("scene", scene_graph)
    tree.set("plan", plan_message)
    tree.set("result", result)
    assert tree.tick() is Status.SUCCESS
    return tree.get("abandoned", None)


def test_a_given_up_object_is_remembered_once_and_forgotten_when_what_covered_it_was_taken():
    tree = load_tree(REMEMBER, executive_registry(), inputs={"scene": None, "plan": None, "result": None})
    two_plates = scene((0, "plate", PLATE), (1, "plate", SLIVER))
    failed = GraspResult(success=False, failure_reason="the gripper closed on nothing")
    gave_up = GraspResult(success=False, failure_reason="6 tries of it failed", gave_up=True)
    assert remember(tree, two_plates, plan(1), failed) == []  # a plain failure is no give-up
    assert remember(tree, two_plates, plan(1), gave_up) == [
        {"category": "plate", "bbox": SLIVER, "reason": "6 tries of it failed"}]
    assert len(remember(tree, two_plates, plan(1), gave_up)) == 1  # the same object again
    # the sliver is neither the plate over it nor a plate elsewhere
    assert list(abandoned_ids(tree.get("abandoned"), two_plates)) == [1]
    assert abandoned_ids(tree.get("abandoned"), scene((4, "plate", PLATE))) == {}
    # a success elsewhere changes nothing; taking the plate whose box held the sliver forgives it
    apart = scene((0, "plate", PLATE), (1, "plate", SLIVER), (2, "apple", [500, 300, 540, 340]))
    assert len(remember(tree, apart, plan(2), GraspResult(success=True))) == 1
    assert remember(tree, two_plates, plan(0), GraspResult(success=True)) == []


class _Plugins:
    """The run's bus as the plugin actions see it: the planner answers with ``reply``."""

    names = {"planner": "p"}

    def __init__(self, reply):
        self.reply, self.requests = reply, []

    def call_async(self, kind, verb, *args, timeout_s):
        self.requests.append((kind, verb, args))
        return SimpleNamespace(poll=lambda: SimpleNamespace(ok=True, value=self.reply(*args), error=None),
                               cancel=lambda: None)


def _plan_tree(plugins):
    return load_tree(PLAN, executive_registry(), inputs={"scene": None, "targets": None, "abandoned": None},
                     context={"plugins": plugins})


def _tick(tree, scene_graph, targets, abandoned):
    tree.set("scene", scene_graph)
    tree.set("targets", targets)
    tree.set("abandoned", abandoned)
    return tree.tick(), tree.get("error", None)


def test_plan_asks_without_the_given_up_objects_and_fails_with_the_robot_s_reason_when_only_they_are_left():
    plugins = _Plugins(lambda s, targets: plan(targets[0]))
    tree = _plan_tree(plugins)
    abandoned = [{"category": "plate", "bbox": SLIVER, "reason": "6 tries of it failed"}]
    two_plates = scene((0, "plate", PLATE), (1, "plate", SLIVER))
    status, _ = _tick(tree, two_plates, [0, 1], abandoned)
    assert status is Status.SUCCESS and plugins.requests[-1][2][1] == [0] and tree.get("plan").first.object == 0
    asked = len(plugins.requests)
    status, error = _tick(tree, scene((1, "plate", SLIVER)), [1], abandoned)
    assert status is Status.FAILURE and len(plugins.requests) == asked  # the planner is not asked
    assert error == "the robot gave up on every remaining target: plate (object 1): 6 tries of it failed"


def test_plan_fails_when_the_plan_begins_with_a_given_up_object():
    # the target lies under the object the robot cannot take: the planner still wants it first
    tree = _plan_tree(_Plugins(lambda s, targets: plan(1)))
    status, error = _tick(tree, scene((0, "bowl", [100, 100, 200, 200]), (1, "apple", [130, 130, 170, 170])), [0],
                          [{"category": "apple", "bbox": [130, 130, 170, 170], "reason": "out of reach"}])
    assert status is Status.FAILURE
    assert error == "the plan begins with apple (object 1), which the robot gave up on: out of reach"
