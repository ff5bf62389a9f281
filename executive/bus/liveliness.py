"""Liveliness: every node declares a token while it runs; callers watch the tokens they depend on.

A token vanishes when its node undeclares it, when the node's session closes, or when zenoh loses
the link to the node. How fast that last case is noticed:

* a process that dies on a live host (crash, SIGKILL) has its TCP sockets closed by the kernel, so
  the peer sees the link drop at once and the token goes within milliseconds (measured in
  tests/test_bus_liveliness.py);
* a host or network that vanishes silently, or a process that hangs (SIGSTOP), is only noticed
  when the link lease expires (``transport/link/tx/lease``, zenoh's default 10 s; see
  ``open_session(lease_ms=...)``). The lease that counts is the one the silent side announced:
  a node served with ``--lease 1`` is given up 1 s after it froze, whatever its callers' lease.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Iterable

import zenoh

from .keys import DEFAULT_NAMESPACE, DEFAULT_PREFIX, alive_key

__all__ = ["LivelinessWatcher", "declare_alive"]

_log = logging.getLogger(__name__)

LossListener = Callable[[str], None]
ChangeListener = Callable[[str, bool], None]


def declare_alive(
    session: zenoh.Session,
    kind: str,
    plugin: str,
    namespace: str = DEFAULT_NAMESPACE,
    prefix: str = DEFAULT_PREFIX,
) -> zenoh.LivelinessToken:
    """Declare ``<prefix>/<namespace>/@alive/<kind>/<plugin>``; keep the token as long as the node runs.

    Declare it *after* the node's services: zenoh keeps declarations in order on a link, so a caller
    that sees the token can also reach the services.
    """
    return session.liveliness().declare_token(alive_key(kind, plugin, namespace, prefix))


class LivelinessWatcher:
    """Tracks which liveliness tokens matching ``key_expr`` are alive.

    Uses a liveliness subscriber with ``history=True``, so tokens that existed before the watcher
    are reported too (asynchronously: use :meth:`wait_for` rather than :meth:`is_alive` right after
    construction).

    Callbacks (``on_lost``, ``on_alive`` and listeners from :meth:`add_loss_listener`) run on the
    Python thread zenoh-python hands the subscriber's samples to: they must be quick, and may make
    only zenoh calls that never wait on the network (cancelling a query: :meth:`.rpc.Client.call`).
    """

    def __init__(
        self,
        session: zenoh.Session,
        key_expr: str,
        on_lost: LossListener | None = None,
        on_alive: LossListener | None = None,
    ) -> None:
        self.key_expr = key_expr
        self._on_lost = on_lost
        self._on_alive = on_alive
        self._changed = threading.Condition()
        self._alive: set[str] = set()
        self._losses: dict[str, int] = {}
        self._comebacks: dict[str, int] = {}
        self._lost_at: dict[str, float] = {}
        self._listeners: dict[str, dict[int, LossListener]] = {}
        self._change_listeners: dict[str, dict[int, ChangeListener]] = {}
        self._next_listener = 0
        self._subscriber = session.liveliness().declare_subscriber(key_expr, self._on_sample, history=True)

    # -- zenoh callback thread ------------------------------------------------------------------

    def _on_sample(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        alive = sample.kind == zenoh.SampleKind.PUT
        with self._changed:
            changed = (key in self._alive) != alive
            if alive:
                if changed and key in self._losses:
                    self._comebacks[key] = self._comebacks.get(key, 0) + 1
                self._alive.add(key)
                listeners: list[LossListener] = []
            else:
                self._alive.discard(key)
                self._losses[key] = self._losses.get(key, 0) + 1
                self._lost_at[key] = time.monotonic()
                listeners = list(self._listeners.get(key, {}).values())
            changes = list(self._change_listeners.get(key, {}).values()) if changed else []
            self._changed.notify_all()
        callback = self._on_alive if alive else self._on_lost
        for listener in ([callback] if callback else []) + listeners:
            try:
                listener(key)
            except Exception:  # a faulty listener must not stop the others or zenoh's thread
                _log.exception("liveliness listener failed for %s", key)
        for change in changes:
            try:
                change(key, alive)
            except Exception:
                _log.exception("liveliness change listener failed for %s", key)

    # -- queries ----------------------------------------------------------------------------------

    def is_alive(self, key: str) -> bool:
        with self._changed:
            return key in self._alive

    def alive(self) -> set[str]:
        """The keys of all tokens currently alive."""
        with self._changed:
            return set(self._alive)

    def loss_count(self, key: str) -> int:
        """How many times the token ``key`` has gone since the watcher started."""
        with self._changed:
            return self._losses.get(key, 0)

    def comeback_count(self, key: str) -> int:
        """How many times the token ``key`` came back after it had gone."""
        with self._changed:
            return self._comebacks.get(key, 0)

    def lost_at(self, key: str) -> float | None:
        """``time.monotonic()`` of the last loss of ``key`` (None if never lost)."""
        with self._changed:
            return self._lost_at.get(key)

    def wait_for(self, keys: Iterable[str], timeout_s: float) -> bool:
        """Block until every key in ``keys`` is alive; False if ``timeout_s`` passes first."""
        wanted = set(keys)
        deadline = time.monotonic() + timeout_s
        with self._changed:
            while not wanted <= self._alive:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return False
                self._changed.wait(remaining)
            return True

    def wait_until_lost(self, key: str, timeout_s: float) -> bool:
        """Block until ``key`` is not alive; False if ``timeout_s`` passes first."""
        deadline = time.monotonic() + timeout_s
        with self._changed:
            while key in self._alive:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return False
                self._changed.wait(remaining)
            return True

    # -- listeners --------------------------------------------------------------------------------

    def add_loss_listener(self, key: str, listener: LossListener) -> Callable[[], None]:
        """Call ``listener(key)`` whenever the token ``key`` goes; returns a function that removes it."""
        with self._changed:
            handle = self._next_listener
            self._next_listener += 1
            self._listeners.setdefault(key, {})[handle] = listener

        def remove() -> None:
            with self._changed:
                per_key = self._listeners.get(key)
                if per_key is not None:
                    per_key.pop(handle, None)
                    if not per_key:
                        del self._listeners[key]

        return remove

    def add_change_listener(self, key: str, listener: ChangeListener) -> Callable[[], None]:
        """Call ``listener(key, alive)`` whenever the token ``key`` comes or goes (changes only);
        returns a function that removes it."""
        with self._changed:
            handle = self._next_listener
            self._next_listener += 1
            self._change_listeners.setdefault(key, {})[handle] = listener

        def remove() -> None:
            with self._changed:
                self._change_listeners.get(key, {}).pop(handle, None)

        return remove

    def close(self) -> None:
        try:
            self._subscriber.undeclare()
        except Exception:  # already undeclared, or the session is closed
            pass

    def __enter__(self) -> LivelinessWatcher:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
