"""What the task's looks say about the grasps already tried: the belief over the robot's success.

The capability file gives each grasp a success rate measured on other instances of the same
categories (calibration).  A particular grasp in a particular scene can be much worse: the
pads keep catching the bowl an orange lies in, a plate stack that cannot be lifted whole.  A
person who has failed twice at lifting a bowl with an orange in it takes the orange out first.

Ours (the paper's transition uses the category rates alone):
- Outcome.  The task trees plan, execute the plan's first grasp (with its retries) and plan
  again from a fresh look; between two plans of a task there is exactly one grasp step.  When
  the object of the last plan's first step is still on the table (same id and category), that
  step failed: it was to take the object off.  An object that left the table, or that this look
  does not show, is no failure.  Where the object lies in the image says nothing here: every
  second look without a grasp between comes from a camera further back, and the oracle's
  moderate noise shifts boxes by more than an object's size (ids are the oracle's, stable over
  the task; a detector that renumbers objects per frame needs the relation tracker's identity
  rule, ``tracking.py``).
- Belief.  The success of an action (the grasped object and the set it was to carry) is
  Bernoulli with a Beta prior whose mean is the capability rate and whose weight is
  ``prior_strength`` pseudo-trials; after ``n`` failures its posterior mean is
  ``rate * prior_strength / (prior_strength + n)``.  Only that action is affected: the same
  object grasped alone after its load was taken off is another action and keeps its rate.
  A failed step is two failed grasps in the task trees (``grasp_attempts``), and the rate was
  measured on other instances in other places: ``prior_strength`` 0.25 (one failed step leaves
  a fifth of the rate, two a ninth).  Less would not do: eq. 4's bonus for carrying a natural
  child and the discount cap what a failing carry costs the look-ahead (at most five tries'
  worth), so a carry of a 0.9 rate gives way to two separate grasps only below about 0.1.
- A task boundary (``reset``) forgets everything; the task trees call it through the
  planner's ``begin_task`` verb.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from executive.messages import Plan, SceneGraph

__all__ = ["GraspOutcomes"]


@dataclass
class GraspOutcomes:
    """Counts the failed grasp steps of one task and tempers their success rates."""

    prior_strength: float = 0.25
    failures: dict[tuple[int, frozenset], int] = field(default_factory=dict)  # (object, carries) -> n
    _pending: tuple | None = None  # the last plan's first step: (object, carries, category)

    def __post_init__(self):
        if not self.prior_strength > 0.0:
            raise ValueError(f"prior_strength must be positive, got {self.prior_strength}")

    def reset(self) -> None:
        self.failures.clear()
        self._pending = None

    def observe(self, scene: SceneGraph) -> None:
        """Count the last planned step as failed when its object is still on the table."""
        pending, self._pending = self._pending, None
        if pending is None:
            return
        obj, carries, category = pending
        if not any(o.id == obj and o.category == category for o in scene.objects):
            return
        key = (obj, carries)
        self.failures[key] = self.failures.get(key, 0) + 1

    def planned(self, scene: SceneGraph, plan: Plan) -> None:
        """Remember the plan's first step, to be judged by the next look."""
        if not plan.chain:
            self._pending = None
            return
        step = plan.chain[0]
        obj = next((o for o in scene.objects if o.id == step.object), None)
        if obj is None:
            self._pending = None
            return
        self._pending = (step.object, frozenset(step.carries), obj.category)

    def factor(self, obj: int, carries) -> float:
        """Posterior over prior mean success of grasping ``obj`` carrying ``carries``."""
        n = self.failures.get((obj, frozenset(carries)), 0)
        return self.prior_strength / (self.prior_strength + n)
