"""RetryAfterReconnect, NodeUnchanged and the NodeMonitor they read: a child that failed because
its plugin node went away is run once more when the node is back; any other failure stands."""

from __future__ import annotations

import time

from py_trees.common import Status

from executive.bus import Client, declare_alive, open_private_session
from executive.hosting import PluginCalls
from executive.outages import NodeMonitor
from executive.runner import executive_registry
from executive.tree import InputPort, SyncAction, load_tree

try:
    from bus_doubles.harness import unique_namespace
except ImportError:  # tests/ collected as a package
    from tests.bus_doubles.harness import unique_namespace


class FakeNodes:
    """The NodeMonitor interface, driven by the test."""

    def __init__(self) -> None:
        self.alive, self.lost, self.back = True, 0, 0

    def is_alive(self, kind: str) -> bool:
        return self.alive

    def losses(self, kind: str) -> int:
        return self.lost

    def epoch(self, kind: str) -> int:
        return self.back

    def go(self) -> None:
        self.alive, self.lost = False, self.lost + 1

    def come_back(self) -> None:
        self.alive, self.back = True, self.back + 1


class Plugins:
    def __init__(self, nodes, node_wait_s: float = 30.0) -> None:
        self.nodes, self.node_wait_s = nodes, node_wait_s


class CallThatLosesItsNode(SyncAction):
    """Fails, the first ``lose`` times because its node goes away meanwhile; then succeeds."""

    ports = [InputPort("lose", int, default=1)]
    calls = 0

    def on_tick(self) -> Status:
        type(self).calls += 1
        if type(self).calls <= self.get_input("lose"):
            self.context["plugins"].nodes.go()
            return Status.FAILURE
        return Status.SUCCESS


def tree_of(body: str, nodes, **plugin_args):
    registry = executive_registry()
    registry.register(CallThatLosesItsNode)
    CallThatLosesItsNode.calls = 0
    xml = f'<root BTCPP_format="4" main_tree_to_execute="M"><BehaviorTree ID="M">{body}</BehaviorTree></root>'
    return load_tree(xml, registry, context={"plugins": Plugins(nodes, **plugin_args) if nodes else None})


def test_a_child_whose_node_went_away_runs_again_once_the_node_is_back():
    nodes = FakeNodes()
    tree = tree_of('<RetryAfterReconnect kind="planner"><CallThatLosesItsNode/></RetryAfterReconnect>', nodes)
    assert tree.tick() is Status.RUNNING and CallThatLosesItsNode.calls == 1
    assert tree.tick() is Status.RUNNING  # waits, without blocking, while the node is gone
    nodes.come_back()
    assert tree.tick() is Status.SUCCESS and CallThatLosesItsNode.calls == 2


def test_a_failure_the_node_answered_itself_stands_at_once():
    nodes = FakeNodes()
    tree = tree_of('<RetryAfterReconnect kind="planner"><AlwaysFailure/></RetryAfterReconnect>', nodes)
    assert tree.tick() is Status.FAILURE


def test_one_retry_only_and_a_node_that_stays_away_fails_the_decorator():
    nodes = FakeNodes()
    tree = tree_of('<RetryAfterReconnect kind="planner"><CallThatLosesItsNode lose="2"/></RetryAfterReconnect>', nodes)
    assert tree.tick() is Status.RUNNING
    nodes.come_back()
    assert tree.tick() is Status.FAILURE and CallThatLosesItsNode.calls == 2  # lost again: the failure stands
    # a node that does not come back within wait_ms (here the run's node wait)
    tree = tree_of('<RetryAfterReconnect kind="planner" error="{why}"><CallThatLosesItsNode/></RetryAfterReconnect>',
                   FakeNodes(), node_wait_s=0.2)
    started = time.monotonic()
    assert tree.tick_while_running(0.01) is Status.FAILURE
    assert 0.2 <= time.monotonic() - started < 2.0
    assert tree.get("why") == "the planner node did not come back within 0.2 s"


def test_node_unchanged_compares_the_epoch_and_without_a_monitor_nothing_changes():
    nodes = FakeNodes()
    check = '<NodeUnchanged kind="planner" epoch="{epoch}"/>'
    tree = tree_of(check, nodes)
    tree.set("epoch", 0)
    assert tree.tick() is Status.SUCCESS
    nodes.go()
    nodes.come_back()
    assert tree.tick() is Status.FAILURE
    tree.set("epoch", 1)
    assert tree.tick() is Status.SUCCESS
    # a bare context: the decorator passes its child's result through, the condition holds
    bare = tree_of(f'<Sequence>{check}<RetryAfterReconnect kind="planner"><AlwaysFailure/></RetryAfterReconnect>'
                   '</Sequence>', None)
    bare.set("epoch", 0)
    assert bare.tick() is Status.FAILURE


def test_the_monitor_counts_a_nodes_outages_from_its_liveliness_token():
    session = open_private_session()
    namespace = unique_namespace()
    try:
        token = declare_alive(session, "planner", "P", namespace)
        calls = PluginCalls(Client(session), {"planner": "P"}, namespace)
        assert not calls.wait_for_nodes(["planner"], 10)
        monitor = NodeMonitor(calls, ["planner"])
        assert (monitor.epoch("planner"), monitor.losses("planner"), monitor.is_alive("planner")) == (0, 0, True)
        token.undeclare()
        watcher = calls.client.watcher_for(calls.alive_key("planner"))
        assert watcher.wait_until_lost(calls.alive_key("planner"), 5)
        assert monitor.losses("planner") == 1 and not monitor.is_alive("planner") and monitor.epoch("planner") == 0
        token = declare_alive(session, "planner", "P", namespace)
        assert watcher.wait_for([calls.alive_key("planner")], 5)
        assert monitor.epoch("planner") == 1
        assert [e["event"] for e in monitor.take_events()] == ["lost", "back"] and monitor.take_events() == []
        [outage] = monitor.outages()
        assert outage["kind"] == "planner" and outage["node"] == "P" and outage["back_at"] > outage["lost_at"]
        monitor.close()
        token.undeclare()
        calls.client.close()
    finally:
        session.close()
