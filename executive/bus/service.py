"""The serving side of request/reply (docs/protocol.md, Calls): one queryable per service key.

Threads: the zenoh callback reads who sent a query (the caller's session id in the query
attachment, :func:`caller_of`) and files it in that caller's queue, on the zenoh thread itself; a pool of at most ``workers`` threads (started as needed) takes the callers in turn, one
query of one caller at a time. So one caller's requests are handled in order, and a caller whose
request takes seconds (a large scene, a robot motion) does not hold up another caller's small one:
no head-of-line blocking between callers. Per caller at most ``max_queued_per_caller`` queries
wait; beyond that the caller gets a ``Busy`` error at once. Whether the handler itself may run
concurrently is the handler's business (a plugin that is not reentrant takes a lock:
:class:`executive.hosting.PluginHost`).
"""

from __future__ import annotations

import collections
import json
import logging
import queue
import threading
import traceback
from collections.abc import Callable
from typing import Any

import zenoh
from zenoh.handlers import Callback

from .codec import CodecError, decode, encode

__all__ = ["AttachmentError", "DEFAULT_MAX_REQUEST_BYTES", "Service", "caller_attachment", "caller_of", "error_tree"]

_log = logging.getLogger(__name__)

Handler = Callable[..., Any]

DEFAULT_MAX_REQUEST_BYTES = 64 * 1024 * 1024  # a 640x480 RGB-D observation is 1.5 MB
DEFAULT_WORKERS = 4  # requests of different callers one service handles at once
DEFAULT_MAX_QUEUED = 16  # requests of one caller that may wait; more are refused with Busy
MAX_ATTACHMENT_BYTES = 1024


def error_tree(error_type: str, message: str) -> dict[str, Any]:
    """The structured error a service sends (``{"error": {"type", "message"}}``)."""
    # Exception texts may hold lone surrogates (undecodable file names); make sure they encode.
    clean = lambda text: str(text).encode("utf-8", "replace").decode("utf-8")  # noqa: E731
    return {"error": {"type": clean(error_type), "message": clean(message)}}


class AttachmentError(ValueError):
    """A query's attachment is not the caller record of docs/protocol.md."""


def caller_attachment(caller: str) -> bytes:
    """The query attachment that names the calling session: UTF-8 JSON ``{"caller": "<zid>"}``."""
    return json.dumps({"caller": caller}).encode()


def caller_of(query: zenoh.Query) -> str | None:
    """The calling session's id from the query attachment; None when the query has none (an
    anonymous caller). Raises :class:`AttachmentError` for an attachment that is not ours."""
    attachment = query.attachment
    if attachment is None:
        return None
    raw = attachment.to_bytes()
    if len(raw) > MAX_ATTACHMENT_BYTES:
        raise AttachmentError(f"attachment of {len(raw)} bytes; at most {MAX_ATTACHMENT_BYTES}")
    try:
        record = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise AttachmentError(f"attachment is not UTF-8 JSON: {exc}") from None
    caller = record.get("caller") if isinstance(record, dict) else None
    if not isinstance(caller, str) or not caller or len(caller) > 64:
        raise AttachmentError('attachment must be {"caller": "<session id>"}')
    return caller


class Service:
    """Serve ``handler(request) -> reply`` (or ``handler(request, caller)`` with
    ``with_caller=True``) on the queryable ``key``.

    A malformed payload, a handler exception or an unencodable reply becomes an error reply; the
    service keeps serving either way. ``close()`` stops accepting queries, answers the ones still
    queued with a ``ServiceClosed`` error and waits for the requests in progress.
    """

    def __init__(self, session: zenoh.Session, key: str, handler: Handler, *, name: str | None = None,
                 max_request_bytes: int = DEFAULT_MAX_REQUEST_BYTES, workers: int = DEFAULT_WORKERS,
                 max_queued_per_caller: int = DEFAULT_MAX_QUEUED, with_caller: bool = False) -> None:
        if workers < 1 or max_queued_per_caller < 1:
            raise ValueError("a service needs at least one worker and room for one queued request")
        self.key = key
        self.name = name or f"service {key}"
        self._handler = handler
        self._with_caller = with_caller
        self.max_request_bytes = int(max_request_bytes)
        self.workers = int(workers)
        self.max_queued_per_caller = int(max_queued_per_caller)
        self._closing = threading.Event()
        self._cond = threading.Condition()
        self._waiting: dict[str | None, collections.deque] = {}  # per caller, in arrival order
        self._ready: collections.deque = collections.deque()  # callers with a waiting query and none in progress
        self._busy: set[str | None] = set()  # callers with a query in progress
        self._threads: list[threading.Thread] = []
        self._refusals: queue.SimpleQueue | None = None  # refused queries, answered on one thread
        self._idle = 0
        self._stopping = False
        self.served = 0  # replies sent (ok or error); handy for monitoring and tests
        self.failed = 0  # of which error replies
        self.most_in_progress = 0  # the most requests handled at once so far
        # complete=True: this queryable answers for the whole key, so zenoh may route to it alone.
        # indirect=False: the callback files the query on the zenoh thread itself (a few dict and deque
        # operations, never the handler): no Python thread between zenoh and the workers.
        self._queryable = session.declare_queryable(key, Callback(self._receive, indirect=False), complete=True)

    # -- intake: who asked, and into that caller's queue ---------------------------------------

    def _receive(self, query: zenoh.Query) -> None:
        filed = False
        try:
            filed = self._file(query)
        except Exception:  # never let one query break the queryable
            _log.exception("service %s failed to queue a query", self.key)
            if not filed:
                self._refuse(query, "InternalError", "the service could not queue the request")

    def _file(self, query: zenoh.Query) -> bool:
        """File ``query`` in its caller's queue (True) or refuse it (False)."""
        try:
            caller = caller_of(query)
        except AttachmentError as exc:
            self._refuse(query, "BadRequest", str(exc))
            return False
        refusal = None
        with self._cond:
            if self._closing.is_set():
                refusal = ("ServiceClosed", f"service {self.key} is shutting down")
            else:
                waiting = self._waiting.setdefault(caller, collections.deque())
                if len(waiting) >= self.max_queued_per_caller:
                    refusal = ("Busy", f"{len(waiting)} requests of this caller already wait at {self.key} "
                                       f"(at most {self.max_queued_per_caller})")
                else:
                    waiting.append(query)
                    if caller not in self._busy and len(waiting) == 1:
                        self._ready.append(caller)
                    self._cond.notify()
                    if len(self._ready) > self._idle and len(self._threads) < self.workers:
                        self._start_thread(self._work, f"#{len(self._threads)}")
                    return True
        self._refuse(query, *refusal)
        return False

    def _start_thread(self, target, label: str) -> None:
        thread = threading.Thread(target=target, name=f"{self.name} {label}", daemon=True)
        self._threads.append(thread)
        thread.start()

    def _refuse(self, query: zenoh.Query, error_type: str, message: str) -> None:
        """Answer a refused query on the service's refusal thread: this runs in a zenoh callback,
        where no zenoh call may be made (a reply from there can deadlock the session)."""
        with self._cond:
            if self._refusals is None:
                self._refusals = queue.SimpleQueue()
                threading.Thread(target=self._answer_refusals, name=f"{self.name} refusals", daemon=True).start()
            self._refusals.put((query, error_type, message))

    def _answer_refusals(self) -> None:
        while True:
            query, error_type, message = self._refusals.get()
            self._reply_error(query, error_type, message)
            self._finish(query)

    # -- workers ------------------------------------------------------------------------------------

    def _work(self) -> None:
        while True:
            with self._cond:
                while not self._ready and not self._stopping:
                    self._idle += 1
                    self._cond.wait()
                    self._idle -= 1
                if not self._ready:
                    return
                caller = self._ready.popleft()
                query = self._waiting[caller].popleft()
                self._busy.add(caller)
                self.most_in_progress = max(self.most_in_progress, len(self._busy))
            try:
                self._answer(query, caller)
            except Exception:  # never let one query kill the worker
                _log.exception("service %s failed to answer a query", self.key)
            finally:
                self._finish(query)
                with self._cond:
                    self._busy.discard(caller)
                    if self._waiting.get(caller):
                        self._ready.append(caller)
                    elif caller in self._waiting:
                        del self._waiting[caller]
                    self._cond.notify_all()

    @staticmethod
    def _finish(query: zenoh.Query) -> None:
        try:
            query.drop()  # finalizes the query so the caller's get completes at once
        except Exception:
            pass

    def _answer(self, query: zenoh.Query, caller: str | None) -> None:
        if self._closing.is_set():
            self._reply_error(query, "ServiceClosed", f"service {self.key} is shutting down")
            return
        payload = query.payload
        if payload is None:
            self._reply_error(query, "BadRequest", "query carries no payload")
            return
        if len(payload) > self.max_request_bytes:  # refused before it is copied or decoded
            self._reply_error(query, "PayloadTooLarge", f"request of {len(payload)} bytes exceeds this service's "
                                                        f"limit of {self.max_request_bytes} bytes")
            return
        try:
            request = decode(payload.to_bytes())
        except CodecError as exc:
            self._reply_error(query, "CodecError", f"malformed request: {exc}")
            return
        try:
            reply = self._handler(request, caller) if self._with_caller else self._handler(request)
        except Exception as exc:
            _log.debug("handler of %s raised", self.key, exc_info=True)
            self._reply_error(query, type(exc).__name__, str(exc) or "".join(traceback.format_exception_only(exc)).strip())
            return
        try:
            frame = encode(reply)
        except CodecError as exc:
            self._reply_error(query, "CodecError", f"handler returned a value that cannot be sent: {exc}")
            return
        query.reply(query.key_expr, frame)
        with self._cond:
            self.served += 1

    def _reply_error(self, query: zenoh.Query, error_type: str, message: str) -> None:
        try:
            query.reply_err(encode(error_tree(error_type, message)))
        except Exception:  # the caller went away meanwhile
            _log.debug("error reply on %s failed", self.key, exc_info=True)
        with self._cond:
            self.served += 1
            self.failed += 1

    # -- state --------------------------------------------------------------------------------------

    @property
    def backlog(self) -> int:
        """Queries received and not yet picked up by a worker."""
        with self._cond:
            return sum(len(q) for q in self._waiting.values())

    @property
    def in_progress(self) -> int:
        """Requests being handled right now."""
        with self._cond:
            return len(self._busy)

    @property
    def closing(self) -> bool:
        return self._closing.is_set()

    def close(self, timeout_s: float = 10.0) -> None:
        """Stop serving; wait up to ``timeout_s`` for the requests being handled to finish."""
        if self._closing.is_set():
            return
        self._closing.set()
        try:
            self._queryable.undeclare()
        except Exception:  # session already closed
            pass
        with self._cond:
            queued = [q for waiting in self._waiting.values() for q in waiting]
            for waiting in self._waiting.values():
                waiting.clear()
            self._ready.clear()
        for query in queued:
            self._reply_error(query, "ServiceClosed", f"service {self.key} is shutting down")
            self._finish(query)
        with self._cond:
            self._cond.wait_for(lambda: not self._busy, timeout_s)
            self._stopping = True
            self._cond.notify_all()

    def __enter__(self) -> Service:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
