"""SceneGraph v1 / Plan v1 / robot messages: round trips and validation naming the bad field."""

import json

import numpy as np
import pytest

from executive.messages import (
    GraspAction, GraspResult, GraspStep, MessageError, Observation, Plan, SceneGraph, SceneSpec,
    message_from_wire, message_to_wire,
)
from tests.doubles.table_robot import DEFAULT_SCENE


def scene(**changes):
    data = json.loads(json.dumps(DEFAULT_SCENE))
    data.update(changes)
    return data


def test_scene_graph_round_trip_and_queries():
    graph = SceneGraph.from_dict(DEFAULT_SCENE)
    assert SceneGraph.from_json(graph.to_json()).to_dict() == graph.to_dict()
    assert [r.child for r in graph.children(0)] == [1, 4]
    assert [r.parent for r in graph.parents(2)] == [1]
    assert graph.ids_of_category("bowl") == [1]


@pytest.mark.parametrize("data, field, text", [
    ({"version": 2}, "version", "unknown SceneGraph version 2"),
    ({"objects": [{"id": 0, "category": "plate"}, {"id": 0, "category": "bowl"}], "relations": []},
     "objects[1].id", "duplicate id 0"),
    ({"relations": [{"parent": 0, "child": 9, "kind": "stable"}]}, "relations[0].child", "unknown object id 9"),
    ({"relations": [{"parent": 1, "child": 1, "kind": "weak"}]}, "relations[0]", "self-loop"),
    ({"relations": [{"parent": 0, "child": 1, "kind": "glued"}]}, "relations[0].kind", "expected one of stable, weak"),
    ({"relations": [{"parent": 0, "child": 1, "kind": "stable"}, {"parent": 1, "child": 2, "kind": "stable"},
                    {"parent": 2, "child": 0, "kind": "weak"}]}, "relations", "cycle in certain relations"),
    ({"objects": [{"id": 0, "category": "plate", "score": 1.5}]}, "objects[0].score", "must lie in [0, 1]"),
    ({"objects": [{"id": 0, "category": "plate", "bbox": [5, 5, 1, 1]}]}, "objects[0].bbox", "x2/y2"),
    ({"colour": "red"}, "colour", "unknown field"),
])
def test_scene_graph_rejects_bad_input_naming_the_field(data, field, text):
    with pytest.raises(MessageError) as info:
        SceneGraph.from_dict(scene(**data) if "version" not in data else data)
    assert info.value.field == field
    assert text in str(info.value)


def test_pair_probs_must_be_distributions():
    n = len(DEFAULT_SCENE["objects"])
    probs = np.zeros((n, n, 5))
    probs[..., 4] = 1.0
    good = scene(pair_probs={"classes": ["op", "oc", "np", "nc", "none"], "probs": probs.tolist()})
    graph = SceneGraph.from_dict(good)
    assert graph.pair_probs.probs.shape == (n, n, 5)
    probs[1, 2] = [0.5, 0.1, 0.1, 0.1, 0.1]  # sums to 0.9
    bad = scene(pair_probs={"classes": ["op", "oc", "np", "nc", "none"], "probs": probs.tolist()})
    with pytest.raises(MessageError, match=r"pair_probs.probs\[1\]\[2\]: probabilities sum to 0.9"):
        SceneGraph.from_dict(bad)
    with pytest.raises(MessageError, match="expected shape"):
        SceneGraph.from_dict(scene(pair_probs={"classes": ["op", "oc", "np", "nc", "none"], "probs": [[0.2] * 5]}))


def test_empty_scene_with_pair_probs_round_trips():
    empty = SceneGraph.from_dict({"version": 1, "objects": [], "relations": [],
                                  "pair_probs": {"classes": ["op", "oc", "np", "nc", "none"], "probs": []}})
    assert empty.pair_probs.probs.shape == (0, 0, 5)
    assert SceneGraph.from_json(empty.to_json()).pair_probs.probs.shape == (0, 0, 5)


def test_cycles_are_allowed_when_relations_are_only_the_most_likely_tree():
    n = len(DEFAULT_SCENE["objects"])
    probs = np.full((n, n, 5), 0.2)
    data = scene(relations=[{"parent": 0, "child": 1, "kind": "weak"}, {"parent": 1, "child": 0, "kind": "weak"}])
    with pytest.raises(MessageError):
        SceneGraph.from_dict(data)
    data["pair_probs"] = {"classes": ["op", "oc", "np", "nc", "none"], "probs": probs.tolist()}
    with pytest.raises(MessageError, match="already related"):
        SceneGraph.from_dict(data)  # still one relation per pair


def test_plan_round_trip_and_validation():
    plan = Plan(planner="p", targets=(1,), chain=(GraspStep(1, "target", (2,)),))
    data = plan.to_dict()
    assert data["first"] == {"object": 1, "destination": "target", "carries": [2]}
    assert Plan.from_dict(data) == plan
    assert Plan(planner="p", targets=(1,)).to_dict()["first"] is None
    data["first"] = {"object": 2, "destination": "target", "carries": []}
    with pytest.raises(MessageError, match="first: must equal chain"):
        Plan.from_dict(data)
    with pytest.raises(MessageError, match=r"chain\[0\].destination"):
        Plan.from_dict({"version": 1, "planner": "p", "targets": [1], "chain": [{"object": 1, "destination": "bin"}]})
    with pytest.raises(MessageError, match="cannot carry itself"):
        GraspStep.from_dict({"object": 1, "destination": "target", "carries": [1]})


def test_robot_messages_on_the_wire():
    obs = Observation(rgb=np.zeros((4, 6, 3), np.uint8), depth=np.zeros((4, 6), np.uint16),
                      intrinsics=np.eye(3), camera_pose=np.eye(4), stamp=1.5)
    back = message_from_wire(message_to_wire(obs), Observation)
    assert back.rgb.shape == (4, 6, 3) and back.stamp == 1.5
    with pytest.raises(MessageError, match="depth: shape"):
        Observation.from_dict({**obs.to_dict(), "depth": np.zeros((3, 6), np.uint16)})
    with pytest.raises(MessageError, match="rgb: expected dtype uint8"):
        Observation.from_dict({**obs.to_dict(), "rgb": np.zeros((4, 6, 3), np.float32)})
    graph = SceneGraph.from_dict(DEFAULT_SCENE)
    action = GraspAction.from_step(GraspStep(1, "target", (2,)), graph)
    assert action.category == "bowl" and action.bbox == (20.0, 12.0, 50.0, 36.0)
    assert GraspAction.from_dict(action.to_dict()) == action
    with pytest.raises(MessageError, match="scene does not contain"):
        GraspAction.from_step(GraspStep(42, "target"), graph)
    result = GraspResult(success=False, duration_s=3.0, failure_reason="slipped")
    assert GraspResult.from_dict(result.to_dict()) == result
    with pytest.raises(MessageError, match="success: expected true or false"):
        GraspResult.from_dict({"version": 1, "success": "yes"})
    assert SceneSpec.from_dict(SceneSpec(seed=3, options={"objects": 4}).to_dict()).seed == 3
    with pytest.raises(MessageError, match="type: expected a Plan message"):
        message_from_wire(message_to_wire(result), Plan)


def test_a_relation_s_probability_is_that_of_its_class_for_its_pair():
    graph = SceneGraph.from_dict(DEFAULT_SCENE)
    assert graph.relation_probability(graph.relations[0]) is None  # no pair probabilities
    n = len(graph.objects)
    probs = np.zeros((n, n, 5))
    probs[..., 4] = 1.0
    stable = next(r for r in graph.relations if r.kind == "stable")
    i, j = graph.index_of(stable.parent), graph.index_of(stable.child)
    probs[i, j] = [0.1, 0.0, 0.7, 0.0, 0.2]  # op, oc, np, nc, none
    graph = SceneGraph.from_dict(scene(pair_probs={"classes": ["op", "oc", "np", "nc", "none"], "probs": probs.tolist()}))
    assert graph.relation_probability(stable) == pytest.approx(0.7)
