"""Action nodes that call a plugin verb over the bus.

Each node sends its request in ``on_start`` and returns RUNNING; ``on_running`` polls the reply
without blocking; a halt cancels the request.  A timeout, a remote error or the loss of the
plugin's node (its liveliness token went away) ends the node with FAILURE and writes the reason
to the ``error`` output port (blackboard key ``error`` unless remapped).

The nodes find the bus through the tree's context key ``plugins``: an object with
``call_async(kind, verb, *args, timeout_s) -> pending`` whose ``poll()`` returns None while
waiting or an outcome with ``ok``, ``value`` and ``error`` (see :mod:`executive.hosting`).
"""

from __future__ import annotations

from typing import Any, ClassVar

from py_trees.common import Status

from ..messages import GraspAction, MessageError, Observation, SceneGraph, SceneSpec
from ..messages import Plan as PlanMessage
from ..tree import InputPort, OutputPort, StatefulAction
from .abandoned import abandoned_ids


def _timeout_port(default_s: float) -> Any:
    return InputPort("timeout_ms", int, default=int(default_s * 1000),
                     description="fail when the plugin has not replied within this many milliseconds")


ERROR_PORT = OutputPort("error", str, default="{error}", description="why the node failed")


class PluginAction(StatefulAction):
    """Base: one request to the run's plugin of ``KIND``, verb ``VERB``."""

    KIND: ClassVar[str] = ""
    VERB: ClassVar[str] = ""
    REPLY_PORT: ClassVar[str | None] = None  # output port that receives the decoded reply
    last_reply: Any = None  # the last decoded reply, for loggers and reports

    def arguments(self) -> tuple:
        """The verb's arguments, read from the input ports."""
        return ()

    def on_reply(self, value: Any) -> Status:
        """Handle the decoded reply; return the node's final status."""
        self.last_reply = value
        if self.REPLY_PORT is not None:
            self.set_output(self.REPLY_PORT, value)
        return Status.SUCCESS

    def on_start(self) -> Status:
        self._pending = None
        plugins = self.context.get("plugins")
        if plugins is None:
            return self.fail(f"{self.node_id()} needs the executive's plugin bus (context 'plugins')")
        try:
            args = self.arguments()
        except (MessageError, ValueError, TypeError) as exc:
            return self.fail(f"bad input: {exc}")
        timeout_s = self.get_input("timeout_ms") / 1000.0
        self._pending = plugins.call_async(self.KIND, self.VERB, *args, timeout_s=timeout_s)
        return self.on_running()

    def on_running(self) -> Status:
        outcome = self._pending.poll()
        if outcome is None:
            return Status.RUNNING
        self._pending = None
        if not outcome.ok:
            return self.fail(f"{self.KIND}/{self.VERB}: {outcome.error}")
        return self.on_reply(outcome.value)

    def on_halted(self) -> None:
        if self._pending is not None:
            self._pending.cancel()
            self._pending = None


class ResetRobot(PluginAction):
    """Reset the robot: a new scene from ``seed`` in simulation, home pose on a real arm."""

    KIND, VERB = "robot", "reset"
    description = "robot.reset(SceneSpec(seed, options))"
    ports = [
        InputPort("seed", int, default=0, description="scene seed"),
        InputPort("options", dict, default=None, description="world options (robot plugin specific)"),
        _timeout_port(300.0),
        ERROR_PORT,
    ]

    def arguments(self) -> tuple:
        return (SceneSpec(seed=self.get_input("seed"), options=self.get_input("options") or {}),)


class Observe(PluginAction):
    """Take one RGB-D frame; writes the Observation to ``observation``."""

    KIND, VERB, REPLY_PORT = "robot", "observe", "observation"
    description = "robot.observe() -> Observation"
    ports = [
        OutputPort("observation", Observation, description="the RGB-D frame"),
        _timeout_port(60.0),
        ERROR_PORT,
    ]


class Perceive(PluginAction):
    """Detect objects and stacking relations; writes the SceneGraph to ``scene``."""

    KIND, VERB, REPLY_PORT = "perception", "perceive", "scene"
    description = "perception.perceive(observation) -> SceneGraph"
    ports = [
        InputPort("observation", Observation, required=True, description="the frame to perceive"),
        OutputPort("scene", SceneGraph, description="detections and their stacking relation tree"),
        _timeout_port(60.0),
        ERROR_PORT,
    ]

    def arguments(self) -> tuple:
        return (self.get_input("observation"),)


class BeginTask(PluginAction):
    """Tell the planner that a new task starts, so that it forgets earlier tasks' observations.

    A planner that tracks its belief over the looks of a task (paper eq. 5) needs the boundary;
    the others ignore it.  Writes to ``epoch`` how many times the planner's node had come back
    from an outage when it was told (``NodeUnchanged`` compares: a planner restarted since then
    has forgotten the task, and is told again).
    """

    KIND, VERB = "planner", "begin_task"
    description = "planner.begin_task()"
    ports = [
        OutputPort("epoch", int, default="{planner_epoch}", description="the planner node's epoch it told"),
        _timeout_port(30.0),
        ERROR_PORT,
    ]

    def on_start(self) -> Status:
        nodes = getattr(self.context.get("plugins"), "nodes", None)
        self._epoch = 0 if nodes is None else nodes.epoch(self.KIND)
        return super().on_start()

    def on_reply(self, value: Any) -> Status:
        self.set_output("epoch", self._epoch)
        return super().on_reply(value)


class Plan(PluginAction):
    """Plan the decision chain for ``targets`` in ``scene``; writes the Plan to ``plan``.

    With no targets left there is nothing to ask: the node writes the empty plan (the report
    action) itself, so the loop ends once every target has left the table.  The objects of
    ``abandoned`` (:class:`RememberAbandoned`: the robot gave up on them) are no targets of the
    request, and FAILURE, with the robot's reason, when they are all that is left of the targets
    or when the plan would begin with one of them: the task ends honestly instead of asking the
    robot for what it said it cannot do.
    """

    KIND, VERB, REPLY_PORT = "planner", "plan", "plan"
    description = "planner.plan(scene, targets) -> Plan"
    ports = [
        InputPort("scene", SceneGraph, required=True, description="the perceived scene"),
        InputPort("targets", list[int], required=True, description="target object ids in that scene"),
        InputPort("abandoned", object, default=None,
                  description="objects the robot gave up on (RememberAbandoned): planned around"),
        OutputPort("plan", PlanMessage, description="the predicted decision chain (empty: nothing to do)"),
        _timeout_port(30.0),
        ERROR_PORT,
    ]

    _skipped: dict[int, dict] = {}  # the request's given-up objects (abandoned_ids), set in on_start

    def arguments(self) -> tuple:
        return (self.get_input("scene"), [t for t in self.get_input("targets") if t not in self._skipped])

    def on_start(self) -> Status:
        targets = list(self.get_input("targets"))
        if not targets:
            names = self.context["plugins"].names if "plugins" in self.context else {}
            return self.on_reply(PlanMessage(planner=names.get("planner", ""), targets=()))
        self._skipped = skipped = abandoned_ids(self.get_input("abandoned"), self.get_input("scene"))
        if all(t in skipped for t in targets):
            return self.fail("the robot gave up on every remaining target: " + "; ".join(
                f"{skipped[t]['category']} (object {t}): {skipped[t].get('reason')}" for t in targets))
        return super().on_start()

    def on_reply(self, value: Any) -> Status:
        first = getattr(value, "first", None)
        if first is not None and first.object in self._skipped:
            entry = self._skipped[first.object]
            super().on_reply(value)
            return self.fail(f"the plan begins with {entry['category']} (object {first.object}), which the robot "
                             f"gave up on: {entry.get('reason')}")
        return super().on_reply(value)


class ExecuteGrasp(PluginAction):
    """Execute the plan's first grasp; FAILURE (with the robot's reason) when the grasp failed.

    Writes the GraspResult to ``result`` and, to ``removed``, the ids (in the scene the plan was
    made for) of what the grasp took off the table: the grasped object and what it was expected
    to carry, or nothing after a failed grasp.  UpdateTargets uses it to tell a fetched target
    from one that merely left its box.
    """

    KIND, VERB, REPLY_PORT = "robot", "execute", "result"
    description = "robot.execute(GraspAction for plan.first) -> GraspResult"
    ports = [
        InputPort("plan", PlanMessage, required=True, description="plan whose first step is executed"),
        InputPort("scene", SceneGraph, required=True, description="the scene the plan was made for (boxes)"),
        OutputPort("result", object, description="the GraspResult"),
        OutputPort("removed", list[int], default="{removed}", description="ids the grasp took off the table"),
        _timeout_port(300.0),
        ERROR_PORT,
    ]

    def arguments(self) -> tuple:
        plan = self.get_input("plan")
        if plan.first is None:
            raise ValueError("the plan is empty: nothing to execute")
        return (GraspAction.from_step(plan.first, self.get_input("scene")),)

    def on_start(self) -> Status:
        self._step = self.get_input("plan").first
        self.set_output("removed", [])
        return super().on_start()

    def on_reply(self, value: Any) -> Status:
        super().on_reply(value)
        if not value.success:
            return self.fail(f"grasp of object {self._step.object} failed: {value.failure_reason or 'no reason given'}")
        self.set_output("removed", [self._step.object, *self._step.carries])
        return Status.SUCCESS


PLUGIN_ACTIONS = (ResetRobot, Observe, Perceive, BeginTask, Plan, ExecuteGrasp)
