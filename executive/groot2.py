"""Live monitoring of a running tree with Groot2-protocol tools (BehaviorTree.CPP's ``Groot2Publisher``).

The protocol is BT.CPP 4.8's, over ZeroMQ: a REP socket on ``port`` answers requests, and a PUB
socket on ``port + 1`` is bound as Groot2 expects (breakpoint notices; none are sent here).

* A request is a multipart message whose first frame is 6 bytes: protocol id 2 (uint8), the request
  type (one ASCII byte) and a request id (uint32, little-endian). Each reply starts with that header
  followed by the tree's 16-byte UUID.
* ``T`` (full tree): the tree XML with ``_uid`` and ``_fullpath`` (:func:`executive.tree.tree_xml.tree_to_xml`).
* ``S`` (status): 3 bytes per node, uid (uint16) then status, subtree instance by instance: 0 idle
  (never ticked), 1 RUNNING, 2 SUCCESS, 3 FAILURE, and 10 + the previous status for a node that went
  back to idle (Groot2 shows what it did last).
* ``B`` (blackboard) with no names gives msgpack nil, as BT.CPP does; blackboard dumps, hooks and
  breakpoints are not offered: those requests, and anything malformed, get ``[b"error", reason]``.

It binds to loopback unless told otherwise: whoever reaches the port sees the tree and its
progress.
"""

from __future__ import annotations

import struct
import threading
import uuid
from typing import TYPE_CHECKING

from .tree.btlog import STATUS_CODES
from .tree.logging import StatusChange
from .tree.tree_xml import subtree_instances, tree_to_xml

if TYPE_CHECKING:
    from .tree import Tree

__all__ = ["Groot2Publisher", "PROTOCOL_ID", "parse_endpoint"]

PROTOCOL_ID = 2
_HEADER = struct.Struct("<BBI")
_POLL_MS = 100


def parse_endpoint(text: str) -> tuple[str, int]:
    """``PORT`` or ``HOST:PORT`` -> (host, port); ValueError with a one-line reason otherwise."""
    host, _, port_text = text.rpartition(":")
    host = host or "127.0.0.1"
    try:
        port = int(port_text)
    except ValueError:
        raise ValueError(f"'{text}' is not PORT or HOST:PORT") from None
    if not 1 <= port <= 65534:  # the PUB socket takes port + 1
        raise ValueError(f"port {port} is out of range (1-65534: the publisher also binds port + 1)")
    return host, port


class Groot2Publisher:
    """Serves ``tree`` to Groot2-protocol monitors (Groot2, ``btview``) until :meth:`close`.

    Raises OSError with a one-line message when a port cannot be bound."""

    def __init__(self, tree: "Tree", port: int = 1667, host: str = "127.0.0.1"):
        import zmq

        self.tree = tree
        self.host, self.port = host, int(port)
        self._xml = tree_to_xml(tree).encode("utf-8")
        self._uuid = uuid.uuid4().bytes
        self._order = [tree.uid(node) for instance in subtree_instances(tree) for node in instance.nodes]
        self._status = dict.fromkeys(self._order, 0)
        self._lock = threading.Lock()
        self._context = zmq.Context()
        self._reply = self._context.socket(zmq.REP)
        self._notices = self._context.socket(zmq.PUB)
        for sock in (self._reply, self._notices):
            sock.setsockopt(zmq.LINGER, 0)
        try:
            self._reply.bind(f"tcp://{host}:{self.port}")
            self._notices.bind(f"tcp://{host}:{self.port + 1}")
        except zmq.ZMQError as exc:
            self._context.destroy(linger=0)
            raise OSError(f"Groot2 publisher cannot bind {host}:{self.port} and {self.port + 1}: {exc}") from None
        self._stop = threading.Event()
        tree.add_logger(self._changed)
        self._thread = threading.Thread(target=self._serve, name="groot2-publisher", daemon=True)
        self._thread.start()

    # --- the tree side ---------------------------------------------------------------------------
    def _changed(self, change: StatusChange) -> None:
        code = STATUS_CODES[change.current]
        if code == 0:  # back to idle: Groot2 shows the status it had
            code = 10 + STATUS_CODES[change.previous]
        with self._lock:
            self._status[change.uid] = code

    def status_buffer(self) -> bytes:
        """What a ``S`` request is answered with now."""
        with self._lock:
            return b"".join(struct.pack("<HB", uid, self._status[uid]) for uid in self._order)

    # --- the socket side -------------------------------------------------------------------------
    def answer(self, frames: list[bytes]) -> list[bytes]:
        """The reply to one request (public for tests of the framing)."""
        if not frames or len(frames[0]) != _HEADER.size:
            return [b"error", b"bad request header (want 6 bytes: protocol, type, id)"]
        protocol, kind, _ = _HEADER.unpack(frames[0])
        if protocol != PROTOCOL_ID:
            return [b"error", f"protocol {protocol} is not supported (this publisher speaks {PROTOCOL_ID})".encode()]
        header = frames[0] + self._uuid
        if kind == ord("T"):
            return [header, self._xml]
        if kind == ord("S"):
            return [header, self.status_buffer()]
        if kind == ord("B") and (len(frames) < 2 or not frames[1]):
            return [header, b"\xc0"]  # msgpack nil: no blackboard asked for
        return [b"error", f"request '{chr(kind)}' is not supported by this publisher".encode()]

    def _serve(self) -> None:
        import zmq

        poller = zmq.Poller()
        poller.register(self._reply, zmq.POLLIN)
        while not self._stop.is_set():
            if not poller.poll(_POLL_MS):
                continue
            try:
                frames = self._reply.recv_multipart(zmq.NOBLOCK)
                self._reply.send_multipart(self.answer(frames))
            except zmq.ZMQError:  # a peer vanished mid-request; REP recovers on the next one
                continue

    def close(self) -> None:
        """Stop serving and release both ports (idempotent)."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join(timeout=2.0)
        try:
            self.tree.remove_logger(self._changed)
        except ValueError:
            pass
        self._context.destroy(linger=0)

    def __enter__(self) -> "Groot2Publisher":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
