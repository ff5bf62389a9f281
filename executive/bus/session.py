"""Opening zenoh sessions the way every tabletop process does (docs/design.md 4.4).

Peer mode, multicast scouting off, explicit endpoints.

How two processes on one machine find each other with no options
-----------------------------------------------------------------
Every process, by default, both *listens* on and *connects* to the well-known loopback endpoint
``DEFAULT_ENDPOINT`` (tcp/127.0.0.1:7447), and also listens on an ephemeral loopback port:

* the first process to start binds 7447; the others fail to bind it (silently: ``exit_on_failure``
  is false) and connect to it instead. A process never needs to know whether it came first, so
  ``executive serve`` and ``executive run`` work in either start order.
* connecting and listening are retried in the background (``timeout_ms: -1``), so a process that
  started before anyone else keeps trying, and if the holder of 7447 exits, another process takes
  the port over and late joiners can still get in.
* the extra ephemeral listener gives every process a locator of its own; zenoh's gossip scouting
  (on by default, and unaffected by turning multicast off) tells the peers about each other, so they
  form a full mesh and keep talking when the process holding 7447 goes away.
* if a zenoh router (zenohd) already listens on 7447, everyone simply connects to it.

Any explicit ``--listen`` / ``--connect`` / ``--zenoh-config`` replaces this default, so routers,
TLS, remote hosts and access control are configured the zenoh way.  A process then listens only
where it is told to: ``--connect`` alone opens no listener (zenoh's own default would listen on
every interface), and with TLS configured every listener must be ``tls/`` (or ``quic/``).
Relative file paths in a ``--zenoh-config`` file (certificates, keys, the password dictionary)
are relative to that file, so a folder written by ``executive keys`` can be copied anywhere.

Private mode (``executive run``): :func:`open_private_session` opens a session with no endpoint
at all, which answers its own queries and sees its own liveliness tokens; the embedded plugins
and the executive share it, and nothing outside the process can reach it.  A plugin that starts
in a process of its own (``Plugin.START_APART``) joins it over a Unix socket in a fresh directory
only the user may enter (:func:`owner_only_socket`); that socket is the session's one endpoint.

Loopback mode (tests, benchmarks): :func:`open_embedded_session` listens on a free loopback port
only and returns the endpoint so that child processes can ``connect`` to it; parallel test runs
never share a port.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import socket
import tempfile
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import zenoh

from .keys import DEFAULT_NAMESPACE, DEFAULT_PREFIX, validate_part

__all__ = [
    "DEFAULT_ENDPOINT",
    "add_bus_arguments",
    "BusConfigError",
    "bus_options_from_args",
    "free_loopback_endpoint",
    "network_config",
    "open_embedded_session",
    "open_private_session",
    "owner_only_socket",
    "open_session",
    "open_session_from_args",
]

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
_EPHEMERAL_LOOPBACK = "tcp/127.0.0.1:0"
# Background retry for the default rendezvous: quick at first so a second process started right
# after the first one connects at once, then capped so an idle process does not spin.
_RETRY = {"period_init_ms": 200, "period_max_ms": 2000, "period_increase_factor": 2}


def open_session(
    listen: Sequence[str] | None = None,
    connect: Sequence[str] | None = None,
    config_file: str | None = None,
    extra_json5: Mapping[str, Any] | None = None,
    lease_ms: int | None = None,
    rendezvous: str = DEFAULT_ENDPOINT,
) -> zenoh.Session:
    """Open a peer-mode zenoh session.

    ``listen`` / ``connect``: endpoint lists (``tcp/host:port``, ``tls/...``); when both are None and
    the config file sets no endpoints, the loopback rendezvous described in the module doc is used.
    ``config_file``: a zenoh JSON5 config; its values win over our defaults (mode, scouting), and
    explicit ``listen`` / ``connect`` win over the file.
    ``extra_json5``: ``{"config/path": value}`` inserted last (values JSON-serialised).
    ``lease_ms``: link lease (``transport/link/tx/lease``); the peer declares our session dead after
    this long without traffic. Shorter than zenoh's 10 s default only matters where links can vanish
    without a TCP reset (a cable pulled, a host frozen): a killed process on a live host closes its
    sockets and is noticed at once.
    ``rendezvous``: the well-known endpoint of the default (no endpoints given) setup.
    """
    return zenoh.open(build_config(listen, connect, config_file, extra_json5, lease_ms, rendezvous))


class BusConfigError(ValueError):
    """The user's bus configuration cannot be used (the message names the flag and says why)."""


def _zenoh_reason(exc: Exception) -> str:
    """zenoh's error text as one line: no Rust source locations, a JSON5 error as 'line L:C: what'."""
    text = re.sub(r" at /\S+?\.rs:\d+\.?", "", str(exc))
    where = re.search(r"--> (\d+:\d+)", text)
    what = re.search(r"= (.+)", text)
    if where and what:
        return f"line {where.group(1)}: {what.group(1).strip()}"
    if "os error 2" in text:
        return "no such file"
    return " ".join(text.split())


def build_config(
    listen: Sequence[str] | None = None,
    connect: Sequence[str] | None = None,
    config_file: str | None = None,
    extra_json5: Mapping[str, Any] | None = None,
    lease_ms: int | None = None,
    rendezvous: str = DEFAULT_ENDPOINT,
) -> zenoh.Config:
    """The zenoh.Config that :func:`open_session` opens (exposed for inspection and tests)."""
    config = load_config_file(config_file) if config_file else zenoh.Config()

    def insert(key: str, value: Any) -> None:
        config.insert_json5(key, json.dumps(value))

    def insert_default(key: str, value: Any) -> None:
        if _unset(config, key):
            insert(key, value)

    insert_default("mode", "peer")
    insert_default("scouting/multicast/enabled", False)

    file_has_endpoints = not (_unset(config, "listen/endpoints") and _unset(config, "connect/endpoints"))
    if listen is None and connect is None and not file_has_endpoints:
        if uses_tls(config):  # the rendezvous is plaintext TCP
            raise BusConfigError(f"--zenoh-config {config_file}: TLS is configured but no endpoint is given; "
                                 f"add --listen tls/HOST:PORT or --connect tls/HOST:PORT")
        insert("listen/endpoints", [rendezvous, _EPHEMERAL_LOOPBACK])
        insert("connect/endpoints", [rendezvous])
        for side in ("listen", "connect"):
            insert(f"{side}/timeout_ms", -1)
            insert(f"{side}/exit_on_failure", False)
            insert(f"{side}/retry", _RETRY)
    else:
        if listen is not None:
            insert("listen/endpoints", list(listen))
        elif _unset(config, "listen/endpoints"):
            # zenoh's own default listens on every interface (tcp/[::]:0): listen only when told to
            insert("listen/endpoints", [])
        if connect is not None:
            insert("connect/endpoints", list(connect))
            # Keep retrying a peer that is not up yet rather than failing the whole process.
            insert_default("connect/timeout_ms", -1)
            insert_default("connect/exit_on_failure", False)
            insert_default("connect/retry", _RETRY)
        _check_no_plaintext_listener(config, config_file)
    if lease_ms is not None:
        insert("transport/link/tx/lease", int(lease_ms))
        # keep_alive messages per lease: zenoh's default ratio, restated so a short lease still
        # leaves a few keep-alives per lease period.
        insert("transport/link/tx/keep_alive", 4)
    for key, value in (extra_json5 or {}).items():
        insert(key, value)
    return config


# Config entries that name files; relative ones are taken relative to the config file.
_PATH_KEYS = (
    "transport/link/tls/root_ca_certificate",
    "transport/link/tls/listen_certificate",
    "transport/link/tls/listen_private_key",
    "transport/link/tls/connect_certificate",
    "transport/link/tls/connect_private_key",
    "transport/auth/usrpwd/dictionary_file",
    "transport/auth/pubkey/public_key_file",
    "transport/auth/pubkey/private_key_file",
    "transport/auth/pubkey/known_keys_file",
)
_SECURE_PROTOCOLS = ("tls", "quic")


def load_config_file(config_file: str) -> zenoh.Config:
    """A ``--zenoh-config`` file as a zenoh.Config, its relative file paths resolved against the
    file's own folder (zenoh would take them relative to the working directory)."""
    try:
        config = zenoh.Config.from_file(config_file)
    except zenoh.ZError as exc:  # name the file; zenoh's own message does not
        raise BusConfigError(f"--zenoh-config {config_file}: {_zenoh_reason(exc)}") from None
    base = os.path.dirname(os.path.abspath(config_file))
    for key in _PATH_KEYS:
        value = json.loads(config.get_json(key))
        if isinstance(value, str) and value and not os.path.isabs(value):
            config.insert_json5(key, json.dumps(os.path.join(base, value)))
    return config


def _endpoint_list(config: zenoh.Config, side: str) -> list[str]:
    value = json.loads(config.get_json(f"{side}/endpoints")) or []
    if isinstance(value, dict):  # zenoh also accepts per-mode endpoint maps
        value = value.get(json.loads(config.get_json("mode")) or "peer", [])
    return list(value)


def uses_tls(config: zenoh.Config) -> bool:
    """True when the config sets up TLS (a certificate, a CA or a tls-only protocol list)."""
    tls = json.loads(config.get_json("transport/link/tls")) or {}
    if any(tls.get(k) for k in ("listen_certificate", "root_ca_certificate", "listen_certificate_base64",
                                "root_ca_certificate_base64")):
        return True
    protocols = json.loads(config.get_json("transport/link/protocols")) or []
    return bool(protocols) and all(p in _SECURE_PROTOCOLS for p in protocols)


def _check_no_plaintext_listener(config: zenoh.Config, config_file: str | None) -> None:
    if not uses_tls(config):
        return
    for endpoint in _endpoint_list(config, "listen"):
        if endpoint.split("/", 1)[0] not in _SECURE_PROTOCOLS:
            where = f" in {config_file}" if config_file else ""
            raise BusConfigError(f"listen endpoint {endpoint}: a plaintext listener while TLS is configured{where}; "
                                 f"listen on tls/... instead")


def _unset(config: zenoh.Config, key: str) -> bool:
    """True when ``key`` still holds zenoh's built-in default in ``config`` (i.e. no file set it)."""
    return config.get_json(key) == zenoh.Config().get_json(key)


def free_loopback_endpoint() -> str:
    """A loopback TCP endpoint on a port that is free right now (the OS picks it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{sock.getsockname()[1]}"


def network_config(why: str, listen: Sequence[str] | None = None, connect: Sequence[str] | None = None,
                   config_file: str | None = None, lease_ms: int | None = None) -> zenoh.Config:
    """build_config for a session that must reach other hosts: its endpoints must be explicit
    (flags or the config file), never the loopback rendezvous; ``why`` names the flag that
    needs them, for the error."""
    if listen is None and connect is None:
        named = load_config_file(config_file) if config_file else None
        if named is None or not any(not _unset(named, f"{side}/endpoints") and _endpoint_list(named, side)
                                    for side in ("listen", "connect")):
            raise BusConfigError(f"{why} needs an explicit bus endpoint (a run opens none by default): give "
                                 f"--connect ENDPOINT where `executive serve` listens, --listen ENDPOINT, or a "
                                 f"--zenoh-config file that names one")
    return build_config(listen, connect, config_file, lease_ms=lease_ms)


def private_config(config_file: str | None = None, listen: Sequence[str] = ()) -> zenoh.Config:
    """The config of :func:`open_private_session`: the user's file, if any, with every endpoint,
    scouting and gossip taken out, so its other settings (authentication, access control, TLS
    files) still apply and still load, but no link can be made except to ``listen``, Unix
    sockets only (:func:`owner_only_socket`)."""
    for endpoint in listen:
        if not endpoint.startswith("unixsock-stream/"):
            raise BusConfigError(f"a private session listens on Unix sockets only, not on {endpoint}")
    config = build_config(listen=list(listen), connect=[], config_file=config_file)
    for key, value in (("mode", "peer"), ("scouting/multicast/enabled", False), ("scouting/gossip/enabled", False)):
        config.insert_json5(key, json.dumps(value))
    return config


def open_private_session(config_file: str | None = None, listen: Sequence[str] = ()) -> zenoh.Session:
    """A session with no listen and no connect endpoint: it answers its own queries and sees its
    own liveliness tokens, and binds no socket, so nothing outside this process can reach it.
    ``listen``: Unix-socket endpoints in :func:`owner_only_socket` directories, for child
    processes of this run."""
    return zenoh.open(private_config(config_file, listen))


def owner_only_socket(prefix: str = "executive-") -> tuple[str, str]:
    """A fresh directory that only this user may enter (mode 0700) and a zenoh Unix-socket
    endpoint in it: a link between the processes of one run that no other user can open.
    The caller removes the directory when done."""
    directory = tempfile.mkdtemp(prefix=prefix)
    return directory, f"unixsock-stream/{directory}/bus.sock"


def open_embedded_session(lease_ms: int | None = None, attempts: int = 5) -> tuple[zenoh.Session, str]:
    """Open a session listening on a free loopback port only; return it and that endpoint.

    For tests and benchmarks whose child processes join with
    ``open_session(connect=[endpoint], listen=["tcp/127.0.0.1:0"])``; ``executive run`` uses
    :func:`open_private_session` instead. The port is picked by the OS; should another process
    grab it between picking and binding, we retry.
    """
    last_error: Exception | None = None
    for _ in range(attempts):
        endpoint = free_loopback_endpoint()
        config = build_config(listen=[endpoint], connect=[], lease_ms=lease_ms)
        config.insert_json5("listen/exit_on_failure", "true")
        try:
            return zenoh.open(config), endpoint
        except zenoh.ZError as exc:
            last_error = exc
    raise RuntimeError(f"could not listen on a free loopback port after {attempts} attempts: {last_error}")


# ------------------------------------------------------------------------------------- CLI options


def add_bus_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add ``--listen``, ``--connect``, ``--zenoh-config``, ``--namespace``, ``--prefix``."""
    group = parser.add_argument_group(
        "bus", f"zenoh options (default: rendezvous on {DEFAULT_ENDPOINT}, loopback only)"
    )
    group.add_argument("--listen", action="append", metavar="ENDPOINT", default=None,
                       help="zenoh endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable)")
    group.add_argument("--connect", action="append", metavar="ENDPOINT", default=None,
                       help="zenoh endpoint to connect to, e.g. tcp/192.168.1.10:7447 (repeatable)")
    group.add_argument("--zenoh-config", metavar="FILE", default=None,
                       help="zenoh JSON5 config file (routers, TLS, access control)")
    group.add_argument("--namespace", default=DEFAULT_NAMESPACE, type=_part("namespace"),
                       help=f"bus namespace, so several setups can share a network (default {DEFAULT_NAMESPACE})")
    group.add_argument("--prefix", default=DEFAULT_PREFIX, type=_part("prefix"),
                       help=f"first chunk of every key (default {DEFAULT_PREFIX})")
    group.add_argument("--max-request-mib", type=float, default=None, metavar="MIB",
                       help="largest request a served plugin accepts (default 64 MiB)")
    group.add_argument("--max-objects", type=int, default=None, metavar="N",
                       help="most objects in a scene a served plugin accepts (default 200)")
    group.add_argument("--lease", type=_positive_seconds, default=None, metavar="S",
                       help="link lease: a peer that stays silent this long counts as gone (zenoh default 10 s)")
    group.add_argument("--node-wait", type=_positive_seconds, default=None, metavar="S",
                       help="how long a run waits for the plugin nodes it needs (default 30 s)")
    return parser


def _positive_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text!r}: must be more than 0 seconds")
    return value


def _part(what: str):
    def check(value: str) -> str:
        try:
            return validate_part(what, value)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return check


def bus_options_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """The keyword arguments of :func:`open_session` carried by parsed CLI args."""
    lease = getattr(args, "lease", None)
    return {
        "listen": _flatten(getattr(args, "listen", None)),
        "connect": _flatten(getattr(args, "connect", None)),
        "config_file": getattr(args, "zenoh_config", None),
        "lease_ms": None if lease is None else int(lease * 1000),
    }


def _flatten(values: Iterable[str] | None) -> list[str] | None:
    """Accept both repeated options and comma-separated lists."""
    if values is None:
        return None
    return [part.strip() for value in values for part in value.split(",") if part.strip()]


def open_session_from_args(args: argparse.Namespace, **overrides: Any) -> zenoh.Session:
    """Open the session that parsed CLI args (see :func:`add_bus_arguments`) ask for."""
    options = bus_options_from_args(args)
    options.update(overrides)
    return open_session(**options)
