"""Dining-table scene plans: which objects, and where they start before settling.

A plan is pure geometry (numpy and scipy): the env builds its actors, drops
them and lets physics settle them.  Containers are placed by Poisson disk
sampling over the table (dart throwing with per-group radii, largest first);
each placed group is one of the stacking patterns of real dining tables
(bowl on plate, nested bowls, plate stack, fruit in a bowl or on a plate,
cutlery in a bowl or mug, cup on a saucer, cutlery lying across two objects,
fruit leaning against a container) or a lone object.  A share of scenes is
*cluttered*: random objects dropped in random orientations onto a small
area, with no order (the negative samples).

Start poses keep a few millimetres of clearance between parts, so nothing
starts interpenetrating; settling closes the gaps.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from .tableware import CATEGORIES, CUTLERY, ObjectModel, make_object

__all__ = [
    "PATTERNS",
    "SCENE_SETS",
    "PlacedObject",
    "ScenePlan",
    "SceneSamplerConfig",
    "rest_height_inside",
    "sample_scene",
]

CLEARANCE = 0.004  # metres between stacked parts at the start


@dataclass
class PlacedObject:
    """An object model and its start pose on the table (world frame, table top at z = 0)."""

    model: ObjectModel
    position: np.ndarray  # (3,)
    quaternion: np.ndarray  # (4,) w x y z
    group: int = 0
    pattern: str = "single"

    @property
    def category(self) -> str:
        return self.model.category


@dataclass
class ScenePlan:
    objects: list[PlacedObject]
    mode: str  # "orderly" or "clutter"
    seed: int | None = None
    patterns: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class SceneSamplerConfig:
    """Knobs of :func:`sample_scene`.

    ``num_objects`` is an inclusive range (dataset: 8-12, robot tasks: 3-6);
    ``area`` the half extents (x, y) of the table region objects go to.
    """

    num_objects: tuple[int, int] = (8, 12)
    clutter_probability: float = 0.15
    area: tuple[float, float] = (0.23, 0.31)
    min_gap: float = 0.015
    categories: tuple[str, ...] = CATEGORIES
    pattern_weights: tuple[tuple[str, float], ...] | None = None


# --------------------------------------------------------------------------- geometry


def _quat(rotation: Rotation) -> np.ndarray:
    x, y, z, w = rotation.as_quat()
    return np.array([w, x, y, z])


def rest_height_inside(container: ObjectModel, obj: ObjectModel) -> float:
    """Lowest base height of ``obj`` (upright, coaxial) inside ``container`` without overlap.

    Uses the revolved profiles: at every height h of the object its outer
    radius must fit the container's free radius at base + h.  Above the rim
    the free radius is unbounded.
    """
    hs = np.linspace(0.0, obj.height, 24)
    r_obj = obj.outer_radius_at(hs)
    zs = np.linspace(0.0, container.height + 1e-4, 200)
    free = container.inner_radius_at(zs)
    base = container.floor_z
    for h, r in zip(hs, r_obj):
        if r <= 0:
            continue
        fits = np.nonzero(free >= r)[0]
        z_needed = zs[fits[0]] if len(fits) else container.height
        base = max(base, z_needed - h)
    return float(base)


@dataclass
class _Part:
    model: ObjectModel
    offset: np.ndarray  # position relative to the group centre, before the group's yaw
    rotation: Rotation  # orientation before the group's yaw


@dataclass
class _Group:
    pattern: str
    parts: list[_Part]
    radius: float


def _upright(model: ObjectModel, x: float = 0.0, y: float = 0.0, z: float = 0.0, yaw: float = 0.0) -> _Part:
    return _Part(model, np.array([x, y, z]), Rotation.from_euler("z", yaw))


def _draw(rng: np.random.Generator, names: tuple[str, ...], allowed: tuple[str, ...]) -> str | None:
    pool = [n for n in names if n in allowed]
    return None if not pool else pool[rng.integers(len(pool))]


# --------------------------------------------------------------------------- patterns
# Each pattern returns a group, or None when its categories are not allowed.
# ``budget`` is the most objects the group may use.


def _single(rng, allowed, budget):
    cat = _draw(rng, tuple(allowed), allowed)
    m = make_object(cat, rng)
    return _Group("single", [_upright(m, yaw=rng.uniform(0, 2 * np.pi))], m.radius)


def _bowl_on_plate(rng, allowed, budget):
    if "plate" not in allowed or "bowl" not in allowed or budget < 2:
        return None
    plate, bowl = make_object("plate", rng), make_object("bowl", rng)
    parts = [_upright(plate), _upright(bowl, z=rest_height_inside(plate, bowl) + CLEARANCE)]
    if budget >= 3 and rng.random() < 0.4:
        extra = _draw(rng, ("apple", "orange", "lemon", "spoon"), allowed)
        if extra:
            parts += _contents(rng, bowl, parts[1].offset[2], extra)
    return _Group("bowl_on_plate", parts, plate.radius)


def _nested_bowls(rng, allowed, budget):
    if "bowl" not in allowed or budget < 2:
        return None
    count = 3 if budget >= 3 and rng.random() < 0.45 else 2
    bowls = sorted((make_object("bowl", rng) for _ in range(count)), key=lambda b: -b.radius)
    # nested bowls shrink: make each a little smaller than the one below
    for k in range(1, count):
        if bowls[k].radius > bowls[k - 1].radius * 0.9:
            bowls[k] = _scaled(bowls[k], bowls[k - 1].radius * 0.82 / bowls[k].radius)
    parts, z = [_upright(bowls[0])], 0.0
    for k in range(1, count):
        z = z + rest_height_inside(bowls[k - 1], bowls[k]) + CLEARANCE
        parts.append(_upright(bowls[k], z=z))
    return _Group("nested_bowls", parts, bowls[0].radius)


def _plate_stack(rng, allowed, budget):
    cat = "plate" if "plate" in allowed else ("saucer" if "saucer" in allowed else None)
    if cat is None or budget < 2:
        return None
    count = 3 if budget >= 3 and rng.random() < 0.4 else 2
    first = make_object(cat, rng)
    # a stack is one set: copies of the bottom plate, within a few per cent
    plates = [first] + [_scaled(first, rng.uniform(0.96, 1.0)) for _ in range(count - 1)]
    parts, z = [_upright(plates[0])], 0.0
    for k in range(1, count):
        z = z + rest_height_inside(plates[k - 1], plates[k]) + CLEARANCE
        parts.append(_upright(plates[k], z=z))
    return _Group("plate_stack", parts, first.radius)


def _fruit_in_bowl(rng, allowed, budget):
    if "bowl" not in allowed or budget < 2:
        return None
    fruit = _draw(rng, ("apple", "orange", "lemon", "pear"), allowed)
    if fruit is None:
        return None
    bowl = make_object("bowl", rng)
    count = min(budget - 1, 1 + int(rng.random() < 0.3))
    parts = [_upright(bowl)]
    for k in range(count):
        parts += _contents(rng, bowl, 0.0, fruit if k == 0 else _draw(rng, ("apple", "orange", "lemon"), allowed) or fruit, above=parts[1:])
    return _Group("fruit_in_bowl", parts, bowl.radius)


def _fruit_on_plate(rng, allowed, budget):
    plate_cat = _draw(rng, ("plate", "saucer"), allowed)
    fruit_names = ("apple", "orange", "lemon", "pear", "banana", "bread")
    if plate_cat is None or budget < 2 or _draw(rng, fruit_names, allowed) is None:
        return None
    plate = make_object(plate_cat, rng)
    count = min(budget - 1, 1 + int(rng.random() < 0.35 and plate_cat == "plate"))
    parts = [_upright(plate)]
    spots = [np.zeros(2)] if count == 1 else [np.array([-0.045, 0.0]), np.array([0.05, 0.0])]
    for spot in spots:
        m = make_object(_draw(rng, fruit_names, allowed), rng)
        if count > 1 and m.category in ("banana", "bread"):
            m = make_object(_draw(rng, ("apple", "orange", "lemon"), allowed) or "apple", rng)
        parts.append(_upright(m, x=spot[0], y=spot[1], z=plate.floor_z + CLEARANCE, yaw=rng.uniform(0, 2 * np.pi)))
    return _Group("fruit_on_plate", parts, plate.radius)


def _cutlery_in_container(rng, allowed, budget):
    holder = _draw(rng, ("bowl", "mug", "cup", "bowl"), allowed)
    tool = _draw(rng, CUTLERY, allowed)
    if holder is None or tool is None or budget < 2:
        return None
    container = make_object(holder, rng)
    return _Group("cutlery_in_" + holder, [_upright(container), _leaning_in(rng, container, 0.0, make_object(tool, rng))], container.radius + 0.07)


def _cup_on_saucer(rng, allowed, budget):
    cup = _draw(rng, ("cup", "mug"), allowed)
    if "saucer" not in allowed or cup is None or budget < 2:
        return None
    saucer, vessel = make_object("saucer", rng), make_object(cup, rng)
    parts = [_upright(saucer), _upright(vessel, z=rest_height_inside(saucer, vessel) + CLEARANCE, yaw=rng.uniform(0, 2 * np.pi))]
    if budget >= 3 and rng.random() < 0.3 and "spoon" in allowed:
        spoon = make_object("spoon", rng)
        parts.append(_upright(spoon, y=saucer.radius * 0.75, z=saucer.floor_z + CLEARANCE + 0.004, yaw=rng.uniform(-0.3, 0.3)))
    return _Group("cup_on_saucer", parts, saucer.radius)


def _cutlery_across(rng, allowed, budget):
    tool = _draw(rng, ("knife", "fork", "spoon", "knife"), allowed)
    first = _draw(rng, ("bowl", "mug", "cup", "glass", "bowl"), allowed)
    if tool is None or first is None or budget < 2:
        return None
    utensil = make_object(tool, rng)
    a = make_object(first, rng)
    length = 2 * utensil.radius
    if budget >= 3 and rng.random() < 0.6:
        second = _draw(rng, ("bowl", "mug", "cup", "glass", "plate"), allowed)
        b = make_object(second, rng)
        # the near rims a few centimetres apart, the utensil's ends over both
        near_gap = rng.uniform(0.04, min(0.08, length * 0.45))
        xa, xb = -(near_gap / 2 + a.radius), near_gap / 2 + b.radius
        top = max(a.height, b.height)
        parts = [_upright(a, x=xa), _upright(b, x=xb), _upright(utensil, z=top + CLEARANCE + 0.002, yaw=rng.uniform(-0.15, 0.15))]
        return _Group("cutlery_across_two", parts, max(-xa + a.radius, xb + b.radius, utensil.radius))
    # one end on the container, the other on the table
    parts = [_upright(a), _resting_on_rim(a, utensil)]
    return _Group("cutlery_across_table", parts, a.radius + length)


def _fruit_leaning(rng, allowed, budget):
    holder = _draw(rng, ("bowl", "mug", "glass", "plate", "cup"), allowed)
    fruit = _draw(rng, ("banana", "lemon", "bread"), allowed)
    if holder is None or fruit is None or budget < 2:
        return None
    a, f = make_object(holder, rng), make_object(fruit, rng)
    part = _resting_on_rim(a, f)
    return _Group("fruit_leaning", [_upright(a), part], a.radius + 2 * f.radius)


def _resting_on_rim(a: ObjectModel, obj: ObjectModel) -> _Part:
    """An elongated object (lying along its local x) with one end over ``a``'s rim and the other on the table."""
    half = obj.radius
    sin_t = min(0.95 * a.height / (2 * half), np.sin(0.9))
    tilt = float(np.arcsin(sin_t))
    high_x = a.radius * 0.7
    x_c = high_x + np.cos(tilt) * half
    z_c = a.height + CLEARANCE - sin_t * half
    # Rotation about y by +tilt lowers the +x end: the -x end lies over the rim
    return _Part(obj, np.array([x_c, 0.0, z_c]), Rotation.from_euler("y", tilt))


PATTERNS: dict[str, tuple[Callable, float]] = {
    "bowl_on_plate": (_bowl_on_plate, 1.2),
    "nested_bowls": (_nested_bowls, 1.0),
    "plate_stack": (_plate_stack, 0.8),
    "fruit_in_bowl": (_fruit_in_bowl, 1.0),
    "fruit_on_plate": (_fruit_on_plate, 0.9),
    "cutlery_in_container": (_cutlery_in_container, 1.1),
    "cup_on_saucer": (_cup_on_saucer, 0.7),
    "cutlery_across": (_cutlery_across, 1.0),
    "fruit_leaning": (_fruit_leaning, 0.6),
    "single": (_single, 0.6),
}


# Named scene sets: which categories a scene may use and how often each pattern is drawn.
# "random" is the sampler's own mix over every category (plates, saucers, glasses, bread...).
# "paper" follows the paper's robot experiment (Sec. IV-E, Fig. 8): "bowls, mugs, tableware, and
# fruits, that are stacked on the operating table in an orderly manner" -- no plates or saucers,
# and the draw favours stacks (things in bowls and mugs, nests) over lone objects.
SCENE_SETS: dict[str, dict] = {
    "random": {},
    "paper": {
        "categories": ("bowl", "mug", "spoon", "fork", "knife", "apple", "banana", "orange", "lemon", "pear"),
        "pattern_weights": (("nested_bowls", 1.0), ("fruit_in_bowl", 1.2), ("cutlery_in_container", 1.2),
                            ("cutlery_across", 0.5), ("fruit_leaning", 0.3), ("single", 0.2)),
    },
}


def _scaled(model: ObjectModel, s: float) -> ObjectModel:
    """A uniformly scaled copy (profiles, pieces and mesh)."""
    return ObjectModel(
        category=model.category, pieces=[p * np.float32(s) for p in model.pieces], vertices=model.vertices * np.float32(s),
        triangles=model.triangles, color=model.color, density=model.density, friction=model.friction,
        height=model.height * s, radius=model.radius * s,
        profile_z=None if model.profile_z is None else model.profile_z * s,
        outer_r=None if model.outer_r is None else model.outer_r * s,
        inner_r=None if model.inner_r is None else model.inner_r * s,
        floor_z=model.floor_z * s, dims={k: v * s for k, v in model.dims.items()}, symmetry=model.symmetry,
    )


def _contents(rng, container: ObjectModel, base_z: float, category: str, above: list[_Part] = ()) -> list[_Part]:
    """One object inside ``container`` standing at ``base_z``."""
    m = make_object(category, rng)
    if category in CUTLERY:
        return [_leaning_in(rng, container, base_z, m)]
    z = base_z + rest_height_inside(container, m) + CLEARANCE
    # later fruit go on top of earlier ones: they settle into the gaps
    for part in above:
        z = max(z, part.offset[2] + part.model.height + CLEARANCE)
    offset = rng.uniform(-0.3, 0.3, 2) * max(container.dims.get("base_radius", container.radius) - m.radius * 0.5, 0.0)
    return [_Part(m, np.array([offset[0], offset[1], z]), Rotation.from_euler("z", rng.uniform(0, 2 * np.pi)))]


def _leaning_in(rng, container: ObjectModel, base_z: float, utensil: ObjectModel) -> _Part:
    """A utensil with its head on the container's floor and its handle over the rim."""
    inner_rim = float(container.inner_radius_at(np.array([container.height - 1e-4]))[0])
    floor = base_z + container.floor_z + 0.006
    run = inner_rim * 1.5
    tilt = np.arctan2(container.height + base_z - floor + 0.012, run)
    # the head (local +x) points down towards -x, the handle rises over the +x rim
    rot = Rotation.from_euler("y", -tilt) * Rotation.from_euler("z", np.pi)
    head_end = np.array([-inner_rim * 0.5, 0.0, floor])
    direction = rot.apply([1.0, 0.0, 0.0])
    centre = head_end - direction * utensil.radius
    return _Part(utensil, centre, rot)


# --------------------------------------------------------------------------- sampling


def _poisson_place(rng, groups: list[_Group], area, min_gap) -> list[tuple[_Group, np.ndarray]]:
    """Dart-throwing Poisson disk placement with per-group radii, largest first."""
    placed: list[tuple[_Group, np.ndarray]] = []
    for g in sorted(groups, key=lambda g: -g.radius):
        lo = -np.asarray(area) + g.radius * 0.6
        hi = np.asarray(area) - g.radius * 0.6
        if np.any(hi <= lo):
            continue
        for _ in range(120):
            c = rng.uniform(lo, hi)
            if all(np.linalg.norm(c - pc) >= g.radius + pg.radius + min_gap for pg, pc in placed):
                placed.append((g, c))
                break
    return placed


def _clutter(rng, count: int, allowed: tuple[str, ...]) -> list[PlacedObject]:
    """Random objects in random orientations dropped as a low pile over a small area: no order.

    Each object's bounding sphere starts clear of the ones already placed
    (lowest free height at a random spot), so the pile falls together
    instead of starting interlocked.
    """
    objs: list[PlacedObject] = []
    spheres: list[tuple[np.ndarray, float]] = []
    centre = rng.uniform(-0.08, 0.08, 2)
    for k in range(count):
        m = make_object(allowed[rng.integers(len(allowed))], rng)
        rot = Rotation.random(random_state=int(rng.integers(2**31)))
        local_centre = (m.vertices.min(axis=0) + m.vertices.max(axis=0)) / 2
        radius = float(np.linalg.norm(m.vertices - local_centre, axis=1).max())
        xy = centre + rng.uniform(-0.15, 0.15, 2)
        z = radius + 0.003
        for c, r in sorted(spheres, key=lambda cr: cr[0][2]):
            if np.linalg.norm(np.array([xy[0], xy[1], z]) - c) < r + radius + 0.003:
                z = max(z, c[2] + np.sqrt(max((r + radius + 0.003) ** 2 - np.sum((c[:2] - xy) ** 2), 0.0)))
        world_centre = np.array([xy[0], xy[1], z])
        spheres.append((world_centre, radius))
        objs.append(PlacedObject(m, world_centre - rot.apply(local_centre), _quat(rot), group=k, pattern="clutter"))
    return objs


def sample_scene(rng: np.random.Generator, config: SceneSamplerConfig = SceneSamplerConfig(), seed: int | None = None,
                 clutter: bool | None = None) -> ScenePlan:
    """A scene plan with a number of objects in ``config.num_objects``.

    ``clutter`` forces a cluttered (True) or orderly (False) scene; None draws
    it with ``config.clutter_probability``.
    """
    lo, hi = config.num_objects
    count = int(rng.integers(lo, hi + 1))
    allowed = tuple(config.categories)
    drawn = rng.random() < config.clutter_probability
    if drawn if clutter is None else clutter:
        return ScenePlan(_clutter(rng, count, allowed), "clutter", seed, ["clutter"])
    weights = dict(config.pattern_weights) if config.pattern_weights else {k: w for k, (_, w) in PATTERNS.items()}
    names = [n for n in PATTERNS if weights.get(n, 0) > 0]
    probs = np.array([weights[n] for n in names], dtype=float)
    probs /= probs.sum()
    objects: list[PlacedObject] = []
    patterns: list[str] = []
    group_id = 0
    for _attempt in range(8):
        remaining = count - len(objects)
        if remaining <= 0:
            break
        groups: list[_Group] = []
        budget = remaining
        tries = 0
        while budget > 0 and tries < 50:
            tries += 1
            name = names[rng.choice(len(names), p=probs)]
            group = PATTERNS[name][0](rng, allowed, budget)
            if group is None or len(group.parts) > budget:
                continue
            groups.append(group)
            budget -= len(group.parts)
        taken = _poisson_place(rng, groups, config.area, config.min_gap)
        # what did not fit is retried with other (often smaller) groups around the ones placed
        placed_centres = [(o.position[:2], o.model.radius) for o in objects]
        for g, c in taken:
            if any(np.linalg.norm(c - pc) < g.radius + pr + config.min_gap for pc, pr in placed_centres):
                continue
            yaw = Rotation.from_euler("z", rng.uniform(0, 2 * np.pi))
            for part in g.parts:
                pos = yaw.apply(part.offset) + np.array([c[0], c[1], 0.0])
                objects.append(PlacedObject(part.model, pos, _quat(yaw * part.rotation), group=group_id, pattern=g.pattern))
            placed_centres.append((c, g.radius))
            patterns.append(g.pattern)
            group_id += 1
        if len(objects) >= count:
            break
    # top up with small lone objects in the gaps, so the count is what was asked
    small = [c for c in allowed if c not in ("plate", "bowl", "saucer")] or list(allowed)
    placed_centres = [(o.position[:2], o.model.radius) for o in objects]
    lo_xy, hi_xy = -np.asarray(config.area), np.asarray(config.area)
    for _ in range(3 * count):
        if len(objects) >= count:
            break
        m = make_object(small[rng.integers(len(small))], rng)
        for _dart in range(150):
            c = rng.uniform(lo_xy + m.radius * 0.6, hi_xy - m.radius * 0.6)
            if all(np.linalg.norm(c - pc) >= m.radius + pr + config.min_gap for pc, pr in placed_centres):
                yaw = Rotation.from_euler("z", rng.uniform(0, 2 * np.pi))
                objects.append(PlacedObject(m, np.array([c[0], c[1], 0.0]), _quat(yaw), group=group_id, pattern="single"))
                placed_centres.append((c, m.radius))
                patterns.append("single")
                group_id += 1
                break
    return ScenePlan(objects, "orderly", seed, patterns)


def pattern_plan(pattern: str, rng: np.random.Generator, categories: tuple[str, ...] = CATEGORIES, budget: int = 3,
                 centre: tuple[float, float] = (0.0, 0.0), yaw: float = 0.0) -> ScenePlan | None:
    """A scene of one pattern group (hand-built scenes with known answers); None if the pattern cannot use ``categories``."""
    group = PATTERNS[pattern][0](rng, tuple(categories), budget)
    if group is None:
        return None
    return plan_from_parts([(part.model, part.offset, part.rotation) for part in group.parts], centre, yaw, group.pattern)


def plan_from_parts(parts: list[tuple[ObjectModel, np.ndarray, Rotation]], centre=(0.0, 0.0), yaw: float = 0.0, pattern: str = "custom") -> ScenePlan:
    """A plan from explicit (model, offset, rotation) parts around ``centre``."""
    turn = Rotation.from_euler("z", yaw)
    objects = [
        PlacedObject(m, turn.apply(np.asarray(off, dtype=float)) + np.array([centre[0], centre[1], 0.0]), _quat(turn * rot), 0, pattern)
        for m, off, rot in parts
    ]
    return ScenePlan(objects, "orderly", None, [pattern])


def upright(model: ObjectModel, x: float = 0.0, y: float = 0.0, z: float = 0.0, yaw: float = 0.0) -> tuple[ObjectModel, np.ndarray, Rotation]:
    """A (model, offset, rotation) part standing upright, for :func:`plan_from_parts`."""
    part = _upright(model, x, y, z, yaw)
    return part.model, part.offset, part.rotation
