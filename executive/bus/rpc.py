"""Request/reply over zenoh queries (docs/design.md 4.4).

Wire protocol
-------------
* request: the query payload, one :mod:`codec` frame holding the request tree;
* success: ``query.reply(key, frame)`` with the reply tree;
* failure: ``query.reply_err(frame)`` whose tree is ``{"error": {"type": ..., "message": ...}}``.
  zenoh's own error channel is used (not a tagged success envelope) so that an ok reply's payload is
  exactly the message, and any zenoh tool sees failures as failures.

Error kinds seen by callers (:class:`ErrorKind`):

``timeout``       no reply within ``timeout_s``
``remote_error``  the service answered with an error (handler raised, bad request, ...)
``node_lost``     the serving node's liveliness token went, or its query was dropped unanswered
``no_server``     nothing serves the key right now (known before anything is sent)
``cancelled``     the caller cancelled (BT halt)

Every query carries the calling session's id as its attachment (``{"caller": "<zid>"}``,
:func:`.service.caller_attachment`): a service keeps one queue per caller, and a robot host accepts
its run's calls only (docs/protocol.md, Runs).

Threads: the zenoh callbacks only file queries or record replies, on zenoh's own threads (no
Python thread per reply). Handlers run on a small pool of worker threads per :class:`Service`
(:mod:`.service`: a seconds-long robot motion never stalls zenoh, one caller's requests are
handled in order, and one caller's slow request does not hold up another's); replies are decoded
on the caller's thread, and a blocking :meth:`Client.call` waits in zenoh's reply channel.
"""

from __future__ import annotations

import enum
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import zenoh
from zenoh.handlers import Callback

from .codec import CodecError, decode, encode
from .keys import InvalidKeyError, alive_pattern, parse_service_key
from .liveliness import LivelinessWatcher
from .service import DEFAULT_MAX_REQUEST_BYTES, Service, caller_attachment, error_tree

__all__ = [
    "CallError",
    "DEFAULT_MAX_REQUEST_BYTES",
    "CallResult",
    "Client",
    "ErrorKind",
    "PendingCall",
    "RemoteError",
    "Service",
    "error_tree",
]

_log = logging.getLogger(__name__)


class ErrorKind(str, enum.Enum):
    """Why a call failed. A str enum: ``result.kind == "timeout"`` works."""

    TIMEOUT = "timeout"
    REMOTE_ERROR = "remote_error"
    NODE_LOST = "node_lost"
    NO_SERVER = "no_server"
    CANCELLED = "cancelled"

    def __str__(self) -> str:
        return self.value


class CallError(Exception):
    """A call failed; ``kind`` says why (an :class:`ErrorKind`)."""

    def __init__(self, kind: ErrorKind, message: str, key: str = "") -> None:
        super().__init__(f"{key}: {kind.value}: {message}" if key else f"{kind.value}: {message}")
        self.kind = kind
        self.message = message
        self.key = key


class RemoteError(CallError):
    """The service replied with an error; ``remote_type`` is the error type it reported."""

    def __init__(self, remote_type: str, message: str, key: str = "") -> None:
        super().__init__(ErrorKind.REMOTE_ERROR, f"{remote_type}: {message}", key)
        self.remote_type = remote_type
        self.remote_message = message


@dataclass(frozen=True)
class CallResult:
    """The outcome of a call: ``ok`` with ``value``, or an error ``kind`` with ``message``."""

    ok: bool
    value: Any = None
    kind: ErrorKind | None = None
    message: str = ""
    remote_type: str | None = None
    key: str = ""

    def unwrap(self) -> Any:
        """The reply value, or raise the matching :class:`CallError` / :class:`RemoteError`."""
        if self.ok:
            return self.value
        raise self.exception()

    def exception(self) -> CallError:
        if self.ok:
            raise ValueError("a successful result has no exception")
        if self.kind is ErrorKind.REMOTE_ERROR:
            return RemoteError(self.remote_type or "Error", self.message, self.key)
        assert self.kind is not None
        return CallError(self.kind, self.message, self.key)


# ------------------------------------------------------------------------------------ client side


class PendingCall:
    """A request in flight. :meth:`poll` never blocks; :meth:`wait` does.

    Created by :meth:`Client.call_async`. Replies and liveliness losses arrive on zenoh threads and
    only store what happened; decoding and deadline checks happen in :meth:`poll` / :meth:`wait` on
    the caller's thread.
    """

    def __init__(self, key: str, timeout_s: float, alive_key: str | None) -> None:
        self.key = key
        self.alive_key = alive_key
        self.started_at = time.monotonic()
        self.deadline = self.started_at + timeout_s
        self._lock = threading.Lock()
        self._settled = threading.Event()
        self._raw: tuple[str, Any] | None = None  # what ended the call, as seen by a zenoh thread
        self._result: CallResult | None = None
        self._cancel_token: Any = None
        self._release: list[Callable[[], None]] = []

    # -- zenoh threads: record only ---------------------------------------------------------------

    def _settle(self, how: str, detail: Any = None) -> None:
        with self._lock:
            if self._raw is None:
                self._raw = (how, detail)
        self._settled.set()

    def _on_reply(self, reply: zenoh.Reply) -> None:
        self._settle("reply", reply)

    def _on_done(self) -> None:
        # zenoh finalized the query. After a reply this is a no-op; without one it means the query
        # ran out of time or nobody answered it.
        self._settle("done")

    def _on_node_lost(self, key: str) -> None:
        self._settle("node_lost", key)

    # -- caller thread ----------------------------------------------------------------------------

    def poll(self) -> CallResult | None:
        """None while waiting, else the (final, cached) :class:`CallResult`. Never blocks."""
        if self._result is not None:
            return self._result
        raw = self._raw
        if raw is None:
            if time.monotonic() < self.deadline:
                return None
            raw = ("timeout", None)
        return self._finish(self._interpret(*raw))

    def wait(self, timeout_s: float | None = None) -> CallResult | None:
        """Block until the call ends (or ``timeout_s`` passes: then None)."""
        limit = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            result = self.poll()
            if result is not None:
                return result
            now = time.monotonic()
            until = self.deadline if limit is None else min(self.deadline, limit)
            if limit is not None and now >= limit:
                return None
            self._settled.wait(max(0.0, until - now) + 0.001)

    def cancel(self) -> None:
        """Give up on the call (BT halt): poll() then reports ``cancelled`` unless it already ended.

        This withdraws the query locally; a service already running the request is not interrupted
        (a plugin whose work should stop on halt exposes its own halt/stop verb).
        """
        if self._result is None:
            self._settle("cancelled")
            self.poll()

    @property
    def done(self) -> bool:
        return self.poll() is not None

    def _finish(self, result: CallResult) -> CallResult:
        with self._lock:
            if self._result is not None:
                return self._result
            self._result = result
            release, self._release = self._release, []
        for undo in release:
            try:
                undo()
            except Exception:
                _log.debug("releasing call resources failed", exc_info=True)
        return result

    def _interpret(self, how: str, detail: Any) -> CallResult:
        fail = lambda kind, message, **kw: CallResult(False, kind=kind, message=message, key=self.key, **kw)  # noqa: E731
        if how == "reply":
            return self._interpret_reply(detail, fail)
        if how == "node_lost":
            return fail(ErrorKind.NODE_LOST, f"node {detail} went away before replying")
        if how == "cancelled":
            return fail(ErrorKind.CANCELLED, "cancelled by the caller")
        if how == "no_server":
            return fail(ErrorKind.NO_SERVER, f"nothing serves {self.key}")
        if how == "timeout" or (how == "done" and time.monotonic() >= self.deadline - 0.01):
            return fail(ErrorKind.TIMEOUT, f"no reply within {self.deadline - self.started_at:.3g} s")
        # Finalized early without any reply: the queryable we routed to vanished (its session closed
        # or its link dropped) before answering; a Service always answers.
        return fail(ErrorKind.NODE_LOST, f"the node serving {self.key} went away before replying")

    def _interpret_reply(self, reply: zenoh.Reply, fail: Callable[..., CallResult]) -> CallResult:
        sample = reply.ok
        if sample is not None:
            try:
                return CallResult(True, value=decode(sample.payload.to_bytes()), key=self.key)
            except CodecError as exc:
                return fail(ErrorKind.REMOTE_ERROR, f"malformed reply: {exc}", remote_type="CodecError")
        raw = reply.err.payload.to_bytes()
        try:
            error = decode(raw)["error"]
            return fail(ErrorKind.REMOTE_ERROR, str(error["message"]), remote_type=str(error["type"]))
        except (CodecError, KeyError, TypeError):
            pass
        # Not one of ours: zenoh itself reports an expired query as an error reply b"Timeout".
        text = raw.decode("utf-8", "replace")
        if text == "Timeout":
            return fail(ErrorKind.TIMEOUT, f"no reply within {self.deadline - self.started_at:.3g} s")
        return fail(ErrorKind.REMOTE_ERROR, text, remote_type="ZenohError")


_AUTO = "auto"


class Client:
    """Calls services. One per session is enough; it is thread-safe.

    Node loss: a call may name the liveliness key of the node that serves it (``alive_key``); by
    default (``"auto"``) it is derived from a service key ``<prefix>/<ns>/<kind>/<plugin>/<verb>``.
    The client then keeps one liveliness watcher per namespace, and a call whose node's token goes
    fails with ``node_lost`` at once instead of waiting for its timeout.
    """

    def __init__(self, session: zenoh.Session) -> None:
        self._session = session
        self.caller = str(session.info.zid())  # who this client's queries say they come from
        self._attachment = caller_attachment(self.caller)
        self._lock = threading.Lock()
        self._queriers: dict[str, Any] = {}
        self._watchers: dict[str, LivelinessWatcher] = {}
        self._alive_keys: dict[str, str | None] = {}

    def watcher_for(self, alive_key: str) -> LivelinessWatcher:
        """The (shared, lazily created) watcher that covers ``alive_key``'s namespace."""
        prefix, namespace = alive_key.split("/")[:2]
        pattern = alive_pattern(namespace, prefix)
        with self._lock:
            watcher = self._watchers.get(pattern)
            if watcher is None:
                watcher = self._watchers[pattern] = LivelinessWatcher(self._session, pattern)
            return watcher

    def _has_server(self, key: str) -> bool:
        with self._lock:
            querier = self._queriers.get(key)
            if querier is None:
                querier = self._queriers[key] = self._session.declare_querier(key)
        status = querier.matching_status
        return bool(getattr(status, "matching", status))

    def _alive_key_of(self, key: str, alive_key: str | None) -> str | None:
        if alive_key != _AUTO:
            return alive_key
        try:  # parsed once per key: validating a key's parts costs more than the rest of a call
            return self._alive_keys[key]
        except KeyError:
            pass
        try:
            derived = parse_service_key(key).alive_key
        except InvalidKeyError:
            derived = None
        with self._lock:
            if len(self._alive_keys) < 4096:
                self._alive_keys[key] = derived
        return derived

    def _get(self, key: str, payload: bytes, timeout_s: float, token: zenoh.CancellationToken, handler: Any = None):
        kwargs = {} if handler is None else {"handler": handler}
        return self._session.get(
            key, payload=payload, attachment=self._attachment, timeout=timeout_s,
            # NONE: hand over the reply as soon as it arrives instead of consolidating at the end.
            consolidation=zenoh.ConsolidationMode.NONE, cancellation_token=token, **kwargs)

    def call_async(self, key: str, request: Any, timeout_s: float = 10.0, alive_key: str | None = _AUTO) -> PendingCall:
        """Send ``request`` to ``key``; returns at once. Encoding errors raise CodecError here."""
        payload = encode(request)
        alive_key = self._alive_key_of(key, alive_key)
        pending = PendingCall(key, timeout_s, alive_key)
        if alive_key is not None:
            watcher = self.watcher_for(alive_key)
            pending._release.append(watcher.add_loss_listener(alive_key, pending._on_node_lost))
        if not self._has_server(key):
            pending._settle("no_server")
            return pending
        token = zenoh.CancellationToken()
        pending._cancel_token = token
        pending._release.append(token.cancel)  # frees zenoh's query state once we have a result
        # indirect=False: the callbacks only record what happened, so they run on the zenoh thread
        # itself (the default hands every reply to a new Python thread: about 0.15 ms a call).
        self._get(key, payload, timeout_s, token, Callback(pending._on_reply, pending._on_done, indirect=False))
        return pending

    def call(self, key: str, request: Any, timeout_s: float = 10.0, alive_key: str | None = _AUTO) -> Any:
        """Blocking call: the reply value, or raise :class:`RemoteError` / :class:`CallError`.

        The caller's thread blocks in zenoh's reply channel (no Python callback, no thread hand-off
        on the way back); a loss of the serving node cancels the query, which ends the wait."""
        payload = encode(request)
        alive_key = self._alive_key_of(key, alive_key)
        pending = PendingCall(key, timeout_s, alive_key)
        if not self._has_server(key):
            pending._settle("no_server")
            return pending.poll().unwrap()
        token = zenoh.CancellationToken()

        def lost(node: str) -> None:
            pending._on_node_lost(node)
            token.cancel()

        release = self.watcher_for(alive_key).add_loss_listener(alive_key, lost) if alive_key is not None else None
        try:
            replies = self._get(key, payload, timeout_s, token)
            try:
                pending._on_reply(replies.recv())
            except zenoh.ZError:  # the channel closed with no reply: timeout, node gone or cancelled
                pending._on_done()
        finally:
            if release is not None:
                release()
            token.cancel()
        return pending.poll().unwrap()

    def close(self) -> None:
        with self._lock:
            watchers, self._watchers = list(self._watchers.values()), {}
            queriers, self._queriers = list(self._queriers.values()), {}
        for watcher in watchers:
            watcher.close()
        for querier in queriers:
            try:
                querier.undeclare()
            except Exception:
                pass

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
