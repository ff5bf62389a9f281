"""What the three planners share: target validation and the Plan they return."""

from __future__ import annotations

from abc import abstractmethod
from typing import Sequence

from executive.messages import GraspStep, Plan, SceneGraph
from executive.plugins import PlannerPlugin

from .principle import normalize_targets


class SrtPlanner(PlannerPlugin):
    """A planner that turns (scene, targets) into a decision chain.

    ``plan`` validates the targets (unknown id, empty list -> :class:`MessageError`)
    and wraps :meth:`chain`.  Planners are pure functions of their inputs: no
    randomness; no state kept between calls, except a belief-tracking planner's evidence from the
    looks of the current task (between two ``begin_task`` calls).
    """

    NAME = ""

    def plan(self, scene: SceneGraph, targets: Sequence[int]) -> Plan:
        chosen = normalize_targets(scene, targets)
        return Plan(planner=self.NAME, targets=chosen, chain=tuple(self.chain(scene, chosen)))

    @abstractmethod
    def chain(self, scene: SceneGraph, targets: tuple[int, ...]) -> Sequence[GraspStep]:
        """The predicted decision chain for validated targets."""
