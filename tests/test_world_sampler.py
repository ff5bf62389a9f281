"""Scene plans: object counts, Poisson-disk spacing, stacking patterns, reproducibility."""

from collections import Counter

import numpy as np
from scipy.spatial.transform import Rotation

from plugins.robots.sapien_ur5e.world.scene_sampler import PATTERNS, SceneSamplerConfig, rest_height_inside, sample_scene
from plugins.robots.sapien_ur5e.world.tableware import make_object


def test_object_count_is_the_parameter():
    for lo, hi in ((8, 12), (3, 6)):
        config = SceneSamplerConfig(num_objects=(lo, hi))
        counts = [len(sample_scene(np.random.default_rng(s), config).objects) for s in range(40)]
        assert min(counts) >= lo and max(counts) <= hi


def test_same_seed_same_plan():
    a = sample_scene(np.random.default_rng(5))
    b = sample_scene(np.random.default_rng(5))
    assert [o.category for o in a.objects] == [o.category for o in b.objects]
    assert np.allclose([o.position for o in a.objects], [o.position for o in b.objects])


def test_all_patterns_and_clutter_occur():
    seen = Counter()
    for s in range(150):
        seen.update(sample_scene(np.random.default_rng(s)).patterns)
    for name in PATTERNS:
        # cutlery patterns record where the cutlery went: cutlery_in_bowl, cutlery_across_two, ...
        prefix = name.replace("_container", "")
        assert any(k.startswith(prefix) for k in seen), name
    assert seen["clutter"] > 0


def test_groups_do_not_overlap_on_the_table():
    for s in range(30):
        plan = sample_scene(np.random.default_rng(s), SceneSamplerConfig(clutter_probability=0.0))
        bases = {}
        for o in plan.objects:
            bases.setdefault(o.group, o)  # the first part of a group stands on the table
        groups = list(bases.values())
        for i, a in enumerate(groups):
            for b in groups[i + 1:]:
                gap = np.linalg.norm(a.position[:2] - b.position[:2]) - a.model.radius - b.model.radius
                assert gap > -1e-6, (s, a.category, b.category)


def test_stacked_parts_start_above_what_they_rest_in():
    rng = np.random.default_rng(0)
    plate, bowl = make_object("plate", rng), make_object("bowl", rng)
    z = rest_height_inside(plate, bowl)
    assert plate.floor_z - 1e-9 <= z < plate.height
    big, small = make_object("bowl", rng), make_object("bowl", rng)
    if small.radius > big.radius:
        big, small = small, big
    assert rest_height_inside(big, small) >= big.floor_z


def test_clutter_can_be_forced_and_starts_without_overlap():
    for s in range(10):
        plan = sample_scene(np.random.default_rng(s), clutter=True)
        assert plan.mode == "clutter"
        assert sample_scene(np.random.default_rng(s), clutter=False).mode == "orderly"
        spheres = []
        for o in plan.objects:
            w, x, y, z = o.quaternion
            verts = Rotation.from_quat([x, y, z, w]).apply(o.model.vertices) + o.position
            centre = (verts.min(axis=0) + verts.max(axis=0)) / 2
            spheres.append((centre, verts))
            assert verts[:, 2].min() > 0, "nothing starts inside the table"
        for i, (_, a) in enumerate(spheres):
            for _, b in spheres[i + 1:]:
                lo, hi = np.maximum(a.min(0), b.min(0)), np.minimum(a.max(0), b.max(0))
                # bounding spheres are apart, so boxes may touch but never overlap deeply
                assert np.any(hi - lo < 0.05)


def test_the_paper_scene_set_stacks_bowls_mugs_cutlery_and_fruit():
    # the paper's robot scenes (its Fig. 8): bowls, mugs, tableware and fruit, stacked in order
    from plugins.robots.sapien_ur5e.world.scene_sampler import SCENE_SETS

    paper = SCENE_SETS["paper"]
    config = SceneSamplerConfig(num_objects=(3, 6), clutter_probability=0.0, **paper)
    stacked = 0
    for seed in range(40):
        plan = sample_scene(np.random.default_rng(seed), config, seed=seed)
        assert {o.category for o in plan.objects} <= set(paper["categories"])
        assert "plate" not in {o.category for o in plan.objects}
        stacked += sum(1 for o in plan.objects if o.pattern != "single")
        assert 3 <= len(plan.objects) <= 6
    total_random = sum(sum(1 for o in sample_scene(np.random.default_rng(s), SceneSamplerConfig(num_objects=(3, 6),
                       clutter_probability=0.0), seed=s).objects if o.pattern != "single") for s in range(40))
    # more objects take part in a stack than in the sampler's own mix
    assert stacked > total_random
