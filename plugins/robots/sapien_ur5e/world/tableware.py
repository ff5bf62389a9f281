"""Procedural tableware and fruit: geometry, mass and friction for 15 categories.

Nothing here is downloaded.  Each instance is described by an
:class:`ObjectModel` in its own frame (origin at the centre of the footprint
on the surface it stands on, z up): a list of convex collision pieces, one
triangle mesh for rendering and amodal masks, colour, density and friction.
Concave objects (plate, bowl, mug, cup, glass, saucer) are many convex pieces
on one actor: a base disc plus wall segments cut around the axis, so that a
spoon can lie inside a bowl and bowls can nest.

Dimensions are those of real tableware (a dinner plate is 25-28 cm across, a
cereal bowl 14-17 cm, a mug 8 cm wide and 9.5 cm tall, ...) with per-instance
variation in size, proportions and colour drawn from a numpy Generator, so a
seed reproduces the instance.

This module needs numpy and scipy only; :mod:`.actors` builds the models as
SAPIEN actors.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import ConvexHull

from executive.vocabulary import categories_of_kind

from .. import SIMULATED_CATEGORIES

__all__ = [
    "CATEGORIES",
    "CONTAINERS",
    "CUTLERY",
    "FRUIT",
    "MAX_OBJECT_HEIGHT",
    "ObjectModel",
    "make_object",
]

CATEGORIES = SIMULATED_CATEGORIES
CONTAINERS = categories_of_kind("plate-like", "container", among=CATEGORIES)
CUTLERY = categories_of_kind("cutlery", among=CATEGORIES)
FRUIT = categories_of_kind("fruit", "food", among=CATEGORIES)  # modelled alike: small rigid bodies
MAX_OBJECT_HEIGHT = 0.25  # m: the tallest stack on a dining table; anything higher is the robot itself

# kg/m^3; ceramic shells, stainless steel, fruit flesh
_CERAMIC = 2300.0
_GLASS = 2500.0
_STEEL = 7800.0


@dataclass
class ObjectModel:
    """One procedural object instance in its own frame (z up, base at z = 0)."""

    category: str
    pieces: list[np.ndarray]  # convex collision pieces, each (k, 3) float32
    vertices: np.ndarray  # visual mesh (n, 3) float32
    triangles: np.ndarray  # (m, 3) uint32
    color: tuple[float, float, float, float]
    density: float
    friction: float
    height: float  # top of the object above its base
    radius: float  # radius of the footprint's bounding circle
    # surfaces of revolution: outer radius and inner (cavity) radius as
    # functions of height, sampled at profile_z; used to nest and stack
    profile_z: np.ndarray | None = None
    outer_r: np.ndarray | None = None
    inner_r: np.ndarray | None = None
    floor_z: float = 0.0  # top of the inside floor (containers) or top surface
    dims: dict = field(default_factory=dict)
    # which rotations leave the object looking the same: "z" (revolved about
    # its upright axis), "x" (revolved, lying along x), "sphere" (round
    # fruit), or None; the lift test does not count those as tipping
    symmetry: str | None = None

    @property
    def is_container(self) -> bool:
        return self.category in CONTAINERS

    def outer_radius_at(self, z: np.ndarray) -> np.ndarray:
        """Outer radius at height z (0 outside [0, height])."""
        if self.profile_z is None:
            return np.where((z >= 0) & (z <= self.height), self.radius, 0.0)
        return np.interp(z, self.profile_z, self.outer_r, left=0.0, right=0.0)

    def inner_radius_at(self, z: np.ndarray) -> np.ndarray:
        """Radius of the free space inside at height z (inf above the rim, 0 below the floor)."""
        z = np.asarray(z, dtype=float)
        if self.inner_r is None:
            return np.where(z >= self.height, np.inf, 0.0)
        r = np.interp(z, self.profile_z, self.inner_r)
        r = np.where(z < self.floor_z, 0.0, r)
        return np.where(z > self.height, np.inf, r)


# --------------------------------------------------------------------------- meshes


def _lathe(profile: np.ndarray, segments: int) -> tuple[np.ndarray, np.ndarray]:
    """Revolve a (r, z) polyline around z into a closed-ish triangle mesh."""
    angles = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    r, z = profile[:, 0], profile[:, 1]
    verts = np.stack(
        [r[None, :] * np.cos(angles)[:, None], r[None, :] * np.sin(angles)[:, None], np.broadcast_to(z, (segments, len(z)))],
        axis=-1,
    ).reshape(-1, 3)
    n = len(profile)
    tris = []
    for a in range(segments):
        b = (a + 1) % segments
        for k in range(n - 1):
            p00, p01 = a * n + k, a * n + k + 1
            p10, p11 = b * n + k, b * n + k + 1
            tris.append((p00, p10, p11))
            tris.append((p00, p11, p01))
    return verts.astype(np.float32), np.asarray(tris, dtype=np.uint32)


def _hull_mesh(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    hull = ConvexHull(points)
    tris = hull.simplices.copy()
    # orient faces outward so rendering normals point away from the centre
    centre = points.mean(axis=0)
    for t in tris:
        a, b, c = points[t]
        if np.dot(np.cross(b - a, c - a), a - centre) < 0:
            t[1], t[2] = t[2], t[1]
    return points.astype(np.float32), tris.astype(np.uint32)


def _merge(meshes: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    verts, tris, offset = [], [], 0
    for v, t in meshes:
        verts.append(v)
        tris.append(t + offset)
        offset += len(v)
    return np.concatenate(verts).astype(np.float32), np.concatenate(tris).astype(np.uint32)


def _ring(radius: float, z: float, n: int = 16, a0: float = 0.0, a1: float = 2 * np.pi, endpoint=False) -> np.ndarray:
    a = np.linspace(a0, a1, n, endpoint=endpoint)
    return np.stack([radius * np.cos(a), radius * np.sin(a), np.full_like(a, z)], axis=1)


def _shell_pieces(z: np.ndarray, outer: np.ndarray, inner: np.ndarray, floor_z: float, base_r: float, segments: int, bands: int) -> list[np.ndarray]:
    """Convex pieces of a shell of revolution: a base disc plus wall segments."""
    pieces = [np.concatenate([_ring(max(base_r, 1e-3), 0.0), _ring(max(base_r, 1e-3), floor_z)])]
    zs = np.linspace(floor_z, z[-1], bands + 1)
    ro = np.interp(zs, z, outer)
    ri = np.interp(zs, z, inner)
    # the lowest band starts at the base so there is no gap between floor and wall
    ro0 = np.interp(0.0, z, outer)
    step = 2 * np.pi / segments
    for s in range(segments):
        a0, a1 = s * step, (s + 1) * step
        for k in range(bands):
            pts = []
            for zz, o, i in ((zs[k] if k else 0.0, ro[k] if k else ro0, ri[k]), (zs[k + 1], ro[k + 1], ri[k + 1])):
                for a in (a0, a1):
                    c, sn = np.cos(a), np.sin(a)
                    pts.append((o * c, o * sn, zz))
                    pts.append((i * c, i * sn, max(zz, floor_z)))
            pieces.append(np.asarray(pts))
    return pieces


def _color(rng: np.random.Generator, base: tuple[float, float, float], jitter: float = 0.08) -> tuple[float, float, float, float]:
    rgb = np.clip(np.asarray(base) + rng.uniform(-jitter, jitter, 3), 0.02, 0.98)
    return (float(rgb[0]), float(rgb[1]), float(rgb[2]), 1.0)


_CERAMIC_COLORS = ((0.93, 0.93, 0.9), (0.85, 0.88, 0.93), (0.55, 0.7, 0.85), (0.9, 0.8, 0.6), (0.75, 0.3, 0.25), (0.4, 0.55, 0.4), (0.2, 0.25, 0.4))


def _ceramic_color(rng: np.random.Generator) -> tuple[float, float, float, float]:
    return _color(rng, _CERAMIC_COLORS[rng.integers(len(_CERAMIC_COLORS))], 0.05)


# --------------------------------------------------------------------------- containers


def _vessel(category: str, rng: np.random.Generator, *, rim_r: float, base_r: float, height: float, wall: float, floor: float,
            curve: float, segments: int, bands: int, density: float, friction: float, color) -> ObjectModel:
    """A bowl-like shell: outer radius grows from base_r to rim_r with a curved profile."""
    n = 12
    t = np.linspace(0.0, 1.0, n)
    z = t * height
    outer = base_r + (rim_r - base_r) * (t ** curve)
    inner = np.maximum(outer - wall, 0.0)
    floor_z = floor
    # visual profile: outer bottom -> outer wall -> rim -> inner wall -> inner floor
    inner_z = np.maximum(z[::-1], floor_z)
    profile = np.concatenate([
        [[0.0, 0.0]],
        np.stack([outer, z], axis=1),
        np.stack([inner[::-1], inner_z], axis=1),
        [[0.0, floor_z]],
    ])
    verts, tris = _lathe(profile, 32)
    pieces = _shell_pieces(z, outer, inner, floor_z, base_r, segments, bands)
    return ObjectModel(
        category=category, pieces=[p.astype(np.float32) for p in pieces], vertices=verts, triangles=tris,
        color=color, density=density, friction=friction, height=height, radius=rim_r,
        profile_z=z, outer_r=outer, inner_r=inner, floor_z=floor_z,
        dims={"rim_radius": rim_r, "base_radius": base_r, "height": height, "wall": wall}, symmetry="z",
    )


def _plate(rng: np.random.Generator, saucer: bool = False) -> ObjectModel:
    s = rng.uniform(0.9, 1.1)
    rim_r = (0.075 if saucer else 0.13) * s
    height = (0.016 if saucer else 0.022) * rng.uniform(0.85, 1.2)
    base_r = rim_r * rng.uniform(0.55, 0.7)
    return _vessel(
        "saucer" if saucer else "plate", rng, rim_r=rim_r, base_r=base_r, height=height, wall=0.005, floor=0.006,
        curve=1.0, segments=16, bands=1, density=_CERAMIC, friction=0.5, color=_ceramic_color(rng),
    )


def _bowl(rng: np.random.Generator) -> ObjectModel:
    rim_r = rng.uniform(0.06, 0.085)
    height = rim_r * rng.uniform(0.7, 0.95)
    base_r = rim_r * rng.uniform(0.45, 0.6)
    return _vessel(
        "bowl", rng, rim_r=rim_r, base_r=base_r, height=height, wall=0.006, floor=0.007,
        curve=rng.uniform(0.55, 0.8), segments=14, bands=2, density=_CERAMIC, friction=0.5, color=_ceramic_color(rng),
    )


def _mug_like(category: str, rng: np.random.Generator) -> ObjectModel:
    if category == "mug":
        rim_r = rng.uniform(0.038, 0.045)
        height = rng.uniform(0.085, 0.105)
        base_r = rim_r * rng.uniform(0.95, 1.0)
        wall, floor, density, color = 0.006, 0.008, _CERAMIC, _ceramic_color(rng)
    elif category == "cup":
        rim_r = rng.uniform(0.037, 0.045)
        height = rng.uniform(0.06, 0.075)
        base_r = rim_r * rng.uniform(0.6, 0.72)
        wall, floor, density, color = 0.004, 0.006, _CERAMIC, _ceramic_color(rng)
    else:  # glass tumbler
        rim_r = rng.uniform(0.032, 0.04)
        height = rng.uniform(0.09, 0.12)
        base_r = rim_r * rng.uniform(0.82, 0.92)
        wall, floor, density = 0.003, 0.012, _GLASS
        color = _color(rng, (0.75, 0.86, 0.9), 0.04)
    model = _vessel(
        category, rng, rim_r=rim_r, base_r=base_r, height=height, wall=wall, floor=floor,
        curve=1.0, segments=12, bands=1, density=density, friction=0.5, color=color,
    )
    if category == "mug":
        # a D-shaped handle on +x: three convex bars
        hr = height * rng.uniform(0.28, 0.34)  # half height of the handle loop
        out = rng.uniform(0.022, 0.03)
        zc = height * 0.52
        th = 0.006
        pts = [
            (rim_r - 0.002, zc + hr), (rim_r + out, zc + hr * 0.8), (rim_r + out, zc - hr * 0.8), (rim_r - 0.002, zc - hr),
        ]
        handle_meshes = []
        for (x0, z0), (x1, z1) in zip(pts[:-1], pts[1:]):
            d = np.array([x1 - x0, z1 - z0]) / np.hypot(x1 - x0, z1 - z0)
            nx, nz = -d[1] * th, d[0] * th
            ends = ((x0 + nx, z0 + nz), (x0 - nx, z0 - nz), (x1 + nx, z1 + nz), (x1 - nx, z1 - nz))
            piece = np.asarray([(x, y, zz) for x, zz in ends for y in (-th, th)])
            model.pieces.append(piece.astype(np.float32))
            handle_meshes.append(_hull_mesh(piece))
        model.vertices, model.triangles = _merge([(model.vertices, model.triangles)] + handle_meshes)
        model.radius = rim_r + out + th
        model.symmetry = None
    return model


# --------------------------------------------------------------------------- cutlery


def _flat_piece(x0: float, x1: float, w0: float, w1: float, thickness: float, z0: float = 0.0) -> np.ndarray:
    """A tapered flat bar along x from x0 (width w0) to x1 (width w1)."""
    return np.asarray([(x, y * w / 2, z0 + zz) for x, w in ((x0, w0), (x1, w1)) for y in (-1, 1) for zz in (0.0, thickness)])


def _cutlery(category: str, rng: np.random.Generator) -> ObjectModel:
    length = {"spoon": 0.18, "fork": 0.19, "knife": 0.22}[category] * rng.uniform(0.92, 1.08)
    thick = 0.0045  # thicker than real steel so thin shapes do not tunnel in the solver
    handle_w = rng.uniform(0.011, 0.016)
    pieces = []
    x_end = length / 2
    if category == "spoon":
        head_len = length * 0.3
        head_w = head_len * rng.uniform(0.55, 0.7)
        xh = x_end - head_len
        pieces.append(_flat_piece(-x_end, xh - 0.004, handle_w, handle_w * 0.6, thick))
        a = np.linspace(0, 2 * np.pi, 14, endpoint=False)
        ell = np.stack([xh + head_len / 2 + head_len / 2 * np.cos(a), head_w / 2 * np.sin(a)], axis=1)
        head = np.concatenate([np.c_[ell, np.zeros(len(a))], np.c_[ell[:, 0], ell[:, 1] * 0.7, np.full(len(a), thick * 1.6)]])
        pieces.append(head)
    elif category == "fork":
        head_len = length * 0.28
        head_w = rng.uniform(0.022, 0.027)
        xh = x_end - head_len
        pieces.append(_flat_piece(-x_end, xh, handle_w, handle_w * 0.55, thick))
        pieces.append(_flat_piece(xh, xh + head_len * 0.4, handle_w * 0.55, head_w, thick))
        pieces.append(_flat_piece(xh + head_len * 0.4, x_end, head_w, head_w * 0.9, thick))
    else:
        blade_len = length * 0.55
        blade_w = rng.uniform(0.018, 0.024)
        xb = x_end - blade_len
        pieces.append(_flat_piece(-x_end, xb, handle_w * 1.1, handle_w, thick * 1.3))
        pieces.append(_flat_piece(xb, x_end - 0.01, blade_w, blade_w * 0.8, thick * 0.8))
        pieces.append(_flat_piece(x_end - 0.01, x_end, blade_w * 0.8, 0.004, thick * 0.8))
    verts, tris = _merge([_hull_mesh(p) for p in pieces])
    color = _color(rng, (0.78, 0.78, 0.8), 0.04) if rng.random() < 0.8 else _color(rng, (0.25, 0.2, 0.18), 0.05)
    height = float(max(p[:, 2].max() for p in pieces))
    return ObjectModel(
        category=category, pieces=[p.astype(np.float32) for p in pieces], vertices=verts, triangles=tris, color=color,
        density=_STEEL * 0.45, friction=0.4, height=height, radius=length / 2, floor_z=height,
        dims={"length": length},
    )


# --------------------------------------------------------------------------- fruit


def _revolved_solid(category: str, rng: np.random.Generator, z: np.ndarray, r: np.ndarray, color, density: float,
                    friction: float, lying: bool = False) -> ObjectModel:
    """A convex fruit from a (r, z) profile; ``lying`` turns its axis along x (a lemon on its side)."""
    verts, tris = _lathe(np.stack([r, z], axis=1), 20)
    pts = verts.astype(np.float64)
    if lying:
        half = z[-1] / 2
        rmax = r.max()
        pts = np.stack([pts[:, 2] - half, pts[:, 1], pts[:, 0] + rmax], axis=1)
        verts = pts.astype(np.float32)
        tris = tris[:, [0, 2, 1]]
        height, radius = 2 * rmax, half
        pz, po = None, None
    else:
        height, radius = float(z[-1]), float(r.max())
        pz, po = z, r
    model = ObjectModel(
        category=category, pieces=[pts.astype(np.float32)], vertices=verts, triangles=tris, color=color, density=density,
        friction=friction, height=float(height), radius=float(radius), profile_z=pz, outer_r=po, floor_z=float(height),
        symmetry="x" if lying else ("sphere" if category in ("apple", "orange") else "z"),
    )
    if lying:
        model.radius = float(max(radius, r.max()))
    return model


def _fruit(category: str, rng: np.random.Generator) -> ObjectModel:
    t = np.linspace(0.0, np.pi, 13)
    if category == "orange":
        rad = rng.uniform(0.035, 0.042)
        return _revolved_solid(category, rng, rad * (1 - np.cos(t)) * 0.96, rad * np.sin(t) + 1e-4,
                               _color(rng, (0.95, 0.55, 0.1), 0.05), 900.0, 0.7)
    if category == "apple":
        rad = rng.uniform(0.035, 0.042)
        r = rad * np.sin(t) * (1 + 0.12 * np.sin(t) * (t > np.pi / 2)) + 1e-4
        base = _color(rng, (0.8, 0.15, 0.12), 0.08) if rng.random() < 0.7 else _color(rng, (0.5, 0.75, 0.2), 0.08)
        return _revolved_solid(category, rng, rad * (1 - np.cos(t)) * 0.9, r, base, 800.0, 0.6)
    if category == "lemon":
        half = rng.uniform(0.032, 0.04)
        rad = half * rng.uniform(0.68, 0.78)
        r = rad * np.sin(t) ** 0.8 + 1e-4
        return _revolved_solid(category, rng, half * (1 - np.cos(t)), r, _color(rng, (0.95, 0.88, 0.2), 0.05), 900.0, 0.6, lying=True)
    if category == "bread":
        half = rng.uniform(0.05, 0.07)
        rad = rng.uniform(0.03, 0.038)
        r = rad * np.sin(t) ** 0.6 + 1e-4
        model = _revolved_solid(category, rng, half * (1 - np.cos(t)), r, _color(rng, (0.78, 0.55, 0.28), 0.06), 250.0, 0.8, lying=True)
        # flatten the bottom half so the roll sits like bread
        for arr in (model.vertices, model.pieces[0]):
            arr[:, 2] = np.where(arr[:, 2] < rad, rad - (rad - arr[:, 2]) * 0.6, arr[:, 2]) - rad * 0.4
        model.height = float(model.vertices[:, 2].max())
        model.floor_z = model.height
        return model
    if category == "pear":
        # a large bulb below a small one, joined by their common tangent cone
        rad = rng.uniform(0.032, 0.038)
        top = rad * rng.uniform(0.55, 0.65)
        zc1, zc2 = rad, rad * rng.uniform(2.0, 2.3)
        zz = np.linspace(0.0, zc2 + top, 17)
        c1 = np.sqrt(np.clip(rad**2 - (zz - zc1) ** 2, 0, None))
        c2 = np.sqrt(np.clip(top**2 - (zz - zc2) ** 2, 0, None))
        cone = np.where((zz > zc1) & (zz < zc2), rad + (top - rad) * (zz - zc1) / (zc2 - zc1), 0.0)
        r = np.maximum(np.maximum(c1, c2), cone) + 1e-4
        return _revolved_solid(category, rng, zz, r, _color(rng, (0.7, 0.78, 0.25), 0.08), 850.0, 0.6)
    if category == "banana":
        return _banana(rng)
    raise ValueError(f"not a fruit category: {category}")


def _banana(rng: np.random.Generator) -> ObjectModel:
    length = rng.uniform(0.17, 0.21)
    bend = rng.uniform(0.5, 0.8)  # radians of arc
    rad = rng.uniform(0.016, 0.019)
    R = length / bend
    segs = 4
    arc = np.linspace(-bend / 2, bend / 2, segs * 3 + 1)
    centres = np.stack([R * np.sin(arc), R * (1 - np.cos(arc)), np.full_like(arc, rad)], axis=1)
    centres[:, 1] -= centres[:, 1].mean()
    taper = rad * (0.55 + 0.45 * np.cos(np.linspace(-np.pi / 2, np.pi / 2, len(arc))))
    rings = []
    for c, a, rr in zip(centres, arc, taper):
        k = np.linspace(0, 2 * np.pi, 10, endpoint=False)
        # ring in the plane perpendicular to the arc tangent (tangent is (cos a, sin a, 0))
        normal = np.array([-np.sin(a), np.cos(a), 0.0])
        ring = c + rr * (np.cos(k)[:, None] * normal + np.sin(k)[:, None] * np.array([0.0, 0.0, 1.0]))
        rings.append(ring)
    pieces = [np.concatenate(rings[i * 3:(i + 1) * 3 + 1]) for i in range(segs)]
    verts, tris = _merge([_hull_mesh(p) for p in pieces])
    lo = min(p[:, 2].min() for p in pieces)
    pieces = [p - [0, 0, lo] for p in pieces]
    verts = (verts - np.asarray([0, 0, lo], dtype=np.float32)).astype(np.float32)
    return ObjectModel(
        category="banana", pieces=[p.astype(np.float32) for p in pieces], vertices=verts, triangles=tris,
        color=_color(rng, (0.95, 0.82, 0.25), 0.05), density=950.0, friction=0.6,
        height=float(2 * rad), radius=float(length / 2), floor_z=float(2 * rad), dims={"length": length},
    )


def make_object(category: str, rng: np.random.Generator) -> ObjectModel:
    """A new instance of ``category`` drawn from ``rng``."""
    if category in ("plate", "saucer"):
        return _plate(rng, saucer=category == "saucer")
    if category == "bowl":
        return _bowl(rng)
    if category in ("mug", "cup", "glass"):
        return _mug_like(category, rng)
    if category in CUTLERY:
        return _cutlery(category, rng)
    if category in FRUIT:
        return _fruit(category, rng)
    raise ValueError(f"unknown category {category!r} (known: {', '.join(CATEGORIES)})")
