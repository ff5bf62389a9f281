"""Procedural tableware: 15 categories, real-world sizes, plausible masses, reproducible."""

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from plugins.robots.sapien_ur5e.world.tableware import CATEGORIES, CONTAINERS, make_object

REQUIRED = ("plate", "bowl", "mug", "cup", "spoon", "fork", "knife", "apple", "banana", "orange", "lemon", "pear")

# (largest footprint radius range, mass range in kg) of real objects
PLAUSIBLE = {
    "plate": ((0.11, 0.15), (0.25, 0.9)),
    "bowl": ((0.055, 0.095), (0.15, 0.6)),
    "mug": ((0.05, 0.09), (0.15, 0.5)),
    "cup": ((0.035, 0.05), (0.06, 0.3)),
    "spoon": ((0.08, 0.11), (0.01, 0.08)),
    "fork": ((0.08, 0.11), (0.01, 0.08)),
    "knife": ((0.09, 0.13), (0.01, 0.1)),
    "apple": ((0.03, 0.05), (0.1, 0.3)),
    "banana": ((0.08, 0.11), (0.08, 0.25)),
    "orange": ((0.03, 0.045), (0.1, 0.3)),
    "lemon": ((0.03, 0.045), (0.05, 0.2)),
    "pear": ((0.03, 0.045), (0.1, 0.3)),
    "saucer": ((0.06, 0.09), (0.08, 0.4)),
    "glass": ((0.03, 0.045), (0.1, 0.5)),
    "bread": ((0.04, 0.075), (0.02, 0.2)),
}


def _mass(model):
    return sum(ConvexHull(p.astype(float)).volume for p in model.pieces) * model.density


def test_fifteen_categories_including_the_required_ones():
    assert len(CATEGORIES) == 15 and len(set(CATEGORIES)) == 15
    assert set(REQUIRED) <= set(CATEGORIES)


@pytest.mark.parametrize("category", CATEGORIES)
def test_instances_have_real_world_size_and_mass(category):
    (r_lo, r_hi), (m_lo, m_hi) = PLAUSIBLE[category]
    for seed in range(5):
        model = make_object(category, np.random.default_rng(seed))
        extent = np.abs(model.vertices[:, :2]).max()
        assert r_lo <= extent <= r_hi, f"{category} footprint {extent:.3f} m"
        assert m_lo <= _mass(model) <= m_hi, f"{category} mass {_mass(model):.3f} kg"
        assert model.vertices[:, 2].min() > -1e-4, "the object frame's origin is on the surface it stands on"
        assert 0.2 <= model.friction <= 1.0
        for piece in model.pieces:
            assert ConvexHull(piece.astype(float)).volume > 0


@pytest.mark.parametrize("category", CONTAINERS)
def test_concave_objects_are_many_convex_pieces_with_a_cavity(category):
    model = make_object(category, np.random.default_rng(3))
    assert len(model.pieces) >= 10
    assert model.floor_z < model.height
    mid = (model.floor_z + model.height) / 2
    assert model.inner_radius_at(np.array([mid]))[0] > 0.02, "there is room inside"


def test_instances_vary_and_are_reproducible():
    a = make_object("bowl", np.random.default_rng(7))
    b = make_object("bowl", np.random.default_rng(7))
    c = make_object("bowl", np.random.default_rng(8))
    assert np.array_equal(a.vertices, b.vertices) and a.color == b.color
    assert not np.isclose(a.radius, c.radius) or a.color != c.color


def test_unknown_category_is_rejected():
    with pytest.raises(ValueError, match="unknown category"):
        make_object("teapot", np.random.default_rng(0))
