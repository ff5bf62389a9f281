"""No head-of-line blocking: a service answers one caller's small request while another caller's
slow one is in progress, keeps each caller's requests in order, bounds its worker pool and each
caller's queue, and a plugin that is not reentrant still sees one call at a time.

The bound asserted here is 0.75 s, a quarter of the slow request; the measured figures are in
docs/results.md ("Bus: concurrency and faults").
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from executive.bus import Client, RemoteError, Service, open_embedded_session, open_session, service_key
from executive.hosting import PluginCalls, PluginHost, RequestLimits
from executive.messages import SceneGraph, SceneObject
from tests.doubles.table_robot import LeafFirstPlanner

try:
    from bus_doubles.harness import unique_namespace
except ImportError:  # tests/ collected as a package
    from tests.bus_doubles.harness import unique_namespace

SLOW_S = 3.0
SMALL_BOUND_S = 0.75  # much lower than SLOW_S, generous for a loaded machine


@pytest.fixture()
def callers():
    """A serving session and two caller sessions linked to it over loopback."""
    server, endpoint = open_embedded_session()
    a = open_session(connect=[endpoint], listen=[])
    b = open_session(connect=[endpoint], listen=[])
    yield server, Client(a), Client(b)
    for session in (a, b, server):
        session.close()


def slow_echo(request):
    time.sleep(float(request.get("sleep_s", 0)))
    return request


def wait_served(client: Client, key: str) -> None:
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        if client.call_async(key, {"n": -1}, timeout_s=5, alive_key=None).wait().ok:
            return
        time.sleep(0.05)
    raise TimeoutError(key)


def test_a_small_request_is_not_held_up_by_another_callers_slow_one(callers):
    server, a, b = callers
    key = service_key("robot", "echo", "slow", unique_namespace())
    service = Service(server, key, slow_echo)
    try:
        wait_served(a, key)
        wait_served(b, key)
        assert a.caller != b.caller
        started = time.monotonic()
        big = a.call_async(key, {"sleep_s": SLOW_S}, timeout_s=30, alive_key=None)
        time.sleep(0.3)
        sent = time.monotonic()
        assert b.call(key, {"n": 1}, timeout_s=30, alive_key=None) == {"n": 1}
        small_s = time.monotonic() - sent
        assert big.wait().ok
        big_s = time.monotonic() - started
        print(f"small request answered in {small_s * 1000:.1f} ms while a {big_s:.2f} s request ran")
        assert big_s >= SLOW_S and small_s < SMALL_BOUND_S
    finally:
        service.close()


def test_one_callers_requests_are_handled_in_order(callers):
    server, a, _ = callers
    key = service_key("robot", "echo", "order", unique_namespace())
    seen: list[int] = []
    service = Service(server, key, lambda request: seen.append(request["n"]) or slow_echo(request))
    try:
        wait_served(a, key)
        seen.clear()
        first = a.call_async(key, {"n": 1, "sleep_s": 1.0}, timeout_s=30, alive_key=None)
        second = a.call_async(key, {"n": 2}, timeout_s=30, alive_key=None)
        assert second.wait().ok and first.poll() is not None  # the small one waited for the first
        assert seen == [1, 2] and service.most_in_progress == 1
    finally:
        service.close()


def test_the_pool_and_each_callers_queue_are_bounded(callers):
    server, a, b = callers
    key = service_key("robot", "echo", "bounded", unique_namespace())
    service = Service(server, key, slow_echo, workers=1, max_queued_per_caller=2)
    try:
        wait_served(a, key)
        wait_served(b, key)
        running = a.call_async(key, {"sleep_s": 1.5}, timeout_s=30, alive_key=None)
        time.sleep(0.3)
        queued = [a.call_async(key, {"n": k}, timeout_s=30, alive_key=None) for k in range(2)]
        time.sleep(0.3)
        refused = a.call_async(key, {"n": 9}, timeout_s=30, alive_key=None).wait(timeout_s=1.0)
        assert refused is not None and refused.remote_type == "Busy", refused
        # the other caller still gets in line (one worker: it waits for the request in progress)
        other = b.call_async(key, {"n": 7}, timeout_s=30, alive_key=None)
        assert all(p.wait().ok for p in [running, *queued, other])
        assert service.most_in_progress == 1
    finally:
        service.close()


def test_several_callers_share_a_bounded_pool(callers):
    server, a, b = callers
    # a third caller: the server's own session
    c = Client(server)
    key = service_key("robot", "echo", "pool", unique_namespace())
    service = Service(server, key, slow_echo, workers=2)
    try:
        for client in (a, b, c):
            wait_served(client, key)
        started = time.monotonic()
        pending = [client.call_async(key, {"sleep_s": 1.0}, timeout_s=30, alive_key=None) for client in (a, b, c)]
        assert all(p.wait().ok for p in pending)
        took = time.monotonic() - started
        assert service.most_in_progress == 2 and 1.9 < took < 3.5  # two at once, then the third
    finally:
        c.close()
        service.close()


# ------------------------------------------------------------------------------ plugins


def scene(n: int) -> SceneGraph:
    return SceneGraph(objects=tuple(SceneObject(id=k, category="apple") for k in range(n)))


class BigScenePlanner(LeafFirstPlanner):
    """A pure planner that takes SLOW_S over a scene of more than 20 objects; counts how many of
    its calls overlap."""

    REENTRANT = True

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.active = 0
        self.most_active = 0

    def plan(self, scene, targets):
        with self._lock:
            self.active += 1
            self.most_active = max(self.most_active, self.active)
        try:
            if len(scene.objects) > 20:
                time.sleep(SLOW_S)
            return super().plan(scene, targets)
        finally:
            with self._lock:
                self.active -= 1


class StatefulPlanner(BigScenePlanner):
    REENTRANT = False


def host_planner(server, plugin, limits=None):
    namespace = unique_namespace()
    plugin.NAME = "big"
    host = PluginHost(plugin, server, namespace, limits=limits or RequestLimits(max_objects=500))
    return host, namespace


def plan_calls(client: Client, namespace: str) -> PluginCalls:
    calls = PluginCalls(client, {"planner": "big"}, namespace)
    assert not calls.wait_for_nodes(["planner"], 20)
    return calls


def test_a_pure_planner_answers_a_small_scene_while_another_caller_plans_a_large_one(callers):
    server, a, b = callers
    plugin = BigScenePlanner()
    host, namespace = host_planner(server, plugin)
    try:
        first, second = plan_calls(a, namespace), plan_calls(b, namespace)
        started = time.monotonic()
        big = first.call_async("planner", "plan", scene(300), [0], timeout_s=30)
        time.sleep(0.3)
        sent = time.monotonic()
        assert second.call("planner", "plan", scene(3), [1]).chain
        small_s = time.monotonic() - sent
        assert big.wait().ok
        big_s = time.monotonic() - started
        print(f"small scene planned in {small_s * 1000:.1f} ms while a 300-object scene took {big_s:.2f} s")
        assert small_s < SMALL_BOUND_S < SLOW_S <= big_s
        assert plugin.most_active == 2
    finally:
        host.close()


def test_a_plugin_that_is_not_reentrant_takes_calls_one_at_a_time_and_limits_still_answer_at_once(callers):
    server, a, b = callers
    plugin = StatefulPlanner()
    host, namespace = host_planner(server, plugin, RequestLimits(max_request_bytes=100_000, max_objects=400))
    try:
        first, second = plan_calls(a, namespace), plan_calls(b, namespace)
        big = first.call_async("planner", "plan", scene(300), [0], timeout_s=30)
        time.sleep(0.3)
        # refusals come before the plugin's turn, so they do not wait for the slow call
        sent = time.monotonic()
        with pytest.raises(Exception, match="401 objects exceed the limit of 400"):
            second.call("planner", "plan", scene(401), [0])
        with pytest.raises(RemoteError, match="PayloadTooLarge"):
            b.call(second.key("planner", "plan"), {"blob": np.zeros(200_000, np.uint8)}, timeout_s=10, alive_key=None)
        refusals_s = time.monotonic() - sent
        small = second.call_async("planner", "plan", scene(3), [1], timeout_s=30)
        assert big.wait().ok and small.wait().ok
        assert refusals_s < SMALL_BOUND_S
        assert plugin.most_active == 1  # the small scene waited for its turn
    finally:
        host.close()
