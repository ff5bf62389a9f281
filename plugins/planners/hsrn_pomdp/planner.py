"""The hsrn_pomdp planner plugin: the POMDP planner of paper IV-D (Table II row "HSRN-POMDP").

Paper:
- a factored belief from detection and HSRN (``belief.py``), tracked over the looks by Bayes'
  rule (eq. 5, ``tracking.py``);
- a POMDP over it (``model.py``) solved by a look-ahead whose actions form the predicted
  decision chain (``search.py``).

Ours (the paper leaves these open):
- belief tracking starts at ``begin_task``; without it (or with ``track_belief=false``) each
  call's belief comes from that observation alone;
- the grasps already tried in the task temper their own success (``outcomes.py``); a caller
  that plans several looks of a scene without grasping in between sets ``learn_outcomes=false``;
- the sampled-SRT choice (``samples`` > 0, off by default, ``sampling.py``): SRTs are drawn
  from the pair probabilities (deterministic given ``seed``), and when the most frequent sampled
  AOS is more often the principle's than the marginal decision's AOS, U and the carriers are
  taken from that sample and the look-ahead only values the capability trade-off on it;
- ``ideal_robot``: every grasp succeeds, nothing slides off or is dragged, the detector sees
  everything; on a certain scene the planner then reduces to the principle.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from executive.messages import GraspStep, Plan, SceneGraph

from ..base import SrtPlanner
from ..capabilities import Capabilities
from .belief import SceneBelief, TaskBelief
from .model import RewardModel, TaskModel
from .outcomes import GraspOutcomes
from .sampling import sample_structures
from .search import PomdpDecision, Search, closes_loop
from .tracking import RelationTracker

__all__ = ["HsrnPomdpPlanner"]


class HsrnPomdpPlanner(SrtPlanner):
    """The paper's POMDP planner over the factored belief of a SceneGraph."""

    NAME = "hsrn_pomdp"
    CAPABILITIES_OPTION = "success_rates_file"
    RECALL_OPTION = "recall_file"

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
        scene_belief = SceneBelief.from_scene(scene)
        belief = TaskBelief.for_targets(scene_belief, tuple(targets))
        model = TaskModel(belief, self.capabilities, self.model, self.outcomes if self._tracking else None)
        decision = Search(belief, model, self.max_exact_edges).run()
        if self.samples == 0 or scene_belief.certain or scene.pair_probs is None or belief.n == 0:
            return decision
        probs = np.asarray(scene.pair_probs.probs, dtype=np.float64)
        sampled = sample_structures(probs, belief.is_target, self.samples, np.random.default_rng(self.seed))
        marginal = sampled.frequency_of.get(_principle_aos(decision, belief.index), 0.0)
        decision.match_marginal, decision.match_sampled = marginal, sampled.frequency
        decision.structure = "marginal"
        if sampled.frequency > marginal:
            # the sampled structure is taken as known: its carries stay unless the robot's
            # capability (carry rate of the carrier) makes cutting them worth it
            search = Search(belief, model, self.max_exact_edges, known_structure=True)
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
        if not closes_loop(out, c, carrier[c]):
            out[c] = carrier[c]
    return out
