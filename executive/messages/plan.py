"""Plan v1: the decision chain a planner returns."""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

from .validation import (
    DESTINATIONS,
    MessageError,
    _check_keys,
    _check_version,
    _require_choice,
    _require_int,
    _require_list,
    _require_mapping,
    _require_str,
)


@dataclass(frozen=True)
class GraspStep:
    object: int
    destination: str  # "target" or "non_target"
    carries: tuple[int, ...] = ()

    def to_dict(self) -> dict:
        return {"object": self.object, "destination": self.destination, "carries": list(self.carries)}

    @classmethod
    def from_dict(cls, data: Any, where: str = "step") -> "GraspStep":
        data = _require_mapping(data, where)
        _check_keys(data, ("object", "destination", "carries"), where)
        for key in ("object", "destination"):
            if key not in data:
                raise MessageError(f"{where}.{key}", "missing")
        carries = tuple(
            _require_int(c, f"{where}.carries[{k}]")
            for k, c in enumerate(_require_list(data.get("carries", []), f"{where}.carries"))
        )
        obj = _require_int(data["object"], f"{where}.object")
        if obj in carries:
            raise MessageError(f"{where}.carries", f"object {obj} cannot carry itself")
        return cls(object=obj, destination=_require_choice(data["destination"], DESTINATIONS, f"{where}.destination"), carries=carries)


@dataclass(frozen=True)
class Plan:
    """Plan v1: the predicted decision chain; an empty chain is the report action."""

    VERSION = 1
    TYPE = "Plan"

    planner: str
    targets: tuple[int, ...]
    chain: tuple[GraspStep, ...] = ()

    @property
    def first(self) -> GraspStep | None:
        return self.chain[0] if self.chain else None

    @property
    def done(self) -> bool:
        return not self.chain

    def to_dict(self) -> dict:
        return {
            "version": self.VERSION,
            "planner": self.planner,
            "targets": list(self.targets),
            "chain": [s.to_dict() for s in self.chain],
            "first": None if self.first is None else self.first.to_dict(),
        }

    def to_json(self, indent: int | None = None) -> str:
        return json.dumps(self.to_dict(), indent=indent)

    @classmethod
    def from_dict(cls, data: Any) -> "Plan":
        data = _require_mapping(data, "")
        _check_version(data, cls.VERSION, "Plan")
        _check_keys(data, ("version", "planner", "targets", "chain", "first"), "")
        planner = _require_str(data.get("planner"), "planner")
        targets = tuple(_require_int(t, f"targets[{k}]") for k, t in enumerate(_require_list(data.get("targets"), "targets")))
        chain = tuple(GraspStep.from_dict(s, f"chain[{k}]") for k, s in enumerate(_require_list(data.get("chain", []), "chain")))
        plan = cls(planner=planner, targets=targets, chain=chain)
        if "first" in data:
            first = None if data["first"] is None else GraspStep.from_dict(data["first"], "first")
            if first != plan.first:
                raise MessageError("first", "must equal chain[0] (or null for an empty chain)")
        return plan
