"""Plugins as bus nodes: serving their verbs, and calling them from trees and other plugins.

* :class:`PluginHost` serves one plugin: a zenoh queryable per verb of its kind
  (``<prefix>/<namespace>/<kind>/<plugin>/<verb>``) and its liveliness token.  Calls into one
  plugin are serialised: simulators and models are not thread-safe, and a robot does one thing
  at a time anyway.
* :class:`PluginCalls` is the calling side for one run: it knows which plugin serves each kind
  and turns ``call_async("planner", "plan", scene, targets)`` into a bus request whose reply is
  decoded back into messages.  Tree action nodes use it, and so do plugins that need a peer
  (the oracle perception asks the robot's ground-truth channel).
* :class:`PluginSet` starts the embedded plugins of ``executive run`` on their own zenoh
  session, so that even in one process every call crosses zenoh over loopback TCP.
* :func:`serve_forever` is ``executive serve``.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping

import zenoh

from .bus.keys import DEFAULT_NAMESPACE, DEFAULT_PREFIX, alive_key, service_key
from .bus.node import NodeServer
from .bus.rpc import DEFAULT_MAX_REQUEST_BYTES, CallResult, Client, PendingCall
from .bus.session import bus_options_from_args, build_config, open_embedded_session, open_session_from_args
from .messages import MessageError
from .plugins import DEFAULT_PLUGINS, KINDS, VERBS, PeerCalls, Plugin, PluginError, load_plugin, plugin_node_name, with_robot_capabilities

NODE_WAIT_S = 30.0


@dataclass(frozen=True)
class RequestLimits:
    """What one request to a plugin may hold: ``max_request_bytes`` of payload and scenes of at
    most ``max_objects`` objects (a planner's belief grows as N^2). ``--max-request-mib`` and
    ``--max-objects`` set them for ``executive run`` and ``serve``."""

    max_request_bytes: int = DEFAULT_MAX_REQUEST_BYTES
    max_objects: int = 200

    @classmethod
    def from_args(cls, args: argparse.Namespace | None) -> "RequestLimits":
        if args is None:
            return cls()
        mib = getattr(args, "max_request_mib", None)
        objects = getattr(args, "max_objects", None)
        return cls(cls.max_request_bytes if mib is None else int(mib * 1024 * 1024),
                   cls.max_objects if objects is None else int(objects))

    def check(self, request: Any) -> None:
        """MessageError when a SceneGraph argument has more objects than allowed."""
        if not isinstance(request, Mapping):
            return
        for name, value in request.items():
            if isinstance(value, Mapping) and value.get("type") == "SceneGraph":
                objects = value.get("body", {}).get("objects") if isinstance(value.get("body"), Mapping) else None
                if isinstance(objects, list) and len(objects) > self.max_objects:
                    raise MessageError(f"{name}.objects", f"{len(objects)} objects exceed the limit of "
                                                          f"{self.max_objects} per request (--max-objects)")


class PluginHost:
    """Serves ``plugin``'s verbs on ``session`` until :meth:`close`."""

    def __init__(self, plugin: Plugin, session: zenoh.Session, namespace: str = DEFAULT_NAMESPACE,
                 prefix: str = DEFAULT_PREFIX, limits: "RequestLimits | None" = None):
        self.plugin = plugin
        self.kind = plugin.KIND
        self.name = plugin.NAME or type(plugin).__name__
        self.limits = limits or RequestLimits()
        self._lock = threading.Lock()
        self._node = NodeServer(session, self.kind, self.name, namespace, prefix)
        for verb in VERBS[self.kind].values():
            self._node.serve(verb.name, self._handler(verb), max_request_bytes=self.limits.max_request_bytes)
        self._node.announce()

    def _handler(self, verb):
        method = getattr(self.plugin, verb.name)

        def handle(request: Any) -> Any:
            self.limits.check(request)  # before anything is built from it
            args = verb.decode_request(request)  # a MessageError becomes a structured error reply
            with self._lock:
                result = method(*args)
            return verb.encode_reply(result)

        return handle

    def close(self, timeout_s: float = 10.0) -> None:
        """Stop serving; wait up to ``timeout_s`` for a request being handled."""
        self._node.close(timeout_s)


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
            return Outcome(ok=False, error=f"{result.kind.value}: {result.message}", kind=result.kind.value)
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
    """Calls the plugins of one run by kind over the bus."""

    def __init__(self, client: Client, names: Mapping[str, str], namespace: str = DEFAULT_NAMESPACE,
                 prefix: str = DEFAULT_PREFIX):
        self.client = client
        self.names = {kind: plugin_node_name(name) for kind, name in names.items()}
        self.namespace = namespace
        self.prefix = prefix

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
        request = spec.encode_request(*args)
        return PendingPluginCall(self.client.call_async(self.key(kind, verb), request, timeout_s), spec)

    def call(self, kind: str, verb: str, *args: Any, timeout_s: float = 30.0) -> Any:
        outcome = self.call_async(kind, verb, *args, timeout_s=timeout_s).wait()
        assert outcome is not None
        if not outcome.ok:
            raise PluginCallError(f"{kind}/{verb}: {outcome.error}")
        return outcome.value

    def wait_for_nodes(self, kinds: Iterable[str], timeout_s: float = NODE_WAIT_S) -> list[str]:
        """Wait until the nodes of ``kinds`` are alive; returns the kinds still missing."""
        kinds = list(kinds)
        if not kinds:
            return []
        watcher = self.client.watcher_for(self.alive_key(kinds[0]))
        watcher.wait_for([self.alive_key(k) for k in kinds], timeout_s)
        return [k for k in kinds if not watcher.is_alive(self.alive_key(k))]


def _executive_config(bus_args: argparse.Namespace | None, embedded_endpoint: str, remote: bool) -> zenoh.Config:
    """The executive's own session: what the user asked for, plus the embedded plugins' endpoint.

    With every plugin embedded (not ``remote``) and no bus option given, the session talks to
    the embedded plugins only and joins no rendezvous, so two runs on one machine never reach
    each other's plugins (their keys are the same in the default namespace).
    """
    options = bus_options_from_args(bus_args) if bus_args is not None else {"listen": None, "connect": None, "config_file": None}
    lease_ms = options.pop("lease_ms", None)
    if not remote and not any(options.values()):
        return build_config(listen=[], connect=[embedded_endpoint], lease_ms=lease_ms)
    options["lease_ms"] = lease_ms
    config = build_config(**options)
    connect = json.loads(config.get_json("connect/endpoints")) or []
    if isinstance(connect, dict):  # zenoh also accepts per-mode endpoint maps
        connect = connect.get("peer", [])
    config.insert_json5("connect/endpoints", json.dumps(list(connect) + [embedded_endpoint]))
    return config


class PluginSet:
    """The plugins of one run: embedded ones started here, remote ones found on the bus.

    Use as a context manager; the object itself is the run's :class:`PluginCalls`.
    """

    def __init__(self, calls: PluginCalls, hosts: list[PluginHost], sessions: list[zenoh.Session],
                 plugins: list[Plugin]):
        self.calls = calls
        self._hosts = hosts
        self._sessions = sessions
        self._plugins = plugins
        # how long close() waits for a request a plugin is still handling (an interrupted run
        # does not wait for the robot's motion to end)
        self.close_timeout_s = 10.0

    @classmethod
    def start(cls, names: Mapping[str, str], remote: Iterable[str] = (),
              options: Mapping[str, Mapping[str, Any]] | None = None,
              bus_args: argparse.Namespace | None = None,
              instances: Mapping[str, Plugin] | None = None,
              node_wait_s: float = NODE_WAIT_S, report_dir: Path | None = None) -> "PluginSet":
        """Start every plugin in ``names`` except the ``remote`` kinds.

        ``instances`` gives ready-made plugin objects by kind (embedding code and tests); the
        others are loaded by entry-point name with ``options[kind]``.  ``report_dir`` is handed
        to every embedded plugin (:meth:`Plugin.set_report_dir`).
        """
        remote = set(remote)
        instances = dict(instances or {})
        # a planner that models the robot reads the robot's own capability file
        options = with_robot_capabilities(names, options or {}, skip=[*remote, *instances])
        namespace = getattr(bus_args, "namespace", DEFAULT_NAMESPACE) if bus_args else DEFAULT_NAMESPACE
        prefix = getattr(bus_args, "prefix", DEFAULT_PREFIX) if bus_args else DEFAULT_PREFIX
        lease = getattr(bus_args, "lease", None) if bus_args is not None else None
        plugin_session, endpoint = open_embedded_session(lease_ms=None if lease is None else int(lease * 1000))
        node_wait_s = getattr(bus_args, "node_wait", None) or node_wait_s
        sessions = [plugin_session]
        plugins: list[Plugin] = []
        hosts: list[PluginHost] = []
        try:
            executive_session = zenoh.open(_executive_config(bus_args, endpoint, bool(remote & set(names))))
            sessions.append(executive_session)
            calls = PluginCalls(Client(executive_session), names, namespace, prefix)
            peer_calls = PluginCalls(Client(plugin_session), names, namespace, prefix)
            for kind in KINDS:
                if kind in remote or kind not in names:
                    continue
                plugin = instances.get(kind) or load_plugin(kind, names[kind], **options.get(kind, {}))
                plugin.NAME = plugin_node_name(names[kind])
                plugins.append(plugin)
                plugin.bind_peers(peer_calls)
                if report_dir is not None:
                    plugin.set_report_dir(Path(report_dir))
                hosts.append(PluginHost(plugin, plugin_session, namespace, prefix, RequestLimits.from_args(bus_args)))
            missing = calls.wait_for_nodes([k for k in KINDS if k in names], node_wait_s)
            if missing:
                where = ", ".join(f"{k} '{calls.names[k]}'" for k in missing)
                raise PluginError(f"no bus node for {where} after {node_wait_s:.0f} s "
                                  f"(is `executive serve` running with the same --namespace and endpoints?)")
        except BaseException:
            cls(None, hosts, sessions, plugins).close()  # type: ignore[arg-type]
            raise
        return cls(calls, hosts, sessions, plugins)

    @property
    def privileged_kinds(self) -> list[str]:
        """Embedded plugins that read ground truth (remote ones cannot be vouched for)."""
        return [p.KIND for p in self._plugins if p.PRIVILEGED]

    # PluginCalls interface, delegated
    @property
    def names(self) -> Mapping[str, str]:
        return self.calls.names

    def call_async(self, kind: str, verb: str, *args: Any, timeout_s: float = 30.0) -> PendingPluginCall:
        return self.calls.call_async(kind, verb, *args, timeout_s=timeout_s)

    def call(self, kind: str, verb: str, *args: Any, timeout_s: float = 30.0) -> Any:
        return self.calls.call(kind, verb, *args, timeout_s=timeout_s)

    def close(self) -> None:
        for host in self._hosts:
            host.close(self.close_timeout_s)
        if self.calls is not None:
            self.calls.client.close()
        for plugin in self._plugins:
            plugin.close()
        for session in reversed(self._sessions):
            try:
                session.close()
            except zenoh.ZError as exc:  # a close that times out under load must not hide the run's result
                print(f"warning: zenoh session close: {exc}", file=sys.stderr)

    def __enter__(self) -> "PluginSet":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def serve_forever(kind: str, name: str, options: Mapping[str, Any], args: argparse.Namespace) -> int:
    """``executive serve``: serve one plugin until SIGINT/SIGTERM."""
    plugin = load_plugin(kind, name, **options)
    session = open_session_from_args(args)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    host = None
    try:
        # a served plugin that needs peers finds them by their default names on the same bus
        plugin.bind_peers(PluginCalls(Client(session), {k: _default_peer(k, kind, plugin.NAME) for k in KINDS},
                                      args.namespace, args.prefix))
        host = PluginHost(plugin, session, args.namespace, args.prefix, RequestLimits.from_args(args))
        print(f"serving {kind} plugin '{host.name}' on {args.prefix}/{args.namespace}/{kind}/{host.name}/* "
              f"(Ctrl-C to stop)", file=sys.stderr, flush=True)
        stop.wait()
    finally:
        if host is not None:
            host.close()
        plugin.close()
        session.close()
    return 0


def _default_peer(kind: str, own_kind: str, own_name: str) -> str:
    return own_name if kind == own_kind else DEFAULT_PLUGINS[kind]
