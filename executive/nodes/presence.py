"""Whether a target out of sight is still on the table: the lost-target rule of UpdateTargets,
and the names under which the tracking follows a target (the detector's measured confusions).

Each frame that misses a target is evidence that it is gone, but weak evidence for a category the
detector often misses; the perception's measured recall says how weak (docs/design.md section 7).
"""

from __future__ import annotations

from typing import Any

__all__ = ["LOST_BELOW", "PRESENT_PRIOR", "category_recall", "confused_with", "is_lost", "present_probability"]

# A target seen in its last frame is still on the table unless a grasp took it: 5 % for a drag or
# a fall that no grasp reported.  It is lost once the frames that missed it leave it less than
# LOST_BELOW likely to be there (each miss is a miss of the detector, at its recall, or a target
# that is gone), and never before ``max_missing`` frames: the looks of one scene are not
# independent, so the count of the frames stays the floor.
PRESENT_PRIOR = 0.95
LOST_BELOW = 0.05


def present_probability(misses: int, recall: float, prior: float = PRESENT_PRIOR) -> float:
    """P(a target is still on the table | ``misses`` frames in a row missed it): each frame
    misses a target that is there with probability 1 - ``recall``, and one that is gone always."""
    there = prior * (1.0 - min(max(recall, 0.0), 1.0)) ** misses
    return there / (there + (1.0 - prior))


def category_recall(recall: Any, category: str) -> float | None:
    """The recall of ``category`` in a recall mapping (its ``categories``, else its ``default``),
    with the shares its ``confusion`` gives to other names the tracking follows it under."""
    if not isinstance(recall, dict):
        return None
    categories = recall.get("categories") or {}
    value = categories.get(category, recall.get("default"))
    if value is None:
        return None
    # the confusions were measured with the category's own recall: not added to the default
    row = (recall.get("confusion") or {}).get(category) if category in categories else None
    other = sum(float(v) for v in row.values()) if isinstance(row, dict) else 0.0
    return min(1.0, float(value) + other)


def confused_with(recall: Any) -> dict[str, frozenset[str]]:
    """Per category, the other names the detector was measured to give its objects (the recall
    mapping's ``confusion``: true category -> {detected category: share})."""
    confusion = recall.get("confusion") if isinstance(recall, dict) else None
    if not isinstance(confusion, dict):
        return {}
    return {str(c): frozenset(str(o) for o, share in row.items() if float(share) > 0)
            for c, row in confusion.items() if isinstance(row, dict)}


def is_lost(target: dict, max_missing: int, recall: Any) -> bool:
    """Whether a tracked target (its ``category`` and ``missing`` frames) counts as gone."""
    misses = target.get("missing", 0)
    if misses < max_missing:
        return False
    rate = category_recall(recall, target["category"])
    return rate is None or present_probability(misses, rate) < LOST_BELOW
