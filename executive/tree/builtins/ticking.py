"""How the built-in controls and decorators tick: BehaviorTree.CPP's ``executeTick`` on py_trees.

A built-in's ``bt_tick()`` is its BT.CPP ``tick()``, written as a py_trees tick generator: it ticks
children with ``result = yield from tick_child(child)`` (a child's result may be SKIPPED), sets
``self.status = Status.RUNNING`` where BT.CPP calls ``setStatus(RUNNING)``, and returns its own
result. The ``tick()`` of the bases below then does what BT.CPP's ``executeTick`` does with it: it
becomes the node's status, except SKIPPED, which leaves the status as it was (so a control that
set itself RUNNING before all its children were skipped stays RUNNING, exactly as in BT.CPP) and is
passed to the parent as the tick's return value; a decorator also resets a child that completed.

``halt_child`` / ``reset_children`` are BT.CPP's ``haltChild`` / ``resetChildren``: a running child
is halted, any other only set back to idle. A node's halt (BT.CPP ``halt()``) is py_trees'
``stop(Status.INVALID)``; nodes with internal state clear it in ``on_halt()``.
"""

from __future__ import annotations

from typing import Generator, Iterator

from py_trees import composites
from py_trees.behaviour import Behaviour
from py_trees.common import Status

from ..base import ControlNode, DecoratorNode, NodeConfig
from ..errors import TreeRuntimeError
from ..status import SKIPPED, TickResult, is_completed, tick_child

BtTick = Generator[Behaviour, None, TickResult]

__all__ = ["BtControl", "BtDecorator", "OrderedControl", "ReactiveControl", "BtTick", "check_result", "halt", "idle_child_error"]


def halt(node: Behaviour) -> None:
    """BT.CPP ``haltChild``: halt ``node`` when it runs (``on_halted``, ``_onHalted``); otherwise
    only set it back to idle (BT.CPP ``resetStatus``: nothing under it is touched)."""
    if node.status is Status.RUNNING:
        node.stop(Status.INVALID)
    else:
        node.status = Status.INVALID


def check_result(node: Behaviour, result: TickResult) -> TickResult:
    """``result`` as ``node``'s own; IDLE (INVALID) is refused as BT.CPP refuses ``setStatus(IDLE)``."""
    if result is Status.INVALID:
        raise TreeRuntimeError(f"{type(node).__name__} '{node.name}': a node may not return IDLE")
    return result


def idle_child_error(node: Behaviour, index: int) -> TreeRuntimeError:
    """What a node raises when child ``index`` returned IDLE (BT.CPP throws a LogicError)."""
    return TreeRuntimeError(f"{type(node).__name__} '{node.name}': child {index} returned IDLE")


class _BuiltinNode:
    """What every built-in does around its BT.CPP ``tick()`` (:meth:`bt_tick`): BT.CPP's
    ``executeTick`` (the result becomes the status, except SKIPPED; then :meth:`after_tick`) and its
    ``halt`` (for INVALID: clear internal state in ``on_halt``, then reset the children)."""

    def bt_tick(self) -> BtTick:
        raise NotImplementedError

    def after_tick(self) -> None:
        """What follows the tick (a decorator resets a child that completed)."""

    def tick(self) -> Iterator[Behaviour]:
        result = check_result(self, (yield from self.bt_tick()))
        if result is not SKIPPED:
            self.status = result
        self.after_tick()
        yield self
        return SKIPPED if result is SKIPPED else None

    def on_halt(self) -> None:
        """Clear internal state when halted (BT.CPP's ``halt()`` overrides)."""

    def stop(self, new_status: Status = Status.INVALID) -> None:
        if new_status is Status.INVALID:
            self.on_halt()
            self.reset_children()
        self.terminate(new_status)
        self.status = new_status


class BtControl(_BuiltinNode, ControlNode, composites.Composite):
    """Base of the built-in controls: a py_trees Composite ticked by :meth:`bt_tick`."""

    def __init__(self, name: str, config: NodeConfig):
        composites.Composite.__init__(self, name)
        self._bind(config)

    def halt_child(self, index: int) -> None:
        halt(self.children[index])

    def reset_children(self) -> None:
        for child in self.children:
            halt(child)


class BtDecorator(_BuiltinNode, DecoratorNode):
    """Base of the built-in decorators: ticked by :meth:`bt_tick`; after each tick a child that
    completed is set back to idle (BT.CPP ``DecoratorNode::executeTick``)."""

    def after_tick(self) -> None:
        if is_completed(self.decorated.status):
            halt(self.decorated)

    def reset_child(self) -> None:
        """BT.CPP ``resetChild``: halt the child if it runs, set it back to idle."""
        halt(self.decorated)

    reset_children = reset_child


class OrderedControl(BtControl):
    """BT.CPP's Sequence and Fallback, which are one loop with two statuses swapped: children are
    ticked in order, a RUNNING child is resumed on the next tick, ``ends`` (FAILURE for a sequence,
    SUCCESS for a fallback) rewinds and is returned at once, ``advances`` moves to the next child,
    SKIPPED is passed over, and when every child advanced (or was skipped) the control returns
    ``advances`` (SKIPPED if all were skipped).  ``asynchronous`` hands control back (RUNNING and an
    immediate wake-up) after each child that advanced from idle."""

    ends: Status
    advances: Status
    asynchronous = False

    def __init__(self, name: str, config: NodeConfig):
        super().__init__(name, config)
        self._index = 0
        self._skipped = 0

    def bt_tick(self) -> BtTick:
        children = self.children
        count = len(children)
        if self.status is Status.INVALID:
            self._skipped = 0
        self.status = Status.RUNNING
        while self._index < count:
            child = children[self._index]
            was_idle = child.status is Status.INVALID
            result = yield from tick_child(child)
            if result is Status.RUNNING:
                return Status.RUNNING
            if result is self.ends:
                self.on_end()
                return self.ends
            if result is self.advances:
                self._index += 1
                if self.asynchronous and was_idle and self._index < count:
                    self.request_wake_up()
                    return Status.RUNNING
            elif result is SKIPPED:
                self._index += 1
                self._skipped += 1
            else:
                raise idle_child_error(self, self._index)
        all_skipped = self._skipped == count
        self.reset_children()
        self._index = 0
        self._skipped = 0
        return SKIPPED if all_skipped else self.advances

    def on_end(self) -> None:
        """A child returned ``ends``: rewind to the first child (SequenceWithMemory does not)."""
        self.reset_children()
        self._index = 0

    def on_halt(self) -> None:
        self._index = 0
        self._skipped = 0


class ReactiveControl(BtControl):
    """BT.CPP's ReactiveSequence and ReactiveFallback, one loop with two statuses swapped: every
    child is ticked from the first on each tick; a RUNNING child halts every other one and is
    returned; ``ends`` resets all children and is returned; ``advances`` moves on, SKIPPED is passed
    over (and the child set back to idle), and when all advanced the control returns ``advances``
    (SKIPPED if every child was skipped)."""

    ends: Status
    advances: Status

    def bt_tick(self) -> BtTick:
        all_skipped = True
        self.status = Status.RUNNING
        for index, child in enumerate(self.children):
            result = yield from tick_child(child)
            all_skipped = all_skipped and result is SKIPPED
            if result is Status.RUNNING:
                for other in range(len(self.children)):
                    if other != index:
                        self.halt_child(other)
                return Status.RUNNING
            if result is self.ends:
                self.reset_children()
                return self.ends
            if result is SKIPPED:
                self.halt_child(index)
            elif result is not self.advances:
                raise idle_child_error(self, index)
        self.reset_children()
        return SKIPPED if all_skipped else self.advances
