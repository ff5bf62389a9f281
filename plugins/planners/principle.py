"""The reference principle of docs/design.md section 5.2 (the "annotated chain" of paper V-B).

Everything here works on a :class:`StackingRelationTree` (an SRT: objects and
parent -> child support edges, ``stable`` or ``weak``) and a set of targets D:

- :func:`relevant_set` U: D plus everything above a target (descendants through child edges);
- :func:`carrier`: u in U is *carried* by p when p is u's only parent, the edge is stable, p is in
  U and p and u are both targets or both non-targets;
- :func:`action_object_set` (AOS): every u in U that is not carried, with its destination;
- :func:`reference_chain`: the AOS as a chain in a valid order (leaf to root);
- :func:`check_chain`: whether a chain is physically executable on this SRT (each grasp happens
  only when everything above the grasped object that it does not carry is gone);
- :func:`first_action_rational` / :func:`whole_chain_rational`: the per-task tests behind AR_f and
  AR_w; :func:`rationality` averages them over tasks.

The SRT may come from a noisy most-likely reading and then contain cycles; every function here
terminates on such graphs (orders break cycles deterministically), but the principle is only
*defined* on acyclic, certain SRTs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable, Mapping, Sequence

from executive.messages import GraspStep, MessageError, SceneGraph

__all__ = [
    "StackingRelationTree",
    "normalize_targets",
    "relevant_set",
    "carrier",
    "carried_relation",
    "carried_closure",
    "acyclic_carries",
    "action_object_set",
    "reference_chain",
    "order_leaf_to_root",
    "chain_aos",
    "physical_carry",
    "ChainReport",
    "check_chain",
    "graspable_now",
    "first_action_rational",
    "whole_chain_rational",
    "Rationality",
    "rationality",
]


class StackingRelationTree:
    """Objects and support edges ``parent -> child`` with kind ``stable`` or ``weak``.

    Immutable after construction; ids keep the scene's order so that every
    iteration (and hence every plan) is deterministic.
    """

    def __init__(self, ids: Sequence[int], edges: Mapping[tuple[int, int], str], categories: Mapping[int, str] | None = None):
        self.ids: tuple[int, ...] = tuple(ids)
        known = set(self.ids)
        self.categories: dict[int, str] = dict(categories or {})
        self._parents: dict[int, dict[int, str]] = {i: {} for i in self.ids}
        self._children: dict[int, dict[int, str]] = {i: {} for i in self.ids}
        for (parent, child), kind in edges.items():
            if parent not in known or child not in known:
                raise ValueError(f"edge {parent} -> {child} names an object that is not in the tree")
            if kind not in ("stable", "weak"):
                raise ValueError(f"edge {parent} -> {child}: kind must be stable or weak, got {kind!r}")
            self._parents[child][parent] = kind
            self._children[parent][child] = kind

    @classmethod
    def from_scene(cls, scene: SceneGraph) -> "StackingRelationTree":
        """The SRT of ``scene.relations`` (its most likely SRT when ``pair_probs`` is set)."""
        edges = {(r.parent, r.child): r.kind for r in scene.relations}
        return cls(scene.ids, edges, {o.id: o.category for o in scene.objects})

    @property
    def edges(self) -> dict[tuple[int, int], str]:
        return {(p, c): k for p, cs in self._children.items() for c, k in cs.items()}

    def parents(self, obj: int) -> dict[int, str]:
        return dict(self._parents[obj])

    def children(self, obj: int) -> dict[int, str]:
        return dict(self._children[obj])

    def kind(self, parent: int, child: int) -> str | None:
        return self._children[parent].get(child)

    def descendants(self, obj: int) -> set[int]:
        """Everything above ``obj`` (reachable through child edges), ``obj`` excluded."""
        seen: set[int] = set()
        stack = list(self._children[obj])
        while stack:
            node = stack.pop()
            if node in seen or node == obj:
                continue
            seen.add(node)
            stack.extend(self._children[node])
        return seen

    def without(self, removed: Iterable[int]) -> "StackingRelationTree":
        """The SRT once ``removed`` objects have left the table."""
        gone = set(removed)
        ids = [i for i in self.ids if i not in gone]
        edges = {(p, c): k for (p, c), k in self.edges.items() if p not in gone and c not in gone}
        return StackingRelationTree(ids, edges, {i: self.categories[i] for i in ids if i in self.categories})


def normalize_targets(scene: SceneGraph, targets: Iterable[int]) -> tuple[int, ...]:
    """Targets as a tuple of scene ids, duplicates dropped; a clear error for bad input."""
    try:
        raw = list(targets)
    except TypeError:
        raise MessageError("targets", f"expected a list of object ids, got {targets!r}") from None
    if not raw:
        raise MessageError("targets", "no targets given; name at least one object id")
    known = scene.ids
    out: list[int] = []
    for t in raw:
        if isinstance(t, bool) or not isinstance(t, int):
            try:
                t = int(t)
            except (TypeError, ValueError):
                raise MessageError("targets", f"target {t!r} is not an object id") from None
        if t not in known:
            listing = ", ".join(map(str, known)) or "none"
            raise MessageError("targets", f"unknown target id {t} (scene object ids: {listing})")
        if t not in out:
            out.append(t)
    return tuple(out)


def relevant_set(srt: StackingRelationTree, targets: Iterable[int]) -> frozenset[int]:
    """U: the targets and every object above some target."""
    targets = set(targets)
    out = set(targets)
    for t in targets:
        out |= srt.descendants(t)
    return frozenset(out)


def carrier(srt: StackingRelationTree, obj: int, targets: Iterable[int], relevant: frozenset[int] | None = None) -> int | None:
    """The object that carries ``obj`` under the principle, or None when ``obj`` needs its own grasp."""
    targets = set(targets)
    relevant = relevant_set(srt, targets) if relevant is None else relevant
    if obj not in relevant:
        return None
    parents = srt.parents(obj)
    if len(parents) != 1:
        return None
    (parent, kind), = parents.items()
    if kind != "stable" or parent not in relevant:
        return None
    # Stable support between a target and a non-target counts as weak: targets and
    # non-targets never travel together (paper IV-D, target grouping).
    if (parent in targets) != (obj in targets):
        return None
    return parent


def carried_relation(srt: StackingRelationTree, targets: Iterable[int]) -> dict[int, int]:
    """``{carried object: its carrier}`` over U."""
    targets = set(targets)
    relevant = relevant_set(srt, targets)
    out = {}
    for u in srt.ids:
        p = carrier(srt, u, targets, relevant)
        if p is not None:
            out[u] = p
    return acyclic_carries(out, srt.ids)


def acyclic_carries(carried: Mapping[int, int], order: Sequence[int]) -> dict[int, int]:
    """Drop carry edges that close a loop (a noisy SRT can say a carries b and b carries a).

    Without this, every member of such a loop would be carried and none grasped.  The
    loop is cut at its member that comes first in ``order``, which then gets its own grasp.
    """
    out = dict(carried)
    for start in order:
        seen = []
        node = start
        while node in out and node not in seen:
            seen.append(node)
            node = out[node]
        if node in seen:  # a loop through node
            loop = seen[seen.index(node):]
            first = min(loop, key=list(order).index)
            del out[first]
    return out


def carried_closure(obj: int, carried: Mapping[int, int]) -> set[int]:
    """Everything that comes along, directly or through other carried objects, when ``obj`` is grasped."""
    children: dict[int, list[int]] = {}
    for c, p in carried.items():
        children.setdefault(p, []).append(c)
    out: set[int] = set()
    stack = list(children.get(obj, ()))
    while stack:
        node = stack.pop()
        if node in out or node == obj:
            continue
        out.add(node)
        stack.extend(children.get(node, ()))
    return out


def action_object_set(srt: StackingRelationTree, targets: Iterable[int]) -> dict[int, str]:
    """The reference AOS: ``{object: "target" | "non_target"}``."""
    targets = set(targets)
    relevant = relevant_set(srt, targets)
    carried = carried_relation(srt, targets)
    return {u: ("target" if u in targets else "non_target") for u in srt.ids if u in relevant and u not in carried}


def order_leaf_to_root(srt: StackingRelationTree, steps: Sequence[GraspStep]) -> tuple[GraspStep, ...]:
    """Steps in an order where each grasp comes after the grasps of everything above it.

    Kahn's algorithm over "step a's objects lie above step b's object"; ties and
    cycles (possible only in a noisy most-likely SRT) are broken by the scene
    order of the grasped object, so the result is deterministic.
    """
    position = {obj: k for k, obj in enumerate(srt.ids)}
    owner: dict[int, int] = {}
    for k, s in enumerate(steps):
        owner[s.object] = k
        for c in s.carries:
            owner.setdefault(c, k)
    must_precede: list[set[int]] = [set() for _ in steps]  # must_precede[b] = steps that go before b
    for b, s in enumerate(steps):
        for above in srt.descendants(s.object):
            a = owner.get(above)
            if a is not None and a != b:
                must_precede[b].add(a)
    remaining = set(range(len(steps)))
    out: list[GraspStep] = []
    while remaining:
        ready = [k for k in remaining if not (must_precede[k] & remaining)]
        if not ready:  # a cycle: take the step with the fewest unmet predecessors
            ready = [min(remaining, key=lambda k: (len(must_precede[k] & remaining), position.get(steps[k].object, 0)))]
        k = min(ready, key=lambda k: position.get(steps[k].object, 0))
        out.append(steps[k])
        remaining.discard(k)
    return tuple(out)


def reference_chain(srt: StackingRelationTree, targets: Iterable[int]) -> tuple[GraspStep, ...]:
    """The AOS as a valid chain: each member with what it carries, leaf to root."""
    targets = set(targets)
    carried = carried_relation(srt, targets)
    steps = [
        GraspStep(object=u, destination=dest, carries=tuple(sorted(carried_closure(u, carried))))
        for u, dest in action_object_set(srt, targets).items()
    ]
    return order_leaf_to_root(srt, steps)


def chain_aos(chain: Iterable[GraspStep]) -> dict[int, str]:
    """The AOS a chain implies; an object grasped twice keeps its last destination."""
    return {s.object: s.destination for s in chain}


def physical_carry(srt: StackingRelationTree, obj: int, present: set[int]) -> set[int]:
    """What truly comes along when ``obj`` is lifted: objects whose only present support is a
    stable edge from ``obj`` or from something that itself comes along (target-ness plays no role
    in physics)."""
    out: set[int] = set()
    frontier = [obj]
    while frontier:
        node = frontier.pop()
        for child, kind in srt.children(node).items():
            if child in out or child == obj or child not in present or kind != "stable":
                continue
            supports = [p for p in srt.parents(child) if p in present]
            if supports == [node]:
                out.add(child)
                frontier.append(child)
    return out


@dataclass
class ChainReport:
    """What :func:`check_chain` found.

    ``valid``: every grasp was executable (object on the table, nothing it does
    not carry above it) and no object was grasped twice.  ``carries_match``: each
    step's declared ``carries`` equals what physically came along.  ``complete``:
    every target ended in the target area.  ``misplaced``: objects delivered to
    the wrong area (a non-target in the target area or the reverse).
    """

    valid: bool
    carries_match: bool
    complete: bool
    problems: list[str] = field(default_factory=list)
    delivered: dict[int, str] = field(default_factory=dict)
    misplaced: list[int] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.valid and self.carries_match and self.complete and not self.misplaced


def check_chain(srt: StackingRelationTree, chain: Sequence[GraspStep], targets: Iterable[int] = ()) -> ChainReport:
    """Execute ``chain`` on ``srt`` (the true scene) and say whether it is valid."""
    targets = set(targets)
    present = set(srt.ids)
    delivered: dict[int, str] = {}
    problems: list[str] = []
    valid = True
    carries_match = True
    for k, step in enumerate(chain):
        if step.object not in srt.ids:
            problems.append(f"chain[{k}]: object {step.object} is not in the scene")
            valid = False
            continue
        if step.object not in present:
            problems.append(f"chain[{k}]: object {step.object} was already removed")
            valid = False
            continue
        comes_along = physical_carry(srt, step.object, present)
        blocking = sorted((srt.descendants(step.object) & present) - comes_along)
        if blocking:
            problems.append(f"chain[{k}]: grasping {step.object} while {', '.join(map(str, blocking))} still above it")
            valid = False
        if set(step.carries) != comes_along:
            carries_match = False
            problems.append(
                f"chain[{k}]: declares carries {sorted(step.carries)} but {sorted(comes_along)} come along with {step.object}"
            )
        for obj in {step.object} | comes_along:
            delivered[obj] = step.destination
        present -= {step.object} | comes_along
    complete = all(delivered.get(t) == "target" for t in targets)
    misplaced = sorted(o for o, d in delivered.items() if (d == "target") != (o in targets))
    if targets and not complete:
        problems.append("targets not delivered: " + ", ".join(str(t) for t in sorted(targets) if delivered.get(t) != "target"))
    return ChainReport(valid, carries_match, complete, problems, delivered, misplaced)


def graspable_now(srt: StackingRelationTree, obj: int, targets: Iterable[int]) -> bool:
    """True when everything above ``obj`` is carried by it under the principle (so it can go first)."""
    carried = carried_relation(srt, targets)
    return srt.descendants(obj) <= carried_closure(obj, carried)


def first_action_rational(srt: StackingRelationTree, targets: Iterable[int], first: GraspStep | None) -> bool:
    """AR_f for one task: the first action is a reference-AOS member (object and destination)
    that is graspable now."""
    if first is None:
        return False
    reference = action_object_set(srt, targets)
    return reference.get(first.object) == first.destination and graspable_now(srt, first.object, targets)


def whole_chain_rational(srt: StackingRelationTree, targets: Iterable[int], chain: Sequence[GraspStep]) -> bool:
    """AR_w for one task: the planned AOS equals the reference AOS (objects and destinations)."""
    return chain_aos(chain) == action_object_set(srt, targets)


@dataclass(frozen=True)
class Rationality:
    tasks: int
    ar_f: float  # percent
    ar_w: float  # percent


def rationality(results: Iterable[tuple[bool, bool]]) -> Rationality:
    """AR_f and AR_w in percent over ``(first_ok, whole_ok)`` per task."""
    results = list(results)
    if not results:
        return Rationality(0, float("nan"), float("nan"))
    n = len(results)
    return Rationality(n, 100.0 * sum(f for f, _ in results) / n, 100.0 * sum(w for _, w in results) / n)
