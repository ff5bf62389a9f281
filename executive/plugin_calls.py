"""The calling side of the plugin bus: :class:`PluginCalls` turns
``call_async("planner", "plan", scene, targets)`` into a bus request to the run's plugin of that
kind, and its reply back into messages (:class:`Outcome`).  Tree action nodes use it, and so do
plugins that need a peer (the oracle perception asks the robot's ground-truth channel).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Iterable, Mapping

from .bus.keys import DEFAULT_NAMESPACE, DEFAULT_PREFIX, alive_key, service_key
from .bus.rpc import CallResult, Client, PendingCall
from .plugins import VERBS, PeerCalls, PluginError, plugin_node_name

NODE_WAIT_S = 30.0


@dataclass(frozen=True)
class Outcome:
    """A finished plugin call: ``value`` when ``ok``, else ``error`` (one line)."""

    ok: bool
    value: Any = None
    error: str = ""
    kind: str = ""


class PendingPluginCall:
    """A plugin call in flight; :meth:`poll` never blocks."""

    def __init__(self, pending: PendingCall, verb):
        self._pending = pending
        self._verb = verb

    def _outcome(self, result: CallResult | None) -> Outcome | None:
        if result is None:
            return None
        if not result.ok:
            # a remote error names its type (ForeignRun, MessageError, ...) before the message
            what = f"{result.remote_type}: {result.message}" if result.remote_type else result.message
            return Outcome(ok=False, error=f"{result.kind.value}: {what}", kind=result.kind.value)
        try:
            return Outcome(ok=True, value=self._verb.decode_reply(result.value))
        except ValueError as exc:
            return Outcome(ok=False, error=f"bad reply: {exc}", kind="bad_reply")

    def poll(self) -> Outcome | None:
        return self._outcome(self._pending.poll())

    def wait(self, timeout_s: float | None = None) -> Outcome | None:
        return self._outcome(self._pending.wait(timeout_s))

    def cancel(self) -> None:
        self._pending.cancel()


class PluginCallError(RuntimeError):
    """A blocking plugin call failed (timeout, lost node, remote error)."""


class PluginCalls(PeerCalls):
    """Calls the plugins of one run by kind over the bus.

    ``routes`` names the client (hence the session) through which each kind is reached; kinds
    not in it go through ``client``.
    """

    def __init__(self, client: Client, names: Mapping[str, str], namespace: str = DEFAULT_NAMESPACE,
                 prefix: str = DEFAULT_PREFIX, routes: Mapping[str, Client] | None = None):
        self.client = client
        self.routes = dict(routes or {})
        self.names = {kind: plugin_node_name(name) for kind, name in names.items()}
        self.namespace = namespace
        self.prefix = prefix

    def client_for(self, kind: str) -> Client:
        return self.routes.get(kind, self.client)

    def clients(self) -> list[Client]:
        """Every distinct client this object calls through."""
        found: dict[int, Client] = {}
        for client in [self.client, *self.routes.values()]:
            if client is not None:
                found.setdefault(id(client), client)
        return list(found.values())

    def _verb(self, kind: str, verb: str):
        if kind not in self.names:
            raise PluginError(f"this run has no {kind} plugin")
        try:
            return VERBS[kind][verb]
        except KeyError:
            raise PluginError(f"{kind} plugins have no verb {verb!r}") from None

    def key(self, kind: str, verb: str) -> str:
        return service_key(kind, self.names[kind], verb, self.namespace, self.prefix)

    def alive_key(self, kind: str) -> str:
        return alive_key(kind, self.names[kind], self.namespace, self.prefix)

    def call_async(self, kind: str, verb: str, *args: Any, timeout_s: float = 30.0) -> PendingPluginCall:
        spec = self._verb(kind, verb)
        return self.send(kind, verb, spec.encode_request(*args), timeout_s)

    def send(self, kind: str, verb: str, request: Any, timeout_s: float = 30.0) -> PendingPluginCall:
        """:meth:`call_async` with the request already encoded (``VERBS[kind][verb].encode_request``)."""
        spec = self._verb(kind, verb)
        return PendingPluginCall(self.client_for(kind).call_async(self.key(kind, verb), request, timeout_s), spec)

    def call(self, kind: str, verb: str, *args: Any, timeout_s: float = 30.0) -> Any:
        return reply_value(self.call_async(kind, verb, *args, timeout_s=timeout_s).wait(), kind, verb)

    def wait_for_nodes(self, kinds: Iterable[str], timeout_s: float = NODE_WAIT_S) -> list[str]:
        """Wait until the nodes of ``kinds`` are alive; returns the kinds still missing."""
        deadline = time.monotonic() + timeout_s
        groups: dict[int, tuple[Client, list[str]]] = {}
        for kind in kinds:
            client = self.client_for(kind)
            groups.setdefault(id(client), (client, []))[1].append(kind)
        missing: list[str] = []
        for client, group in groups.values():
            watcher = client.watcher_for(self.alive_key(group[0]))
            watcher.wait_for([self.alive_key(k) for k in group], max(0.0, deadline - time.monotonic()))
            missing += [k for k in group if not watcher.is_alive(self.alive_key(k))]
        return [k for k in kinds if k in missing]


def reply_value(outcome: Outcome | None, kind: str, verb: str) -> Any:
    """The value of a finished call; PluginCallError with the call's error if it failed."""
    assert outcome is not None
    if not outcome.ok:
        raise PluginCallError(f"{kind}/{verb}: {outcome.error}")
    return outcome.value
