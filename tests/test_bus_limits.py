"""Request limits of a served plugin: an oversized payload or a scene with too many objects is
refused with a clear error before anything is built from it, and the node keeps serving."""

from __future__ import annotations

import numpy as np
import pytest

from executive.bus import Client, RemoteError, open_embedded_session
from executive.hosting import PluginCalls, PluginHost, RequestLimits
from executive.messages import SceneGraph, SceneObject
from plugins.planners.traversal import TraversalPlanner

try:
    from bus_doubles.harness import unique_namespace
except ImportError:  # tests/ collected as a package
    from tests.bus_doubles.harness import unique_namespace


def scene(n: int) -> SceneGraph:
    return SceneGraph(objects=tuple(SceneObject(id=k, category="apple") for k in range(n)))


@pytest.fixture(scope="module")
def planner():
    session, _ = open_embedded_session()
    namespace = unique_namespace()
    plugin = TraversalPlanner()
    plugin.NAME = "limited"
    host = PluginHost(plugin, session, namespace, limits=RequestLimits(max_request_bytes=200_000, max_objects=50))
    calls = PluginCalls(Client(session), {"planner": "limited"}, namespace)
    assert not calls.wait_for_nodes(["planner"], 20)
    yield calls
    host.close()
    session.close()


def test_a_scene_over_the_object_limit_is_refused_and_the_node_keeps_serving(planner):
    with pytest.raises(Exception, match=r"scene\.objects: 51 objects exceed the limit of 50 per request"):
        planner.call("planner", "plan", scene(51), [0])
    assert planner.call("planner", "plan", scene(50), [0]).chain  # the limit itself is allowed


def test_an_oversized_request_is_refused_before_it_is_decoded(planner):
    client, key = planner.client, planner.key("planner", "plan")
    with pytest.raises(RemoteError, match="PayloadTooLarge: request of .* bytes exceeds this service's limit of 200000"):
        client.call(key, {"blob": np.zeros(300_000, np.uint8)}, timeout_s=10, alive_key=None)
    assert planner.call("planner", "plan", scene(3), [1]).chain


def test_limits_from_the_command_line():
    import argparse

    from executive.bus.session import add_bus_arguments

    parser = add_bus_arguments(argparse.ArgumentParser())
    limits = RequestLimits.from_args(parser.parse_args(["--max-request-mib", "0.5", "--max-objects", "12"]))
    assert limits == RequestLimits(max_request_bytes=524288, max_objects=12)
    assert RequestLimits.from_args(parser.parse_args([])) == RequestLimits(64 * 1024 * 1024, 200)
