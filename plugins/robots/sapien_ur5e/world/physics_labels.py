"""Support and stability labels from physics, as REGRAD defines them.

For an ordered pair (i, j) of settled objects:

* **support** (the removal test): freeze every other object where it rests,
  take i out of the scene and let j move for a moment.  If j falls, slides
  or tips, i supports j.
* **stable** (the lift test), for supporting pairs only: keep i and the other
  supporters of j (frozen) and nothing else, then lift i by a few centimetres
  without rotating it.  If j comes along without sliding or tipping relative
  to i, the support is stable (natural parent/child), else weak (ordinary).

Only pairs whose bounding boxes come within a few millimetres are tested:
objects that do not touch cannot support each other.  All tests run in the
env's one physics scene from one snapshot of the settled state, which is
restored afterwards, so labelling leaves the scene as it found it.

:class:`SupportLabels` turns the result into the 5-class pair matrix
(``PAIR_CLASSES``: i is op/oc/np/nc/none of j) and the SRT of SceneGraph v1.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import sapien

from executive.messages import PAIR_CLASSES, Relation, SceneGraph, SceneObject

__all__ = ["LabelConfig", "SupportLabels", "label_scene", "retest_stable", "lift_test", "removal_test"]

_OP, _OC, _NP, _NC, _NONE = (PAIR_CLASSES.index(c) for c in ("op", "oc", "np", "nc", "none"))


@dataclass(frozen=True)
class LabelConfig:
    lift_height: float = 0.03  # metres the parent is raised in the lift test (default of lift_test)
    stable_heights: tuple[float, ...] = (0.03, 0.06)  # a stable label must pass the lift test from each
    removal_time: float = 0.25  # simulated seconds j may move once i is gone
    lift_time: float = 0.35
    hold_time: float = 0.15
    # j "fell" in the removal test when its centre of mass dropped this much
    # more than with i in place; a plate's floor is 6 mm thick, so what falls
    # off it drops only that
    move_drop: float = 0.002
    move_translation: float = 0.02  # or when it moved this far in any direction
    carry_translation: float = 0.008  # j "came along" in the lift test within this
    carry_rotation: float = 0.1
    contact_margin: float = 0.006  # AABB gap below which a pair is a candidate


@dataclass
class SupportLabels:
    """Relations among ``indices`` (env object indices); matrices are indexed in that order."""

    indices: list[int]
    support: np.ndarray  # bool (n, n): [a, b] -> a supports b
    stable: np.ndarray  # bool (n, n): [a, b] -> the support a -> b is stable
    motion: np.ndarray  # float (n, n): how far b moved when a was removed (m + rad)
    tested_pairs: int = 0
    timings: dict = field(default_factory=dict)

    def pair_matrix(self, subset: list[int] | None = None) -> np.ndarray:
        """``M[a, b]`` = index into PAIR_CLASSES of "a is ... of b", over ``subset`` (env indices)."""
        rows = list(range(len(self.indices))) if subset is None else [self.indices.index(k) for k in subset]
        n = len(rows)
        out = np.full((n, n), _NONE, dtype=np.int64)
        for a, ra in enumerate(rows):
            for b, rb in enumerate(rows):
                if a == b:
                    continue
                if self.support[ra, rb]:
                    out[a, b] = _NP if self.stable[ra, rb] else _OP
                elif self.support[rb, ra]:
                    out[a, b] = _NC if self.stable[rb, ra] else _OC
        return out

    def relations(self, subset: list[int] | None = None) -> list[tuple[int, int, str]]:
        """(parent, child, kind) in env indices, restricted to ``subset``."""
        keep = set(self.indices if subset is None else subset)
        out = []
        for a, pa in enumerate(self.indices):
            for b, pb in enumerate(self.indices):
                if self.support[a, b] and pa in keep and pb in keep:
                    out.append((pa, pb, "stable" if self.stable[a, b] else "weak"))
        return out

    def scene_graph(self, categories: dict[int, str], boxes: dict[int, tuple] | None = None, subset: list[int] | None = None) -> SceneGraph:
        """SceneGraph v1 with object ids = env indices (``subset`` in order)."""
        ids = list(self.indices if subset is None else subset)
        objects = tuple(
            SceneObject(id=int(k), category=categories[k], score=1.0, bbox=None if boxes is None else tuple(float(v) for v in boxes[k]))
            for k in ids
        )
        relations = tuple(Relation(parent=int(p), child=int(c), kind=kind) for p, c, kind in self.relations(ids))
        return SceneGraph(objects=objects, relations=relations, pair_probs=None)

    def to_dict(self) -> dict:
        return {
            "indices": list(map(int, self.indices)),
            "relations": [[int(p), int(c), k] for p, c, k in self.relations()],
            "tested_pairs": int(self.tested_pairs),
        }

    @classmethod
    def from_relations(cls, indices: list[int], relations: list) -> "SupportLabels":
        n = len(indices)
        support = np.zeros((n, n), dtype=bool)
        stable = np.zeros((n, n), dtype=bool)
        for p, c, kind in relations:
            a, b = indices.index(p), indices.index(c)
            support[a, b] = True
            stable[a, b] = kind == "stable"
        return cls(list(indices), support, stable, np.zeros((n, n)))


# --------------------------------------------------------------------------- the probe


class _Probe:
    """Snapshot of the settled scene and the moves the tests make on it."""

    def __init__(self, env):
        self.env = env
        self.indices = list(env.present)
        self.components = {k: env.rigid_component(env.objects[k]) for k in self.indices}
        self.entities = {k: env.objects[k]._objs[0] for k in self.indices}
        self.snapshot = {k: self.entities[k].get_pose() for k in self.indices}
        self.symmetry = {k: env.plan.objects[k].model.symmetry for k in self.indices}
        self.dt = 1.0 / env.sim_freq

    def restore(self, dynamic: set[int] = frozenset(), frozen: set[int] | None = None) -> None:
        """Back to the snapshot; ``dynamic`` objects move freely, ``frozen`` ones (default: the rest) are
        kinematic where they rest, and all others are parked away."""
        frozen = set(self.indices) - set(dynamic) if frozen is None else set(frozen)
        for k in self.indices:
            c, e = self.components[k], self.entities[k]
            if k in dynamic:
                c.set_kinematic(False)
                e.set_pose(self.snapshot[k])
                c.set_linear_velocity(np.zeros(3))
                c.set_angular_velocity(np.zeros(3))
                c.wake_up()
            else:
                c.set_kinematic(True)
                e.set_pose(self.snapshot[k] if k in frozen else self._parking(k))

    def centre_of_mass(self, k: int) -> np.ndarray:
        pose = self.entities[k].get_pose() * self.components[k].get_cmass_local_pose()
        return np.asarray(pose.p, dtype=float)

    def _parking(self, k: int) -> sapien.Pose:
        return sapien.Pose(p=[60.0 + 2.0 * k, 10.0, -5.0])

    def release(self) -> None:
        """Everything back where it settled, free to move."""
        self.restore(dynamic=set(self.indices))

    def steps(self, seconds: float) -> int:
        return max(1, int(round(seconds / self.dt)))

    @staticmethod
    def motion(before: sapien.Pose, after: sapien.Pose) -> tuple[float, float]:
        translation = float(np.linalg.norm(np.asarray(after.p) - np.asarray(before.p)))
        rel = before.inv() * after
        w = float(np.clip(abs(rel.q[0]), 0.0, 1.0))
        return translation, 2.0 * float(np.arccos(w))


def _free_motion(probe: _Probe, child: int, frozen: set[int], config: LabelConfig) -> tuple[float, float]:
    """(drop of the centre of mass, translation) of ``child`` after ``removal_time`` with only it free."""
    probe.restore(dynamic={child}, frozen=frozen)
    before = probe.centre_of_mass(child)
    probe.env.step_physics(probe.steps(config.removal_time))
    after = probe.centre_of_mass(child)
    return float(before[2] - after[2]), float(np.linalg.norm(after - before))


def removal_test(probe: _Probe, parent: int, child: int, config: LabelConfig, baseline: tuple[float, float] = (0.0, 0.0)) -> tuple[bool, float]:
    """Does ``child`` fall, slide off or tip when ``parent`` is taken away and everything else is frozen?

    Support means gravity pulls the child down once the parent is gone, so
    the test is the drop of its centre of mass (tipping lowers it too); a
    neighbour that was only touching from the side lets it roll a little
    but not drop.  ``baseline`` is the child's motion with nothing removed.
    """
    drop, moved = _free_motion(probe, child, set(probe.indices) - {parent, child}, config)
    drop -= baseline[0]
    moved -= baseline[1]
    return (drop > config.move_drop or moved > config.move_translation), max(drop, 0.0) + max(moved, 0.0)


def lift_test(probe: _Probe, parent: int, child: int, other_supporters: set[int], config: LabelConfig, lift_height: float | None = None) -> bool:
    """Lift ``parent`` straight up: does ``child`` come along without sliding or tipping?"""
    height = config.lift_height if lift_height is None else lift_height
    probe.restore(dynamic={child}, frozen=set(other_supporters) | {parent})
    start = probe.snapshot[parent]
    rel0 = start.inv() * probe.snapshot[child]
    comp = probe.components[parent]
    n_lift = probe.steps(config.lift_time)
    for s in range(1, n_lift + 1):
        # a cosine ramp: no jerk at either end, so friction alone can carry j
        dz = height * 0.5 * (1.0 - np.cos(np.pi * s / n_lift))
        comp.set_kinematic_target(sapien.Pose(p=np.asarray(start.p) + [0.0, 0.0, dz], q=start.q))
        probe.env.step_physics(1)
    end = sapien.Pose(p=np.asarray(start.p) + [0.0, 0.0, height], q=start.q)
    for _ in range(probe.steps(config.hold_time)):
        comp.set_kinematic_target(end)
        probe.env.step_physics(1)
    rel1 = end.inv() * probe.entities[child].get_pose()
    t, r = probe.motion(rel0, rel1)
    # a bowl spinning about its axis or a lemon rolling in its bowl has
    # neither slid nor tipped: only rotations that change its look count
    symmetry = probe.symmetry[child]
    if symmetry == "sphere":
        r = 0.0
    elif symmetry in ("x", "z"):
        r = _axis_change(rel0, rel1, "xz".index(symmetry) * 2)
    return t < config.carry_translation and r < config.carry_rotation


def _axis_change(before: sapien.Pose, after: sapien.Pose, axis: int) -> float:
    """Angle between one of the object's axes (0 = x, 2 = z) before and after, in the parent's frame."""
    a = before.to_transformation_matrix()[:3, axis]
    b = after.to_transformation_matrix()[:3, axis]
    return float(np.arccos(np.clip(np.dot(a, b), -1.0, 1.0)))


def _candidates(probe: _Probe, margin: float) -> list[tuple[int, int]]:
    boxes = {}
    for k in probe.indices:
        lo, hi = probe.components[k].compute_global_aabb_tight()
        boxes[k] = (np.asarray(lo) - margin, np.asarray(hi) + margin)
    pairs = []
    for a in probe.indices:
        for b in probe.indices:
            if a < b and np.all(boxes[a][0] <= boxes[b][1]) and np.all(boxes[b][0] <= boxes[a][1]):
                pairs.append((a, b))
    return pairs


def _break_cycles(support: np.ndarray, motion: np.ndarray) -> None:
    """Drop the weakest edge of every cycle (A-frames, mutual leaning) until the graph is a DAG."""
    while True:
        cycle = _find_cycle(support)
        if not cycle:
            return
        edges = list(zip(cycle[:-1], cycle[1:]))
        a, b = min(edges, key=lambda e: motion[e])
        support[a, b] = False


def _find_cycle(adj: np.ndarray) -> list[int]:
    n = len(adj)
    state = [0] * n
    stack: list[int] = []

    def visit(u):
        state[u] = 1
        stack.append(u)
        for v in np.nonzero(adj[u])[0]:
            if state[v] == 1:
                return stack[stack.index(v):] + [int(v)]
            if state[v] == 0:
                found = visit(int(v))
                if found:
                    return found
        stack.pop()
        state[u] = 2
        return []

    for u in range(n):
        if state[u] == 0:
            found = visit(u)
            if found:
                return found
    return []


def label_scene(env, config: LabelConfig = LabelConfig()) -> SupportLabels:
    """Support and stability of every ordered pair of the env's present objects."""
    probe = _Probe(env)
    idx = probe.indices
    n = len(idx)
    pos = {k: a for a, k in enumerate(idx)}
    support = np.zeros((n, n), dtype=bool)
    stable = np.zeros((n, n), dtype=bool)
    motion = np.zeros((n, n))
    t0 = time.perf_counter()
    pairs = _candidates(probe, config.contact_margin)
    tested = 0
    baselines: dict[int, tuple[float, float]] = {}
    for a, b in pairs:
        for parent, child in ((a, b), (b, a)):
            if child not in baselines:
                baselines[child] = _free_motion(probe, child, set(idx) - {child}, config)
            moved, amount = removal_test(probe, parent, child, config, baselines[child])
            tested += 1
            if moved:
                support[pos[parent], pos[child]] = True
                motion[pos[parent], pos[child]] = amount
    _break_cycles(support, motion)
    t1 = time.perf_counter()
    for pa in range(n):
        for ch in range(n):
            if support[pa, ch]:
                others = {idx[k] for k in np.nonzero(support[:, ch])[0] if k != pa}
                # stable only if the child comes along from two lift heights:
                # one lucky solver run does not make a natural parent
                stable[pa, ch] = all(lift_test(probe, idx[pa], idx[ch], others, config, h) for h in config.stable_heights)
    probe.release()
    t2 = time.perf_counter()
    return SupportLabels(idx, support, stable, motion, tested, {"removal_s": t1 - t0, "lift_s": t2 - t1})


def retest_stable(env, labels: SupportLabels, lift_height: float, config: LabelConfig = LabelConfig()) -> list[tuple[int, int]]:
    """Stable relations that fail the lift test from ``lift_height``: should be none."""
    probe = _Probe(env)
    failures = []
    for a, pa in enumerate(labels.indices):
        for b, pb in enumerate(labels.indices):
            if labels.support[a, b] and labels.stable[a, b]:
                others = {labels.indices[k] for k in np.nonzero(labels.support[:, b])[0] if k != a}
                if not lift_test(probe, pa, pb, others, config, lift_height=lift_height):
                    failures.append((pa, pb))
    probe.release()
    return failures
