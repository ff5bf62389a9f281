"""SceneGraph v1: what perception reports and planners read (objects, relations, pair probabilities)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .validation import (
    MessageError,
    PAIR_CLASSES,
    PROB_TOLERANCE,
    RELATION_KINDS,
    _check_keys,
    _check_version,
    _require_choice,
    _require_int,
    _require_list,
    _require_mapping,
    _require_number,
    _require_str,
)


@dataclass(frozen=True)
class SceneObject:
    id: int
    category: str
    score: float = 1.0
    bbox: tuple[float, float, float, float] | None = None  # pixels, x1 y1 x2 y2

    def to_dict(self) -> dict:
        out: dict = {"id": self.id, "category": self.category, "score": self.score}
        if self.bbox is not None:
            out["bbox"] = list(self.bbox)
        return out

    @classmethod
    def from_dict(cls, data: Any, where: str = "object") -> "SceneObject":
        data = _require_mapping(data, where)
        _check_keys(data, ("id", "category", "score", "bbox"), where)
        if "id" not in data:
            raise MessageError(f"{where}.id", "missing")
        if "category" not in data:
            raise MessageError(f"{where}.category", "missing")
        score = _require_number(data.get("score", 1.0), f"{where}.score")
        if not 0.0 <= score <= 1.0:
            raise MessageError(f"{where}.score", f"must lie in [0, 1], got {score}")
        bbox = data.get("bbox")
        if bbox is not None:
            bbox = _require_list(bbox, f"{where}.bbox")
            if len(bbox) != 4:
                raise MessageError(f"{where}.bbox", f"expected 4 numbers x1 y1 x2 y2, got {len(bbox)}")
            bbox = tuple(_require_number(v, f"{where}.bbox[{k}]") for k, v in enumerate(bbox))
            if bbox[2] < bbox[0] or bbox[3] < bbox[1]:
                raise MessageError(f"{where}.bbox", f"x2/y2 must not be smaller than x1/y1, got {list(bbox)}")
        return cls(
            id=_require_int(data["id"], f"{where}.id"),
            category=_require_str(data["category"], f"{where}.category"),
            score=score,
            bbox=bbox,
        )


@dataclass(frozen=True)
class Relation:
    """``parent`` supports ``child`` (the parent is underneath)."""

    parent: int
    child: int
    kind: str  # "stable" (natural parent/child) or "weak" (ordinary parent/child)

    def to_dict(self) -> dict:
        return {"parent": self.parent, "child": self.child, "kind": self.kind}

    @classmethod
    def from_dict(cls, data: Any, where: str = "relation") -> "Relation":
        data = _require_mapping(data, where)
        _check_keys(data, ("parent", "child", "kind"), where)
        for key in ("parent", "child", "kind"):
            if key not in data:
                raise MessageError(f"{where}.{key}", "missing")
        return cls(
            parent=_require_int(data["parent"], f"{where}.parent"),
            child=_require_int(data["child"], f"{where}.child"),
            kind=_require_choice(data["kind"], RELATION_KINDS, f"{where}.kind"),
        )


@dataclass(frozen=True, eq=False)
class PairProbs:
    """``probs[i, j]`` is the distribution over PAIR_CLASSES for object i relative to j.

    Indexed in the scene's ``objects`` order.  The diagonal is meaningless
    and ignored by consumers.
    """

    probs: np.ndarray  # float, shape (N, N, 5)
    classes: tuple[str, ...] = PAIR_CLASSES

    def to_dict(self) -> dict:
        return {"classes": list(self.classes), "probs": self.probs.tolist()}

    def class_index(self, name: str) -> int:
        return self.classes.index(name)

    @classmethod
    def from_dict(cls, data: Any, n_objects: int, where: str = "pair_probs") -> "PairProbs":
        data = _require_mapping(data, where)
        _check_keys(data, ("classes", "probs"), where)
        classes = tuple(_require_list(data.get("classes"), f"{where}.classes"))
        if classes != PAIR_CLASSES:
            raise MessageError(f"{where}.classes", f"expected {list(PAIR_CLASSES)}, got {list(classes)}")
        raw = data.get("probs")
        if raw is None:
            raise MessageError(f"{where}.probs", "missing")
        try:
            probs = np.asarray(raw, dtype=np.float64)
        except (TypeError, ValueError):
            raise MessageError(f"{where}.probs", "must be an N x N x 5 array of numbers") from None
        expected = (n_objects, n_objects, len(PAIR_CLASSES))
        if n_objects == 0 and probs.size == 0:
            probs = probs.reshape(expected)  # JSON cannot tell [] from an empty N x N x 5 array
        if probs.shape != expected:
            raise MessageError(f"{where}.probs", f"expected shape {list(expected)} for {n_objects} objects, got {list(probs.shape)}")
        if not np.all(np.isfinite(probs)):
            raise MessageError(f"{where}.probs", "contains a non-finite value")
        for i in range(n_objects):
            for j in range(n_objects):
                if i == j:
                    continue
                row = probs[i, j]
                if np.any(row < -PROB_TOLERANCE):
                    raise MessageError(f"{where}.probs[{i}][{j}]", f"negative probability in {row.tolist()}")
                total = float(row.sum())
                if abs(total - 1.0) > PROB_TOLERANCE:
                    raise MessageError(f"{where}.probs[{i}][{j}]", f"probabilities sum to {total:.6g}, not 1")
        probs.setflags(write=False)
        return cls(probs=probs, classes=classes)


@dataclass(frozen=True, eq=False)
class SceneGraph:
    """SceneGraph v1: detected objects, their stacking relation tree and its uncertainty."""

    VERSION = 1
    TYPE = "SceneGraph"

    objects: tuple[SceneObject, ...]
    relations: tuple[Relation, ...] = ()
    pair_probs: PairProbs | None = None

    # -- queries used by planners and nodes
    @property
    def ids(self) -> list[int]:
        return [o.id for o in self.objects]

    def object(self, object_id: int) -> SceneObject:
        for o in self.objects:
            if o.id == object_id:
                return o
        raise KeyError(f"no object with id {object_id}")

    def index_of(self, object_id: int) -> int:
        """Position of an object in ``objects`` (the index into ``pair_probs``)."""
        for k, o in enumerate(self.objects):
            if o.id == object_id:
                return k
        raise KeyError(f"no object with id {object_id}")

    def parents(self, object_id: int) -> list[Relation]:
        return [r for r in self.relations if r.child == object_id]

    def children(self, object_id: int) -> list[Relation]:
        return [r for r in self.relations if r.parent == object_id]

    def ids_of_category(self, category: str) -> list[int]:
        return [o.id for o in self.objects if o.category == category]

    def relation_probability(self, relation: Relation) -> float | None:
        """The pair probability of ``relation``'s class: P(parent is the natural parent of child)
        for a stable relation, P(ordinary parent) for a weak one; None without ``pair_probs``."""
        if self.pair_probs is None:
            return None
        k = self.pair_probs.class_index("np" if relation.kind == "stable" else "op")
        return float(self.pair_probs.probs[self.index_of(relation.parent), self.index_of(relation.child), k])

    # -- (de)serialisation
    def to_dict(self) -> dict:
        return {
            "version": self.VERSION,
            "objects": [o.to_dict() for o in self.objects],
            "relations": [r.to_dict() for r in self.relations],
            "pair_probs": None if self.pair_probs is None else self.pair_probs.to_dict(),
        }

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent)

    @classmethod
    def from_dict(cls, data: Any) -> "SceneGraph":
        data = _require_mapping(data, "")
        _check_version(data, cls.VERSION, "SceneGraph")
        _check_keys(data, ("version", "objects", "relations", "pair_probs"), "")
        objects = tuple(
            SceneObject.from_dict(o, f"objects[{k}]")
            for k, o in enumerate(_require_list(data.get("objects", []), "objects"))
        )
        seen: dict[int, int] = {}
        for k, o in enumerate(objects):
            if o.id in seen:
                raise MessageError(f"objects[{k}].id", f"duplicate id {o.id} (also objects[{seen[o.id]}])")
            seen[o.id] = k
        relations = tuple(
            Relation.from_dict(r, f"relations[{k}]")
            for k, r in enumerate(_require_list(data.get("relations", []), "relations"))
        )
        pairs: dict[tuple[int, int], int] = {}
        for k, r in enumerate(relations):
            for end in ("parent", "child"):
                if getattr(r, end) not in seen:
                    raise MessageError(f"relations[{k}].{end}", f"unknown object id {getattr(r, end)}")
            if r.parent == r.child:
                raise MessageError(f"relations[{k}]", f"self-loop on object {r.parent}")
            key = (min(r.parent, r.child), max(r.parent, r.child))
            if key in pairs:
                raise MessageError(f"relations[{k}]", f"objects {key[0]} and {key[1]} already related in relations[{pairs[key]}]")
            pairs[key] = k
        raw_probs = data.get("pair_probs")
        pair_probs = None if raw_probs is None else PairProbs.from_dict(raw_probs, len(objects))
        graph = cls(objects=objects, relations=relations, pair_probs=pair_probs)
        if pair_probs is None:
            # Certain relations must form a support DAG; with pair_probs the
            # relations are only the most likely SRT and the planner reasons
            # over the probabilities instead.
            cycle = graph._find_cycle()
            if cycle:
                raise MessageError("relations", "cycle in certain relations: " + " -> ".join(map(str, cycle)))
        return graph

    @classmethod
    def from_json(cls, text: str) -> "SceneGraph":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise MessageError("", f"not valid JSON: {exc}") from None
        return cls.from_dict(data)

    @classmethod
    def load(cls, path: str | Path) -> "SceneGraph":
        try:
            text = Path(path).read_text()
        except OSError as exc:
            raise MessageError("", f"cannot read {path}: {exc.strerror}") from None
        return cls.from_json(text)

    def _find_cycle(self) -> list[int]:
        children: dict[int, list[int]] = {o.id: [] for o in self.objects}
        for r in self.relations:
            children[r.parent].append(r.child)
        state: dict[int, int] = {}  # 1 = on stack, 2 = done
        stack: list[int] = []

        def visit(node: int) -> list[int]:
            state[node] = 1
            stack.append(node)
            for nxt in children[node]:
                if state.get(nxt) == 1:
                    return stack[stack.index(nxt):] + [nxt]
                if nxt not in state:
                    found = visit(nxt)
                    if found:
                        return found
            stack.pop()
            state[node] = 2
            return []

        for o in self.objects:
            if o.id not in state:
                found = visit(o.id)
                if found:
                    return found
        return []
