"""The sequences of BehaviorTree.CPP v4: Sequence, AsyncSequence, SequenceWithMemory (and its
BT.CPP 3 name SequenceStar), ReactiveSequence.

Each is BT.CPP's ``tick()`` line by line (:mod:`.ticking`), so what BT.CPP does in the corners is
done here too:

* a skipped child is passed over; a sequence all of whose children were skipped returns SKIPPED;
* AsyncSequence and SequenceWithMemory hand control back after a child that succeeded from idle
  (they return RUNNING and ask for an immediate wake-up), so a reactive parent can interrupt them
  between two synchronous children;
* a FAILURE rewinds Sequence and AsyncSequence to their first child, not SequenceWithMemory,
  which resumes at the child that failed; halting does not rewind it either;
* ReactiveSequence ticks every child from the first on each tick and, when one is RUNNING, resets
  all the others (halting the one that ran before).

None of them touches the blackboard.
"""

from __future__ import annotations

from py_trees.common import Status

from .ticking import OrderedControl, ReactiveControl


class Sequence(OrderedControl):
    """Tick children in order; a RUNNING child is resumed on the next tick; SUCCESS when all
    succeeded (or were skipped), FAILURE (rewinding to the first child) as soon as one fails."""

    ID = "Sequence"
    asynchronous = False  # AsyncSequence: hand control back after each synchronous success
    ends = Status.FAILURE
    advances = Status.SUCCESS


class AsyncSequence(Sequence):
    """Like Sequence, but returns RUNNING after each child that succeeded from idle and asks to be
    ticked again at once, so the tree can interrupt it between synchronous children."""

    ID = "AsyncSequence"
    asynchronous = True


class SequenceWithMemory(OrderedControl):
    """Like Sequence, but a FAILURE does not rewind it: the next tick resumes at the child that
    failed (children before it are not ticked again); halting keeps the position too.

    Like BT.CPP v4 it hands control back after each child that succeeded from idle: it returns
    RUNNING and asks to be ticked again at once, so a reactive parent re-checks its guard between
    two synchronous children instead of one child too late."""

    ID = "SequenceWithMemory"
    ends, advances = Status.FAILURE, Status.SUCCESS
    asynchronous = True

    def on_end(self) -> None:
        for index in range(self._index, len(self.children)):
            self.halt_child(index)

    def on_halt(self) -> None:
        """Halting keeps the position (BT.CPP's SequenceWithMemory::halt)."""


class SequenceStar(SequenceWithMemory):
    """BT.CPP 3's name of SequenceWithMemory, kept so that older trees load (BT.CPP v4 accepts it
    only when built with ``USE_BTCPP3_OLD_NAMES``)."""

    ID = "SequenceStar"


class ReactiveSequence(ReactiveControl):
    """Tick every child from the first on each tick: a child that fails resets the whole sequence
    (halting a running child after it); a RUNNING child resets every other one, so a running action
    is halted as soon as an earlier condition fails."""

    ID = "ReactiveSequence"
    ends, advances = Status.FAILURE, Status.SUCCESS


SEQUENCES = (Sequence, AsyncSequence, SequenceWithMemory, SequenceStar, ReactiveSequence)
