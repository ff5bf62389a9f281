"""Two network namespaces joined by a veth pair, for tests of the bus across "hosts".

Both ends of the pair are created directly inside the namespaces and the addresses exist only
there; processes run inside with ``ip netns exec``. Nothing is ever sent to these addresses from
the namespace the tests run in.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import uuid


class NetnsUnavailable(RuntimeError):
    """Network namespaces cannot be created here (the message says why)."""


class NetnsPair:
    """Namespaces ``a`` and ``b``, addresses ``address_a`` / ``address_b`` on one /24."""

    def __init__(self, subnet: str = "10.77.0") -> None:
        tag = uuid.uuid4().hex[:6]
        self.a, self.b = f"ttex-{tag}-a", f"ttex-{tag}-b"
        self.address_a, self.address_b = f"{subnet}.1", f"{subnet}.2"
        self._veth = (f"tta{tag}", f"ttb{tag}")  # at most 15 characters
        self._created: list[str] = []

    def _ip(self, *args: str) -> None:
        result = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=20)
        if result.returncode != 0:
            raise NetnsUnavailable(f"`ip {' '.join(args)}` failed: {result.stderr.strip() or result.returncode}")

    def create(self) -> "NetnsPair":
        if shutil.which("ip") is None:
            raise NetnsUnavailable("the `ip` command (iproute2) is not installed")
        if os.geteuid() != 0:
            raise NetnsUnavailable("creating network namespaces needs root")
        try:
            for name in (self.a, self.b):
                self._ip("netns", "add", name)
                self._created.append(name)
            va, vb = self._veth
            self._ip("link", "add", va, "netns", self.a, "type", "veth", "peer", "name", vb, "netns", self.b)
            for ns, dev, address in ((self.a, va, self.address_a), (self.b, vb, self.address_b)):
                self._ip("-n", ns, "addr", "add", f"{address}/24", "dev", dev)
                self._ip("-n", ns, "link", "set", dev, "up")
                self._ip("-n", ns, "link", "set", "lo", "up")
        except BaseException:
            self.delete()
            raise
        return self

    def set_link(self, up: bool) -> None:
        """Cut (``up=False``) or restore the veth link between the two namespaces: namespace
        ``a``'s end goes down, so nothing passes either way and no TCP reset is sent."""
        self._ip("-n", self.a, "link", "set", self._veth[0], "up" if up else "down")

    def command(self, ns: str, argv: list[str]) -> list[str]:
        """``argv`` run inside namespace ``ns``."""
        return ["ip", "netns", "exec", ns, *argv]

    def delete(self) -> None:
        for name in reversed(self._created):
            subprocess.run(["ip", "netns", "del", name], capture_output=True, timeout=20)
        self._created.clear()
