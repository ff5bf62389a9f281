"""A loaded, runnable behavior tree and its tick API, named like BehaviorTree.CPP's ``Tree``.

* :meth:`Tree.tick_exactly_once` -- ``tickExactlyOnce()``: tick the root once;
* :meth:`Tree.tick_once` -- ``tickOnce()``: tick, and tick again at once for as long as the root is
  RUNNING and a node asked for a wake-up (a SequenceWithMemory handing control back, a Repeat
  between two synchronous cycles, a timer that fired);
* :meth:`Tree.tick_while_running` -- ``tickWhileRunning(sleep)``: ``tick_once`` until the root is
  no longer RUNNING, sleeping ``sleep`` seconds between ticks unless woken earlier.

Each returns the root's result: SUCCESS, FAILURE, RUNNING, or SKIPPED when the root was skipped.
As in BT.CPP the root is reset to idle after it completed, so the next tick starts it afresh (its
pre-conditions are checked again). ``halt()`` is BT.CPP's ``haltTree()``.
"""

from __future__ import annotations

import time
from typing import Any, Callable, Generator, Iterator

from py_trees.behaviour import Behaviour
from py_trees.common import Status

from .blackboard import Blackboard
from .conditions import halt_node
from .logging import StatusChange, StatusLogger, status_name
from .ports import MISSING
from .status import SKIPPED, TickResult, is_completed


class TreeSignals:
    """What nodes tell the tree between ticks: the wake-up signal and failure reasons.

    The wake-up signal works like BT.CPP's ``WakeUpSignal``: raised at once (``wake_up``) or when a
    timer fires (``wake_up_at``), it stays raised until a tick loop or :meth:`Tree.sleep` takes it
    (``take_wake_up``). ``asked_this_tick`` records a wake-up asked at once during the last tick.
    """

    def __init__(self) -> None:
        self.asked_this_tick = False
        self.failures: list[tuple[str, str]] = []
        self._raised = False
        self._timers: dict[int, float] = {}  # token -> time.monotonic() deadline
        self._tokens = 0

    def wake_up(self) -> None:
        self._raised = True
        self.asked_this_tick = True

    def wake_up_at(self, deadline: float) -> int:
        self._tokens += 1
        self._timers[self._tokens] = deadline
        return self._tokens

    def cancel_wake_up(self, token: int) -> None:
        """Cancel a timer that has not fired yet (one whose deadline passed has raised the signal)."""
        if self._timers.get(token, float("-inf")) > time.monotonic():
            del self._timers[token]

    def next_timer(self) -> float | None:
        return min(self._timers.values(), default=None)

    def take_wake_up(self, now: float) -> bool:
        """Whether the signal is raised at ``now`` (a timer due counts); lowers it."""
        fired = [token for token, deadline in self._timers.items() if deadline <= now]
        for token in fired:
            del self._timers[token]
        raised = self._raised or bool(fired)
        self._raised = False
        return raised

    def report_failure(self, node: str, reason: str) -> None:
        self.failures.append((node, reason))


def _run(tick: Generator[Behaviour, None, Any]) -> Any:
    """Run a tick generator to its end; its return value (SKIPPED or None)."""
    while True:
        try:
            next(tick)
        except StopIteration as stop:
            return stop.value


class Tree:
    """A runnable tree: py_trees behaviours under ``root``, a root :class:`Blackboard`, and the
    tick loops. Built by :func:`executive.tree.load_tree`.

    ``tick_once()`` / ``tick_exactly_once()`` / ``tick_while_running()`` are BT.CPP's tick API
    (module docstring); ``tick()`` is ``tick_exactly_once()`` and ``tick_until_done()`` the older
    loop with a tick limit and a per-tick callback. ``halt()`` halts every running node (actions get
    ``on_halted``). ``blackboard`` is the root scope; ``get``/``set`` are shortcuts on it.
    """

    def __init__(self, root: Behaviour, blackboard: Blackboard, *, main_tree_id: str, file: str,
                 signals: TreeSignals | None = None, subtree_blackboards: list[tuple[str, Blackboard]] | None = None,
                 registry: Any = None):
        self.root = root
        self.blackboard = blackboard
        self.main_tree_id = main_tree_id
        self.file = file
        self.tick_count = 0
        self._signals = signals or TreeSignals()
        self._status: TickResult = Status.INVALID
        self.subtree_blackboards = subtree_blackboards or []
        self._loggers: list[StatusLogger] = []
        self.registry = registry  # the NodeRegistry it was loaded with (its models go to Groot2)
        self._nodes: list[Behaviour] = list(_preorder(root))
        # BT.CPP numbers nodes 1, 2, ... as it creates them: depth first, a subtree's nodes right
        # after its SubTree node, which is this preorder
        self._uids = {id(node): k + 1 for k, node in enumerate(self._nodes)}
        for node in self._nodes:
            node.status_observer = self._status_changed

    # --- blackboard shortcuts ----------------------------------------------------------------------
    def get(self, key: str, default: Any = MISSING) -> Any:
        """Value of root blackboard key ``key`` (KeyError when unset and no default is given)."""
        return self.blackboard.get(key, default)

    def set(self, key: str, value: Any) -> None:
        self.blackboard.set(key, value)

    # --- introspection ---------------------------------------------------------------------------
    @property
    def status(self) -> TickResult:
        """What the last tick returned (SUCCESS, FAILURE, RUNNING or SKIPPED); INVALID before the
        first tick and after :meth:`halt`."""
        return self._status

    @property
    def wake_up_requested(self) -> bool:
        """Whether a node asked, during the last tick, to be ticked again at once (BT.CPP's
        ``emitWakeUpSignal``: e.g. a SequenceWithMemory handing control back between children)."""
        return self._signals.asked_this_tick

    @property
    def failures(self) -> list[tuple[str, str]]:
        """(node name, reason) reported by nodes through ``TreeNode.fail``, oldest first."""
        return self._signals.failures

    def nodes(self) -> Iterator[Behaviour]:
        """Every node, parents before children, in document order."""
        return iter(self._nodes)

    def uid(self, node: Behaviour) -> int:
        """The node's uid as BT.CPP gives it (``_uid`` in Groot2's tree XML and in ``.btlog`` files)."""
        return self._uids[id(node)]

    def find(self, name: str) -> Behaviour:
        """The first node named ``name`` (its ``name`` attribute, or its ID when unnamed)."""
        for node in self._nodes:
            if node.name == name:
                return node
        raise KeyError(name)

    def find_all(self, name: str) -> list[Behaviour]:
        return [node for node in self._nodes if node.name == name]

    # --- loggers ---------------------------------------------------------------------------------
    def add_logger(self, logger: StatusLogger) -> StatusLogger:
        """Call ``logger(StatusChange)`` for each node status change, as it happens."""
        self._loggers.append(logger)
        return logger

    def remove_logger(self, logger: StatusLogger) -> None:
        self._loggers.remove(logger)

    def _status_changed(self, node: Behaviour, previous: Status, current: Status) -> None:
        """Every status change of every node, as it happens (BT.CPP's status-change signal)."""
        if not self._loggers:
            return
        node_id = getattr(node, "node_id", lambda: type(node).__name__)()
        change = StatusChange(self.tick_count, time.time(), node.name, node_id, status_name(previous),
                              status_name(current), self._uids[id(node)])
        for logger in self._loggers:
            logger(change)

    # --- running ---------------------------------------------------------------------------------
    def tick_exactly_once(self) -> TickResult:
        """Tick the root once (BT.CPP ``tickExactlyOnce``) and return its result; a wake-up asked
        during the tick stays raised for the next :meth:`sleep` or :meth:`tick_once`."""
        self._signals.asked_this_tick = False
        self.tick_count += 1
        result = _run(self.root.tick())
        status: TickResult = SKIPPED if result is SKIPPED else self.root.status
        if is_completed(status):
            self.root.status = Status.INVALID  # BT.CPP resets the root once it completed
        self._status = status
        return status

    def tick(self) -> TickResult:
        """The same as :meth:`tick_exactly_once`."""
        return self.tick_exactly_once()

    def tick_once(self) -> TickResult:
        """Tick the root, then tick it again at once while it is RUNNING and a node asked for a
        wake-up (BT.CPP ``tickOnce``)."""
        status = self.tick_exactly_once()
        while status is Status.RUNNING and self.sleep(0):
            status = self.tick_exactly_once()
        return status

    def tick_while_running(self, sleep: float = 0.01, *, timeout_s: float | None = None,
                           should_stop: Callable[[], bool] | None = None) -> TickResult:
        """:meth:`tick_once` until the root is no longer RUNNING, sleeping ``sleep`` seconds
        between ticks unless a wake-up comes first (BT.CPP ``tickWhileRunning``).

        ``timeout_s`` and ``should_stop`` (this project's additions): once that many seconds have
        passed with the root still RUNNING, or ``should_stop()`` is true after a tick (a signal
        arrived), the tree is halted (a run that stops must not leave actions going) and RUNNING
        is returned."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            status = self.tick_once()
            if status is not Status.RUNNING:
                return status
            if (deadline is not None and time.monotonic() >= deadline) or (should_stop is not None and should_stop()):
                self.halt()
                return Status.RUNNING
            if sleep > 0:
                self.sleep(sleep if deadline is None else max(0.0, min(sleep, deadline - time.monotonic())))

    def sleep(self, seconds: float) -> bool:
        """Sleep up to ``seconds``, less when a node's wake-up timer fires first; True (and the
        signal taken) when a wake-up was raised (BT.CPP ``Tree::sleep``). ``sleep(0)`` only looks."""
        now = time.monotonic()
        if self._signals.take_wake_up(now):
            return True
        if seconds <= 0:
            return False
        wake = now + seconds
        timer = self._signals.next_timer()
        if timer is not None and timer < wake:
            wake = timer
        if wake > now:
            time.sleep(wake - now)
        return self._signals.take_wake_up(max(time.monotonic(), wake))

    def tick_until_done(self, period_s: float = 0.01, max_ticks: int | None = None,
                        on_tick: Callable[["Tree", TickResult], None] | None = None,
                        timeout_s: float | None = None) -> TickResult:
        """Tick until the root is no longer RUNNING; sleep ``period_s`` between ticks unless a
        node asked for a wake-up. ``on_tick(tree, status)`` runs after every tick.

        Returns RUNNING when ``max_ticks`` ticks or ``timeout_s`` seconds ran out first; the tree
        is then halted when ``timeout_s`` expired (a run that timed out must not leave actions
        going), and left running when only ``max_ticks`` ran out (call :meth:`halt` to stop it).
        """
        ticks = 0
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            status = self.tick_exactly_once()
            ticks += 1
            if on_tick is not None:
                on_tick(self, status)
            if status is not Status.RUNNING:
                return status
            if max_ticks is not None and ticks >= max_ticks:
                return status
            if deadline is not None and time.monotonic() >= deadline:
                self.halt()
                return Status.RUNNING
            if not self.sleep(0) and period_s > 0:
                self.sleep(period_s)

    def halt(self) -> None:
        """Halt the tree as BT.CPP's ``haltTree`` does: halt the root (every running node is halted:
        ``StatefulAction.on_halted``, ``_onHalted``), then halt every node once more, which runs
        every node's ``_onHalted`` script, running or not, and stops whatever a node left running."""
        halt_node(self.root)
        for node in self._nodes:
            halt_node(node)
        self._status = Status.INVALID

    def __repr__(self) -> str:
        return f"Tree({self.main_tree_id!r} from {self.file!r}, {len(self._nodes)} nodes, status={self.status.name})"


def _preorder(node: Behaviour) -> Iterator[Behaviour]:
    yield node
    for child in node.children:
        yield from _preorder(child)
