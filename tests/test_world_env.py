"""The DiningTable-v1 ManiSkill env: offline gym.make, settling, no robot needed, rendering."""

import gymnasium as gym
import numpy as np
import pytest

from plugins.robots.sapien_ur5e.world import dining_table_env as world
from plugins.robots.sapien_ur5e.dataset.writer import settle_checks
from plugins.robots.sapien_ur5e.world.rendering import object_views, render_view, sample_view_poses
from plugins.robots.sapien_ur5e.world.scene_sampler import SceneSamplerConfig


@pytest.fixture(scope="module")
def env():
    env = gym.make(world.ENV_ID, sim_backend="cpu", render_backend="cpu", obs_mode="none", num_objects=(3, 6),
                   camera_width=160, camera_height=120)
    yield env.unwrapped
    env.close()


def test_registered_and_without_robot(env):
    assert world.ENV_ID in gym.registry
    assert env.agent is None and env.robot_uids == "none"


def test_reset_settles_objects_on_the_table(env):
    for seed in (0, 1, 2):
        env.reset(seed=seed, options={"reconfigure": True})
        assert 3 <= len(env.plan.objects) <= 6
        assert len(env.present) >= 2
        checks = settle_checks(env)
        assert not checks["below_table"], checks
        assert not checks["interpenetrating"], checks
        assert env.max_speed() < 0.05


def test_same_seed_same_scene(env):
    env.reset(seed=11, options={"reconfigure": True})
    first = [(o.category, env.objects[k]._objs[0].get_pose().p.copy()) for k, o in enumerate(env.plan.objects)]
    env.reset(seed=11, options={"reconfigure": True})
    again = [(o.category, env.objects[k]._objs[0].get_pose().p.copy()) for k, o in enumerate(env.plan.objects)]
    assert [c for c, _ in first] == [c for c, _ in again]
    assert np.allclose([p for _, p in first], [p for _, p in again], atol=1e-3)


def test_a_reset_samples_with_the_sampler_config_it_is_given(env):
    fruit = SceneSamplerConfig(num_objects=(2, 2), clutter_probability=0.0, categories=("apple", "orange"))
    env.reset(seed=4, options={"reconfigure": True, "sampler_config": fruit})
    assert {o.category for o in env.plan.objects} <= {"apple", "orange"} and len(env.plan.objects) <= 2
    env.reset(seed=4, options={"reconfigure": True})  # the env's own config again
    assert 3 <= len(env.plan.objects) <= 6


def test_evaluate_reports_which_objects_lie_on_the_table(env):
    env.reset(seed=3, options={"reconfigure": True})
    info = env.evaluate()
    assert "success" not in info  # the task's success is the executive's to judge
    assert info["on_table"][0].tolist() == [k in env.present for k in range(len(env.objects))]
    env.park(env.present[0])
    assert info["on_table"][0].sum() - 1 == env.evaluate()["on_table"][0].sum()


def test_views_give_rgb_depth_segmentation_and_cameras(env):
    env.reset(seed=3, options={"reconfigure": True})
    poses = sample_view_poses(np.random.default_rng(0), 2)
    view = render_view(env, poses[0])
    assert view.rgb.shape == (120, 160, 3) and view.rgb.dtype == np.uint8
    assert view.depth_mm.dtype == np.uint16 and 300 < np.median(view.depth_mm) < 2000
    assert set(np.unique(view.segmentation)) - {-1} <= set(env.present)
    assert np.allclose(view.extrinsics @ view.camera_pose, np.eye(4), atol=1e-5)
    assert view.intrinsics[0, 2] == pytest.approx(80, abs=1)
    visible = object_views(env, view)
    assert visible, "the observation view sees the objects"
    for ov in visible:
        x1, y1, x2, y2 = ov.bbox
        assert 0 <= x1 < x2 <= 160 and 0 <= y1 < y2 <= 120
        assert 0 < ov.visible_fraction <= 1
    other = render_view(env, poses[1])
    assert not np.allclose(other.extrinsics, view.extrinsics)


def test_our_brdf_table_changes_no_pixel_and_spares_the_renderer_its_own(env):
    """The cameras read the BRDF table of brdf_lut.py instead of the one the renderer computes on
    its first picture (seconds on the CPU): a camera left with the renderer's own table, at the same
    pose, sees exactly the same frame."""
    import sapien

    from plugins.robots.sapien_ur5e.world.brdf_lut import compute_brdf_lut

    env.reset(seed=3, options={"reconfigure": True})
    ours = env.camera.camera._render_cameras[0]
    reference = sapien.render.RenderCameraComponent(160, 120)
    k = ours.get_intrinsic_matrix()
    reference.set_perspective_parameters(ours.near, ours.far, k[0, 0], k[1, 1], k[0, 2], k[1, 2], 0.0)
    holder = sapien.Entity()
    holder.add_component(reference)
    env.scene.sub_scenes[0].add_entity(holder)
    reference.set_local_pose(ours.get_global_pose())
    env.scene.update_render()
    ours.take_picture()
    reference.take_picture()
    frame = ours.get_picture("Color")
    assert frame[..., :3].std() > 10  # a real frame of the table, not a blank one
    assert np.array_equal(frame, reference.get_picture("Color"))
    assert np.array_equal(ours.get_picture("GbufferDepth"), reference.get_picture("GbufferDepth"))
    holder.remove_from_scene()
    # the table is the split-sum integral: a smooth surface seen head-on reflects all of F0, and
    # at grazing angles all of the Fresnel term
    table = compute_brdf_lut(32, 128)
    assert table.shape == (32, 32, 2) and table.dtype == np.float32
    assert table[-1, 0] == pytest.approx([1.0, 0.0], abs=0.02)
    assert table[0, 0, 1] > 0.9 and np.all((table >= 0) & (table <= 1.0001))
