"""hsrn_greedy: plan directly on HSRN's most likely SRT (paper Table II row "HSRN").

The paper's "HSRN without POMDP": everything above a target must go, and when an
object's only support is a stable edge from an object that must also go, grasp the
parent and let it carry the child.  Unlike the reference principle it neither
separates targets from non-targets (a non-target in a target bowl travels to the
target area with it) nor looks at the uncertainty (``pair_probs`` are ignored;
``relations`` is taken as the truth).  Each step's destination is that of the
grasped object.
"""

from __future__ import annotations

from typing import Sequence

from executive.messages import GraspStep, SceneGraph

from ..base import SrtPlanner
from ..principle import StackingRelationTree, acyclic_carries, carried_closure, order_leaf_to_root, relevant_set

__all__ = ["HsrnGreedyPlanner", "greedy_chain"]


def greedy_chain(srt: StackingRelationTree, targets: tuple[int, ...]) -> tuple[GraspStep, ...]:
    wanted = set(targets)
    relevant = relevant_set(srt, wanted)
    carried: dict[int, int] = {}
    for u in srt.ids:
        if u not in relevant:
            continue
        parents = srt.parents(u)
        if len(parents) == 1:
            (p, kind), = parents.items()
            if kind == "stable" and p in relevant:
                carried[u] = p
    carried = acyclic_carries(carried, srt.ids)
    steps = [
        GraspStep(
            object=u,
            destination="target" if u in wanted else "non_target",
            carries=tuple(sorted(carried_closure(u, carried))),
        )
        for u in srt.ids
        if u in relevant and u not in carried
    ]
    return order_leaf_to_root(srt, steps)


class HsrnGreedyPlanner(SrtPlanner):
    """Most likely SRT, grasp the parent of stable support, no target grouping, no uncertainty."""

    NAME = "hsrn_greedy"
    REENTRANT = True  # a pure function of its request: callers are served concurrently

    def __init__(self, **options):
        super().__init__(**options)

    def chain(self, scene: SceneGraph, targets: tuple[int, ...]) -> Sequence[GraspStep]:
        return greedy_chain(StackingRelationTree.from_scene(scene), targets)
