"""The plugin nodes of one run over time: when each went away and when it came back.

A node is gone when its liveliness token goes (killed: at once; frozen or cut off: when its
lease expires) and back when the token returns (restarted, or its link healed). The tree reads
:meth:`NodeMonitor.epoch` (how many times a kind's node came back) and :meth:`losses` through the
recovery nodes (:mod:`executive.nodes.recovery`), and the run's report records every outage
(``tree_log.jsonl`` and ``summary.json``'s ``outages``). Token changes arrive on zenoh threads and
are only recorded here; readers run on the tick thread.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterable
from typing import Any, Protocol

from .bus.liveliness import LivelinessWatcher

__all__ = ["NodeMonitor"]


class _Calls(Protocol):
    """What the monitor needs of :class:`executive.hosting.PluginCalls`."""

    names: Any

    def alive_key(self, kind: str) -> str: ...

    def client_for(self, kind: str) -> Any: ...


class NodeMonitor:
    """Watches the liveliness tokens of the run's plugin nodes, one per kind, from now on."""

    def __init__(self, calls: _Calls, kinds: Iterable[str]) -> None:
        self._lock = threading.Lock()
        self._watch: dict[str, tuple[LivelinessWatcher, str, int, int]] = {}
        self._events: list[dict[str, Any]] = []
        self._read = 0
        self._outages: list[dict[str, Any]] = []
        self._open: dict[str, dict[str, Any]] = {}
        self._remove = []
        self._names = dict(calls.names)
        for kind in kinds:
            key = calls.alive_key(kind)
            watcher = calls.client_for(kind).watcher_for(key)
            # counts since the run began: a token that flapped before it does not count
            self._watch[kind] = (watcher, key, watcher.comeback_count(key), watcher.loss_count(key))
            self._remove.append(watcher.add_change_listener(key, lambda _key, alive, kind=kind: self._changed(kind, alive)))

    def _changed(self, kind: str, alive: bool) -> None:  # a zenoh thread: record only
        at = time.monotonic()
        with self._lock:
            if alive and kind not in self._open:
                return  # a node that was still starting (Plugin.START_APART) came up: no comeback
            self._events.append({"at": at, "kind": kind, "node": self._names.get(kind, ""),
                                 "event": "back" if alive else "lost"})
            if not alive:
                outage = {"kind": kind, "node": self._names.get(kind, ""), "lost_at": at, "back_at": None}
                self._outages.append(outage)
                self._open[kind] = outage
            elif kind in self._open:
                self._open.pop(kind)["back_at"] = at

    def _entry(self, kind: str) -> tuple[LivelinessWatcher, str, int, int]:
        try:
            return self._watch[kind]
        except KeyError:
            raise KeyError(f"this run has no {kind} node") from None

    def epoch(self, kind: str) -> int:
        """How many times the node of ``kind`` came back since the run began (0: never gone)."""
        watcher, key, comebacks, _ = self._entry(kind)
        return watcher.comeback_count(key) - comebacks

    def losses(self, kind: str) -> int:
        """How many times the node of ``kind`` went away since the run began."""
        watcher, key, _, losses = self._entry(kind)
        return watcher.loss_count(key) - losses

    def is_alive(self, kind: str) -> bool:
        watcher, key, _, _ = self._entry(kind)
        return watcher.is_alive(key)

    def take_events(self) -> list[dict[str, Any]]:
        """The token changes since the last call: ``{"at" (monotonic s), "kind", "node", "event":
        "lost" | "back"}``."""
        with self._lock:
            new, self._read = self._events[self._read:], len(self._events)
        return new

    def outages(self) -> list[dict[str, Any]]:
        """Every outage so far: ``{"kind", "node", "lost_at", "back_at"}`` (monotonic s; back_at
        None while the node is still gone)."""
        with self._lock:
            return [dict(o) for o in self._outages]

    def close(self) -> None:
        for remove in self._remove:
            remove()
        self._remove = []
