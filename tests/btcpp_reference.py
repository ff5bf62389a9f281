"""Differential harness: the same tree, with the same scripted leaves, in BehaviorTree.CPP v4
(through ``behaviortreepy``) and in ``executive.tree``, reduced to one comparable :class:`Trace`.

(A helper of ``test_tree_differential.py``; it holds no tests itself. ``behaviortreepy`` is a test
dependency only: nothing under ``executive/`` imports it.)

Scripted leaves, registered under the same IDs in both engines and told apart by their ``name``
attribute (BT.CPP's Python bindings register leaves without ports, so a leaf's script cannot come
from a port; it comes from :class:`LeafPlan`, keyed by name):

* ``ScriptedAction`` -- a stateful action: ``start`` / ``run`` events return the next status of its
  plan (``"RRS"``: RUNNING, RUNNING, then SUCCESS; the last letter repeats), ``halt`` when halted
  while RUNNING;
* ``ScriptedSync`` -- a synchronous action (``tick``), SUCCESS or FAILURE only;
* ``ScriptedCondition`` -- a condition (``check``), SUCCESS or FAILURE only.

A trace is, per call of the engine's single tick (BT.CPP ``tickExactlyOnce``; or ``tickOnce``,
``tickWhileRunning``): the leaf events in order with the status each returned, the root status (or
``ERROR`` when the tick raised), and whether a wake-up signal is left raised (BT.CPP's
``sleep(0)``); then the events of a final halt of the tree, and the root blackboard, each value
rendered as BT.CPP's ``Blackboard::get<std::string>`` renders it (``1``, ``2.500000``, ``text``;
``<empty>`` for an entry that exists without a value, ``<opaque>`` for one whose value has no
string form, such as LoopInt's queue). A trace may pause once, after its first tick
(``pause_s``), for the timed nodes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable

from executive.tree import Condition, ScriptError, StatefulAction, Status, SyncAction, TreeRuntimeError
from executive.tree import PortError, default_registry, load_tree
from executive.tree.btlog import FileLogger2

LETTERS = {"S": "SUCCESS", "F": "FAILURE", "R": "RUNNING"}
LEAF_IDS = ("ScriptedAction", "ScriptedSync", "ScriptedCondition")
EMPTY = "<empty>"
OPAQUE = "<opaque>"

# What executive.tree raises for a tick that BT.CPP ends with an exception; anything else is a bug
# in the engine under test and must not be mistaken for an agreed ERROR.
RUNTIME_ERRORS = (ScriptError, TreeRuntimeError, PortError)


class BtcppRefused(Exception):
    """BehaviorTree.CPP refused to create the tree (its message is the exception's)."""


@dataclass
class LeafPlan:
    """Status scripts of the leaves (name -> letters, default ``"S"``) and the events they record."""

    plans: dict[str, str] = field(default_factory=dict)
    events: list[str] = field(default_factory=list)
    _cursor: dict[str, int] = field(default_factory=dict)

    def next_status(self, name: str) -> str:
        plan = self.plans.get(name, "S")
        index = self._cursor.get(name, 0)
        self._cursor[name] = index + 1
        return LETTERS[plan[min(index, len(plan) - 1)]]

    def record(self, name: str, event: str, status: str | None = None) -> str | None:
        self.events.append(f"{name}:{event}" if status is None else f"{name}:{event}={status[0]}")
        return status

    def take(self) -> tuple[str, ...]:
        taken = tuple(self.events)
        self.events.clear()
        return taken


@dataclass(frozen=True)
class TickRecord:
    events: tuple[str, ...]
    status: str  # SUCCESS / FAILURE / RUNNING / ERROR
    wake_up: bool

    def __str__(self) -> str:
        wake = " (wake-up)" if self.wake_up else ""
        return f"{' '.join(self.events) or '-'} -> {self.status}{wake}"


@dataclass(frozen=True)
class Trace:
    ticks: tuple[TickRecord, ...]
    halt: tuple[str, ...]
    blackboard: tuple[tuple[str, str], ...]

    def render(self) -> str:
        lines = [f"tick {i + 1}: {tick}" for i, tick in enumerate(self.ticks)]
        lines.append(f"halt: {' '.join(self.halt) or '-'}")
        lines.append("blackboard: " + ", ".join(f"{k}={v}" for k, v in self.blackboard))
        return "\n".join(lines)


def render_value(value: Any) -> str:
    """A value as BT.CPP's ``get<std::string>`` shows it (``std::to_string`` for doubles)."""
    if not isinstance(value, (bool, int, float, str)):
        return OPAQUE
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if value != value:
            return "nan" if str(value)[0] != "-" else "-nan"
        if value in (float("inf"), float("-inf")):
            return "inf" if value > 0 else "-inf"
        return f"{value:f}"
    return str(value)


def wrap_xml(main_body: str, subtrees: dict[str, str] | None = None) -> str:
    """A BT.CPP v4 document whose ``Main`` tree is ``main_body``, plus ``subtrees`` (ID -> body)."""
    parts = [f'<BehaviorTree ID="Main">{main_body}</BehaviorTree>']
    parts += [f'<BehaviorTree ID="{tree_id}">{body}</BehaviorTree>' for tree_id, body in (subtrees or {}).items()]
    return f'<root BTCPP_format="4" main_tree_to_execute="Main">{"".join(parts)}</root>'


# --- executive.tree -------------------------------------------------------------------------------

class ScriptedAction(StatefulAction):
    def on_start(self) -> Status:
        plan: LeafPlan = self.context["leaves"]
        return Status[plan.record(self.name, "start", plan.next_status(self.name))]

    def on_running(self) -> Status:
        plan: LeafPlan = self.context["leaves"]
        return Status[plan.record(self.name, "run", plan.next_status(self.name))]

    def on_halted(self) -> None:
        self.context["leaves"].record(self.name, "halt")


class ScriptedSync(SyncAction):
    def on_tick(self) -> Status:
        # the reference registers this leaf as a SimpleActionNode, which passes through RUNNING
        # inside its tick (seen only by status loggers: the .btlog comparison)
        if self.status is Status.INVALID:
            self.status = Status.RUNNING
        plan: LeafPlan = self.context["leaves"]
        return Status[plan.record(self.name, "tick", plan.next_status(self.name))]


class ScriptedCondition(Condition):
    def check(self) -> bool:
        plan: LeafPlan = self.context["leaves"]
        return plan.record(self.name, "check", plan.next_status(self.name)) == "SUCCESS"


def executive_registry():
    registry = default_registry()
    for node in (ScriptedAction, ScriptedSync, ScriptedCondition):
        registry.register(node)
    return registry


# The tick calls a trace may use: BT.CPP's name -> how each engine makes it (tick_while_running
# sleeps 1 ms between ticks).
TICK_CALLS = {
    "tick_exactly_once": (lambda tree: tree.tick_exactly_once(), lambda tree: tree.tick_exactly_once()),
    "tick_once": (lambda tree: tree.tick_once(), lambda tree: tree.tick_once()),
    "tick_while_running": (lambda tree: tree.tick_while_running(0.001), lambda tree: tree.tick_while_running(1)),
}


def _tick_records(tree: Any, tick: Callable[[Any], Any], leaves: LeafPlan, ticks: int, pause_s: float,
                  errors: Any, halt: Callable[[], Any]) -> list[TickRecord]:
    """Tick ``ticks`` times (pausing ``pause_s`` after the first), one record per tick; a tick that
    raises ``errors`` ends the trace with ERROR, otherwise the tree is halted at the end. ``sleep(0)``
    returns at once in both engines: whether a wake-up was raised during the tick (and takes it)."""
    records: list[TickRecord] = []
    for index in range(ticks):
        if pause_s and index == 1:
            time.sleep(pause_s)
        try:
            status = tick(tree)
        except errors:
            records.append(TickRecord(leaves.take(), "ERROR", False))
            break
        records.append(TickRecord(leaves.take(), status.name, bool(tree.sleep(0))))
    else:
        halt()
    return records


def run_executive(xml: str, plans: dict[str, str], ticks: int, pause_s: float = 0.0,
                  call: str = "tick_exactly_once", btlog: str | None = None) -> Trace:
    """Load ``xml`` with executive.tree and trace ``ticks`` ticks (TreeValidationError propagates);
    with ``btlog``, every status change also goes to that ``.btlog`` file (FileLogger2)."""
    tick = TICK_CALLS[call][0]
    leaves = LeafPlan(dict(plans))
    tree = load_tree(xml, executive_registry(), context={"leaves": leaves})
    logger = tree.add_logger(FileLogger2(tree, btlog)) if btlog else None
    records = _tick_records(tree, tick, leaves, ticks, pause_s, RUNTIME_ERRORS, tree.halt)
    if logger is not None:
        logger.close()
    halt = leaves.take()
    blackboard = tree.blackboard
    values = {key: render_value(blackboard.get(key)) if key in blackboard else EMPTY
              for key in blackboard.entry_keys()}
    return Trace(tuple(records), halt, tuple(sorted(values.items())))


# --- BehaviorTree.CPP -----------------------------------------------------------------------------

def _btcpp_factory(leaves: LeafPlan):
    import behaviortreepy as bt

    status_of = {"SUCCESS": bt.NodeStatus.SUCCESS, "FAILURE": bt.NodeStatus.FAILURE,
                 "RUNNING": bt.NodeStatus.RUNNING}
    factory = bt.BehaviorTreeFactory()

    def step(event: str) -> Callable[[Any], Any]:
        return lambda node: status_of[leaves.record(node.name(), event, leaves.next_status(node.name()))]

    factory.register_simple_stateful_action("ScriptedAction", step("start"), step("run"),
                                            lambda node: leaves.record(node.name(), "halt"))
    factory.register_simple_action("ScriptedSync", step("tick"))
    factory.register_simple_condition("ScriptedCondition", step("check"))
    return factory


def run_btcpp(xml: str, plans: dict[str, str], ticks: int, pause_s: float = 0.0,
              call: str = "tick_exactly_once", btlog: str | None = None) -> Trace:
    """Create ``xml`` in BehaviorTree.CPP and trace ``ticks`` calls of ``tick_exactly_once`` (or
    ``call``); raises :class:`BtcppRefused` when BT.CPP does not create the tree. With ``btlog``,
    BT.CPP's own FileLogger2 writes that ``.btlog`` file."""
    import behaviortreepy as bt

    tick = TICK_CALLS[call][1]
    leaves = LeafPlan(dict(plans))
    # the factory must outlive the tree: its nodes call back into what the factory registered
    factory = _btcpp_factory(leaves)
    try:
        tree = factory.create_tree_from_text(xml)
    except RuntimeError as exc:
        raise BtcppRefused(str(exc)) from None
    logger = bt.FileLogger(tree, btlog) if btlog else None
    records = _tick_records(tree, tick, leaves, ticks, pause_s, RuntimeError, tree.halt_tree)
    if logger is not None:
        time.sleep(0.03)  # BT.CPP's writer thread drains its queue every 10 ms and not on destruction
        logger.flush()
        del logger  # its writer thread drains the queue and closes the file
    halt = leaves.take()
    blackboard = tree.root_blackboard()
    values = {}
    for key in blackboard.get_keys():
        try:
            values[key] = blackboard.get_string(key)
        except RuntimeError as exc:  # an entry created (by a port or a failed script) but never given a value
            values[key] = EMPTY if "initialized" in str(exc) else OPAQUE
    del tree, factory  # the tree first
    return Trace(tuple(records), halt, tuple(sorted(values.items())))
