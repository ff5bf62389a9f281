"""The fallbacks of BehaviorTree.CPP v4: Fallback, AsyncFallback, ReactiveFallback.

Each is BT.CPP's ``tick()`` line by line (:mod:`.ticking`): a skipped child is passed over (it is
not a failure); a fallback all of whose children were skipped returns SKIPPED. AsyncFallback hands
control back (RUNNING and an immediate wake-up) after each child that failed from idle, so the tree
can interrupt it between synchronous children. None of them touches the blackboard.
"""

from __future__ import annotations

from py_trees.common import Status

from .ticking import OrderedControl, ReactiveControl


class Fallback(OrderedControl):
    """Tick children in order until one succeeds; a RUNNING child is resumed on the next tick;
    FAILURE when all failed (or were skipped)."""

    ID = "Fallback"
    asynchronous = False
    ends = Status.SUCCESS
    advances = Status.FAILURE


class AsyncFallback(Fallback):
    """Like Fallback, but returns RUNNING after each child that failed from idle and asks to be
    ticked again at once, so the tree can interrupt it between synchronous children."""

    ID = "AsyncFallback"
    asynchronous = True


class ReactiveFallback(ReactiveControl):
    """Tick every child from the first on each tick until one succeeds: a higher-priority child
    that succeeds or is RUNNING resets (halting) the lower-priority one that was running."""

    ID = "ReactiveFallback"
    ends, advances = Status.SUCCESS, Status.FAILURE


FALLBACKS = (Fallback, AsyncFallback, ReactiveFallback)
