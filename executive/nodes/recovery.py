"""Tree nodes for plugin nodes that go away and come back (docs/design.md 7).

Recovery is spelled out in the trees, not hidden in the plugin actions:

* ``RetryAfterReconnect kind="planner"`` (decorator) ticks its child; when the child fails
  because the plugin node of ``kind`` went away (its liveliness token went while the child ran,
  or the node is gone now), it waits, RUNNING and without blocking, for the node to come back
  (up to ``wait_ms``, by default the run's ``--node-wait``) and then runs the child once more
  (``num_attempts`` times at most). A failure the node answered itself stands at once.
* ``NodeUnchanged kind="planner" epoch="{planner_epoch}"`` (condition) is SUCCESS while the node
  has not come back from an outage since ``epoch``, the node's epoch ``BeginTask`` wrote when it
  told the planner the task began; a restarted planner has lost the task's looks and is told to
  begin it again (``trees/fetch_loop.xml``).

Both read the run's :class:`executive.outages.NodeMonitor` (``plugins.nodes`` in the tree's
context); without one (a tree ticked on a bare bus), RetryAfterReconnect passes its child's result
through and NodeUnchanged is SUCCESS.
"""

from __future__ import annotations

import time
from typing import Any

from py_trees.behaviour import Behaviour
from py_trees.common import Status

from ..tree import Condition, InputPort, NodeConfig
from ..tree.builtins.ticking import BtDecorator, BtTick
from ..tree.status import tick_child
from .plugin_actions import ERROR_PORT

NODE_WAIT_S = 30.0  # when the context does not say (executive.hosting.NODE_WAIT_S)


def node_monitor(context: Any) -> Any:
    """The run's node monitor, or None."""
    return getattr(context.get("plugins"), "nodes", None)


KIND_PORT = InputPort("kind", str, required=True, description="the plugin kind: perception, planner or robot")


class RetryAfterReconnect(BtDecorator):
    """Run the child again once its plugin node is back, after a failure its outage caused."""

    ID = "RetryAfterReconnect"
    description = "retry the child after its plugin node went away and came back"
    ports = [
        KIND_PORT,
        InputPort("num_attempts", int, default=1, description="retries after outages before a failure stands"),
        InputPort("wait_ms", int, default=-1,
                  description="how long to wait for the node to come back; -1: the run's --node-wait"),
        ERROR_PORT,
    ]

    def __init__(self, name: str, config: NodeConfig, child: Behaviour):
        super().__init__(name, config, child)
        self._retries = 0
        self._losses = 0  # the node's losses when the child started
        self._deadline: float | None = None  # while waiting for the node to come back
        self._timer: int | None = None

    def _stop_waiting(self) -> None:
        self._deadline = None
        if self._timer is not None:
            self.cancel_wake_up(self._timer)
            self._timer = None

    def on_halt(self) -> None:
        self._stop_waiting()
        self._retries = 0

    def _wait_s(self) -> float:
        wait_ms = self.get_input("wait_ms")
        if wait_ms >= 0:
            return wait_ms / 1000.0
        return float(getattr(self.context.get("plugins"), "node_wait_s", NODE_WAIT_S))

    def bt_tick(self) -> BtTick:
        nodes = node_monitor(self.context)
        kind = self.get_input("kind")
        child = self.decorated
        self.status = Status.RUNNING
        if nodes is None:
            return (yield from tick_child(child))
        if self._deadline is not None:
            if not nodes.is_alive(kind):
                if time.monotonic() < self._deadline:
                    return Status.RUNNING
                self._stop_waiting()
                self._retries = 0
                return self.fail(f"the {kind} node did not come back within {self._wait_s():.3g} s")
            self._stop_waiting()
            self._retries += 1
        if child.status is Status.INVALID:
            self._losses = nodes.losses(kind)
        result = yield from tick_child(child)
        if result is Status.FAILURE:
            self.reset_child()
            outage = nodes.losses(kind) != self._losses or not nodes.is_alive(kind)
            if outage and self._retries < self.get_input("num_attempts"):
                self._deadline = time.monotonic() + self._wait_s()
                self._timer = self.request_wake_up_at(self._deadline)
                self.request_wake_up()  # it may be back already
                self.feedback_message = f"waiting for the {kind} node to come back"
                return Status.RUNNING
            self._retries = 0
        elif result is Status.SUCCESS:
            self._retries = 0
        return result


class NodeUnchanged(Condition):
    """SUCCESS while the plugin node of ``kind`` has not come back from an outage since ``epoch``."""

    description = "the plugin node of kind has not come back from an outage since epoch (BeginTask's)"
    ports = [
        KIND_PORT,
        InputPort("epoch", int, default=0, description="the node's epoch when the task began (BeginTask's epoch)"),
    ]

    def check(self) -> bool:
        nodes = node_monitor(self.context)
        return nodes is None or nodes.epoch(self.get_input("kind")) <= self.get_input("epoch")


RECOVERY_NODES = (RetryAfterReconnect, NodeUnchanged)
