"""The POMDP model of paper IV-D: eq. 4's reward, and the transition and observation of a grasp.

Paper:
- reward (eq. 4): -10 per grasp, +5 tanh(N_nc), else -10 tanh(N_oc), else -2 if the object has a
  natural parent; discount 0.8 (eq. 6);
- transition: a grasp removes the object and what it carries with the category's success rate
  (``grasp_success_rates.json``); a failed grasp leaves the state unchanged;
- observation: the product of the recalls of the removed set (``category_recall.json``; each
  with the shares the detector gives the category's objects under names the tracking follows).

Ours (the paper leaves these open):
- eq. 4 is taken in expectation over the factored belief: the counts of natural and ordinary
  children are Poisson-binomial, the natural parent a noisy-OR;
- an attempt succeeds with ``grasp * prod(recall)`` over the removed set: an outcome the
  detector does not confirm is replanned as if nothing had moved, so an action is retried until
  it succeeds (:meth:`TaskModel.retry`);
- children the robot cannot take alone: a non-target grasped off the target it likely rests on
  has the capability file's ``child_alone`` rate for that pair, mixed with its own rate by the
  belief, and may *drag* its supporter along (``child_alone`` drag);
- grasps the task already tried (``outcomes.py``) temper the success of that very action;
- penalties for what the paper's reward does not see: a carried object that falls
  (``accident_penalty``), a non-target carried into the target area (``misplaced_penalty``), a
  target dragged into the non-target area (``lost_target_penalty``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..capabilities import Capabilities
from .belief import TaskBelief
from .outcomes import GraspOutcomes

__all__ = ["NEGLIGIBLE", "RewardModel", "TaskModel", "poisson_binomial"]

NEGLIGIBLE = 1e-6  # probabilities below this are treated as zero


@dataclass(frozen=True)
class RewardModel:
    grasp_cost: float = -10.0  # paper eq. 4
    natural_child_bonus: float = 5.0  # paper eq. 4, times tanh(N_nc)
    ordinary_child_penalty: float = -10.0  # paper eq. 4, times tanh(N_oc)
    natural_parent_penalty: float = -2.0  # paper eq. 4
    discount: float = 0.8  # paper eq. 6
    accident_penalty: float = -20.0  # ours: a carried object that falls costs two grasps' worth
    # ours: a non-target carried into the target area on purpose, because grasping it off the
    # target seldom holds or takes the target along
    misplaced_penalty: float = -20.0
    # ours: a target taken along into the non-target area is lost and the task fails: priced
    # worse than ten more grasps, so that no saving of grasps is worth risking it
    lost_target_penalty: float = -100.0


def poisson_binomial(probs: Sequence[float]) -> np.ndarray:
    """Distribution of the number of successes of independent Bernoulli trials ``probs``."""
    dist = np.zeros(len(probs) + 1)
    dist[0] = 1.0
    for k, p in enumerate(probs):
        dist[1 : k + 2] = dist[1 : k + 2] * (1.0 - p) + dist[0 : k + 1] * p
        dist[0] *= 1.0 - p
    return dist


class TaskModel:
    """The model of one planning call: reward, transition and observation of each object's grasp.

    Arrays are indexed like the belief's objects and read-only; ``[p, x]`` is "p relative to x".
    """

    def __init__(self, belief: TaskBelief, caps: Capabilities, reward: RewardModel,
                 outcomes: GraspOutcomes | None = None):
        self.belief = belief
        self.reward = reward
        cats = belief.categories
        # (n,) P(a grasp of the object holds): the category's rate, for an isolated object
        self.own_grasp_rate = np.array([caps.grasp(c) for c in cats])
        # (n,) P(a grasp of the object holds) where it lies: the per-object success of a grasp
        self.grasp_rate = self._child_alone_rates(caps, self.own_grasp_rate)
        # (n, n) P(x stays on carrier p while p is carried), by both categories
        self.carry_rate = np.array([[caps.carry(c, d) for d in cats] for c in cats])
        # (n, n) P(a grasp of x alone, where it rests on p, lifts p too); 0 where never measured
        self.drag = np.array([[caps.drag(c, d) for d in cats] for c in cats])
        # (n,) the recall of the category: P(the detector confirms a grasp that removed it)
        self.recall = np.array([caps.recall(c) for c in cats])
        for a in (self.own_grasp_rate, self.grasp_rate, self.carry_rate, self.drag, self.recall):
            a.setflags(write=False)
        # (root, removed set) -> factor on that action's success, for the task's failed steps
        self.tried = self._tried_factors(outcomes)

    def _child_alone_rates(self, caps: Capabilities, own: np.ndarray) -> np.ndarray:
        """Grasp rates with the child-alone rate mixed in where a non-target likely rests on a target.

        Mixed by P(only, stable support on that target), and only there: it decides what the
        principle leaves to the robot (take the child off, or bring it along).  Elsewhere the
        carry rates already weigh the same stack, and mixing in both would count a supporter's
        weakness twice, into near-ties that flip from one look to the next.
        """
        b = self.belief
        rate = own.copy()
        if b.n:
            rest = b.only_stable_support.argmax(axis=0)
            for u in range(b.n):
                w = float(b.only_stable_support[rest[u], u])
                if w > NEGLIGIBLE and not b.is_target[u] and b.is_target[rest[u]]:
                    alone = caps.grasp_alone(b.categories[rest[u]], b.categories[u])
                    rate[u] = w * alone + (1.0 - w) * rate[u]
        return rate

    def _tried_factors(self, outcomes: GraspOutcomes | None) -> dict[tuple[int, frozenset], float]:
        index = self.belief.index
        tried: dict[tuple[int, frozenset], float] = {}
        for obj, carries in (outcomes.failures if outcomes is not None else ()):
            if obj in index and all(c in index for c in carries):
                k = index[obj]
                tried[(k, frozenset({k, *(index[c] for c in carries)}))] = outcomes.factor(obj, carries)
        return tried

    # ------------------------------------------------------------------ transition
    def attempt_success(self, root: int, removed: list[int]) -> float:
        """P(one attempt at grasping ``root`` with ``removed`` (root included) succeeds and is seen)."""
        success = self.grasp_rate[root] * float(np.prod(self.recall[removed]))
        success *= self.tried.get((root, frozenset(removed)), 1.0)
        return success

    def lifts(self, p: int, q: int) -> float:
        """P(grasping q alone lifts p too): q rests on p alone and the grasp drags it."""
        return self.belief.only_stable_support[p, q] * self.drag[p, q]

    # ------------------------------------------------------------------ value
    def retry(self, reward: float, success: float) -> tuple[float, float]:
        """Value of repeating an action until it succeeds, and the discount left after it."""
        gamma = self.reward.discount
        denom = 1.0 - gamma * (1.0 - success)
        return reward / denom, gamma * success / denom

    def separate_value(self, k: int, own_rate: bool = False) -> float:
        """Value of grasping k on its own until it holds (at its isolated rate with ``own_rate``)."""
        rate = self.own_grasp_rate if own_rate else self.grasp_rate
        value, _ = self.retry(self.reward.grasp_cost, rate[k] * self.recall[k])
        return value

    def expected_reward(self, k: int, present: frozenset) -> float:
        """E[eq. 4] for grasping object k while ``present`` objects are on the table."""
        m = self.reward
        natural, ordinary = self.belief.natural_parent, self.belief.ordinary_parent
        nat, ordn = [], []
        no_natural_parent = 1.0
        for x in present:
            if x == k:
                continue
            s, w = natural[k, x], ordinary[k, x]
            if s > NEGLIGIBLE or w > NEGLIGIBLE:
                nat.append(s)
                ordn.append(w / (1.0 - s) if s < 1.0 else 0.0)  # ordinary child given not natural
            no_natural_parent *= 1.0 - natural[x, k]
        n_nc = poisson_binomial(nat)
        counts = np.arange(len(n_nc))
        bonus = float(np.dot(n_nc[1:], m.natural_child_bonus * np.tanh(counts[1:])))
        n_oc = poisson_binomial(ordn)  # given no natural child
        penalty = n_nc[0] * float(np.dot(n_oc[1:], m.ordinary_child_penalty * np.tanh(counts[1:])))
        leaf = n_nc[0] * n_oc[0] * (1.0 - no_natural_parent) * m.natural_parent_penalty
        return m.grasp_cost + bonus + penalty + leaf
