"""Which run a node belongs to: the calling session that claimed it (docs/protocol.md, Runs).

A robot takes commands from one run at a time. The run is the zenoh session that reset it: its
id travels in every query's attachment (:func:`.service.caller_of`). Once a session has claimed
the node with the claiming verb (``reset``), the guarded verbs (``reset``, ``observe``,
``execute``) from any other session, or from an anonymous caller, are refused with
:class:`ForeignRun` and logged; the owning run never notices.

The claim ends when the owner's session is gone: it is this node's own session (an embedded run)
or one of the peers zenoh is linked to right now, and a killed run's link drops at once, a frozen
one's when its lease expires. Calls that come through a zenoh router hide the caller's link;
there the claim lapses after ``idle_lapse_s`` without a call from its owner instead.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Iterable

import zenoh

__all__ = ["Claim", "ForeignRun"]

_log = logging.getLogger(__name__)

IDLE_LAPSE_S = 300.0


class ForeignRun(RuntimeError):
    """A guarded call from a session other than the run that owns the node (the error type on the
    wire is ``ForeignRun``)."""


class Claim:
    """The owner of one node: ``admit(verb, caller)`` raises :class:`ForeignRun` or lets it in.

    Thread-safe: the services of a node call it from their worker threads, before the node's
    plugin lock, so a foreign call is refused at once even while the owner's motion runs.
    """

    def __init__(self, session: zenoh.Session, what: str, claim_verb: str, guarded: Iterable[str],
                 idle_lapse_s: float = IDLE_LAPSE_S) -> None:
        self._session = session
        self._own = str(session.info.zid())
        self.what = what
        self.claim_verb = claim_verb
        self.guarded = frozenset(guarded) | {claim_verb}
        self.idle_lapse_s = idle_lapse_s
        self._lock = threading.Lock()
        self.owner: str | None = None
        self._last_call = 0.0
        self.refused = 0  # calls refused so far (monitoring and tests)

    def _present(self, owner: str) -> bool:
        if owner == self._own:
            return True
        info = self._session.info
        try:
            if owner in {str(zid) for zid in info.peers_zid()}:
                return True
            behind_router = bool(info.routers_zid())
        except zenoh.ZError:  # the session is closing
            return False
        return behind_router and time.monotonic() - self._last_call < self.idle_lapse_s

    def admit(self, verb: str, caller: str | None) -> None:
        if verb not in self.guarded:
            return
        with self._lock:
            owner = self.owner
            if owner is not None and owner != caller and not self._present(owner):
                _log.warning("%s: the run of session %s is gone; its claim ends", self.what, owner)
                self.owner = owner = None
            if owner is None or owner == caller:
                if verb == self.claim_verb and caller is not None:
                    if owner is None:
                        _log.info("%s: claimed by the run of session %s", self.what, caller)
                    self.owner = caller
                if self.owner is not None:
                    self._last_call = time.monotonic()
                return
            self.refused += 1
        who = f"session {caller}" if caller is not None else "an anonymous caller (no caller attachment)"
        message = (f"{self.what} belongs to the run of session {owner}, which reset it; "
                   f"{verb} from {who} refused")
        _log.warning("%s", message)
        raise ForeignRun(message)
