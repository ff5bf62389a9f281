"""A plugin node on the bus: its services plus its liveliness token, started and stopped together."""

from __future__ import annotations

from typing import Any

import zenoh

from .keys import DEFAULT_NAMESPACE, DEFAULT_PREFIX, alive_key, service_key
from .liveliness import declare_alive
from .service import Handler, Service

__all__ = ["NodeServer"]


class NodeServer:
    """Serves ``<prefix>/<namespace>/<kind>/<plugin>/<verb>`` services and announces the node.

    Usage::

        node = NodeServer(session, "perception", "hsrn")
        node.serve("perceive", perceive)
        node.announce()      # declare the liveliness token once every service is up
        ...
        node.close()         # token first, so callers stop sending before the services go

    The token is declared after the services because zenoh keeps declarations in order on a link:
    a caller that sees the token can reach every service.
    """

    def __init__(
        self,
        session: zenoh.Session,
        kind: str,
        plugin: str,
        namespace: str = DEFAULT_NAMESPACE,
        prefix: str = DEFAULT_PREFIX,
    ) -> None:
        self.session = session
        self.kind, self.plugin, self.namespace, self.prefix = kind, plugin, namespace, prefix
        self.alive_key = alive_key(kind, plugin, namespace, prefix)  # validates the parts early
        self.services: dict[str, Service] = {}
        self._token: Any = None

    def key(self, verb: str) -> str:
        return service_key(self.kind, self.plugin, verb, self.namespace, self.prefix)

    def serve(self, verb: str, handler: Handler, **options: Any) -> Service:
        """Serve ``verb``; ``options`` go to :class:`Service` (limits, workers, ``with_caller``)."""
        if verb in self.services:
            raise ValueError(f"{self.key(verb)} is already served")
        service = self.services[verb] = Service(self.session, self.key(verb), handler, **options)
        return service

    def announce(self) -> None:
        if self._token is None:
            self._token = declare_alive(self.session, self.kind, self.plugin, self.namespace, self.prefix)

    def close(self, timeout_s: float = 10.0) -> None:
        if self._token is not None:
            try:
                self._token.undeclare()
            except Exception:  # session already closed
                pass
            self._token = None
        for service in self.services.values():
            service.close(timeout_s)

    def __enter__(self) -> NodeServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
