"""The sockets a process owns, read from /proc: its fds name socket inodes, and the kernel's
tables (of the process's own network namespace) give each inode's protocol, address and state."""

from __future__ import annotations

import ipaddress
import os
from dataclasses import dataclass

_STATES = {"0A": "LISTEN", "01": "ESTABLISHED", "07": "CLOSE"}


@dataclass(frozen=True)
class Socket:
    proto: str  # tcp, tcp6, udp, udp6, unix
    local: str  # host:port (a path or "" for unix sockets)
    remote: str
    state: str

    @property
    def port(self) -> int:
        return int(self.local.rsplit(":", 1)[1])


def _inodes(pid: int) -> set[str]:
    found = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            link = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:  # closed meanwhile
            continue
        if link.startswith("socket:["):
            found.add(link[len("socket:["):-1])
    return found


def _address(text: str) -> str:
    host, port = text.split(":")
    raw = bytes.fromhex(host)
    if len(raw) == 4:
        ip = str(ipaddress.IPv4Address(raw[::-1]))
    else:  # four little-endian 32-bit words
        ip = "[" + str(ipaddress.IPv6Address(b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4)))) + "]"
    return f"{ip}:{int(port, 16)}"


def process_sockets(pid: int) -> list[Socket]:
    """Every inet and unix socket ``pid`` holds right now."""
    mine = _inodes(pid)
    found: list[Socket] = []
    for proto in ("tcp", "tcp6", "udp", "udp6"):
        with open(f"/proc/{pid}/net/{proto}") as table:
            next(table)
            for line in table:
                fields = line.split()
                if fields[9] in mine:
                    found.append(Socket(proto, _address(fields[1]), _address(fields[2]),
                                        _STATES.get(fields[3], fields[3])))
    with open(f"/proc/{pid}/net/unix") as table:
        next(table)
        for line in table:
            fields = line.split()
            if fields[6] in mine:
                found.append(Socket("unix", fields[7] if len(fields) > 7 else "", "", "flags " + fields[3]))
    return found


def listeners(pid: int) -> list[Socket]:
    """What can be reached from outside ``pid``: listening TCP sockets, bound UDP sockets and unix
    sockets (zenoh's unixsock-stream listener)."""
    return [s for s in process_sockets(pid) if s.proto.startswith("udp") or s.proto == "unix"
            or s.state == "LISTEN"]
