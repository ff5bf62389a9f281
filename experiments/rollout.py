"""The paper's decision protocol (V-B): plan, execute the first grasp, look again, re-decide.

Paper V-B: "since we update the scene and redecision after each action to ensure robustness, we
evaluate the average rationality of the first step decision AR_f and the whole decision chain
AR_w".  :func:`closed_loop` does that on a true scene without a simulator: the planner plans
from an observation, the first step of its plan is executed on the true scene with an ideal
robot (the grasp succeeds; what physically rests on the grasped object alone, by stable support,
comes along, whether target or not), the rest of the scene is observed afresh through the noise
model (a new image: a fresh draw of the image's difficulty and every pair's evidence), and the
planner re-decides, until it reports done.

The executed chain is judged as docs/design.md 5.2 judges a chain: its AOS (grasped objects and
their destinations) against the reference AOS of the initial true scene.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from executive.messages import GraspStep, SceneGraph

from plugins.perception.noise import NoiseLevel, observe
from plugins.planners.principle import StackingRelationTree, action_object_set, physical_carry

__all__ = ["Rollout", "closed_loop", "restrict"]

Observer = Callable[[SceneGraph, np.random.Generator], SceneGraph]


@dataclass
class Rollout:
    """What one closed-loop task did.

    ``executed``: the grasps in order; ``aos_ok``: their AOS equals the reference AOS and every
    grasp was executable (the paper's AR_w; a grasp under an object it does not carry would
    knock that object over, so a chain that does it is not rational even with the right AOS);
    ``valid``: every grasp was executable (nothing it did not carry above it);
    ``complete``: every target ended in the target area; ``misplaced``: non-targets that ended
    there; ``task_ok``: valid, complete and nothing misplaced;
    ``looks``: observations made (the first one included); ``gave_up``: the step limit ended it.
    """

    executed: list[GraspStep] = field(default_factory=list)
    aos_ok: bool = False
    valid: bool = True
    complete: bool = False
    misplaced: set[int] = field(default_factory=set)
    task_ok: bool = False
    looks: int = 0
    gave_up: bool = False

    @property
    def first(self) -> GraspStep | None:
        return self.executed[0] if self.executed else None


def restrict(truth: SceneGraph, present: set[int]) -> SceneGraph:
    """The true scene with only ``present`` objects (and the relations among them)."""
    objects = tuple(o for o in truth.objects if o.id in present)
    relations = tuple(r for r in truth.relations if r.parent in present and r.child in present)
    return SceneGraph(objects=objects, relations=relations, pair_probs=None)


def closed_loop(
    planner,
    truth: SceneGraph,
    targets: Sequence[int],
    level: NoiseLevel | Observer,
    rng: np.random.Generator,
    first_observation: SceneGraph | None = None,
    first_chain: Sequence[GraspStep] | None = None,
    max_steps: int | None = None,
    max_blind_looks: int = 3,
) -> Rollout:
    """Plan, execute the first step on ``truth``, observe the rest afresh, replan, until done.

    ``first_observation`` is the observation of the full scene (so that the first decision is
    the one AR_f judges), ``first_chain`` the plan already made from it, if any; later ones come
    from ``level`` (a noise level or a function
    ``(scene, rng) -> observation``).  A target the detector misses is not given to the planner
    (the user designates targets among detections); when no remaining target is seen the scene
    is looked at again, at most ``max_blind_looks`` times in a row, as the task trees do.
    """
    observer: Observer = level if callable(level) else (lambda scene, r: observe(scene, level, r))
    srt = StackingRelationTree.from_scene(truth)
    reference = action_object_set(srt, targets)
    present = set(truth.ids)
    limit = max_steps if max_steps is not None else 2 * len(present) + 2
    out = Rollout()
    delivered: dict[int, str] = {}
    blind = 0
    observed = first_observation
    while len(out.executed) < limit:
        if observed is None:
            observed = observer(restrict(truth, present), rng)
        out.looks += 1
        seen = set(observed.ids)
        given = tuple(t for t in targets if t in present and t in seen)
        if not given:
            if any(t in present for t in targets) and blind < max_blind_looks:
                blind += 1
                observed = None
                continue  # nothing of the task seen this time: look again
            break
        blind = 0
        if first_chain is not None and out.looks == 1:
            chain = tuple(first_chain)  # the caller planned on this very observation already
        else:
            chain = planner.plan(observed, given).chain
        observed = None
        if not chain:
            break
        step = chain[0]
        if step.object not in present:
            out.valid = False  # a grasp of something that is not there: the chain is broken
            break
        comes = physical_carry(srt, step.object, present)
        if (srt.descendants(step.object) & present) - comes:
            out.valid = False  # something it does not carry was above it: knocked over
        out.executed.append(step)
        for o in {step.object} | comes:
            delivered[o] = step.destination
        present -= {step.object} | comes
    else:
        out.gave_up = True
    aos = {s.object: s.destination for s in out.executed}
    out.aos_ok = aos == reference and out.valid
    tset = set(targets)
    out.complete = all(delivered.get(t) == "target" for t in tset)
    out.misplaced = {o for o, d in delivered.items() if d == "target" and o not in tset}
    out.task_ok = out.valid and out.complete and not out.misplaced
    return out
