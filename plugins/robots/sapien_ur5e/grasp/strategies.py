"""Which grasps each category tries, in which order, and the groups of candidates they give.

:data:`GRASP_TABLES` maps each category to its strategies in order of preference; the robot's
``grasp_planner`` option picks the table.  :func:`grasp_groups` runs them on one view: each
strategy's candidates are one group, and the robot uses the first group it can reach.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ..world.tableware import CATEGORIES, CUTLERY
from .candidate import GraspCandidate, GraspError, GraspStrategy, GraspView
from .chord import saucer_chord
from .handle_end import handle_end
from .points import refine_box
from .rim import plate_rim, rim_pinch
from .side import side_band, side_half_height
from .top_down import top_down_centre, top_down_grip

__all__ = ["GRASP_TABLES", "STRATEGIES", "GraspTable", "grasp_groups"]

STRATEGIES: dict[str, GraspStrategy] = {
    "side_band": side_band, "side_half_height": side_half_height,
    "plate_rim": plate_rim, "rim_pinch": rim_pinch, "saucer_chord": saucer_chord,
    "top_down_centre": top_down_centre, "top_down_grip": top_down_grip,
    "handle_end": handle_end,
}

_VESSELS = ("bowl", "mug", "cup", "glass")
_FLAT = ("plate", "saucer")
_BODIES = ("apple", "banana", "orange", "lemon", "pear", "bread")


@dataclass(frozen=True)
class GraspTable:
    """Category -> strategy names, preferred first."""

    rows: dict[str, tuple[str, ...]]
    # True: a strategy that finds nothing leaves the next one to try; False: its GraspError is the answer
    fallbacks: bool = True


GRASP_TABLES = {
    # the measured grasps first, the support-level ones behind them; cutlery is led by the grasps
    # that reach lowest (a raised end across its faces, then the fingertips at the support: the
    # measured grasp stays 6 mm above the table, more than a fork is thick)
    "grasp_pose": GraspTable({
        **{c: ("side_band", "rim_pinch") for c in _VESSELS},
        "plate": ("plate_rim", "rim_pinch"),
        "saucer": ("saucer_chord", "plate_rim", "rim_pinch"),
        **{c: ("top_down_centre", "top_down_grip") for c in _BODIES},
        **{c: ("handle_end", "top_down_grip", "top_down_centre") for c in CUTLERY},
    }),
    # the support-level grasps alone: mugs, cups and glasses from the side, bowls and plates by
    # the rim, the rest top-down
    "perception_grasp": GraspTable({
        **{c: ("side_half_height", "rim_pinch") for c in ("mug", "cup", "glass")},
        "bowl": ("rim_pinch", "side_half_height"),
        **{c: ("rim_pinch",) for c in _FLAT},
        **{c: ("top_down_grip",) for c in _BODIES + CUTLERY},
    }, fallbacks=False),
}


def grasp_groups(view: GraspView, planner: str = "grasp_pose", attempt: int = 0) -> list[list[GraspCandidate]]:
    """Groups of candidates for ``view``'s object, preferred first (``attempt``: its failed tries so far).

    The box is first shrunk to the thing standing in it (:func:`.points.refine_box`).  A side
    approach whose fingers would run into something (``GraspCandidate.path_clear``) gives way
    to the rim pinch -- on the first and every other attempt only: what blocks the path may be
    the object itself (a bowl lying on its side), and then the side grasp is the one that holds.
    """
    if view.category not in CATEGORIES:
        raise GraspError(f"unknown category {view.category!r}: no grasp strategy (known: {', '.join(CATEGORIES)})")
    table = GRASP_TABLES[planner]
    view = dataclasses.replace(view, bbox=refine_box(view.bbox, view.depth, view.intrinsics, view.camera_pose))
    groups: list[list[GraspCandidate]] = []
    errors: list[str] = []
    for name in table.rows[view.category]:
        if not table.fallbacks:
            groups.append(STRATEGIES[name](view))
            continue
        try:
            group = STRATEGIES[name](view)
        except ValueError as exc:  # a GraspError, or numpy's on degenerate points
            errors.append(str(exc))
            continue
        if group:
            groups.append(group)
    if attempt % 2 == 0 and any(not g[0].path_clear for g in groups):
        groups = [g for g in groups if g[0].kind == "rim"] + [g for g in groups if g[0].kind != "rim"]
    if not groups:
        raise GraspError(f"no object in the box's depth points ({'; '.join(errors)})")
    return groups
