"""Key expressions of the tabletop bus (docs/design.md 4.4).

Services:   ``<prefix>/<namespace>/<kind>/<plugin>/<verb>``, e.g. ``tabletop/default/perception/hsrn/perceive``
Liveliness: ``<prefix>/<namespace>/@alive/<kind>/<plugin>``

``@alive`` is a zenoh *verbatim* chunk: wildcards never match it, so a ``tabletop/default/**``
subscription or query can never be answered by a liveliness token, and the two key spaces stay apart.

Every part is validated here so that a bad plugin or namespace name fails when the key is built, with
a message that names the part, instead of silently matching the wrong nodes (``*``, ``$``) or
producing a key of the wrong depth (``/``).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..vocabulary import NODE_KINDS

DEFAULT_PREFIX = "tabletop"
DEFAULT_NAMESPACE = "default"
KINDS = NODE_KINDS
ALIVE_CHUNK = "@alive"

# Characters with a meaning in zenoh key expressions or selectors: '/' separates chunks, '*' and '$*'
# are wildcards, '?' starts selector parameters, '#' is reserved.
_FORBIDDEN = frozenset("/*$?#")


class InvalidKeyError(ValueError):
    """A key expression part is invalid."""


def validate_part(what: str, value: str) -> str:
    """Return ``value`` if it is usable as one chunk of a key expression, else raise InvalidKeyError."""
    if not isinstance(value, str):
        raise InvalidKeyError(f"{what} must be a string, got {type(value).__name__}")
    if not value:
        raise InvalidKeyError(f"{what} must not be empty")
    bad = sorted(set(value) & _FORBIDDEN)
    if bad:
        raise InvalidKeyError(f"{what} {value!r} contains forbidden character(s) {''.join(bad)!r}")
    if value.startswith("@"):
        raise InvalidKeyError(f"{what} {value!r} must not start with '@' (reserved for zenoh verbatim chunks)")
    if value != value.strip() or any(c.isspace() for c in value):
        raise InvalidKeyError(f"{what} {value!r} must not contain whitespace")
    return value


def validate_kind(kind: str) -> str:
    if kind not in KINDS:
        raise InvalidKeyError(f"kind {kind!r} is not one of {', '.join(KINDS)}")
    return kind


def service_key(
    kind: str, plugin: str, verb: str, namespace: str = DEFAULT_NAMESPACE, prefix: str = DEFAULT_PREFIX
) -> str:
    """Key of one service (request/reply) of a plugin node."""
    validate_part("prefix", prefix)
    validate_part("namespace", namespace)
    validate_kind(kind)
    validate_part("plugin", plugin)
    validate_part("verb", verb)
    return f"{prefix}/{namespace}/{kind}/{plugin}/{verb}"


def alive_key(kind: str, plugin: str, namespace: str = DEFAULT_NAMESPACE, prefix: str = DEFAULT_PREFIX) -> str:
    """Key of the liveliness token a plugin node declares while it runs."""
    validate_part("prefix", prefix)
    validate_part("namespace", namespace)
    validate_kind(kind)
    validate_part("plugin", plugin)
    return f"{prefix}/{namespace}/{ALIVE_CHUNK}/{kind}/{plugin}"


def alive_pattern(namespace: str = DEFAULT_NAMESPACE, prefix: str = DEFAULT_PREFIX, kind: str | None = None) -> str:
    """Key expression matching every liveliness token of a namespace (or of one kind in it)."""
    validate_part("prefix", prefix)
    validate_part("namespace", namespace)
    if kind is None:
        return f"{prefix}/{namespace}/{ALIVE_CHUNK}/**"
    validate_kind(kind)
    return f"{prefix}/{namespace}/{ALIVE_CHUNK}/{kind}/*"


@dataclass(frozen=True)
class ServiceAddress:
    """The parts of a service key."""

    prefix: str
    namespace: str
    kind: str
    plugin: str
    verb: str

    @property
    def key(self) -> str:
        return service_key(self.kind, self.plugin, self.verb, self.namespace, self.prefix)

    @property
    def alive_key(self) -> str:
        """Liveliness key of the node that serves this key."""
        return alive_key(self.kind, self.plugin, self.namespace, self.prefix)


def parse_service_key(key: str) -> ServiceAddress:
    """Split and validate ``<prefix>/<namespace>/<kind>/<plugin>/<verb>``."""
    parts = str(key).split("/")
    if len(parts) != 5:
        raise InvalidKeyError(f"service key {key!r} must have 5 parts <prefix>/<namespace>/<kind>/<plugin>/<verb>")
    address = ServiceAddress(*parts)
    address.key  # validates every part
    return address


def alive_key_for_service(key: str) -> str:
    """Liveliness key of the node that serves ``key`` (what a caller watches for node loss)."""
    return parse_service_key(key).alive_key
