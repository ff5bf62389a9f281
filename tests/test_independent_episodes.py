"""Independent episodes: a reset starts an episode from its seed alone, so Table III can be split and merged.

The robot-level test replays one scene after a different episode and compares everything the
executive sees (frames with camera noise on, ground truth, a grasp's result, the clock); the
evaluation-level test runs a scene after another and alone (a shard) and merges shards into the
unsplit run's table.  The shard and merge bookkeeping is also tested on written files, without
a simulator.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from experiments.episode_shards import merge_runs, parse_shard, shard_seeds

from tests.conftest import run_command

# what an episode's result is: everything but its wall time
RESULT_KEYS = ("task", "planner", "seed", "targets", "target_ids", "status", "success", "grasps", "sim_s", "placements",
               "objects", "non_targets_in_target_area", "targets_left_at", "failures", "looks", "grasp_log", "ideal_grasps")


def test_shards_split_the_scene_seeds_round_robin():
    assert parse_shard("2/4") == (2, 4) and parse_shard("1/1") == (1, 1)
    for bad in ("0/4", "5/4", "2", "a/b", "2/4/1", ""):
        with pytest.raises(ValueError, match="K/N"):
            parse_shard(bad)
    shards = [shard_seeds(3, 10, (k, 3)) for k in (1, 2, 3)]
    assert shards == [[3, 6, 9, 12], [4, 7, 10], [5, 8, 11]]
    assert sorted(sum(shards, [])) == shard_seeds(3, 10)
    # the second of two shards from seed 6 is the run of scene 7 alone
    assert shard_seeds(6, 2, (2, 2)) == shard_seeds(7, 1) == [7]


def _episode(seed, task, planner, grasps=2, success=True):
    return {"task": task, "planner": planner, "perception": "oracle", "planner_plugin": planner, "seed": seed,
            "targets": [0], "target_ids": [0], "status": "SUCCESS" if success else "FAILURE", "success": success,
            "grasps": grasps, "sim_s": 10.0 * grasps, "wall_s": 3.0, "placements": {"obj00_bowl": "target"},
            "objects": {"0": "obj00_bowl"}, "non_targets_in_target_area": 0, "targets_left_at": {}, "failures": [],
            "looks": [], "grasp_log": [], "ideal_grasps": 1}


def _write_run(folder, seeds, episodes, **settings):
    folder.mkdir(parents=True)
    table = {"systems": {"traversal": ["oracle", "traversal"], "hsrn_pomdp": ["oracle", "hsrn_pomdp"]},
             "tasks": ["ST", "TC"], "noise": "moderate", "objects": "3-6", "scene_set": "random",
             "success_rates": "rates.json", "max_grasps": 15, "image_size": "640x480", "scene_seeds": seeds,
             "privileged": ["oracle"], "wall_s": 100.0, "peak_rss_mb": 900.0, **settings}
    (folder / "table3.json").write_text(json.dumps(table))
    (folder / "episodes.json").write_text(json.dumps(episodes))
    return folder


def test_a_merge_orders_the_shards_episodes_as_the_unsplit_run_and_refuses_what_does_not_fit(tmp_path):
    order = [(seed, task, planner) for seed in range(4) for task in ("ST", "TC") for planner in ("traversal", "hsrn_pomdp")]
    episodes = {key: _episode(*key, grasps=1 + sum(map(ord, key[1] + key[2])) % 5) for key in order}
    # shard 2/2 ran scenes 1 and 3, shard 1/2 scenes 0 and 2; each in its own order
    second = _write_run(tmp_path / "s2", [1, 3], [episodes[k] for k in order if k[0] % 2 == 1])
    (second / "episodes").mkdir()
    (second / "episodes" / "scene01_ST_traversal").mkdir()
    first = _write_run(tmp_path / "s1", [0, 2], [episodes[k] for k in order if k[0] % 2 == 0])
    merged, joined = merge_runs([second, first], tmp_path / "out")
    assert [(e["seed"], e["task"], e["planner"]) for e in joined] == order
    assert merged["scene_seeds"] == [0, 1, 2, 3] and merged["scenes"] == 4 and merged["first_seed"] == 0
    assert merged["wall_s"] == 200.0 and merged["tasks"] == ["ST", "TC"]
    assert (tmp_path / "out" / "episodes" / "scene01_ST_traversal").is_dir()  # the step reports come along
    other = _write_run(tmp_path / "noisy", [5], [], noise="heavy")
    with pytest.raises(ValueError, match="noise"):
        merge_runs([first, other], tmp_path / "out")
    with pytest.raises(ValueError, match="scene 2 is in both"):
        merge_runs([first, _write_run(tmp_path / "again", [2], [])], tmp_path / "out")
    (tmp_path / "running").mkdir()
    (tmp_path / "running" / "episodes.json").write_text("[]")
    with pytest.raises(ValueError, match="not a finished"):
        merge_runs([first, tmp_path / "running"], tmp_path / "out")


def test_the_merge_command_writes_the_table_of_its_runs(tmp_path):
    from experiments.episode_table import EvalEpisodes

    first = _write_run(tmp_path / "a", [0], [_episode(0, "ST", "traversal", 3), _episode(0, "ST", "hsrn_pomdp", 2)],
                       tasks=["ST"])
    second = _write_run(tmp_path / "b", [1], [_episode(1, "ST", "traversal", 1), _episode(1, "ST", "hsrn_pomdp", 1,
                                                                                           success=False)], tasks=["ST"])
    out = tmp_path / "merged"
    assert run_command(EvalEpisodes, ["--merge", str(first), str(second), "--out", str(out)]) == 0
    table = json.loads((out / "table3.json").read_text())
    assert table["table"]["ST"]["traversal"]["mean_grasps"] == 2.0 and table["table"]["ST"]["traversal"]["successes"] == 2
    assert table["table"]["ST"]["hsrn_pomdp"]["successes"] == 1 and table["scene_seeds"] == [0, 1]
    assert len(json.loads((out / "episodes.json").read_text())) == 4
    assert "2 scenes of 3-6 objects from seed 0 (merged from 2 runs)" in (out / "table3.md").read_text()
    assert run_command(EvalEpisodes, ["--merge", str(first), str(first), "--out", str(tmp_path / "twice")]) == 2


def test_a_merge_with_scenes_tabulates_a_runs_first_scenes_alone(tmp_path):
    from experiments.episode_table import EvalEpisodes

    episodes = [_episode(seed, "ST", planner, grasps=1 + seed) for seed in range(4) for planner in ("traversal", "hsrn_pomdp")]
    run = _write_run(tmp_path / "run4", [0, 1, 2, 3], episodes, tasks=["ST"])
    (run / "episodes").mkdir()
    for seed in (1, 3):
        (run / "episodes" / f"scene{seed:02d}_ST_traversal").mkdir()
    merged, kept = merge_runs([run], tmp_path / "out", only_seeds=[0, 1])
    assert [e["seed"] for e in kept] == [0, 0, 1, 1] and merged["scene_seeds"] == [0, 1]
    assert merged["wall_s"] == 50.0 and merged["selected_from"] == 4  # half the episodes, half the run's wall time
    assert (tmp_path / "out" / "episodes" / "scene01_ST_traversal").is_dir()
    assert not (tmp_path / "out" / "episodes" / "scene03_ST_traversal").exists()
    with pytest.raises(ValueError, match="scene 4 is in none of the runs .*0-3"):
        merge_runs([run], tmp_path / "out", only_seeds=[3, 4])
    out = tmp_path / "first2"
    assert run_command(EvalEpisodes, ["--merge", str(run), "--scenes", "2", "--out", str(out)]) == 0
    table = json.loads((out / "table3.json").read_text())
    assert table["table"]["ST"]["traversal"]["mean_grasps"] == 1.5 and table["scene_seeds"] == [0, 1]
    assert "2 scenes of 3-6 objects from seed 0 (taken from a run of 4 scenes" in (out / "table3.md").read_text()
    assert run_command(EvalEpisodes, ["--merge", str(run), "--scenes", "0", "--out", str(out)]) == 2


def test_seeding_motion_makes_rrt_paths_and_ik_restarts_repeat():
    pytest.importorskip("mplib")
    from plugins.robots.sapien_ur5e.motion import MotionPlanner, seed_motion
    from plugins.robots.sapien_ur5e.ur5e_agent import REST_QPOS

    planner = MotionPlanner()
    start = np.array([0.0, -1.57, 1.4, -1.4, -1.57, 0.0])
    goal = np.array([2.5, -1.57, 1.4, -1.4, -1.57, 0.0])
    # a box where the straight joint move passes: only RRTConnect (OMPL's samplers) gets around it
    planner.add_box("wall", (0.2, 0.2, 0.2), (planner.fk((start + goal) / 2)[0], np.array([1.0, 0, 0, 0])))
    pose = planner.fk(REST_QPOS[:6])

    def draws():
        path = planner.plan_path(start, goal)
        _, solutions = planner.planner.IK(planner._to_base(pose), planner._full(REST_QPOS[:6]), n_init_qpos=12)
        return path, solutions

    seed_motion(5)
    path, solutions = draws()
    assert len(path) > 2  # the line collides: the path came from RRTConnect
    draws()  # what an earlier episode drew in between
    seed_motion(5)
    again, solutions_again = draws()
    assert again.shape == path.shape and np.array_equal(again, path)
    assert len(solutions_again) == len(solutions) and all(np.array_equal(a, b) for a, b in zip(solutions, solutions_again))


@pytest.fixture(scope="module")
def noisy_robot():
    pytest.importorskip("mani_skill")
    from plugins.robots.sapien_ur5e.robot_plugin import SapienUR5eRobot

    robot = SapienUR5eRobot(objects=3, image_width=320, image_height=240)  # camera noise on
    yield robot
    robot.close()


def _episode_on(robot, seed):
    """Reset to ``seed``, a usual and a wide look, the ground truth, a grasp of one object, a look after it."""
    from executive.messages import GraspAction, SceneSpec

    robot.reset(SceneSpec(seed=seed))
    scene = robot.env.scene
    usual, truth, wide = robot.observe(), robot.ground_truth(), robot.observe()
    target = truth.objects[0]
    result = robot.execute(GraspAction(object=target.id, category=target.category, bbox=target.bbox, destination="target"))
    return {"scene": scene, "frames": [usual, wide, robot.observe()], "truth": truth.to_dict(), "result": result.to_dict(),
            "sim_time": robot.sim_time, "placements": dict(robot.placements)}


def test_a_reset_replays_its_scene_whatever_ran_before(noisy_robot):
    first = _episode_on(noisy_robot, 7)
    between = _episode_on(noisy_robot, 3)  # other objects, another grasp, other noise draws and IK restarts
    again = _episode_on(noisy_robot, 7)
    assert again["scene"] is not first["scene"] and between["truth"] != first["truth"]  # a new PhysX scene
    for a, b in zip(first["frames"], again["frames"]):
        assert np.array_equal(a.depth, b.depth) and np.array_equal(a.rgb, b.rgb)  # the noisy depth included
        assert np.array_equal(a.camera_pose, b.camera_pose) and a.stamp == b.stamp
    assert not np.allclose(first["frames"][0].camera_pose, first["frames"][1].camera_pose)  # the second look is wide
    assert again["truth"] == first["truth"] and again["result"] == first["result"]
    assert again["sim_time"] == first["sim_time"] and again["placements"] == first["placements"]


@pytest.mark.slow
def test_a_scene_gives_the_same_episodes_after_another_scene_alone_and_merged(tmp_path):
    # ~70 s: three small runs of one planner on ST
    from experiments.episode_table import EvalEpisodes

    common = ["--tasks", "ST", "--planners", "traversal", "--objects", "3", "--image-size", "320x240", "--max-grasps", "4",
              "--scenes", "2", "--seed", "6"]
    runs = {"both": [], "shard1": ["--shard", "1/2"], "alone": ["--shard", "2/2"]}  # shard 2/2 is scene 7 alone
    for name, extra in runs.items():
        assert run_command(EvalEpisodes, common + extra + ["--out", str(tmp_path / name)]) == 0
    episodes = {name: json.loads((tmp_path / name / "episodes.json").read_text()) for name in runs}
    after = [{k: e[k] for k in RESULT_KEYS} for e in episodes["both"] if e["seed"] == 7]
    alone = [{k: e[k] for k in RESULT_KEYS} for e in episodes["alone"]]
    assert after and after == alone
    assert run_command(EvalEpisodes, ["--merge", str(tmp_path / "alone"), str(tmp_path / "shard1"),
                                      "--out", str(tmp_path / "merged")]) == 0
    merged = json.loads((tmp_path / "merged" / "episodes.json").read_text())
    assert [{k: e[k] for k in RESULT_KEYS} for e in merged] == [{k: e[k] for k in RESULT_KEYS} for e in episodes["both"]]
    tables = [json.loads((tmp_path / name / "table3.json").read_text()) for name in ("both", "merged")]
    for table in tables:
        for row in table["table"]["ST"].values():
            row.pop("mean_wall_s")
    assert tables[0]["table"] == tables[1]["table"] and tables[0]["scene_seeds"] == tables[1]["scene_seeds"] == [6, 7]
