"""The status-mapping decorators of BehaviorTree.CPP v4: Inverter, ForceSuccess, ForceFailure,
KeepRunningUntilFailure.

Each sets itself RUNNING, ticks its child and maps the child's result, as BT.CPP's ``tick()``
does (:mod:`.ticking`): RUNNING passes through; a skipped child makes Inverter and the Force*
decorators return SKIPPED (and stay RUNNING themselves, as in BT.CPP), KeepRunningUntilFailure
RUNNING. None of them touches the blackboard.
"""

from __future__ import annotations

from py_trees.common import Status

from ..status import is_completed, tick_child
from .ticking import BtDecorator, BtTick


class _StatusMap(BtDecorator):
    """Maps the child's result: SUCCESS to ``on_success``, FAILURE to ``on_failure`` (the child is
    set back to idle), anything else (RUNNING, SKIPPED) to ``on_other``, or through when None."""

    on_success: Status
    on_failure: Status
    on_other: Status | None = None

    def bt_tick(self) -> BtTick:
        self.status = Status.RUNNING
        result = yield from tick_child(self.decorated)
        if is_completed(result):
            self.reset_child()
            return self.on_success if result is Status.SUCCESS else self.on_failure
        return result if self.on_other is None else self.on_other


class Inverter(_StatusMap):
    """SUCCESS becomes FAILURE and FAILURE becomes SUCCESS; RUNNING and SKIPPED pass through."""

    ID = "Inverter"
    on_success, on_failure = Status.FAILURE, Status.SUCCESS


class ForceSuccess(_StatusMap):
    """SUCCESS when the child completes, whatever its result; RUNNING and SKIPPED pass through."""

    ID = "ForceSuccess"
    on_success = on_failure = Status.SUCCESS


class ForceFailure(_StatusMap):
    """FAILURE when the child completes, whatever its result; RUNNING and SKIPPED pass through."""

    ID = "ForceFailure"
    on_success = on_failure = Status.FAILURE


class KeepRunningUntilFailure(_StatusMap):
    """RUNNING while the child succeeds (the child restarts on the next tick) or is skipped;
    FAILURE when it fails."""

    ID = "KeepRunningUntilFailure"
    # also RUNNING for SKIPPED: BT.CPP returns its own status, RUNNING
    on_success, on_failure, on_other = Status.RUNNING, Status.FAILURE, Status.RUNNING


STATUS_DECORATORS = (Inverter, ForceSuccess, ForceFailure, KeepRunningUntilFailure)
