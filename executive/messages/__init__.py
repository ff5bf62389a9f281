"""The typed messages that cross plugin boundaries (docs/design.md, "Messages").

One place for every message: perception, planners, robots and the executive
import these classes, the bus carries their ``to_dict()`` form, and files on
disk (SceneGraph JSON v1, Plan JSON v1) are the same dictionaries.

Every ``from_dict`` validates its input and raises :class:`MessageError`
naming the offending field (``relations[2].child: unknown object id 7``), so a
bad file or a bad reply is rejected where it enters, never deep inside a
planner.  Numpy arrays stay numpy arrays in ``to_dict()``; the bus codec sends
them as dtype + shape + bytes, JSON files never contain them.

One module per message family: :mod:`.scene` (SceneGraph v1), :mod:`.plan` (Plan v1),
:mod:`.robot` (observation, scene spec, grasp action and result), :mod:`.validation` (the
field checks and :class:`MessageError`); this package re-exports them and holds the wire form.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any, Mapping

from .plan import GraspStep, Plan
from .robot import GraspAction, GraspResult, Observation, SceneSpec
from .scene import PairProbs, Relation, SceneGraph, SceneObject
from .validation import DESTINATIONS, PAIR_CLASSES, RELATION_KINDS, MessageError, _require_mapping

__all__ = [
    "MessageError",
    "SceneObject",
    "Relation",
    "PairProbs",
    "SceneGraph",
    "GraspStep",
    "Plan",
    "Observation",
    "SceneSpec",
    "GraspAction",
    "GraspResult",
    "RELATION_KINDS",
    "PAIR_CLASSES",
    "DESTINATIONS",
    "MESSAGE_TYPES",
    "message_to_wire",
    "message_from_wire",
]

MESSAGE_TYPES: Mapping[str, type] = MappingProxyType(
    {cls.TYPE: cls for cls in (SceneGraph, Plan, Observation, SceneSpec, GraspAction, GraspResult)}
)


def message_to_wire(message: Any) -> dict:
    """The tagged dictionary the bus codec sends: ``{"type": ..., "body": ...}``."""
    kind = getattr(type(message), "TYPE", None)
    if kind not in MESSAGE_TYPES:
        raise MessageError("type", f"{type(message).__name__} is not a bus message")
    return {"type": kind, "body": message.to_dict()}


def message_from_wire(data: Any, expected: type | None = None) -> Any:
    """Inverse of :func:`message_to_wire`; validates the body."""
    data = _require_mapping(data, "")
    kind = data.get("type")
    if kind not in MESSAGE_TYPES:
        raise MessageError("type", f"unknown message type {kind!r}")
    cls = MESSAGE_TYPES[kind]
    if expected is not None and cls is not expected:
        raise MessageError("type", f"expected a {expected.TYPE} message, got {kind}")
    return cls.from_dict(data.get("body"))
