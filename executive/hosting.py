"""Plugins as bus nodes: serving their verbs, and calling them from trees and other plugins.

* :class:`PluginHost` serves one plugin: a zenoh queryable per verb of its kind
  (``<prefix>/<namespace>/<kind>/<plugin>/<verb>``) and its liveliness token.  Several callers
  are served at once (:mod:`.bus.service`), but calls into a plugin that is not
  :attr:`~.plugins.Plugin.REENTRANT` take turns: simulators and models are not thread-safe, and a
  robot does one thing at a time anyway.  A robot obeys only the run that reset it
  (:mod:`.bus.claim`); the limits and the claim are checked before the plugin's turn, so a
  refusal never waits for a motion.
* :class:`~.plugin_calls.PluginCalls` (re-exported here) is the calling side for one run.
* :class:`PluginSet` starts the embedded plugins of ``executive run``.  They and the executive
  share one private zenoh session with no endpoint (every call still goes through zenoh, but
  nothing outside the process can reach it).  A plugin whose start is long and its own
  (:attr:`Plugin.START_APART`, a model to load) is served by a child process instead
  (:mod:`.plugin_process`), joined to that session over an owner-only Unix socket, so that it
  starts on another core while the others start here.  Only with ``--remote`` is a network
  session opened, on the endpoints the user gives; an embedded plugin joins it only when a remote plugin calls it
  (:attr:`Plugin.PEER_KINDS`) or ``--expose`` asks, and every call is routed to the session
  where its kind lives.  Its :class:`~.outages.NodeMonitor` records the plugin nodes' outages
  for the tree's recovery nodes and the report.
* :func:`serve_forever` is ``executive serve``.
"""

from __future__ import annotations

import argparse
import contextlib
import shutil
import signal
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping

import zenoh

from .bus.claim import Claim
from .bus.keys import DEFAULT_NAMESPACE, DEFAULT_PREFIX
from .bus.node import NodeServer
from .bus.rpc import DEFAULT_MAX_REQUEST_BYTES, Client
from .bus.session import (bus_options_from_args, network_config, open_private_session, open_session_from_args,
                          owner_only_socket)
from .messages import MessageError
from .outages import NodeMonitor
# the calling side, re-exported: callers import it from here
from .plugin_calls import NODE_WAIT_S, Outcome, PendingPluginCall, PluginCallError, PluginCalls, reply_value
from .plugin_process import ApartPlugin, CallOnceUp
from .plugins import (DEFAULT_PLUGINS, KINDS, VERBS, Plugin, PluginError, load_plugin, plugin_class,
                      perception_recall_file, plugin_node_name, read_recall_file, with_perception_recall,
                      with_robot_capabilities)

__all__ = ["ApartPlugin", "NODE_WAIT_S", "Outcome", "PendingPluginCall", "PluginCallError", "PluginCalls",
           "PluginHost", "PluginSet", "RequestLimits", "serve_forever"]
SESSION_CLOSE_WAIT_S = 0.3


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
        # one lock for every verb of a plugin that is not reentrant; none for one that is
        self._lock = contextlib.nullcontext() if plugin.REENTRANT else threading.Lock()
        self.claim = (Claim(session, f"{self.kind} {self.name}", plugin.CLAIM_VERB, plugin.CLAIMED_VERBS)
                      if plugin.CLAIM_VERB else None)
        self._node = NodeServer(session, self.kind, self.name, namespace, prefix)
        for verb in VERBS[self.kind].values():
            self._node.serve(verb.name, self._handler(verb), with_caller=True,
                             max_request_bytes=self.limits.max_request_bytes)
        self._node.announce()

    def _handler(self, verb):
        method = getattr(self.plugin, verb.name)

        def handle(request: Any, caller: str | None) -> Any:
            self.limits.check(request)  # before anything is built from it
            args = verb.decode_request(request)  # a MessageError becomes a structured error reply
            if self.claim is not None:
                self.claim.admit(verb.name, caller)  # ForeignRun for another run's robot call
            with self._lock:
                result = method(*args)
            return verb.encode_reply(result)

        return handle

    def close(self, timeout_s: float = 10.0) -> None:
        """Stop serving; wait up to ``timeout_s`` for a request being handled."""
        self._node.close(timeout_s)


def _peer_kinds(kind: str, name: str) -> tuple[str, ...]:
    """The kinds a (remote) plugin calls, from its class when it is installed here."""
    try:
        return tuple(getattr(plugin_class(kind, name), "PEER_KINDS", ()))
    except PluginError:  # not installed on this machine: --expose says what it needs
        return ()


class PluginSet:
    """The plugins of one run: embedded ones started here, remote ones found on the bus.

    Use as a context manager; the object itself is the run's :class:`PluginCalls`.
    """

    def __init__(self, calls: PluginCalls, hosts: list[PluginHost], sessions: list[zenoh.Session],
                 plugins: list[Plugin], public_kinds: Iterable[str] = (), networked: bool = False,
                 nodes: NodeMonitor | None = None, node_wait_s: float = NODE_WAIT_S,
                 apart: Iterable[ApartPlugin] = (), socket_dir: str | None = None):
        self.calls = calls
        # the perception's measured per-category recall (PerceptionPlugin.RECALL_FILE), for the
        # tree's target tracking; None when unmeasured
        self.perception_recall: dict | None = None
        self.apart = list(apart)  # embedded plugins served by child processes
        self._socket_dir = socket_dir  # the owner-only directory of their Unix socket
        # children whose node is not up yet: a call for their kind waits for it (CallOnceUp)
        self._starting = {child.kind: child for child in self.apart}
        self._starting_lock = threading.Lock()
        # the plugin nodes' outages since the run began (the recovery nodes and the report read it)
        self.nodes = nodes
        self.node_wait_s = node_wait_s  # how long a recovery node waits for a node to come back
        self._hosts = hosts
        self._sessions = sessions
        self._plugins = plugins
        # embedded kinds served on the network session (the others are private to the process)
        self.public_kinds = list(public_kinds)
        self.networked = networked  # whether a network session was opened at all
        # how long close() waits for a request a plugin is still handling (an interrupted run
        # does not wait for the robot's motion to end)
        self.close_timeout_s = 10.0
        # how long close() waits for the zenoh sessions to close (see _close_sessions)
        self.session_close_wait_s = SESSION_CLOSE_WAIT_S

    @classmethod
    def start(cls, names: Mapping[str, str], remote: Iterable[str] = (),
              options: Mapping[str, Mapping[str, Any]] | None = None,
              bus_args: argparse.Namespace | None = None,
              instances: Mapping[str, Plugin] | None = None,
              node_wait_s: float = NODE_WAIT_S, report_dir: Path | None = None,
              expose: Iterable[str] = (), apart: bool = False) -> "PluginSet":
        """Start every plugin in ``names`` except the ``remote`` kinds.

        ``instances`` gives ready-made plugin objects by kind (embedding code and tests); the
        others are loaded by entry-point name with ``options[kind]``.  ``report_dir`` is handed
        to every plugin built here (:meth:`Plugin.set_report_dir`).  Embedded plugins are private
        unless a remote plugin calls their kind or ``expose`` names it; remote ones, and exposed
        ones, live on a network session opened on ``bus_args``'s explicit endpoints.  With
        ``apart``, a private plugin whose class says :attr:`Plugin.START_APART` is started first,
        in a child process (:class:`ApartPlugin`; not under a ``--zenoh-config``, whose links and
        access rules would not admit the socket), and the others load meanwhile.
        """
        wanted = [k for k in KINDS if k in names]
        remote = {k for k in remote if k in names}
        embedded = [k for k in wanted if k not in remote]
        needed = set(expose)
        for kind in sorted(remote):
            needed.update(_peer_kinds(kind, names[kind]))
        public = [k for k in embedded if k in needed]
        private = [k for k in embedded if k not in needed]
        instances = dict(instances or {})
        # a planner that models the robot reads the robot's own capability file
        # and the perception's measured recall
        options = with_robot_capabilities(names, options or {}, skip=[*remote, *instances])
        options = with_perception_recall(names, options, skip=[*remote, *instances])
        namespace = getattr(bus_args, "namespace", DEFAULT_NAMESPACE) if bus_args else DEFAULT_NAMESPACE
        prefix = getattr(bus_args, "prefix", DEFAULT_PREFIX) if bus_args else DEFAULT_PREFIX
        node_wait_s = getattr(bus_args, "node_wait", None) or node_wait_s
        bus = bus_options_from_args(bus_args) if bus_args is not None else {}
        sessions: list[zenoh.Session] = []
        plugins: list[Plugin] = []
        hosts: list[PluginHost] = []
        children: list[ApartPlugin] = []
        calls = None
        socket_dir = endpoint = None
        limits = RequestLimits.from_args(bus_args)
        try:
            apart_kinds = [k for k in private if apart and k not in instances and not bus.get("config_file")
                           and plugin_class(k, names[k]).START_APART]
            if apart_kinds:
                socket_dir, endpoint = owner_only_socket("executive-run-")
            private_session = network_session = None
            if private:
                private_session = open_private_session(bus.get("config_file"), [endpoint] if endpoint else ())
                sessions.append(private_session)
            # a child's log outlives the run in its output directory (the socket's goes with it)
            log_dir = report_dir if report_dir is not None else socket_dir
            for kind in apart_kinds:  # first: they start while the others load here
                children.append(ApartPlugin(kind, names[kind], options.get(kind, {}), endpoint, log_dir, namespace,
                                            prefix, limits.max_request_bytes, limits.max_objects, names))
            if remote or public:
                why = f"--remote {','.join(sorted(remote))}" if remote else f"--expose {','.join(public)}"
                network_session = zenoh.open(network_config(why, **bus))
                sessions.append(network_session)
            private_client = Client(private_session) if private_session is not None else None
            network_client = Client(network_session) if network_session is not None else None
            routes = {k: (private_client if k in private else network_client) for k in wanted}
            calls = PluginCalls(private_client or network_client, names, namespace, prefix, routes)  # type: ignore[arg-type]
            for kind in embedded:
                if kind in apart_kinds:
                    continue
                plugin = instances.get(kind) or load_plugin(kind, names[kind], **options.get(kind, {}))
                plugin.NAME = plugin_node_name(names[kind])
                plugins.append(plugin)
                plugin.bind_peers(calls)  # a peer call goes to the session where that kind lives
                if report_dir is not None:
                    plugin.set_report_dir(Path(report_dir))
                session = private_session if kind in private else network_session
                hosts.append(PluginHost(plugin, session, namespace, prefix, limits))
            for child in children:  # a bad option fails at once; the load itself is not waited for
                if child.failure() is not None:
                    raise PluginError(child.failure())
            missing = calls.wait_for_nodes([k for k in wanted if k not in apart_kinds], node_wait_s)
            if missing:
                where = ", ".join(f"{k} '{calls.names[k]}'" for k in missing)
                raise PluginError(f"no bus node for {where} after {node_wait_s:.0f} s "
                                  f"(is `executive serve` running with the same --namespace and endpoints?)")
            nodes = NodeMonitor(calls, wanted)
        except BaseException:
            cls(calls, hosts, sessions, plugins, apart=children, socket_dir=socket_dir).close()  # type: ignore[arg-type]
            raise
        run = cls(calls, hosts, sessions, plugins, public, network_session is not None, nodes, node_wait_s,
                  children, socket_dir)
        run.perception_recall = read_recall_file(perception_recall_file(names))
        return run

    @property
    def privileged_kinds(self) -> list[str]:
        """Embedded plugins that read ground truth (remote ones cannot be vouched for)."""
        return [p.KIND for p in self._plugins if p.PRIVILEGED] + [c.kind for c in self.apart if c.privileged]

    # PluginCalls interface, delegated
    @property
    def names(self) -> Mapping[str, str]:
        return self.calls.names

    def call_async(self, kind: str, verb: str, *args: Any,
                   timeout_s: float = 30.0) -> "PendingPluginCall | CallOnceUp":
        child = self._still_starting(kind)
        if child is not None:
            return CallOnceUp(self.calls, child, self.node_wait_s, verb, args, timeout_s)
        return self.calls.call_async(kind, verb, *args, timeout_s=timeout_s)

    def call(self, kind: str, verb: str, *args: Any, timeout_s: float = 30.0) -> Any:
        return reply_value(self.call_async(kind, verb, *args, timeout_s=timeout_s).wait(), kind, verb)

    def _still_starting(self, kind: str) -> "ApartPlugin | None":
        """The child process serving ``kind`` while its node is not up yet, else None."""
        with self._starting_lock:
            child = self._starting.get(kind)
            if child is not None and not self.calls.wait_for_nodes([kind], 0.0):
                del self._starting[kind]
                child = None
            return child

    def child_failure(self) -> str | None:
        """Why a child process serving a plugin of this run exited, if one did (nobody restarts
        it, so the run cannot go on)."""
        return next((why for why in (child.failure() for child in self.apart) if why is not None), None)

    def close(self) -> None:
        for child in self.apart:  # they stop while the rest closes
            child.ask_to_stop()
        if self.nodes is not None:
            self.nodes.close()
        for host in self._hosts:
            host.close(self.close_timeout_s)
        if self.calls is not None:
            for client in self.calls.clients():
                client.close()
        for plugin in self._plugins:
            plugin.close()
        for child in self.apart:
            child.stop()
        _close_sessions(self._sessions, self.session_close_wait_s)
        if self._socket_dir is not None:
            shutil.rmtree(self._socket_dir, ignore_errors=True)

    def __enter__(self) -> "PluginSet":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _close_one(session: zenoh.Session) -> None:
    try:
        session.close()
    except zenoh.ZError as exc:  # a close that times out under load must not hide the run's result
        print(f"warning: zenoh session close: {exc}", file=sys.stderr)


def _close_sessions(sessions: list[zenoh.Session], wait_s: float) -> None:
    """Close the sessions, each on its own thread, waiting at most ``wait_s`` for them all.

    A session whose peer froze can take zenoh's open timeout (10 s) to close: its connector is
    in a handshake the frozen process will never answer (the kernel still accepts the TCP
    connection). The run's work is done by then, and a process that exits closes its sockets,
    so the run does not wait for it.
    """
    threads = [threading.Thread(target=_close_one, args=(s,), name="zenoh session close", daemon=True)
               for s in sessions]
    for thread in threads:
        thread.start()
    deadline = time.monotonic() + wait_s
    for thread in threads:
        thread.join(max(0.0, deadline - time.monotonic()))
    if any(thread.is_alive() for thread in threads):
        print(f"note: a zenoh session is still closing after {wait_s:g} s (a peer does not answer); "
              f"not waiting for it", file=sys.stderr)


def serve_forever(kind: str, name: str, options: Mapping[str, Any], args: argparse.Namespace,
                  peers: Mapping[str, str] | None = None) -> int:
    """``executive serve``: serve one plugin until SIGINT/SIGTERM.

    ``peers`` names the plugins (by kind) that this one calls; other kinds get their default
    plugin's name.
    """
    peer_names = {k: _default_peer(k, kind, "") for k in KINDS}
    peer_names.update(peers or {})
    plugin = load_plugin(kind, name, **options)
    peer_names[kind] = plugin.NAME
    plugin.warm_up()  # before the node is announced: its first call is then as fast as the next
    session = open_session_from_args(args)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    if getattr(args, "until_stdin_closes", False):  # started by a run: end with it, even if it was killed
        threading.Thread(target=lambda: (sys.stdin.read(), stop.set()), daemon=True).start()
    host = None
    try:
        # a served plugin that needs peers finds them on the same bus, by --peer or default names
        plugin.bind_peers(PluginCalls(Client(session), peer_names, args.namespace, args.prefix))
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
