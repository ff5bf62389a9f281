"""The typed messages that cross plugin boundaries (docs/design.md section 4).

One place for every message: perception, planners, robots and the executive
import these classes, the bus carries their ``to_dict()`` form, and files on
disk (SceneGraph JSON v1, Plan JSON v1) are the same dictionaries.

Every ``from_dict`` validates its input and raises :class:`MessageError`
naming the offending field (``relations[2].child: unknown object id 7``), so a
bad file or a bad reply is rejected where it enters, never deep inside a
planner.  Numpy arrays stay numpy arrays in ``to_dict()``; the bus codec sends
them as dtype + shape + bytes, JSON files never contain them.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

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

RELATION_KINDS = ("stable", "weak")
# "object i is ordinary parent / ordinary child / natural parent / natural child / unrelated of j"
PAIR_CLASSES = ("op", "oc", "np", "nc", "none")
DESTINATIONS = ("target", "non_target")
PROB_TOLERANCE = 1e-3


class MessageError(ValueError):
    """A message or file failed validation; ``field`` names the bad entry."""

    def __init__(self, field_path: str, problem: str):
        self.field = field_path
        self.problem = problem
        super().__init__(f"{field_path}: {problem}" if field_path else problem)


# --------------------------------------------------------------------------- helpers


def _require_mapping(value: Any, where: str) -> Mapping:
    if not isinstance(value, Mapping):
        raise MessageError(where, f"expected an object, got {type(value).__name__}")
    return value


def _require_list(value: Any, where: str) -> list:
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
        raise MessageError(where, f"expected a list, got {type(value).__name__}")
    return list(value)


def _require_int(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise MessageError(where, f"expected an integer, got {value!r}")
    return int(value)


def _require_number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise MessageError(where, f"expected a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise MessageError(where, f"expected a finite number, got {value!r}")
    return number


def _require_bool(value: Any, where: str) -> bool:
    if not isinstance(value, bool):
        raise MessageError(where, f"expected true or false, got {value!r}")
    return value


def _require_str(value: Any, where: str) -> str:
    if not isinstance(value, str) or not value:
        raise MessageError(where, f"expected a non-empty string, got {value!r}")
    return value


def _require_choice(value: Any, choices: Sequence[str], where: str) -> str:
    if value not in choices:
        raise MessageError(where, f"expected one of {', '.join(choices)}, got {value!r}")
    return value


def _check_version(data: Mapping, expected: int, what: str) -> None:
    if "version" not in data:
        raise MessageError("version", f"missing; {what} needs version {expected}")
    if data["version"] != expected:
        raise MessageError("version", f"unknown {what} version {data['version']!r} (supported: {expected})")


def _check_keys(data: Mapping, allowed: Iterable[str], where: str) -> None:
    unknown = sorted(set(data) - set(allowed))
    if unknown:
        prefix = f"{where}." if where else ""
        raise MessageError(f"{prefix}{unknown[0]}", "unknown field")


def _require_array(value: Any, where: str, dtype=None, ndim: int | None = None, shape_tail=None) -> np.ndarray:
    if not isinstance(value, np.ndarray):
        raise MessageError(where, f"expected a numpy array, got {type(value).__name__}")
    if dtype is not None and value.dtype != np.dtype(dtype):
        raise MessageError(where, f"expected dtype {np.dtype(dtype)}, got {value.dtype}")
    if ndim is not None and value.ndim != ndim:
        raise MessageError(where, f"expected {ndim} dimensions, got shape {value.shape}")
    if shape_tail is not None and tuple(value.shape[-len(shape_tail):]) != tuple(shape_tail):
        raise MessageError(where, f"expected shape (..., {', '.join(map(str, shape_tail))}), got {value.shape}")
    return value


# --------------------------------------------------------------------------- SceneGraph v1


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


# --------------------------------------------------------------------------- Plan v1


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


# --------------------------------------------------------------------------- robot messages


@dataclass(frozen=True, eq=False)
class Observation:
    """One RGB-D frame from the robot's camera.

    ``depth`` is in millimetres (uint16, 0 = no reading), as a D435i delivers it.
    ``camera_pose`` is the world-from-camera transform, OpenCV axes (x right,
    y down, z forward).
    """

    VERSION = 1
    TYPE = "Observation"

    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) uint16, millimetres
    intrinsics: np.ndarray  # (3, 3) float64
    camera_pose: np.ndarray  # (4, 4) float64
    stamp: float = 0.0  # simulated seconds
    frame_id: str = "wrist_camera"

    def to_dict(self) -> dict:
        return {
            "version": self.VERSION,
            "rgb": self.rgb,
            "depth": self.depth,
            "intrinsics": self.intrinsics,
            "camera_pose": self.camera_pose,
            "stamp": self.stamp,
            "frame_id": self.frame_id,
        }

    @classmethod
    def from_dict(cls, data: Any) -> "Observation":
        data = _require_mapping(data, "")
        _check_version(data, cls.VERSION, "Observation")
        rgb = _require_array(data.get("rgb"), "rgb", dtype=np.uint8, ndim=3, shape_tail=(3,))
        depth = _require_array(data.get("depth"), "depth", dtype=np.uint16, ndim=2)
        if depth.shape != rgb.shape[:2]:
            raise MessageError("depth", f"shape {depth.shape} does not match rgb {rgb.shape[:2]}")
        intrinsics = _require_array(data.get("intrinsics"), "intrinsics", ndim=2)
        if intrinsics.shape != (3, 3):
            raise MessageError("intrinsics", f"expected shape (3, 3), got {intrinsics.shape}")
        pose = _require_array(data.get("camera_pose"), "camera_pose", ndim=2)
        if pose.shape != (4, 4):
            raise MessageError("camera_pose", f"expected shape (4, 4), got {pose.shape}")
        return cls(
            rgb=rgb,
            depth=depth,
            intrinsics=intrinsics.astype(np.float64, copy=False),
            camera_pose=pose.astype(np.float64, copy=False),
            stamp=_require_number(data.get("stamp", 0.0), "stamp"),
            frame_id=_require_str(data.get("frame_id", "wrist_camera"), "frame_id"),
        )


@dataclass(frozen=True)
class SceneSpec:
    """What the robot's ``reset`` builds: a scene from a seed plus world options."""

    VERSION = 1
    TYPE = "SceneSpec"

    seed: int
    options: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"version": self.VERSION, "seed": self.seed, "options": dict(self.options)}

    @classmethod
    def from_dict(cls, data: Any) -> "SceneSpec":
        data = _require_mapping(data, "")
        _check_version(data, cls.VERSION, "SceneSpec")
        _check_keys(data, ("version", "seed", "options"), "")
        return cls(
            seed=_require_int(data.get("seed"), "seed"),
            options=dict(_require_mapping(data.get("options", {}), "options")),
        )


@dataclass(frozen=True)
class GraspAction:
    """Grasp one perceived object and put it (with what it carries) in an area.

    The robot computes the grasp from ``bbox`` and its own depth image, not
    from ground truth; ``object`` is the id perception gave the object.
    """

    VERSION = 1
    TYPE = "GraspAction"

    object: int
    category: str
    bbox: tuple[float, float, float, float]
    destination: str
    carries: tuple[int, ...] = ()

    def to_dict(self) -> dict:
        return {
            "version": self.VERSION,
            "object": self.object,
            "category": self.category,
            "bbox": list(self.bbox),
            "destination": self.destination,
            "carries": list(self.carries),
        }

    @classmethod
    def from_dict(cls, data: Any) -> "GraspAction":
        data = _require_mapping(data, "")
        _check_version(data, cls.VERSION, "GraspAction")
        _check_keys(data, ("version", "object", "category", "bbox", "destination", "carries"), "")
        obj = SceneObject.from_dict(
            {"id": data.get("object"), "category": data.get("category"), "bbox": data.get("bbox")}, "action"
        )
        if obj.bbox is None:
            raise MessageError("bbox", "missing; the robot grasps from the detection box")
        return cls(
            object=obj.id,
            category=obj.category,
            bbox=obj.bbox,
            destination=_require_choice(data.get("destination"), DESTINATIONS, "destination"),
            carries=tuple(_require_int(c, f"carries[{k}]") for k, c in enumerate(_require_list(data.get("carries", []), "carries"))),
        )

    @classmethod
    def from_step(cls, step: GraspStep, scene: SceneGraph) -> "GraspAction":
        """The action for a plan step, with the category and box perception reported."""
        try:
            obj = scene.object(step.object)
        except KeyError:
            raise MessageError("object", f"plan step names object {step.object}, which the scene does not contain") from None
        if obj.bbox is None:
            raise MessageError("bbox", f"object {obj.id} has no detection box to grasp from")
        return cls(object=obj.id, category=obj.category, bbox=obj.bbox, destination=step.destination, carries=step.carries)


@dataclass(frozen=True)
class GraspResult:
    """What happened when the robot executed a GraspAction."""

    VERSION = 1
    TYPE = "GraspResult"

    success: bool
    duration_s: float = 0.0  # simulated execution time
    moved: tuple[str, ...] = ()  # names of the objects that left the table
    failure_reason: str | None = None
    gave_up: bool = False  # the robot will not try this object again (out of reach, too many failed tries)

    def to_dict(self) -> dict:
        return {
            "version": self.VERSION,
            "success": self.success,
            "duration_s": self.duration_s,
            "moved": list(self.moved),
            "failure_reason": self.failure_reason,
            "gave_up": self.gave_up,
        }

    @classmethod
    def from_dict(cls, data: Any) -> "GraspResult":
        data = _require_mapping(data, "")
        _check_version(data, cls.VERSION, "GraspResult")
        _check_keys(data, ("version", "success", "duration_s", "moved", "failure_reason", "gave_up"), "")
        success = data.get("success")
        if not isinstance(success, bool):
            raise MessageError("success", f"expected true or false, got {success!r}")
        reason = data.get("failure_reason")
        if reason is not None:
            reason = _require_str(reason, "failure_reason")
        return cls(
            success=success,
            duration_s=_require_number(data.get("duration_s", 0.0), "duration_s"),
            moved=tuple(_require_str(m, f"moved[{k}]") for k, m in enumerate(_require_list(data.get("moved", []), "moved"))),
            failure_reason=reason,
            gave_up=_require_bool(data.get("gave_up", False), "gave_up"),
        )


# --------------------------------------------------------------------------- wire form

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
