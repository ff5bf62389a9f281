"""The zenoh transport of the executive: sessions, keys, codec, request/reply, liveliness.

Typical use::

    from executive.bus import open_session, NodeServer, Client, service_key

    # a plugin process
    session = open_session()
    node = NodeServer(session, "planner", "traversal")
    node.serve("plan", lambda request: {...})
    node.announce()

    # the executive
    client = Client(session)
    pending = client.call_async(service_key("planner", "traversal", "plan"), request, timeout_s=5)
    ...  # each tick: result = pending.poll()
"""

from .codec import CODEC_VERSION, CodecError, decode, encode
from .keys import (
    DEFAULT_NAMESPACE,
    DEFAULT_PREFIX,
    KINDS,
    InvalidKeyError,
    ServiceAddress,
    alive_key,
    alive_key_for_service,
    alive_pattern,
    parse_service_key,
    service_key,
    validate_part,
)
from .liveliness import LivelinessWatcher, declare_alive
from .node import NodeServer
from .rpc import CallError, CallResult, Client, ErrorKind, PendingCall, RemoteError, Service, error_tree
from .session import (
    DEFAULT_ENDPOINT,
    add_bus_arguments,
    build_config,
    bus_options_from_args,
    free_loopback_endpoint,
    open_embedded_session,
    open_private_session,
    open_session,
    open_session_from_args,
)

__all__ = [
    "CODEC_VERSION",
    "DEFAULT_ENDPOINT",
    "DEFAULT_NAMESPACE",
    "DEFAULT_PREFIX",
    "KINDS",
    "CallError",
    "CallResult",
    "Client",
    "CodecError",
    "ErrorKind",
    "InvalidKeyError",
    "LivelinessWatcher",
    "NodeServer",
    "PendingCall",
    "RemoteError",
    "Service",
    "ServiceAddress",
    "add_bus_arguments",
    "alive_key",
    "alive_key_for_service",
    "alive_pattern",
    "build_config",
    "bus_options_from_args",
    "declare_alive",
    "decode",
    "encode",
    "error_tree",
    "free_loopback_endpoint",
    "open_embedded_session",
    "open_private_session",
    "open_session",
    "open_session_from_args",
    "parse_service_key",
    "service_key",
    "validate_part",
]
