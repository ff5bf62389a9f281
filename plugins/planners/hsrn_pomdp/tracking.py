"""Belief tracking across looks: paper eq. 5 for the relation part of the factored belief.

Paper IV-D.6: "The planner starts with an initial belief b_0, applies Bayes' rule to track the
belief at each step": ``b'(s') = lambda O(s', a, z) sum_s T(s, a, s') b(s)``, each object's
(and pair's) belief updated on its own.

Ours (the paper does not give T or O for the relations):
- State of a pair: its 5-class relation.  Transition: a grasp removes the grasped object and
  what came along (their pairs leave the belief); a remaining pair keeps its relation with
  probability ``persistence`` and is otherwise redrawn from the uniform distribution (a
  grasp can disturb what it did not take: a fruit rolls off a plate).  An object whose box
  centre moved by more than ``moved_fraction`` of its box size since the last look was
  disturbed: its pairs start afresh.
- Observation: the relation network's 5-class posterior for the pair, read as a likelihood
  under a uniform class prior (the network's training prior is not part of the SceneGraph);
  ``evidence_weight`` (0-1] tempers each look (1: looks independent given the state, as the
  paper's Bayes update assumes; below 1 counts a look as less than one independent
  observation, for a camera that re-images an unchanged pair from the same pose).
- Identity: an object is the same across looks when it keeps its id and category and its box
  stays put (the oracle and the ground-truth channel keep ids; with a detector that renumbers
  objects per frame, an id now on another object of the same category in about the same place
  would be taken for the same object).  Presence is not tracked: each look's
  detection score stands, because the closed loop already looks again for what it missed.
- A task boundary (``reset``) forgets everything; the task trees call it through the planner's
  ``begin_task`` verb.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from executive.messages import PAIR_CLASSES, PairProbs, SceneGraph

__all__ = ["RelationTracker"]

_FLOOR = 1e-12


@dataclass
class _Seen:
    category: str
    centre: tuple[float, float] | None
    size: float | None


def _box_centre_size(bbox) -> tuple[tuple[float, float] | None, float | None]:
    if bbox is None:
        return None, None
    x1, y1, x2, y2 = bbox
    return ((x1 + x2) / 2.0, (y1 + y2) / 2.0), max(x2 - x1, y2 - y1, 1.0)


@dataclass
class RelationTracker:
    """Fuses each pair's relation evidence over the looks of one task (paper eq. 5)."""

    persistence: float = 0.95
    evidence_weight: float = 1.0
    moved_fraction: float = 0.25
    _objects: dict[int, _Seen] = field(default_factory=dict)
    _pairs: dict[tuple[int, int], np.ndarray] = field(default_factory=dict)  # (lo id, hi id) -> belief
    looks: int = 0

    def __post_init__(self):
        if not 0.0 <= self.persistence <= 1.0:
            raise ValueError(f"persistence must lie in [0, 1], got {self.persistence}")
        if not 0.0 < self.evidence_weight <= 1.0:
            raise ValueError(f"evidence_weight must lie in (0, 1], got {self.evidence_weight}")

    def reset(self) -> None:
        self._objects.clear()
        self._pairs.clear()
        self.looks = 0

    def _continuing(self, scene: SceneGraph) -> set[int]:
        """Ids of this look's objects that are the same, undisturbed objects as last look's."""
        same = set()
        for o in scene.objects:
            before = self._objects.get(o.id)
            if before is None or before.category != o.category:
                continue
            centre, size = _box_centre_size(o.bbox)
            if centre is not None and before.centre is not None:
                shift = float(np.hypot(centre[0] - before.centre[0], centre[1] - before.centre[1]))
                if shift > self.moved_fraction * before.size:
                    continue
            same.add(o.id)
        return same

    def update(self, scene: SceneGraph) -> SceneGraph:
        """The scene with ``pair_probs`` replaced by the tracked belief after this look.

        A certain scene (no ``pair_probs``) is returned as it is and leaves the tracker alone.
        """
        if scene.pair_probs is None:
            return scene
        ids = scene.ids
        same = self._continuing(scene)
        observed = np.asarray(scene.pair_probs.probs, dtype=np.float64)
        n = len(ids)
        fused = observed.copy()
        pairs: dict[tuple[int, int], np.ndarray] = {}
        uniform = np.full(observed.shape[-1], 1.0 / observed.shape[-1])
        for a in range(n):
            for b in range(a + 1, n):
                key = (ids[a], ids[b]) if ids[a] < ids[b] else (ids[b], ids[a])
                # the belief is kept in the orientation (lower id relative to higher id)
                forward = ids[a] < ids[b]
                likelihood = observed[a, b] if forward else observed[b, a]
                likelihood = np.clip(likelihood, _FLOOR, None) ** self.evidence_weight
                prior = self._pairs.get(key) if ids[a] in same and ids[b] in same else None
                if prior is None:
                    post = likelihood / likelihood.sum()
                else:
                    predicted = self.persistence * prior + (1.0 - self.persistence) * uniform
                    post = likelihood * predicted
                    post = post / post.sum()
                pairs[key] = post
                row = post if forward else post[_SWAP]
                fused[a, b] = row
                fused[b, a] = row[_SWAP]
        self._pairs = pairs
        self._objects = {}
        for o in scene.objects:
            centre, size = _box_centre_size(o.bbox)
            self._objects[o.id] = _Seen(o.category, centre, size)
        self.looks += 1
        fused.setflags(write=False)
        return replace(scene, pair_probs=PairProbs(probs=fused, classes=scene.pair_probs.classes))


_MIRROR = {"op": "oc", "oc": "op", "np": "nc", "nc": "np", "none": "none"}
# class index of (j relative to i) for each class of (i relative to j)
_SWAP = [PAIR_CLASSES.index(_MIRROR[c]) for c in PAIR_CLASSES]
