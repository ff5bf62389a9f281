"""hsrn_pomdp: the POMDP planner of paper IV-D (Table II row "HSRN-POMDP").

What is the paper's and what is ours
------------------------------------
Paper (IV-D):
- factored belief: presence per object, relation per pair, from detection and HSRN (belief.py);
- actions: grasp object i to the target area or the non-target area, or report (2N + 1);
  a grasp removes the object and what it carries; the report action is the empty chain;
- transition: per-category grasp success (``grasp_success_rates.json``), a failed grasp
  leaves the state unchanged;
- observation: product of the recalls of the removed set (``category_recall.json``);
- reward: eq. 4, -10 per grasp, +5 tanh(N_nc), else -10 tanh(N_oc), else -2 if the object has
  a natural parent; discount 0.8;
- targets grouped by stable support, stable support between targets and non-targets
  downgraded to weak, groups handled leaf to root, each group's action space its descendant
  hash table (DHT: what lies above it, leaf to root), a look-ahead picks the actions, and the
  actions form the predicted decision chain.

Ours (the paper leaves these open):
- The look-ahead is exact expectimax over the open-loop alternatives that matter: for each
  carry tree inside a group's action space (a root and the objects it may carry), every way of
  cutting its carry edges (each cut child grasped separately first) is valued with the
  belief, retries after failures (a failure leaves the state unchanged, so the replanned
  action is the same) and discounting; trees with more than ``max_exact_edges`` edges are cut
  greedily, deepest edge first.
- A grasp attempt succeeds with ``grasp(category) * prod(recall)`` over the removed set: an
  outcome the detector does not confirm is replanned as if nothing had moved.
- The relation uncertainty enters through the expected eq. 4 reward (counts of natural and
  ordinary children and of natural parents are Poisson-binomial under the factored belief) and
  through an *accident* term: an object planned to be carried that is not (its support was
  weak, or it has a second supporter) or that slides off (``carry`` rate of the carrier's
  category for the child's category) costs ``accident_penalty`` (-20: the price of two grasps) and, if it is a target,
  a later grasp of its own.  The fall is charged only on the probability that the child lies
  on its carrier at all (``P(carrier supports child) - P(stays)``); a child that is not on it
  is not disturbed and only needs its own grasp (fixed: it used to be charged on
  ``1 - P(stays)``, which counted "unrelated" mass as falls and made the planner grasp apart
  what most likely is not on the carrier).  Diagnostics: ``python -m experiments.planner_diagnostics``.  This is what makes the planner grasp separately what may not be
  stably supported, and a spoon off a plate that does not keep its load (the paper's plate
  case, V-B/V-C); with an ideal robot on a certain scene it reduces to the principle.
- Children the robot cannot take alone (ours).  The paper's grasp rates are per category, of an
  isolated object.  A child grasped where it rests is another grasp: a spoon leaning in a bowl
  held in 0 of 9 calibration setups against 17 of 20 on the table, and the inner bowl of a nest
  always takes the outer one with it (the rims stand level and the gap between them is
  narrower than a finger).  The capability file's ``child_alone`` (measured by ``executive
  calibrate grasps``) gives per supporter and child the grasp rate of the child alone and its
  *drag*, the share of those grasps that lift the supporter too.  A non-target whose likely
  supporter is a target takes that rate, mixed with its own by ``P(only, stable support)``
  (whether it is worth removing at all is still judged by its own rate).
  The principle grasps a non-target on a target apart, to the non-target area; where that
  grasp seldom holds, or takes the target along (the task is then lost), a person lifts the
  two together.  So a non-target u whose likely only stable support is a target t is a
  candidate carry edge t -> u, and the look-ahead values both ways: carried, u ends in the
  target area (eq. 4's ordinary-child penalty plus ``misplaced_penalty`` -20); grasped apart,
  it costs its retries at its grasp-alone rate and, with the drag probability, the target
  (``lost_target_penalty`` -100).  A drag goes on down a chain: the top bowl of a three-bowl nest
  lifts the middle one, which lifts the bottom one (the product of the drags on the way).  With
  the measured robot the nest and the cutlery in a bowl are carried whole, fruit in a bowl is
  not.  An ideal robot never drags and never misses, so
  the principle's chains are unchanged; Table II counts such tasks among the deviation tasks.
- Grasps already tried (ours, ``outcomes.py``): after ``begin_task`` a step whose object is
  still on the table at the next look failed, and the success of that action (the object
  and what it was to carry) is tempered by a Beta posterior (``outcome_prior`` 0.25: two
  failed steps leave a ninth of the rate).  A carry that keeps failing (a bowl with an orange
  in it whose pinch holds the orange) gives way to taking the load off first; a child that
  cannot be taken off its target is brought along.  It assumes what the task trees do, one
  grasp step between two plans; a caller that plans several looks of a scene without grasping
  in between sets ``learn_outcomes=false``.
- Which objects must go (U): an object whose probability of lying above a target makes
  removing it worth a grasp, i.e. ``P(above) * (accident + 10 tanh 1) >= value of grasping it``;
  on a certain scene that is exactly "above a target".
- Candidate carrier of u: the same-group object p maximising
  ``P(p natural parent of u) * prod_x (1 - P(x supports u))`` (u's only support is p).
- Sampled-SRT choice (``samples`` > 0; off by default): ``samples`` SRTs are drawn pair by pair
  from the pair probabilities (one generator seeded with ``seed`` per call: deterministic), the
  principle's AOS of each is computed (``sampling.py``, batched), and when the most frequent
  sampled AOS is more often the principle's than the marginal decision's AOS (deliberate cuts
  counted as carried), U and the carriers are taken from that sample and the look-ahead only
  values the capability trade-off on it.  Not the default because it did not help on the
  held-out seed: seed 1, 100 scenes, AR_w ST / MT / TC with 64 samples vs without: moderate
  89.0 / 77.5 / 45.0 vs 88.5 / 77.5 / 46.0, independent_moderate 91.5 / 72.5 / 38.0 vs
  91.0 / 71.5 / 39.0.  Under the calibrated noise the modal sampled AOS is itself the
  principle's in only 178 / 199 ST, 157 / 200 MT and 55 / 100 TC tasks: the errors are
  confident (hard images, mislocalised objects), so no choice from the belief recovers them.
- Belief tracking (paper eq. 5, ``tracking.py``): after ``begin_task`` the relation belief is
  tracked over the task's looks by Bayes' rule (transition: a pair keeps its relation with
  ``persistence`` 0.95; an object that moved, or an id that changed category, starts afresh;
  observation: each look's 5-class posterior as a likelihood under a uniform prior, tempered by
  ``evidence_weight``).  Without ``begin_task`` (or with ``track_belief=false``) each call's
  belief comes from that observation alone.  Why it matters: with the memoryless belief
  hsrn_pomdp trailed hsrn_greedy on table clearing at ``moderate``, seed 0 (AR_w excluding
  deviation tasks 93.00 vs 95.00).  In both lost tasks the last two objects of a stack with a
  true stable edge (cup -> spoon, plate -> bowl) were re-observed as ambiguous (P(np) 0.58 /
  0.67, the rest weak) after every earlier look said ~1.0; the -20 accident on the weak share
  puts the carry threshold near P(np) 0.65, so the planner grasped the child apart, while
  hsrn_greedy's argmax carried it.  Tracked, the earlier looks carry the decision: 98.00 on seed
  0 (``executive eval planners``, same capability file); the numbers do not move for persistence
  0.9-1.0 or an evidence weight of 0.5.  With the re-measured carry rates (more stacks are
  deviation tasks) it is 100.00 against hsrn_greedy's 98.31.  The looks of the noise model are
  independent given the scene; a real camera re-imaging an unchanged pair from the same pose is
  not, which is what ``evidence_weight`` < 1 is for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path
from typing import Sequence

import numpy as np

from executive.messages import GraspStep, Plan, SceneGraph

from ..base import SrtPlanner
from ..capabilities import Capabilities
from .belief import SceneBelief
from .outcomes import GraspOutcomes
from .sampling import sample_structures
from .tracking import RelationTracker

__all__ = ["HsrnPomdpPlanner", "PomdpDecision", "RewardModel"]

_TANH1 = math.tanh(1.0)
_CANDIDATE_MIN = 0.05  # carry edges less likely than this are not worth valuing (ours)
_NEGLIGIBLE = 1e-6


@dataclass(frozen=True)
class RewardModel:
    grasp_cost: float = -10.0  # paper eq. 4
    natural_child_bonus: float = 5.0  # paper eq. 4, times tanh(N_nc)
    ordinary_child_penalty: float = -10.0  # paper eq. 4, times tanh(N_oc)
    natural_parent_penalty: float = -2.0  # paper eq. 4
    discount: float = 0.8  # paper eq. 6
    accident_penalty: float = -20.0  # ours: a carried object that falls costs two grasps' worth
    # ours: a non-target carried into the target area on purpose ("Children the robot cannot take
    # alone" in the module docstring)
    misplaced_penalty: float = -20.0
    # ours: a target taken along into the non-target area is lost, and the task fails: worse than
    # ten more grasps.  At five grasps' worth (-50) the bottom bowl of a three-bowl nest was
    # lost: taking the middle bowl off (the top one in it) was valued -50.1 against -51.6 for
    # bringing the nest whole (two non-targets delivered), although the middle bowl lifts the
    # bottom one 9 times in 10 (four single-target tasks of 48 paper-like scenes failed so)
    lost_target_penalty: float = -100.0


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


def _poisson_binomial(probs: Sequence[float]) -> np.ndarray:
    dist = np.zeros(len(probs) + 1)
    dist[0] = 1.0
    for k, p in enumerate(probs):
        dist[1 : k + 2] = dist[1 : k + 2] * (1.0 - p) + dist[0 : k + 1] * p
        dist[0] *= 1.0 - p
    return dist


class HsrnPomdpPlanner(SrtPlanner):
    """The paper's POMDP planner over the factored belief of a SceneGraph."""

    NAME = "hsrn_pomdp"
    CAPABILITIES_OPTION = "success_rates_file"

    def __init__(
        self,
        success_rates_file: str | Path | None = None,
        recall_file: str | Path | None = None,
        discount: float = 0.8,
        accident_penalty: float = -20.0,
        max_exact_edges: int = 6,
        ideal_robot: bool = False,
        samples: int = 0,
        seed: int = 0,
        track_belief: bool = True,
        persistence: float = 0.95,
        evidence_weight: float = 1.0,
        outcome_prior: float = 0.25,
        learn_outcomes: bool = True,
    ):
        super().__init__()
        if not 0.0 < float(discount) < 1.0:
            raise ValueError(f"discount must lie in (0, 1), got {discount}")
        if float(accident_penalty) > 0:
            raise ValueError(f"accident_penalty is a penalty and must not be positive, got {accident_penalty}")
        self.capabilities = Capabilities.ideal() if ideal_robot else Capabilities.load(success_rates_file, recall_file)
        self.model = RewardModel(discount=float(discount), accident_penalty=float(accident_penalty))
        self.max_exact_edges = int(max_exact_edges)
        if int(samples) < 0:
            raise ValueError(f"samples must not be negative, got {samples}")
        self.samples = int(samples)
        self.seed = int(seed)
        # paper eq. 5: the relation belief is tracked over the looks of a task (tracking.py)
        self.tracker = (
            RelationTracker(persistence=float(persistence), evidence_weight=float(evidence_weight))
            if _flag(track_belief) else None
        )
        # ours: the grasps already tried in the task temper their own success (outcomes.py)
        self.outcomes = GraspOutcomes(prior_strength=float(outcome_prior))
        self._learn_outcomes = _flag(learn_outcomes)
        self._tracking = False

    def begin_task(self) -> None:
        """Start tracking the belief over the looks of a new task (and forget the last task's).

        Until the first call the planner is memoryless: a caller that plans unrelated scenes
        with one instance (the ``plan`` CLI, tests) never mixes their evidence.
        """
        self._tracking = self.tracker is not None
        if self.tracker is not None:
            self.tracker.reset()
        self.outcomes.reset()

    def plan(self, scene: SceneGraph, targets: Sequence[int]) -> Plan:
        if not self._tracking:
            return super().plan(scene, targets)
        scene = self.tracker.update(scene)
        if self._learn_outcomes:
            self.outcomes.observe(scene)
        plan = super().plan(scene, targets)
        if self._learn_outcomes:
            self.outcomes.planned(scene, plan)
        return plan

    def chain(self, scene: SceneGraph, targets: tuple[int, ...]) -> Sequence[GraspStep]:
        return self.decide(scene, targets).chain

    def decide(self, scene: SceneGraph, targets: Sequence[int]) -> PomdpDecision:
        belief = SceneBelief.from_scene(scene)
        search = _Search(belief, tuple(targets), self.capabilities, self.model, self.max_exact_edges,
                         self.outcomes if self._tracking else None)
        decision = search.run()
        if self.samples == 0 or belief.certain or scene.pair_probs is None or belief.n == 0:
            return decision
        probs = np.asarray(scene.pair_probs.probs, dtype=np.float64)
        sampled = sample_structures(probs, search.is_target, self.samples, np.random.default_rng(self.seed))
        marginal = sampled.frequency_of.get(_principle_aos(decision, search.index), 0.0)
        decision.match_marginal, decision.match_sampled = marginal, sampled.frequency
        decision.structure = "marginal"
        if sampled.frequency > marginal:
            alternative = search.run((set(sampled.relevant), _loop_free(sampled.carrier)))
            alternative.match_marginal, alternative.match_sampled = marginal, sampled.frequency
            alternative.structure = "sampled"
            return alternative
        return decision


def _flag(value) -> bool:
    """A boolean option; strings too (``"false"``), for callers that pass option values unparsed."""
    if isinstance(value, str):
        if value.lower() in ("1", "true", "yes", "on"):
            return True
        if value.lower() in ("0", "false", "no", "off"):
            return False
        raise ValueError(f"expected a boolean, got {value!r}")
    return bool(value)


def _principle_aos(decision: PomdpDecision, index: dict[int, int]) -> frozenset[int]:
    """The decision's AOS as the principle would count it if every deliberate cut were carried
    (cuts are the look-ahead's capability trade-off, not a belief about the structure)."""
    return frozenset(index[s.object] for s in decision.chain if s.object not in decision.cut)


def _loop_free(carrier: dict[int, int]) -> dict[int, int]:
    """``carrier`` without the edges that close a loop (a sampled SRT may hold a cycle)."""
    out: dict[int, int] = {}
    for c in sorted(carrier):
        if not _closes_loop(out, c, carrier[c]):
            out[c] = carrier[c]
    return out


def _closes_loop(parent_of: dict[int, int], child: int, parent: int) -> bool:
    """Whether the edge ``parent -> child`` would close a loop in ``parent_of`` (child -> parent)."""
    y = parent
    while y in parent_of and y != child:
        y = parent_of[y]
    return y == child


class _Search:
    """One planning call; holds the per-call caches (never shared between calls)."""

    def __init__(self, belief: SceneBelief, targets: tuple[int, ...], caps: Capabilities, model: RewardModel, max_exact: int,
                 outcomes: GraspOutcomes | None = None):
        self.b = belief
        self.model = model
        self.caps = caps
        self.max_exact = max_exact
        self.index = {obj: k for k, obj in enumerate(belief.ids)}
        n = belief.n
        self.is_target = np.zeros(n, dtype=bool)
        for t in targets:
            self.is_target[self.index[t]] = True
        g = belief.presence
        same = self.is_target[:, None] == self.is_target[None, :]
        # Stable support between a target and a non-target counts as weak (paper: downgrade).
        self.nat = np.where(same, belief.stable, 0.0) * g[None, :]
        self.ordn = (belief.weak + np.where(same, 0.0, belief.stable)) * g[None, :]
        sup = belief.support * g[:, None]  # P(x supports u) with x really present
        self.sup = sup
        self.above = belief.above_matrix()
        cats = belief.categories
        self.own_rate = np.array([caps.grasp(c) for c in cats])  # the category's, isolated
        self.grasp_rate = self.own_rate.copy()  # refined below for children
        # carry_rate[p, x]: x stays on carrier p while p is carried (may depend on x's category)
        self.carry_rate = np.array([[caps.carry(c, d) for d in cats] for c in cats])
        self.recall = np.array([caps.recall(c) for c in cats])
        # P(p is u's only support and that support is stable), whatever p and u are; a carry
        # needs p and u in the same group too
        log_free = np.log(np.clip(1.0 - sup, 1e-300, None))
        others_free = np.exp(log_free.sum(axis=0)[None, :] - log_free)
        self.p_rest = belief.stable * g[:, None] * others_free
        np.fill_diagonal(self.p_rest, 0.0)
        self.p_carry = np.where(same, self.p_rest, 0.0)
        # drag[p, u]: a grasp of u alone lifts p too (the robot's measured capability; 0 where it
        # never happened)
        self.drag = np.array([[caps.drag(c, d) for d in cats] for c in cats])
        # A non-target grasped off the target it likely rests on: the robot's rate for that child
        # on that supporter (a spoon in a bowl), mixed with its own by the belief.  Only there:
        # it decides what the principle leaves to the robot (take it off, or bring it along);
        # elsewhere the carry rates already weigh the same stack, and mixing in both counts a
        # plate's weakness twice (fruit alone on a plate 5/9, a plate that drops it 0/9) into
        # near-ties that flip from one look to the next.
        if n:
            rest = self.p_rest.argmax(axis=0)
            for u in range(n):
                w = float(self.p_rest[rest[u], u])
                if w > _NEGLIGIBLE and not self.is_target[u] and self.is_target[rest[u]]:
                    alone = caps.grasp_alone(cats[rest[u]], cats[u])
                    self.grasp_rate[u] = w * alone + (1.0 - w) * self.grasp_rate[u]
        # the task's failed grasp steps, as (root, removed set) in index space -> success factor
        self.tried: dict[tuple[int, frozenset], float] = {}
        for obj, carries in (outcomes.failures if outcomes is not None else ()):
            if obj in self.index and all(c in self.index for c in carries):
                k = self.index[obj]
                self.tried[(k, frozenset({k, *(self.index[c] for c in carries)}))] = outcomes.factor(obj, carries)
        self._reward_cache: dict[tuple[int, frozenset], float] = {}

    # ------------------------------------------------------------------ value pieces
    def _retry(self, reward: float, success: float) -> tuple[float, float]:
        """Value of repeating an action until it succeeds, and the discount left after it."""
        gamma = self.model.discount
        denom = 1.0 - gamma * (1.0 - success)
        return reward / denom, gamma * success / denom

    def _separate_value(self, k: int, rate: np.ndarray | None = None) -> float:
        rate = self.grasp_rate if rate is None else rate
        value, _ = self._retry(self.model.grasp_cost, rate[k] * self.recall[k])
        return value

    def _expected_reward(self, k: int, present: frozenset) -> float:
        """E[eq. 4] for grasping object k while ``present`` objects are on the table."""
        key = (k, present)
        cached = self._reward_cache.get(key)
        if cached is not None:
            return cached
        m = self.model
        nat, ordn = [], []
        no_natural_parent = 1.0
        for x in present:
            if x == k:
                continue
            s, w = self.nat[k, x], self.ordn[k, x]
            if s > _NEGLIGIBLE or w > _NEGLIGIBLE:
                nat.append(s)
                ordn.append(w / (1.0 - s) if s < 1.0 else 0.0)
            no_natural_parent *= 1.0 - self.nat[x, k]
        n_nc = _poisson_binomial(nat)
        counts = np.arange(len(n_nc))
        bonus = float(np.dot(n_nc[1:], m.natural_child_bonus * np.tanh(counts[1:])))
        n_oc = _poisson_binomial(ordn)  # given no natural child
        penalty = n_nc[0] * float(np.dot(n_oc[1:], m.ordinary_child_penalty * np.tanh(counts[1:])))
        leaf = n_nc[0] * n_oc[0] * (1.0 - no_natural_parent) * m.natural_parent_penalty
        value = m.grasp_cost + bonus + penalty + leaf
        self._reward_cache[key] = value
        return value

    def _tree_value(self, nodes: list[int], parent_of: dict[int, int], cut: frozenset, present: frozenset) -> float:
        """Expected discounted reward of grasping a carry tree with ``cut`` edges (children) cut."""
        root_of: dict[int, int] = {}

        def comp_root(x: int) -> int:
            while x in parent_of and x not in cut:
                x = parent_of[x]
            return x

        depth: dict[int, int] = {}
        for x in nodes:
            d, y = 0, x
            while y in parent_of:
                y = parent_of[y]
                d += 1
            depth[x] = d
            root_of[x] = comp_root(x)
        members: dict[int, list[int]] = {}
        for x in nodes:
            members.setdefault(root_of[x], []).append(x)
        # Leaf to root: a cut child's component lies above its carrier's.
        order = sorted(members, key=lambda r: (-depth[r], r))
        total, weight = 0.0, 1.0
        gone: set[int] = set()
        m = self.model
        for r in order:
            here = present - gone
            reward = self._expected_reward(r, frozenset(here))
            removed = members[r]
            success = self.grasp_rate[r] * float(np.prod(self.recall[removed]))
            success *= self.tried.get((r, frozenset(removed)), 1.0)
            value, after = self._retry(reward, success)
            risk = 0.0
            for x in removed:
                if x == r:
                    continue
                p = parent_of[x]
                stays = self.p_carry[p, x] * self.carry_rate[p, x]
                regrasp = self._separate_value(x) if self.is_target[x] else 0.0
                # An accident needs x to lie on p: if p does not support x at all, lifting p
                # disturbs nothing and x (a target) just needs its own grasp later.
                on_p = max(float(self.sup[p, x]), stays)
                risk += (on_p - stays) * m.accident_penalty + (1.0 - stays) * m.discount * regrasp
                if self.is_target[r] and not self.is_target[x]:
                    risk += stays * m.misplaced_penalty  # a cross edge carried: x goes with the target
            if r in parent_of and r in cut and not self.is_target[r]:
                # grasped apart from what it rests on, a non-target may lift that too, and what
                # is lifted so may lift what it rests on in turn (the top bowl of a three-bowl
                # nest takes all three): a target so taken along is lost
                q, dragged = r, 1.0
                while q in parent_of and dragged > _NEGLIGIBLE:
                    p = parent_of[q]
                    dragged *= self.p_rest[p, q] * self.drag[p, q]
                    if self.is_target[p]:
                        risk += dragged * m.lost_target_penalty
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
        def depth(x: int) -> int:
            d = 0
            while x in parent_of:
                x = parent_of[x]
                d += 1
            return d

        cut: frozenset = frozenset()
        value = self._tree_value(nodes, parent_of, cut, present)
        for e in sorted(edges, key=lambda x: (-depth(x), x)):
            trial = cut | {e}
            trial_value = self._tree_value(nodes, parent_of, trial, present)
            if trial_value > value + 1e-12:
                cut, value = trial, trial_value
        return cut, value

    # ------------------------------------------------------------------ the procedure
    def _order(self, blocks: list[list[int]]) -> list[int]:
        """Indices of ``blocks`` (each a root first, then what it carries) leaf to root."""
        def over(a: list[int], b: list[int]) -> float:
            # probability that something of block a lies above the root of block b
            return max(self.above[b[0], x] for x in a)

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
        belief-marginal choice of U and of the candidate carriers (the sampled-SRT choice)."""
        n = self.b.n
        m = self.model
        targets = [k for k in range(n) if self.is_target[k]]
        if structure is not None:
            relevant, parent_of = set(structure[0]) | set(targets), dict(structure[1])
            # The structure is taken as known: its carries stay unless the robot's capability
            # (carry rate of the carrier) makes cutting them worth it.
            saved = self.p_carry, self.sup, self._reward_cache
            self.p_carry, self.sup = self.p_carry.copy(), self.sup.copy()
            for x, p in parent_of.items():
                self.p_carry[p, x] = self.sup[p, x] = 1.0
            self._reward_cache = {}
            try:
                return self._finish(targets, relevant, parent_of)
            finally:
                self.p_carry, self.sup, self._reward_cache = saved
        # -- U: targets and what is worth removing from above them
        above_any = 1.0 - np.prod(1.0 - self.above[targets, :], axis=0)
        relevant = set(targets)
        leave_cost = -m.accident_penalty - m.ordinary_child_penalty * _TANH1
        for j in range(n):
            if self.is_target[j]:
                continue
            p = above_any[j] * self.b.presence[j]
            # Worth removing by the category's own rate: a child that is hard to take alone
            # where it lies is then carried along or cut by the look-ahead, never left unplanned
            # because the belief that it lies there is not quite certain.
            if p >= 1.0 - 1e-9 or (p > _NEGLIGIBLE and p * leave_cost >= -self._separate_value(j, self.own_rate)):
                relevant.add(j)
        # -- candidate carriers inside U (same group by construction of p_carry)
        candidates = []
        ordered = sorted(relevant)
        for u in ordered:
            best_p, best = None, _CANDIDATE_MIN
            for p in ordered:  # ascending, so ties go to the first object in scene order
                if p != u and self.p_carry[p, u] > best + 1e-12 or (best_p is None and p != u and self.p_carry[p, u] >= best):
                    best_p, best = p, self.p_carry[p, u]
            if best_p is not None:
                candidates.append((best, u, best_p))
        parent_of: dict[int, int] = {}
        for _, u, p in sorted(candidates, key=lambda c: (-c[0], c[1])):
            if not _closes_loop(parent_of, u, p):
                parent_of[u] = p
        self._add_cross_edges(relevant, parent_of)
        return self._finish(targets, relevant, parent_of)

    def _add_cross_edges(self, relevant: set[int], parent_of: dict[int, int]) -> None:
        """Let the look-ahead carry a non-target along with the target it rests on (see
        "Children the robot cannot take alone" in the module docstring).

        The edge is only a candidate: ``_best_cuts`` cuts it (the principle's chain) unless
        grasping the child alone is so unlikely to hold, or so likely to lift the target with
        it, that delivering the child into the target area (``misplaced_penalty``) is cheaper.
        """
        for u in sorted(relevant):
            if self.is_target[u] or u in parent_of:
                continue
            rests = [(self.p_rest[t, u], t) for t in sorted(relevant) if self.is_target[t]]
            q, t = max(rests, key=lambda item: (item[0], -item[1]), default=(0.0, None))
            if t is not None and q >= _CANDIDATE_MIN and not _closes_loop(parent_of, u, t):
                parent_of[u] = t
                self.p_carry[t, u] = self.p_rest[t, u]

    def _finish(self, targets: list[int], relevant: set[int], parent_of: dict[int, int]) -> PomdpDecision:
        n = self.b.n
        m = self.model  # noqa: F841
        # -- target groups (targets joined by candidate stable edges), leaf to root
        group_of: dict[int, int] = {}
        for t in targets:
            r = t
            while r in parent_of and self.is_target[parent_of[r]]:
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
            scores = [max(self.above[t, j] for t in grp) for grp in group_order]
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
                tree = sorted(x for x in space if self._root_in(x, local_parent) == r)
                # What else of this action space lies above the tree's root is grasped before it.
                earlier = {x for x in space if x not in tree and self.above[r, x] > self.above[x, r]}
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
                        object=self.b.ids[root],
                        destination="target" if self.is_target[root] else "non_target",
                        carries=tuple(sorted(self.b.ids[x] for x in rest)),
                    )
                )
            handled |= space
        ids = self.b.ids
        return PomdpDecision(
            chain=tuple(chain),
            relevant=tuple(ids[k] for k in sorted(relevant)),
            carried={ids[c]: ids[p] for c, p in carried_final.items()},
            cut={ids[c]: ids[p] for c, p in cut_final.items()},
            groups=[tuple(ids[k] for k in grp) for grp in group_order],
            value=total_value,
        )

    @staticmethod
    def _root_in(x: int, parent_of: dict[int, int]) -> int:
        while x in parent_of:
            x = parent_of[x]
        return x
