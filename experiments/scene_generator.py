"""Realistic dining-table SRTs for the planner evaluation (no simulator needed).

A scene is a few *piles* placed on a 640 x 480 image of the table, the way tableware is
laid out: nested bowls, a bowl on a plate, cutlery in a mug or a bowl, a knife lying
across two objects, fruit in a bowl or on a plate, stacked plates, a cup on a plate,
cutlery leaning on a rim, and isolated objects.  Stable support is what lifting the
parent carries (a container holding something, a plate under a bowl); weak support is
a child resting on something else as well (two supporters, or a rim and the table).

Every object gets a plausible bounding box (children inside or across their parents),
so the noise model can tell near pairs (overlapping boxes, where relation networks
err) from far ones.  Deterministic given the ``numpy.random.Generator``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from executive.messages import Relation, SceneGraph, SceneObject
from executive.vocabulary import PAPER_CATEGORIES, categories_of_kind

__all__ = ["CATEGORIES", "CUTLERY", "FRUIT", "generate_scene", "generate_scenes", "PILE_TEMPLATES"]

# the paper's 15 dining-table categories, in the order the generator draws them
CATEGORIES = PAPER_CATEGORIES
CUTLERY = categories_of_kind("cutlery", among=CATEGORIES)
FRUIT = categories_of_kind("fruit", among=CATEGORIES)

# half extents (w, h) of each category's box in pixels on a 640 x 480 view of the table
_HALF = {
    "plate": (62, 50), "bowl": (44, 36), "mug": (26, 26), "cup": (22, 22),
    "spoon": (40, 9), "fork": (42, 9), "knife": (46, 7), "chopsticks": (52, 6),
    "apple": (18, 18), "orange": (18, 18), "pear": (16, 20), "peach": (17, 17),
    "lemon": (15, 13), "banana": (32, 14), "plum": (12, 12),
}
_WIDTH, _HEIGHT = 640.0, 480.0


@dataclass
class _Builder:
    rng: np.random.Generator
    categories: list[str] = field(default_factory=list)
    boxes: list[tuple[float, float, float, float]] = field(default_factory=list)
    relations: list[tuple[int, int, str]] = field(default_factory=list)

    def add(self, category: str, center: tuple[float, float], scale: float = 1.0, parents=()) -> int:
        hw, hh = _HALF[category]
        hw, hh = hw * scale, hh * scale
        if category in CUTLERY or category == "banana":
            if self.rng.random() < 0.5:  # lying the other way
                hw, hh = hh, hw
        cx, cy = center
        self.categories.append(category)
        self.boxes.append((cx - hw, cy - hh, cx + hw, cy + hh))
        k = len(self.categories) - 1
        for parent, kind in parents:
            self.relations.append((parent, k, kind))
        return k

    def center(self, k: int) -> tuple[float, float]:
        x1, y1, x2, y2 = self.boxes[k]
        return (x1 + x2) / 2, (y1 + y2) / 2

    def jitter(self, k: int, amount: float = 6.0) -> tuple[float, float]:
        cx, cy = self.center(k)
        return cx + self.rng.uniform(-amount, amount), cy + self.rng.uniform(-amount, amount)


def _pick(rng, options):
    return options[int(rng.integers(len(options)))]


# Each template adds one pile at ``at`` using at most ``budget`` objects and returns how many it used.
def _isolated(b: _Builder, at, budget):
    b.add(_pick(b.rng, CATEGORIES), at)
    return 1


def _plate_bowl(b: _Builder, at, budget):
    plate = b.add("plate", at)
    bowl = b.add("bowl", b.jitter(plate), parents=[(plate, "stable")])
    used = 2
    if used < budget and b.rng.random() < 0.35:
        bowl = b.add("bowl", b.jitter(bowl, 3), scale=0.8, parents=[(bowl, "stable")])
        used += 1
    if used < budget and b.rng.random() < 0.7:
        item = _pick(b.rng, CUTLERY + FRUIT)
        b.add(item, b.jitter(bowl, 8), scale=0.8, parents=[(bowl, "stable")])
        used += 1
    return used


def _nested_bowls(b: _Builder, at, budget):
    count = min(budget, int(b.rng.integers(2, 4)))
    k = b.add("bowl", at)
    for level in range(1, count):
        k = b.add("bowl", b.jitter(k, 3), scale=1.0 - 0.12 * level, parents=[(k, "stable")])
    used = count
    if used < budget and b.rng.random() < 0.5:
        b.add(_pick(b.rng, ("spoon", "chopsticks")), b.jitter(k, 6), scale=0.8, parents=[(k, "stable")])
        used += 1
    return used


def _mug_cutlery(b: _Builder, at, budget):
    used = 0
    base = None
    if budget >= 3 and b.rng.random() < 0.3:
        base = b.add("plate", at)
        used += 1
    mug = b.add(_pick(b.rng, ("mug", "cup")), at if base is None else b.jitter(base), parents=[] if base is None else [(base, "stable")])
    used += 1
    for _ in range(min(budget - used, int(b.rng.integers(1, 3)))):
        b.add(_pick(b.rng, CUTLERY), b.jitter(mug, 10), scale=0.8, parents=[(mug, "stable")])
        used += 1
    return used


def _fruit_on(container: str):
    def template(b: _Builder, at, budget):
        base = b.add(container, at)
        used = 1
        for _ in range(min(budget - 1, int(b.rng.integers(1, 4)))):
            b.add(_pick(b.rng, FRUIT), b.jitter(base, 20), parents=[(base, "stable")])
            used += 1
        return used

    return template


def _across(b: _Builder, at, budget):
    """Cutlery (or a banana) lying across two neighbouring objects: weak support from both."""
    if budget < 3:
        return _isolated(b, at, budget)
    left = b.add(_pick(b.rng, ("plate", "bowl", "mug")), (at[0] - 45, at[1]))
    right = b.add(_pick(b.rng, ("plate", "bowl", "mug", "cup")), (at[0] + 45, at[1] + b.rng.uniform(-10, 10)))
    used = 2
    if used + 1 < budget and b.rng.random() < 0.4:
        holder = _pick(b.rng, (left, right))
        if b.categories[holder] in ("plate", "bowl"):
            b.add(_pick(b.rng, FRUIT[:5]), b.jitter(holder, 15), parents=[(holder, "stable")])
            used += 1
    item = _pick(b.rng, ("knife", "fork", "spoon", "chopsticks", "banana"))
    k = b.add(item, at, parents=[(left, "weak"), (right, "weak")])
    x1, y1, x2, y2 = b.boxes[k]
    b.boxes[k] = (at[0] - 70, min(y1, at[1] - 8), at[0] + 70, max(y2, at[1] + 8))  # spans both
    return used + 1


def _leaning(b: _Builder, at, budget):
    """Cutlery resting on a rim and on the table: weak support from one parent."""
    base = b.add(_pick(b.rng, ("plate", "bowl")), at)
    used = 1
    if used + 1 < budget and b.rng.random() < 0.5:
        b.add(_pick(b.rng, FRUIT), b.jitter(base, 12), parents=[(base, "stable")])
        used += 1
    x1, y1, x2, y2 = b.boxes[base]
    b.add(_pick(b.rng, CUTLERY), (x2, (y1 + y2) / 2), parents=[(base, "weak")])
    return used + 1


def _plate_stack(b: _Builder, at, budget):
    count = min(budget, int(b.rng.integers(2, 4)))
    k = b.add("plate", at)
    for _ in range(1, count):
        k = b.add("plate", b.jitter(k, 4), parents=[(k, "stable")])
    used = count
    if used < budget and b.rng.random() < 0.5:
        b.add(_pick(b.rng, FRUIT + ("bowl",)), b.jitter(k, 10), parents=[(k, "stable")])
        used += 1
    return used


def _cup_on_plate(b: _Builder, at, budget):
    plate = b.add("plate", at, scale=0.75)
    cup = b.add(_pick(b.rng, ("cup", "mug")), b.jitter(plate, 8), parents=[(plate, "stable")])
    used = 2
    if used < budget and b.rng.random() < 0.6:
        b.add("spoon", b.jitter(cup, 8), scale=0.7, parents=[(cup, "stable")])
        used += 1
    return used


# (template, weight): weights say how often a pile of that kind is laid on a dining table (ours)
PILE_TEMPLATES = (
    (_isolated, 3.0),
    (_plate_bowl, 2.0),
    (_nested_bowls, 1.2),
    (_mug_cutlery, 1.5),
    (_fruit_on("plate"), 1.2),
    (_fruit_on("bowl"), 1.2),
    (_across, 1.0),
    (_leaning, 0.8),
    (_plate_stack, 0.8),
    (_cup_on_plate, 0.8),
)


def generate_scene(rng: np.random.Generator, n_objects: int | None = None, min_objects: int = 3, max_objects: int = 12) -> SceneGraph:
    """One certain SceneGraph of ``n_objects`` (default: uniform in [min_objects, max_objects])."""
    if n_objects is None:
        n_objects = int(rng.integers(min_objects, max_objects + 1))
    if n_objects < 1:
        raise ValueError("a scene needs at least one object")
    b = _Builder(rng)
    weights = np.array([w for _, w in PILE_TEMPLATES])
    weights = weights / weights.sum()
    # Pile sites on a jittered grid over the table, so piles do not overlap each other.
    sites = [(x, y) for y in (95.0, 240.0, 385.0) for x in (80.0, 240.0, 400.0, 560.0)]
    order = rng.permutation(len(sites))
    used = 0
    site = 0
    while used < n_objects:
        budget = n_objects - used
        if site < len(sites):
            cx, cy = sites[order[site]]
            at = (cx + rng.uniform(-12, 12), cy + rng.uniform(-12, 12))
        else:  # more piles than sites: put isolated objects anywhere
            at = (rng.uniform(30, _WIDTH - 30), rng.uniform(30, _HEIGHT - 30))
        template = PILE_TEMPLATES[int(rng.choice(len(PILE_TEMPLATES), p=weights))][0] if site < len(sites) else _isolated
        if budget < 2:  # every pile template but the isolated object needs two objects
            template = _isolated
        used += template(b, at, budget)
        site += 1
    # Shuffle ids so that planners cannot lean on "parents come first".
    perm = rng.permutation(len(b.categories))
    objects = []
    for new_id in range(len(b.categories)):
        old = int(np.nonzero(perm == new_id)[0][0])
        x1, y1, x2, y2 = b.boxes[old]
        box = (max(0.0, x1), max(0.0, y1), min(_WIDTH, x2), min(_HEIGHT, y2))
        objects.append(SceneObject(id=new_id, category=b.categories[old], score=1.0, bbox=tuple(round(v, 1) for v in box)))
    relations = tuple(Relation(parent=int(perm[p]), child=int(perm[c]), kind=k) for p, c, k in b.relations)
    return SceneGraph(objects=tuple(objects), relations=relations, pair_probs=None)


def generate_scenes(count: int, seed: int, min_objects: int = 3, max_objects: int = 12) -> list[SceneGraph]:
    """``count`` scenes, scene k from its own stream so that a scene does not depend on ``count``."""
    return [generate_scene(np.random.default_rng([seed, k]), None, min_objects, max_objects) for k in range(count)]
