"""The factored belief of paper IV-D.1: per-object presence and per-pair relation marginals.

Paper: the state factorises per object into presence ``s_i^g`` and the relations
``s_ij^r``; the belief is initialised from perception (detection scores for
presence, HSRN's 5-class pair probabilities for relations).

Ours:
- presence ``b_i^g`` is the detection score (taken as a calibrated probability that the
  detection is a real object); a certain scene (``pair_probs`` null) has presence 1;
- the pair marginals are symmetrised as HSRN does at test time:
  ``stable[a, b] = (P[a, b, np] + P[b, a, nc]) / 2`` is "a is b's natural parent",
  ``weak[a, b] = (P[a, b, op] + P[b, a, oc]) / 2`` is "a is b's ordinary parent";
- the probability that b lies (transitively) above a is a noisy-OR over support paths,
  which treats the pairs as independent, as the factored belief does;
- :class:`TaskBelief` is that belief seen from one call's targets: the paper's downgrade of
  stable support between a target and a non-target to weak, and the derived quantities the
  reward and the look-ahead read (only stable support, candidate carries), computed once.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from executive.messages import SceneGraph

__all__ = ["SceneBelief", "TaskBelief"]

_OP, _OC, _NP, _NC, _NONE = range(5)


@dataclass(frozen=True, eq=False)
class SceneBelief:
    ids: tuple[int, ...]
    categories: tuple[str, ...]
    presence: np.ndarray  # (n,) b_i^g
    stable: np.ndarray  # (n, n) P(a natural parent of b), zero diagonal
    weak: np.ndarray  # (n, n) P(a ordinary parent of b), zero diagonal
    certain: bool

    @property
    def n(self) -> int:
        return len(self.ids)

    @property
    def support(self) -> np.ndarray:
        """P(a supports b), stable or weak."""
        return self.stable + self.weak

    @classmethod
    def from_scene(cls, scene: SceneGraph) -> "SceneBelief":
        n = len(scene.objects)
        index = {o.id: k for k, o in enumerate(scene.objects)}
        if scene.pair_probs is None:
            stable = np.zeros((n, n))
            weak = np.zeros((n, n))
            for r in scene.relations:
                (stable if r.kind == "stable" else weak)[index[r.parent], index[r.child]] = 1.0
            presence = np.ones(n)
            certain = True
        else:
            p = np.asarray(scene.pair_probs.probs, dtype=np.float64)
            stable = 0.5 * (p[:, :, _NP] + p[:, :, _NC].T)
            weak = 0.5 * (p[:, :, _OP] + p[:, :, _OC].T)
            np.fill_diagonal(stable, 0.0)
            np.fill_diagonal(weak, 0.0)
            presence = np.array([o.score for o in scene.objects], dtype=np.float64)
            certain = False
        for a in (stable, weak, presence):
            a.setflags(write=False)
        return cls(
            ids=tuple(scene.ids),
            categories=tuple(o.category for o in scene.objects),
            presence=presence,
            stable=stable,
            weak=weak,
            certain=certain,
        )

    def above_matrix(self, max_iterations: int | None = None) -> np.ndarray:
        """``above[a, b]`` = P(b lies above a): b is a descendant of a through support edges.

        Noisy-OR over paths, iterated to a fixed point (exact reachability when the
        belief is certain).  Support from objects that may be absent is weighted by
        their presence.
        """
        sup = self.support * self.presence[None, :] * self.presence[:, None]
        n = self.n
        above = sup.copy()
        iterations = n if max_iterations is None else max_iterations
        for _ in range(max(iterations - 1, 0)):
            new = 1.0 - (1.0 - sup) * _no_path_through(above, sup)
            np.fill_diagonal(new, 0.0)
            if np.max(np.abs(new - above)) < 1e-9:
                above = new
                break
            above = new
        return above


@dataclass(frozen=True, eq=False)
class TaskBelief:
    """The belief of one planning call: a :class:`SceneBelief` and the call's targets.

    Indices are the scene's object order; every (n, n) array reads ``[a, b]`` as "a relative to
    b", like ``SceneBelief.stable``.  Stable support between a target and a non-target counts
    as weak (the paper's downgrade), so a carry keeps to one side of the target split.  All
    arrays are read-only.
    """

    scene: SceneBelief
    index: dict[int, int]  # object id -> index
    is_target: np.ndarray  # (n,) whether the object is one of the call's targets
    natural_parent: np.ndarray  # (n, n) P(a natural parent of b, b present); 0 across the target split
    ordinary_parent: np.ndarray  # (n, n) P(a ordinary parent of b, b present), downgraded stable included
    supports: np.ndarray  # (n, n) P(a is present and supports b), stable or weak
    above: np.ndarray  # (n, n) P(b lies above a), ``SceneBelief.above_matrix``
    above_any_target: np.ndarray  # (n,) P(the object lies above some target), noisy-OR over targets
    only_stable_support: np.ndarray  # (n, n) P(a present, b's only support, stably): b comes along with a
    carry_candidate: np.ndarray  # (n, n) only_stable_support within one side of the target split

    @property
    def n(self) -> int:
        return self.scene.n

    @property
    def ids(self) -> tuple[int, ...]:
        return self.scene.ids

    @property
    def categories(self) -> tuple[str, ...]:
        return self.scene.categories

    @property
    def presence(self) -> np.ndarray:
        return self.scene.presence

    @property
    def targets(self) -> list[int]:
        """Indices of the targets, ascending."""
        return [k for k in range(self.n) if self.is_target[k]]

    @classmethod
    def for_targets(cls, scene: SceneBelief, targets: Sequence[int]) -> "TaskBelief":
        """The belief of ``scene`` for the target ids ``targets`` (all in the scene)."""
        index = {obj: k for k, obj in enumerate(scene.ids)}
        n = scene.n
        is_target = np.zeros(n, dtype=bool)
        for t in targets:
            is_target[index[t]] = True
        g = scene.presence
        same = is_target[:, None] == is_target[None, :]
        natural_parent = np.where(same, scene.stable, 0.0) * g[None, :]
        ordinary_parent = (scene.weak + np.where(same, 0.0, scene.stable)) * g[None, :]
        supports = scene.support * g[:, None]
        above = scene.above_matrix()
        above_any_target = 1.0 - np.prod(1.0 - above[[k for k in range(n) if is_target[k]], :], axis=0)
        # b's other supports are all absent: prod over x != a of (1 - supports[x, b]), in logs
        log_free = np.log(np.clip(1.0 - supports, 1e-300, None))
        others_free = np.exp(log_free.sum(axis=0)[None, :] - log_free)
        only_stable_support = scene.stable * g[:, None] * others_free
        np.fill_diagonal(only_stable_support, 0.0)
        carry_candidate = np.where(same, only_stable_support, 0.0)
        arrays = (is_target, natural_parent, ordinary_parent, supports, above, above_any_target,
                  only_stable_support, carry_candidate)
        for a in arrays:
            a.setflags(write=False)
        return cls(scene, index, *arrays)


# rows of ``above`` per block in _no_path_through: at most this many float64 (a, k, b) products at
# once, so memory stays O(N^2) (8 MB for them) however many objects a request has
_BLOCK_ELEMENTS = 1 << 20


def _no_path_through(above: np.ndarray, sup: np.ndarray) -> np.ndarray:
    """``out[a, b] = prod_k (1 - P(k above a) * P(k supports b))``, a block of rows at a time."""
    n = above.shape[0]
    out = np.empty_like(above)
    block = max(1, _BLOCK_ELEMENTS // max(1, n * n))
    for start in range(0, n, block):
        rows = above[start:start + block]
        out[start:start + block] = np.prod(1.0 - rows[:, :, None] * sup[None, :, :], axis=1)
    return out
