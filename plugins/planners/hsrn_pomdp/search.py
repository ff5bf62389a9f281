"""The look-ahead of paper IV-D: which objects to grasp, which to carry, in which order.

Paper:
- the action space is 2N + 1 (grasp an object to the target or the non-target area, or
  report); a grasp removes the object and what it carries; the report is the empty chain;
- targets are grouped by stable support, groups are handled leaf to root, each group's action
  space is its descendant hash table (DHT: what lies above it), a look-ahead picks the actions,
  and they form the predicted decision chain.

Ours (the paper leaves these open):
- the look-ahead is exact expectimax over the open-loop alternatives that matter: for each carry
  tree of an action space (a root and what it may carry), every way of cutting its carry edges
  (a cut child is grasped on its own first) is valued with the belief, retries and discounting;
  trees with more than ``max_exact`` edges are cut greedily, deepest edge first;
- an accident term: a child planned to be carried that is not on its carrier alone and stably,
  or slides off it, costs ``accident_penalty``, charged only where the child lies on the carrier
  at all (one that is not is left undisturbed), and a target so left needs a grasp of its own;
- the objects that must go (U): the targets and every object whose probability of lying above a
  target makes removing it worth a grasp (on a certain scene: exactly what lies above a target);
- the candidate carrier of an object is the one most likely its only, stable support;
- a non-target whose likely only stable support is a target is a candidate carry edge across the
  split (:meth:`Search._add_cross_edges`), kept only where taking it off costs more.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from itertools import product

from executive.messages import GraspStep

from .belief import TaskBelief
from .model import NEGLIGIBLE, TaskModel

__all__ = ["PomdpDecision", "Search", "closes_loop"]

_TANH1 = math.tanh(1.0)
_CANDIDATE_MIN = 0.05  # carry edges less likely than this are not worth valuing


@dataclass
class PomdpDecision:
    """The chain plus why: which carries were chosen and which cut, and the values compared."""

    chain: tuple[GraspStep, ...]
    relevant: tuple[int, ...]
    carried: dict[int, int] = field(default_factory=dict)  # child -> carrier, as executed
    cut: dict[int, int] = field(default_factory=dict)  # child -> candidate carrier, grasped apart
    groups: list[tuple[int, ...]] = field(default_factory=list)  # target groups, leaf to root
    value: float = 0.0  # expected discounted reward of the chosen chain (sum over trees)
    # sampled-SRT choice: estimated P(AOS = principle's) of the marginal and the sampled structure,
    # and which one was taken ("marginal", "sampled"; None when not run: certain scene or samples=0)
    match_marginal: float | None = None
    match_sampled: float | None = None
    structure: str | None = None


def closes_loop(parent_of: dict[int, int], child: int, parent: int) -> bool:
    """Whether the edge ``parent -> child`` would close a loop in ``parent_of`` (child -> parent)."""
    y = parent
    while y in parent_of and y != child:
        y = parent_of[y]
    return y == child


def _root_in(x: int, parent_of: dict[int, int]) -> int:
    while x in parent_of:
        x = parent_of[x]
    return x


def _depth(x: int, parent_of: dict[int, int]) -> int:
    d = 0
    while x in parent_of:
        x = parent_of[x]
        d += 1
    return d


class Search:
    """One look-ahead over a belief and a model; holds its reward cache (never shared).

    ``known_structure``: the carry edges handed to :meth:`run` are taken as certain (the
    sampled-SRT choice), so only the robot's capability can make cutting them worth it.
    """

    def __init__(self, belief: TaskBelief, model: TaskModel, max_exact: int, known_structure: bool = False):
        self.b = belief
        self.model = model
        self.max_exact = max_exact
        self.known_structure = known_structure
        self._reward_cache: dict[tuple[int, frozenset], float] = {}

    # ------------------------------------------------------------------ value pieces
    def _expected_reward(self, k: int, present: frozenset) -> float:
        key = (k, present)
        cached = self._reward_cache.get(key)
        if cached is None:
            cached = self._reward_cache[key] = self.model.expected_reward(k, present)
        return cached

    def _carry_belief(self, p: int, x: int) -> tuple[float, float]:
        """P(x rests on p alone and stably) and P(p supports x at all), for a carry edge p -> x."""
        if self.known_structure:
            return 1.0, 1.0
        return self.b.only_stable_support[p, x], float(self.b.supports[p, x])

    def _tree_value(self, nodes: list[int], parent_of: dict[int, int], cut: frozenset, present: frozenset) -> float:
        """Expected discounted reward of grasping a carry tree with ``cut`` edges (children) cut."""
        root_of: dict[int, int] = {}

        def comp_root(x: int) -> int:
            while x in parent_of and x not in cut:
                x = parent_of[x]
            return x

        depth: dict[int, int] = {}
        for x in nodes:
            depth[x] = _depth(x, parent_of)
            root_of[x] = comp_root(x)
        members: dict[int, list[int]] = {}
        for x in nodes:
            members.setdefault(root_of[x], []).append(x)
        # Leaf to root: a cut child's component lies above its carrier's.
        order = sorted(members, key=lambda r: (-depth[r], r))
        total, weight = 0.0, 1.0
        gone: set[int] = set()
        m, b, r_model = self.model, self.b, self.model.reward
        for r in order:
            here = present - gone
            reward = self._expected_reward(r, frozenset(here))
            removed = members[r]
            value, after = m.retry(reward, m.attempt_success(r, removed))
            risk = 0.0
            for x in removed:
                if x == r:
                    continue
                p = parent_of[x]
                carried, supported = self._carry_belief(p, x)
                stays = carried * m.carry_rate[p, x]
                regrasp = m.separate_value(x) if b.is_target[x] else 0.0
                # An accident needs x to lie on p: if p does not support x at all, lifting p
                # disturbs nothing and x (a target) just needs its own grasp later.
                on_p = max(supported, stays)
                risk += (on_p - stays) * r_model.accident_penalty + (1.0 - stays) * r_model.discount * regrasp
                if b.is_target[r] and not b.is_target[x]:
                    risk += stays * r_model.misplaced_penalty  # a cross edge carried: x goes with the target
            if r in parent_of and r in cut and not b.is_target[r]:
                # grasped apart from what it rests on, a non-target may lift that too, and what
                # is lifted so may lift what it rests on in turn (the top bowl of a three-bowl
                # nest takes all three): a target so taken along is lost
                q, dragged = r, 1.0
                while q in parent_of and dragged > NEGLIGIBLE:
                    p = parent_of[q]
                    dragged *= m.lifts(p, q)
                    if b.is_target[p]:
                        risk += dragged * r_model.lost_target_penalty
                        break
                    q = p
            total += weight * (value + after * risk)
            weight *= after
            gone.update(removed)
        return total

    def _best_cuts(self, nodes: list[int], parent_of: dict[int, int], present: frozenset) -> tuple[frozenset, float]:
        edges = sorted((x for x in nodes if x in parent_of), key=lambda x: (self.b.ids[x]))
        if not edges:
            return frozenset(), self._tree_value(nodes, parent_of, frozenset(), present)
        if len(edges) <= self.max_exact:
            best, best_value = None, -math.inf
            for bits in product((False, True), repeat=len(edges)):
                cut = frozenset(e for e, c in zip(edges, bits) if c)
                value = self._tree_value(nodes, parent_of, cut, present)
                if value > best_value + 1e-12:
                    best, best_value = cut, value
            return best, best_value
        # Large trees: start from carrying everything, cut deepest edges first while it helps.
        cut: frozenset = frozenset()
        value = self._tree_value(nodes, parent_of, cut, present)
        for e in sorted(edges, key=lambda x: (-_depth(x, parent_of), x)):
            trial = cut | {e}
            trial_value = self._tree_value(nodes, parent_of, trial, present)
            if trial_value > value + 1e-12:
                cut, value = trial, trial_value
        return cut, value

    # ------------------------------------------------------------------ the procedure
    def _order(self, blocks: list[list[int]]) -> list[int]:
        """Indices of ``blocks`` (each a root first, then what it carries) leaf to root."""
        above = self.b.above

        def over(a: list[int], b: list[int]) -> float:
            # probability that something of block a lies above the root of block b
            return max(above[b[0], x] for x in a)

        count = len(blocks)
        before = [set() for _ in range(count)]
        for i in range(count):
            for j in range(count):
                if i != j:
                    p_ij, p_ji = over(blocks[i], blocks[j]), over(blocks[j], blocks[i])
                    if p_ij > p_ji and p_ij >= 0.2:
                        before[j].add(i)
        remaining = set(range(count))
        out = []
        while remaining:
            ready = [k for k in remaining if not (before[k] & remaining)]
            if not ready:  # a cycle in a noisy belief
                ready = [min(remaining, key=lambda k: (len(before[k] & remaining), blocks[k][0]))]
            k = min(ready, key=lambda k: blocks[k][0])
            out.append(k)
            remaining.discard(k)
        return out

    def run(self, structure: tuple[set[int], dict[int, int]] | None = None) -> PomdpDecision:
        """The decision; ``structure`` = (U, carrier of each carried object) replaces the
        belief-marginal choice of U and of the candidate carriers (the sampled-SRT choice, with
        ``known_structure``)."""
        b, m = self.b, self.model
        targets = b.targets
        if structure is not None:
            return self._finish(targets, set(structure[0]) | set(targets), dict(structure[1]))
        # -- U: targets and what is worth removing from above them
        relevant = set(targets)
        leave_cost = -m.reward.accident_penalty - m.reward.ordinary_child_penalty * _TANH1
        for j in range(b.n):
            if b.is_target[j]:
                continue
            p = b.above_any_target[j] * b.presence[j]
            # Worth removing by the category's own rate: a child that is hard to take alone
            # where it lies is then carried along or cut by the look-ahead, never left unplanned
            # because the belief that it lies there is not quite certain.
            if p >= 1.0 - 1e-9 or (p > NEGLIGIBLE and p * leave_cost >= -m.separate_value(j, own_rate=True)):
                relevant.add(j)
        # -- candidate carriers inside U (same group by construction of carry_candidate)
        candidate = b.carry_candidate
        candidates = []
        ordered = sorted(relevant)
        for u in ordered:
            best_p, best = None, _CANDIDATE_MIN
            for p in ordered:  # ascending, so ties go to the first object in scene order
                if p != u and candidate[p, u] > best + 1e-12 or (best_p is None and p != u and candidate[p, u] >= best):
                    best_p, best = p, candidate[p, u]
            if best_p is not None:
                candidates.append((best, u, best_p))
        parent_of: dict[int, int] = {}
        for _, u, p in sorted(candidates, key=lambda c: (-c[0], c[1])):
            if not closes_loop(parent_of, u, p):
                parent_of[u] = p
        self._add_cross_edges(relevant, parent_of)
        return self._finish(targets, relevant, parent_of)

    def _add_cross_edges(self, relevant: set[int], parent_of: dict[int, int]) -> None:
        """Let the look-ahead carry a non-target along with the target it rests on.

        The principle grasps a non-target on a target apart, to the non-target area; where that
        grasp seldom holds, or takes the target along, a person lifts the two together.  The edge
        is only a candidate: ``_best_cuts`` cuts it (the principle's chain) unless delivering the
        child into the target area (``misplaced_penalty``) is cheaper than taking it off.
        """
        b = self.b
        for u in sorted(relevant):
            if b.is_target[u] or u in parent_of:
                continue
            rests = [(b.only_stable_support[t, u], t) for t in sorted(relevant) if b.is_target[t]]
            q, t = max(rests, key=lambda item: (item[0], -item[1]), default=(0.0, None))
            if t is not None and q >= _CANDIDATE_MIN and not closes_loop(parent_of, u, t):
                parent_of[u] = t

    def _finish(self, targets: list[int], relevant: set[int], parent_of: dict[int, int]) -> PomdpDecision:
        b = self.b
        n = b.n
        # -- target groups (targets joined by candidate stable edges), leaf to root
        group_of: dict[int, int] = {}
        for t in targets:
            r = t
            while r in parent_of and b.is_target[parent_of[r]]:
                r = parent_of[r]
            group_of[t] = r
        groups: dict[int, list[int]] = {}
        for t in targets:
            groups.setdefault(group_of[t], []).append(t)
        group_list = [[r] + [t for t in ts if t != r] for r, ts in sorted(groups.items())]
        group_order = [group_list[k] for k in self._order(group_list)]
        # -- descendant hash table: assign each non-target of U to the first group it is above
        assigned: dict[int, int] = {}
        for j in sorted(relevant - set(targets)):
            scores = [max(b.above[t, j] for t in grp) for grp in group_order]
            top = max(scores) if scores else 0.0
            for gi, s in enumerate(scores):
                if s >= 0.5 * top:
                    assigned[j] = gi
                    break
        # -- each group's action space, leaf to root, valued by the look-ahead
        chain: list[GraspStep] = []
        carried_final: dict[int, int] = {}
        cut_final: dict[int, int] = {}
        handled: set[int] = set()
        total_value = 0.0
        for gi, grp in enumerate(group_order):
            space = set(grp) | {j for j, g in assigned.items() if g == gi}
            space -= handled
            local_parent = {x: p for x, p in parent_of.items() if x in space and p in space}
            roots = sorted(x for x in space if x not in local_parent)
            present = frozenset(range(n)) - frozenset(handled)
            blocks: list[list[int]] = []
            for r in roots:
                tree = sorted(x for x in space if _root_in(x, local_parent) == r)
                # What else of this action space lies above the tree's root is grasped before it.
                earlier = {x for x in space if x not in tree and b.above[r, x] > b.above[x, r]}
                cut, value = self._best_cuts(tree, local_parent, present - frozenset(earlier))
                total_value += value
                for x in tree:
                    if x in local_parent:
                        (cut_final if x in cut else carried_final)[x] = local_parent[x]
                comps: dict[int, list[int]] = {}
                for x in tree:
                    y = x
                    while y in local_parent and y not in cut:
                        y = local_parent[y]
                    comps.setdefault(y, []).append(x)
                for c_root, mem in comps.items():
                    blocks.append([c_root] + sorted(x for x in mem if x != c_root))
            for k in self._order(blocks):
                root, *rest = blocks[k]
                chain.append(
                    GraspStep(
                        object=b.ids[root],
                        destination="target" if b.is_target[root] else "non_target",
                        carries=tuple(sorted(b.ids[x] for x in rest)),
                    )
                )
            handled |= space
        ids = b.ids
        return PomdpDecision(
            chain=tuple(chain),
            relevant=tuple(ids[k] for k in sorted(relevant)),
            carried={ids[c]: ids[p] for c, p in carried_final.items()},
            cut={ids[c]: ids[p] for c, p in cut_final.items()},
            groups=[tuple(ids[k] for k in grp) for grp in group_order],
            value=total_value,
        )
