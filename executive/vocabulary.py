"""The shared vocabulary: plugin kinds and the dining-table categories with their kinds.

Defined once here, next to the messages that carry them; every package reads these names.

- :data:`PLUGIN_KINDS`: the three plugin roles of a run, also the first word of bus keys.
- :data:`NODE_KINDS`: every kind of bus node: the plugin roles and ``worker`` (a process that runs
  whole jobs, e.g. episodes, handed out by a distributed evaluation).
- :data:`CATEGORY_KINDS`: every tableware category any part of the project knows, with its kind
  (``plate-like``: flat supporters; ``container``: bowls and cups that hold things; ``cutlery``;
  ``fruit``; ``food``: other small rigid food).  A robot declares which of them it can simulate
  or grasp; the paper's 15 categories are :data:`PAPER_CATEGORIES`.
"""

from __future__ import annotations

from types import MappingProxyType

__all__ = ["PLUGIN_KINDS", "NODE_KINDS", "CATEGORY_KINDS", "OBJECT_KINDS", "PAPER_CATEGORIES", "categories_of_kind", "kind_of"]

PLUGIN_KINDS = ("perception", "planner", "robot")
NODE_KINDS = PLUGIN_KINDS + ("worker",)

OBJECT_KINDS = ("plate-like", "container", "cutlery", "fruit", "food")

# Order matters where categories are drawn at random (generated scenes): the paper's categories
# first, in the order the scene generator has always drawn them.
CATEGORY_KINDS = MappingProxyType({
    "plate": "plate-like",
    "bowl": "container",
    "mug": "container",
    "cup": "container",
    "spoon": "cutlery",
    "fork": "cutlery",
    "knife": "cutlery",
    "chopsticks": "cutlery",
    "apple": "fruit",
    "orange": "fruit",
    "pear": "fruit",
    "peach": "fruit",
    "lemon": "fruit",
    "banana": "fruit",
    "plum": "fruit",
    "saucer": "plate-like",
    "glass": "container",
    "bread": "food",
})

# The paper's 15 dining-table categories (its REGRAD-like scenes and Table II)
PAPER_CATEGORIES = tuple(list(CATEGORY_KINDS)[:15])


def kind_of(category: str) -> str | None:
    """The kind of ``category`` (one of :data:`OBJECT_KINDS`), None for an unknown category."""
    return CATEGORY_KINDS.get(category)


def categories_of_kind(*kinds: str, among: tuple[str, ...] | None = None) -> tuple[str, ...]:
    """The categories of any of ``kinds``, in the order of ``among`` (default: every category)."""
    unknown = [k for k in kinds if k not in OBJECT_KINDS]
    if unknown:
        raise ValueError(f"unknown object kind {unknown[0]!r} (kinds: {', '.join(OBJECT_KINDS)})")
    return tuple(c for c in (among if among is not None else tuple(CATEGORY_KINDS)) if CATEGORY_KINDS.get(c) in kinds)
