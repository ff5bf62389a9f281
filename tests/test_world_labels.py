"""Physics labels on hand-built scenes with known answers, and their invariants."""

import gymnasium as gym
import numpy as np
import pytest

from executive.messages import PAIR_CLASSES, SceneGraph
from plugins.robots.sapien_ur5e.world import dining_table_env as world
from plugins.robots.sapien_ur5e.world import scene_sampler as ss
from plugins.robots.sapien_ur5e.world.physics_labels import label_scene, retest_stable
from plugins.robots.sapien_ur5e.world.tableware import make_object


@pytest.fixture(scope="module")
def env():
    env = gym.make(world.ENV_ID, sim_backend="cpu", render_backend="cpu", obs_mode="none", camera_width=64, camera_height=48)
    yield env.unwrapped
    env.close()


def _label(env, plan):
    env.reset(seed=0, options={"plan": plan, "reconfigure": True})
    assert env.present == list(range(len(plan.objects))), "nothing fell off"
    return label_scene(env)


def _categories(plan):
    return [o.category for o in plan.objects]


@pytest.mark.parametrize("seed", [0, 1])
def test_spoon_in_bowl_is_stable(env, seed):
    plan = ss.pattern_plan("cutlery_in_container", np.random.default_rng(seed), ("bowl", "spoon"), 2)
    assert _categories(plan) == ["bowl", "spoon"]
    assert _label(env, plan).relations() == [(0, 1, "stable")]


def test_knife_across_bowl_and_table_is_weak(env):
    plan = ss.pattern_plan("cutlery_across", np.random.default_rng(1), ("bowl", "knife"), 2)
    assert _categories(plan) == ["bowl", "knife"]
    labels = _label(env, plan)
    assert labels.relations() == [(0, 1, "weak")]
    m = labels.pair_matrix()
    assert PAIR_CLASSES[m[0, 1]] == "op" and PAIR_CLASSES[m[1, 0]] == "oc"


def test_knife_across_two_bowls_is_weak_on_both(env):
    rng = np.random.default_rng(4)
    a, b, knife = make_object("bowl", rng), make_object("bowl", rng), make_object("knife", rng)
    # near rims 6 cm apart, the knife lying across both
    top = max(a.height, b.height) + 0.006
    plan = ss.plan_from_parts([ss.upright(a, x=-0.03 - a.radius), ss.upright(b, x=0.03 + b.radius), ss.upright(knife, z=top)])
    labels = _label(env, plan)
    assert sorted(labels.relations()) == [(0, 2, "weak"), (1, 2, "weak")]


def test_bowl_on_plate_is_stable(env):
    plan = ss.pattern_plan("bowl_on_plate", np.random.default_rng(2), ("plate", "bowl"), 2)
    assert _categories(plan) == ["plate", "bowl"]
    labels = _label(env, plan)
    assert labels.relations() == [(0, 1, "stable")]
    m = labels.pair_matrix()
    assert PAIR_CLASSES[m[0, 1]] == "np" and PAIR_CLASSES[m[1, 0]] == "nc"


def test_apple_beside_bowl_is_none(env):
    rng = np.random.default_rng(3)
    bowl, apple = make_object("bowl", rng), make_object("apple", rng)
    # touching: the candidate test runs, and removing either moves nothing
    plan = ss.plan_from_parts([ss.upright(bowl), ss.upright(apple, x=bowl.radius + apple.radius + 0.002)])
    labels = _label(env, plan)
    assert labels.tested_pairs == 2
    assert labels.relations() == []
    assert (labels.pair_matrix()[~np.eye(2, dtype=bool)] == PAIR_CLASSES.index("none")).all()


def test_three_nested_bowls_are_a_chain_of_stable_edges(env):
    rng = np.random.default_rng(5)
    plan = None
    while plan is None or len(plan.objects) != 3:
        plan = ss.pattern_plan("nested_bowls", rng, ("bowl",), 3)
    labels = _label(env, plan)
    assert labels.relations() == [(0, 1, "stable"), (1, 2, "stable")]
    assert retest_stable(env, labels, lift_height=0.045) == []


def test_apple_on_plate_is_stable_and_graph_is_valid(env):
    rng = np.random.default_rng(6)
    plate, apple = make_object("plate", rng), make_object("apple", rng)
    plan = ss.plan_from_parts([ss.upright(plate), ss.upright(apple, z=plate.floor_z + 0.004)])
    labels = _label(env, plan)
    assert labels.relations() == [(0, 1, "stable")]
    graph = labels.scene_graph({0: "plate", 1: "apple"})
    assert SceneGraph.from_dict(graph.to_dict()).relations == graph.relations


def test_labelling_leaves_the_scene_where_it_settled(env):
    plan = ss.pattern_plan("bowl_on_plate", np.random.default_rng(2), ("plate", "bowl"), 2)
    env.reset(seed=0, options={"plan": plan, "reconfigure": True})
    before = [env.objects[k]._objs[0].get_pose().p.copy() for k in env.present]
    label_scene(env)
    after = [env.objects[k]._objs[0].get_pose().p.copy() for k in env.present]
    assert np.allclose(before, after, atol=1e-6)
    assert all(not env.rigid_component(env.objects[k]).kinematic for k in env.present)
