"""traversal: the VMRN baseline (Zhang et al.; paper Table II row "VMRN").

VMRN knows three relations (parent, child, none), so stable and weak support look
the same to it: everything above a target is removed one object per grasp, leaf
to root, then the target itself.  Nothing is ever carried on purpose.

When the scene carries HSRN's 5-class ``pair_probs``, they are collapsed to VMRN's
3 classes (op|np -> parent, oc|nc -> child, docs/design.md 5.1) and the SRT is the
per-pair argmax of the collapsed distribution, i.e. what a 3-class network with
the same evidence would report.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from executive.messages import GraspStep, SceneGraph

from ..base import SrtPlanner
from ..principle import StackingRelationTree, order_leaf_to_root, relevant_set

__all__ = ["TraversalPlanner", "vmrn_tree"]


def vmrn_tree(scene: SceneGraph) -> StackingRelationTree:
    """The SRT as VMRN sees it: support edges without a stable/weak distinction (all ``weak``)."""
    if scene.pair_probs is None:
        edges = {(r.parent, r.child): "weak" for r in scene.relations}
        return StackingRelationTree(scene.ids, edges, {o.id: o.category for o in scene.objects})
    p = scene.pair_probs.probs
    ids = scene.ids
    n = len(ids)
    # i parent of j, seen from both directions (the test-time averaging of docs/design.md 5.1)
    parent = 0.5 * (p[:, :, 0] + p[:, :, 2] + np.transpose(p[:, :, 1] + p[:, :, 3]))
    edges = {}
    for i in range(n):
        for j in range(i + 1, n):
            none = 0.5 * (p[i, j, 4] + p[j, i, 4])
            scores = (parent[i, j], parent[j, i], none)
            best = int(np.argmax(scores))
            if best == 0:
                edges[(ids[i], ids[j])] = "weak"
            elif best == 1:
                edges[(ids[j], ids[i])] = "weak"
    return StackingRelationTree(ids, edges, {o.id: o.category for o in scene.objects})


class TraversalPlanner(SrtPlanner):
    """VMRN-style: one object per grasp, everything above a target first, leaf to root."""

    NAME = "traversal"
    REENTRANT = True  # a pure function of its request: callers are served concurrently

    def __init__(self, **options):
        super().__init__(**options)  # takes no options; the base rejects unknown ones

    def chain(self, scene: SceneGraph, targets: tuple[int, ...]) -> Sequence[GraspStep]:
        srt = vmrn_tree(scene)
        wanted = set(targets)
        steps = [
            GraspStep(object=u, destination="target" if u in wanted else "non_target")
            for u in srt.ids
            if u in relevant_set(srt, wanted)
        ]
        return order_leaf_to_root(srt, steps)
