"""One vocabulary: plugin kinds and tableware categories are defined once, in executive/vocabulary.py."""

from __future__ import annotations

import pytest

from executive import plugins
from executive.bus import keys
from executive.vocabulary import (CATEGORY_KINDS, NODE_KINDS, OBJECT_KINDS, PAPER_CATEGORIES, PLUGIN_KINDS,
                                  categories_of_kind, kind_of)


def test_plugin_kinds_are_one_tuple():
    assert plugins.KINDS is PLUGIN_KINDS and keys.KINDS is NODE_KINDS
    assert NODE_KINDS[:len(PLUGIN_KINDS)] == PLUGIN_KINDS and set(NODE_KINDS) - set(PLUGIN_KINDS) == {"worker"}


def test_every_category_has_one_kind_and_the_paper_has_fifteen():
    assert set(CATEGORY_KINDS.values()) <= set(OBJECT_KINDS)
    assert len(PAPER_CATEGORIES) == 15 and set(PAPER_CATEGORIES) <= set(CATEGORY_KINDS)
    assert kind_of("saucer") == "plate-like" and kind_of("bread") == "food" and kind_of("teapot") is None
    assert categories_of_kind("cutlery", among=PAPER_CATEGORIES) == ("spoon", "fork", "knife", "chopsticks")
    with pytest.raises(ValueError, match="unknown object kind"):
        categories_of_kind("furniture")


def test_the_robot_declares_what_it_simulates_in_the_shared_words():
    from plugins.robots.sapien_ur5e import SIMULATED_CATEGORIES
    from plugins.robots.sapien_ur5e.world import tableware

    assert set(SIMULATED_CATEGORIES) <= set(CATEGORY_KINDS)
    assert tableware.CATEGORIES == SIMULATED_CATEGORIES
    # its groups are the vocabulary's kinds, not lists of its own
    assert set(tableware.CUTLERY) == {c for c in SIMULATED_CATEGORIES if kind_of(c) == "cutlery"}
    assert set(tableware.CONTAINERS) == {c for c in SIMULATED_CATEGORIES if kind_of(c) in ("plate-like", "container")}


def test_the_generated_scenes_draw_the_paper_categories():
    from experiments.scene_generator import CATEGORIES, CUTLERY, FRUIT

    assert CATEGORIES == PAPER_CATEGORIES
    assert CUTLERY == categories_of_kind("cutlery") and FRUIT == categories_of_kind("fruit")
