"""The simulated UR5e robot plugin: bad actions fail cleanly, observations, ground truth, a closed loop.

One robot (one SAPIEN renderer) is shared by the module; its scenes are 3 objects and its
images small so that the default run stays short.  The closed-loop episode runs the real task
tree over the bus with the oracle perception (privileged ground truth, no noise here so that the
test is deterministic).
"""

from __future__ import annotations

import contextlib

import numpy as np
import pytest

pytest.importorskip("mani_skill")
pytest.importorskip("mplib")

from executive.messages import GraspAction, GraspResult, Observation, SceneGraph, SceneSpec  # noqa: E402
from executive.plugins import PluginError, RobotPlugin  # noqa: E402

EASY = ("apple", "pear", "glass", "bowl", "plate", "orange")


@pytest.fixture(scope="module")
def robot():
    from plugins.robots.sapien_ur5e.robot_plugin import SapienUR5eRobot

    robot = SapienUR5eRobot(objects=3, image_width=320, image_height=240, camera_noise=False)
    yield robot
    robot.close()


def test_options_are_checked():
    from plugins.robots.sapien_ur5e.robot_plugin import SapienUR5eRobot
    from plugins.robots.sapien_ur5e.scene_options import parse_object_range

    assert parse_object_range("3-6") == (3, 6)
    assert parse_object_range(4) == (4, 4)
    with pytest.raises(PluginError):
        parse_object_range("six")
    with pytest.raises(PluginError):
        SapienUR5eRobot(image_width=2)
    with pytest.raises(PluginError, match="scene_set"):
        SapienUR5eRobot(scene_set="kitchen")
    with pytest.raises(PluginError, match="grasp_planner"):
        SapienUR5eRobot(grasp_planner="by_hand")


def test_a_reset_draws_from_its_scene_set_and_the_choice_does_not_stick(robot):
    robot.reset(SceneSpec(seed=5, options={"scene_set": "paper", "objects": 4}))
    paper = {robot.env.plan.objects[k].category for k in range(len(robot.env.plan.objects))}
    assert paper <= {"bowl", "mug", "spoon", "fork", "knife", "apple", "banana", "orange", "lemon", "pear"}
    with pytest.raises(PluginError, match="unknown categories"):
        robot.reset(SceneSpec(seed=5, options={"categories": ["teapot"]}))
    with pytest.raises(PluginError, match="unknown scene_set"):
        robot.reset(SceneSpec(seed=5, options={"scene_set": "kitchen"}))
    # a later reset without options draws from every category again
    drawn = set()
    for seed in range(6):
        robot.reset(SceneSpec(seed=seed, options={"objects": 6}))
        drawn |= {o.category for o in robot.env.plan.objects}
    assert drawn & {"plate", "saucer", "glass", "cup", "bread"}


def test_a_robot_made_for_the_paper_scene_set_resets_to_it_without_options():
    # the task trees reset the robot with a seed only: the set must be the robot's own option
    from plugins.robots.sapien_ur5e.robot_plugin import SapienUR5eRobot
    from plugins.robots.sapien_ur5e.world.scene_sampler import SCENE_SETS

    robot = SapienUR5eRobot(objects="3-6", image_width=64, image_height=48, camera_noise=False, scene_set="paper")
    try:
        for seed in range(3):
            robot.reset(SceneSpec(seed=seed))
            assert {o.category for o in robot.env.plan.objects} <= set(SCENE_SETS["paper"]["categories"])
    finally:
        robot.close()


def _candidate(kind="top_down", position=(0.3, 0.1, 0.03), opening=0.06):
    from plugins.robots.sapien_ur5e.grasp.candidate import GraspCandidate, frame

    rotation = frame(np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0]))
    return GraspCandidate(np.array(position, dtype=float), rotation, rotation[:, 2], opening, kind, 0.0, 0.05)


def test_a_body_grasp_closed_to_a_wall_is_not_a_hold():
    # an apple grasp whose pads closed to 9.5 mm caught the wall of the bowl it lies in (the bowl
    # went off to the bin instead); a banana at 36 mm is held even when its width was measured
    # with the saucer under it
    import dataclasses

    from plugins.robots.sapien_ur5e.outcome import holds_a_wall

    apple = dataclasses.replace(_candidate(), object_width=0.07)
    assert holds_a_wall(apple, 0.0095)
    assert not holds_a_wall(apple, 0.065) and not holds_a_wall(apple, 0.001)  # body; nothing (another failure)
    assert not holds_a_wall(dataclasses.replace(_candidate(), object_width=0.129), 0.036)
    # rim pinches and cutlery hold thin things by design
    assert not holds_a_wall(_candidate(kind="rim"), 0.006)
    assert not holds_a_wall(_candidate(), 0.004)  # no body width: a utensil


def test_a_retry_of_the_same_object_varies_the_grasp():
    from plugins.robots.sapien_ur5e.grasp.candidate import PAD_HALF_LENGTH
    from plugins.robots.sapien_ur5e.retries import RETRY_VARIATIONS, varied

    fruit = _candidate()
    assert varied(fruit, "apple", 0) is fruit
    turned = varied(fruit, "apple", 1)
    assert abs(float(np.dot(turned.rotation[:, 1], fruit.rotation[:, 1]))) < 1e-6  # jaws turned 90 degrees
    assert np.allclose(turned.approach, [0.0, 0.0, -1.0])
    poses = {tuple(np.round(varied(fruit, "apple", k).position, 4)) + tuple(np.round(varied(fruit, "apple", k).rotation[:, 1], 3))
             for k in range(len(RETRY_VARIATIONS["top_down"]))}
    assert len(poses) == len(RETRY_VARIATIONS["top_down"])  # every retry in a cycle is a different grasp
    # lower, but never deeper than a millimetre into the table
    low = _candidate(position=(0.3, 0.1, PAD_HALF_LENGTH + 0.002))
    assert varied(low, "apple", 2).position[2] >= PAD_HALF_LENGTH - 0.001 - 1e-9
    # a utensil is gripped elsewhere along itself, across it as before
    knife = varied(fruit, "knife", 1)
    assert np.linalg.norm(knife.position - fruit.position) == pytest.approx(0.02)
    assert abs(float(np.dot(knife.position - fruit.position, fruit.rotation[:, 1]))) < 1e-9
    assert np.allclose(knife.rotation, fruit.rotation)


def test_failed_grasps_of_an_object_are_counted_until_it_is_taken():
    from plugins.robots.sapien_ur5e.retries import FailedGrasps, Footprint

    failed = FailedGrasps()
    apple = Footprint(0.10, 0.10, 0.18, 0.18)
    moved_a_little = Footprint(0.11, 0.095, 0.19, 0.178)
    other = Footprint(0.30, 0.10, 0.38, 0.18)
    assert failed.attempts("apple", apple) == 0
    failed.remember("apple", apple, False)
    failed.remember("apple", moved_a_little, False)
    assert failed.attempts("apple", apple) == 2 and failed.attempts("apple", other) == 0
    assert failed.attempts("orange", apple) == 0
    failed.remember("apple", moved_a_little, True)
    assert failed.attempts("apple", apple) == 0


def test_a_failed_sliver_is_not_the_plate_over_it_and_taking_the_plate_forgives_it():
    from plugins.robots.sapien_ur5e.retries import FailedGrasps, Footprint

    failed = FailedGrasps()
    # the lower strip of a plate's footprint (another plate under it, or a second partial detection)
    sliver = Footprint(0.00, 0.00, 0.26, 0.09)
    plate = Footprint(-0.01, -0.14, 0.27, 0.09)
    elsewhere = Footprint(0.40, 0.30, 0.53, 0.34)
    for _ in range(3):
        failed.remember("plate", sliver, False)
    failed.remember("plate", elsewhere, False)
    assert failed.attempts("plate", sliver) == 3 and failed.attempts("plate", plate) == 0
    failed.remember("plate", plate, True)  # the sliver's centre lay within the plate's footprint
    assert failed.attempts("plate", sliver) == 0 and failed.attempts("plate", elsewhere) == 1


def _look_at_a_block(eye, block=(0.05, 0.10, 0.15, 0.20), height=0.06, size=(320, 240), f=260.0):
    """A depth frame from a camera at ``eye`` looking straight down at a block standing on the
    table (table top z = 0; world x to the image's right, y up it), and the block's image box
    (None for ``block=None``: the bare table)."""
    from types import SimpleNamespace

    w, h = size
    k = np.array([[f, 0, w / 2], [0, f, h / 2], [0, 0, 1.0]])
    pose = np.eye(4)
    pose[:3, :3] = np.diag([1.0, -1.0, -1.0])  # OpenCV axes: z (the view) straight down
    pose[:3, 3] = eye
    us, vs = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    rays = np.stack([(us - k[0, 2]) / f, (vs - k[1, 2]) / f, np.ones_like(us)], axis=-1) @ pose[:3, :3].T
    depth_m = np.full((h, w), eye[2])  # depth along the optical axis: the table's is the camera's height
    bbox = None
    if block is not None:
        xy_top = eye[:2] + rays[..., :2] * ((height - eye[2]) / rays[..., 2])[..., None]
        on_top = ((xy_top[..., 0] >= block[0]) & (xy_top[..., 0] <= block[2])
                  & (xy_top[..., 1] >= block[1]) & (xy_top[..., 1] <= block[3]))
        depth_m[on_top] = eye[2] - height
        vs_on, us_on = np.nonzero(on_top)
        bbox = (float(us_on.min()), float(vs_on.min()), float(us_on.max() + 1), float(vs_on.max() + 1))
    frame = SimpleNamespace(depth=np.round(depth_m * 1000).astype(np.uint16), intrinsics=k, camera_pose=pose)
    return frame, bbox


def test_an_object_seen_from_the_usual_and_the_wide_look_is_one_object_for_its_retries():
    # every second look is the wider one: the same bowl's image box moves by more than its size
    # between the two poses, and the retries counted its failed grasps as two objects' (paper-like
    # scene 41 grasped one nest 14 times, never reaching the six tries that give up on it)
    from plugins.robots.sapien_ur5e.retries import FailedGrasps, footprint

    usual, usual_box = _look_at_a_block(np.array([0.10, 0.15, 0.45]))
    wide, wide_box = _look_at_a_block(np.array([-0.05, 0.02, 0.60]))
    diagonal = np.hypot(usual_box[2] - usual_box[0], usual_box[3] - usual_box[1])
    moved = np.hypot((usual_box[0] + usual_box[2] - wide_box[0] - wide_box[2]) / 2,
                     (usual_box[1] + usual_box[3] - wide_box[1] - wide_box[3]) / 2)
    assert moved > 0.5 * diagonal  # as image boxes, two objects
    for frame, box in ((usual, usual_box), (wide, wide_box)):
        where = footprint(frame, box)
        assert np.allclose([where.x1, where.y1, where.x2, where.y2], [0.05, 0.10, 0.15, 0.20], atol=0.01)
    failed = FailedGrasps()
    failed.remember("bowl", footprint(usual, usual_box), False)
    failed.remember("bowl", footprint(wide, wide_box), False)
    assert failed.attempts("bowl", footprint(usual, usual_box)) == 2
    # a box with no depth points above the table (a phantom) lies where its rays meet the table
    empty, _ = _look_at_a_block(np.array([0.10, 0.15, 0.45]), block=None)
    phantom = footprint(empty, usual_box)
    assert phantom.x1 < 0.10 < phantom.x2 and phantom.y1 < 0.15 < phantom.y2


def test_a_far_grasp_leans_away_from_the_robot_without_going_deeper():
    from plugins.robots.sapien_ur5e.retries import tilted

    base = (-0.62, 0.0)
    upright = _candidate(position=(0.3, 0.1, 0.03))
    leaned = tilted(upright, 30.0, base)
    radial = np.array([0.92, 0.1]) / np.linalg.norm([0.92, 0.1])
    assert float(np.dot(leaned.approach[:2], radial)) == pytest.approx(np.sin(np.radians(30)), abs=1e-6)
    assert leaned.approach[2] == pytest.approx(-np.cos(np.radians(30)), abs=1e-6)
    assert np.allclose(leaned.position[:2], upright.position[:2])
    corners = lambda c: [(c.position + c.rotation @ np.array([x, y, 0.025]))[2]  # noqa: E731
                         for x in (-0.011, 0.011) for y in (-c.opening / 2, c.opening / 2)]
    assert min(corners(leaned)) >= min(corners(upright)) - 1e-9


def test_calibration_file_has_measured_carry_rates_and_no_hand_chosen_value(tmp_path):
    from plugins.planners.capabilities import Capabilities
    from experiments.grasp_calibration import CARRY_SETUPS, carry_plan, write_rates_file

    grasps = {"plate": {"trials": 20, "successes": 15}, "apple": {"trials": 20, "successes": 20}}
    fruit = {"trials": 5, "lifts": 4, "stays": 0, "outcomes": {}, "children": ["apple", "pear"]}
    bowl = {"trials": 5, "lifts": 4, "stays": 4, "outcomes": {}, "children": ["bowl"]}
    carry = {"plate": {"trials": 10, "lifts": 8, "stays": 4, "outcomes": {}, "kinds": {"fruit": fruit, "bowl": bowl}},
             "saucer": {"trials": 10, "lifts": 0, "stays": 0, "outcomes": {}, "kinds": {}}}
    data = write_rates_file(tmp_path / "rates.json", grasps, 20, 0, 1.0, carry, 5)
    plate = data["categories"]["plate"]
    assert plate["carry"] == 0.5 and plate["carry_lifts"] == 8 and plate["carry_stays"] == 4  # pooled over its kinds
    assert plate["carry_by_child"]["bowl"]["carry"] == 1.0
    assert plate["carry_by_child"]["apple"]["carry"] == plate["carry_by_child"]["pear"]["carry"] == 0.125  # 0 of 4, floored
    assert data["default"]["carry"] == 0.5  # pooled over every lift
    assert data["categories"]["saucer"]["carry"] == 0.5  # no lift succeeded: the pooled share stands in
    assert "carry" not in data["categories"]["apple"]  # supports nothing: the default applies
    capabilities = Capabilities.load(tmp_path / "rates.json")
    assert capabilities.carry("plate", "bowl") == 1.0 and capabilities.carry("plate", "apple") == 0.125
    assert capabilities.carry("plate", "mug") == 0.5 and capabilities.carry("apple") == 0.5
    assert capabilities.grasp("plate") == 0.75
    from experiments import grasp_calibration as calibration
    from plugins.robots.sapien_ur5e.world import tableware

    assert calibration.CUTLERY == tableware.CUTLERY and set(calibration.FRUIT) <= set(tableware.FRUIT)
    for (supporter, kind), (_, children) in CARRY_SETUPS.items():
        plan = carry_plan(supporter, kind, 7)
        assert plan.objects[0].model.category == supporter and plan.objects[1].model.category in children


def test_execute_before_reset_is_a_failure_not_an_exception():
    from plugins.robots.sapien_ur5e.robot_plugin import SapienUR5eRobot

    result = SapienUR5eRobot().execute(GraspAction(object=0, category="bowl", bbox=(10, 10, 50, 50), destination="target"))
    assert isinstance(result, GraspResult) and not result.success
    assert "reset" in result.failure_reason


def test_observation_and_ground_truth(robot):
    robot.reset(SceneSpec(seed=3))
    obs = robot.observe()
    assert isinstance(obs, Observation)
    assert obs.rgb.shape == (240, 320, 3) and obs.rgb.dtype == np.uint8
    assert obs.depth.shape == (240, 320) and obs.depth.dtype == np.uint16
    table = obs.depth[obs.depth > 0]
    assert 300 < np.median(table) < 1500  # millimetres: the table is well under a metre and a half away
    assert obs.intrinsics[0, 0] == pytest.approx(615.0 / 2)
    # the camera looks down at the table: its optical axis (OpenCV z) points downwards
    assert obs.camera_pose[2, 2] < -0.5
    truth = robot.ground_truth()
    assert isinstance(truth, SceneGraph)
    assert 1 <= len(truth.objects) <= 3
    for o in truth.objects:
        x1, y1, x2, y2 = o.bbox
        assert 0 <= x1 < x2 <= 320 and 0 <= y1 < y2 <= 240
    SceneGraph.from_dict(truth.to_dict())  # valid SceneGraph v1 (ids known, no cycles)


@pytest.mark.parametrize("action, reason", [
    (GraspAction(object=0, category="teapot", bbox=(100, 100, 140, 140), destination="target"), "unknown category"),
    (GraspAction(object=0, category="bowl", bbox=(400, 300, 480, 360), destination="target"), "outside"),
    (GraspAction(object=7, category="apple", bbox=(0, 0, 3, 3), destination="non_target"), "depth points"),
])
def test_bad_actions_return_a_clear_failure(robot, action, reason):
    robot.reset(SceneSpec(seed=3))
    robot.observe()
    result = robot.execute(action)
    assert not result.success
    assert reason in result.failure_reason
    assert result.moved == ()


def test_grasp_of_empty_table_fails_and_moves_nothing(robot):
    robot.reset(SceneSpec(seed=3))
    obs = robot.observe()
    truth = robot.ground_truth()
    before = list(robot.env.present)
    box = _empty_patch(obs, truth)
    result = robot.execute(GraspAction(object=0, category="apple", bbox=box, destination="target"))
    assert not result.success and "no object" in result.failure_reason
    assert robot.env.present == before


def test_a_second_look_without_a_grasp_looks_wider_and_a_grasp_brings_the_usual_look_back(robot):
    from plugins.robots.sapien_ur5e.world.wrist_view import WIDE_LOOK_BACK

    robot.reset(SceneSpec(seed=3))
    usual = robot.observe().camera_pose
    wide = robot.observe().camera_pose
    # the same view from further back along it: the frame covers more of the table
    assert np.allclose(wide[:3, :3], usual[:3, :3], atol=0.02)
    assert np.allclose(wide[:3, 3], usual[:3, 3] - WIDE_LOOK_BACK * usual[:3, 2], atol=0.01)
    assert np.allclose(robot.observe().camera_pose, usual, atol=1e-3)  # and back again
    robot.observe()  # a wide look ...
    truth = robot.ground_truth()
    obj = truth.objects[0]
    robot.execute(GraspAction(object=obj.id, category=obj.category, bbox=obj.bbox, destination="target"))
    assert np.allclose(robot.observe().camera_pose, usual, atol=1e-3)  # ... and after a grasp the usual one


class _FirstGraspAtNothing(RobotPlugin):
    """The real robot, except that the first grasp is aimed at a bare patch of table."""

    def __init__(self, robot):
        self.robot = robot
        self.results: list[GraspResult] = []

    def reset(self, spec):
        self.robot.reset(spec)

    def observe(self):
        return self.robot.observe()

    def ground_truth(self):
        return self.robot.ground_truth()

    def execute(self, action):
        if not self.results:
            truth = self.robot.ground_truth()
            action = GraspAction(object=action.object, category=action.category,
                                 bbox=_empty_patch(self.robot._observation, truth), destination=action.destination)
        result = self.robot.execute(action)
        self.results.append(result)
        return result


def _empty_patch(obs, truth):
    h, w = obs.depth.shape
    boxes = [o.bbox for o in truth.objects]
    for y in range(10, h - 30, 10):
        for x in range(10, w - 30, 10):
            box = (x, y, x + 20, y + 20)
            if obs.depth[y:y + 20, x:x + 20].min() > 0 and not any(
                    b[0] - 5 < box[2] and box[0] < b[2] + 5 and b[1] - 5 < box[3] and box[1] < b[3] + 5 for b in boxes):
                return box
    raise AssertionError("no bare table in view")


def test_closed_loop_single_target_with_a_failed_first_grasp(robot):
    """A failed grasp is reported as failed, the tree retries, and the target reaches the target area."""
    from executive.hosting import PluginSet
    from executive.runner import executive_registry
    from executive.tree import load_tree
    from experiments.episode_run import TREES_DIR

    seed, target = None, None
    for candidate in range(20):
        robot.reset(SceneSpec(seed=candidate))
        robot.observe()
        truth = robot.ground_truth()
        free = [o for o in truth.objects if o.category in EASY and not truth.children(o.id) and not truth.parents(o.id)]
        if free:
            seed, target = candidate, free[0]
            break
    assert target is not None
    wrapper = _FirstGraspAtNothing(robot)
    names = {"perception": "oracle", "planner": "hsrn_pomdp", "robot": "sapien_ur5e"}
    inputs = {"targets": [target.id], "seed": seed, "max_grasps": 6}
    with PluginSet.start(names, options={"perception": {"noise": "none"}}, instances={"robot": wrapper}) as plugins:
        tree = load_tree(str(TREES_DIR / "single_target.xml"), executive_registry(), context={"plugins": plugins}, inputs=inputs)
        status = tree.tick_until_done(period_s=0.005, timeout_s=300)
    assert not wrapper.results[0].success and "no object" in wrapper.results[0].failure_reason
    assert len(wrapper.results) >= 2  # the tree retried
    assert status.name == "SUCCESS", tree.failures
    assert robot.placements.get(target.id) == "target"
    # the env's evaluation reports the same: off the table, in the target area, nothing held
    info = robot.env.evaluate()
    assert bool(info["in_target_area"][0, target.id]) and not bool(info["on_table"][0, target.id])
    assert not bool(info["holding"][0])
    assert all(r.duration_s >= 0 for r in wrapper.results)
    assert 2.0 < wrapper.results[-1].duration_s < 30.0  # a grasp-and-place takes seconds of robot time


@pytest.mark.slow
def test_calibration_refuses_negative_trial_counts(tmp_path, capsys):
    import argparse

    from experiments.grasp_calibration import CalibrateGrasps

    command = CalibrateGrasps()
    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    assert command.run(parser.parse_args(["--alone-trials", "-1", "--out", str(tmp_path)])) == 2
    assert "--alone-trials must not be negative" in capsys.readouterr().err
    assert not (tmp_path / "grasp_success_rates.json").exists()


def test_calibration_writes_a_capability_file_the_planners_read(tmp_path):
    import argparse

    from plugins.planners.capabilities import Capabilities
    from experiments.grasp_calibration import CalibrateGrasps

    command = CalibrateGrasps()
    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    args = parser.parse_args(["--trials", "2", "--categories", "apple,fork,saucer", "--carry-trials", "2",
                              "--alone-trials", "2", "--image-size", "320x240", "--out", str(tmp_path)])
    assert command.run(args) == 0
    data = __import__("json").loads((tmp_path / "grasp_success_rates.json").read_text())
    assert data["provisional"] is False and data["trials"] == 2 and data["carry_trials"] == 2
    assert set(data["categories"]) == {"apple", "fork", "saucer"}
    assert data["categories"]["saucer"]["carry_trials"] == 2 and "carry" not in data["categories"]["apple"]
    assert set(data["categories"]["saucer"].get("carry_by_child", {})) <= {"cup"}
    assert set(data["categories"]["saucer"].get("child_alone", {})) <= {"cup"}
    capabilities = Capabilities.load(tmp_path / "grasp_success_rates.json")
    # the recall file is still provisional (the perception issue measures it); the grasp rates are not
    assert 0.0 < capabilities.grasp("apple") <= 1.0 and capabilities.grasp_rates["apple"] == data["categories"]["apple"]["grasp"]
    assert (tmp_path / "grasp_success_rates.png").stat().st_size > 0


@pytest.mark.slow
def test_episode_evaluation_on_one_scene(tmp_path):
    import argparse
    import json

    from experiments.episode_table import EvalEpisodes

    command = EvalEpisodes()
    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    args = parser.parse_args(["--scenes", "1", "--tasks", "ST", "--objects", "3", "--image-size", "320x240",
                              "--max-grasps", "4", "--step-reports", "--out", str(tmp_path)])
    assert command.run(args) == 0
    table = json.loads((tmp_path / "table3.json").read_text())
    assert set(table["table"]["ST"]) == {"traversal", "hsrn_pomdp"}
    assert "privileged" in (tmp_path / "table3.md").read_text().lower()
    for episode in json.loads((tmp_path / "episodes.json").read_text()):
        assert episode["ideal_grasps"] >= 1  # a target to fetch needs a grasp even with an ideal robot
        steps = tmp_path / "episodes" / f"scene00_ST_{episode['planner']}" / "steps"
        assert len(list(steps.glob("step_*.png"))) == episode["grasps"]
        # each episode's own page, linked from the evaluation's page
        assert (steps.parent / "index.html").is_file()
        assert f'href="episodes/scene00_ST_{episode["planner"]}/index.html"' in (tmp_path / "index.html").read_text()


def test_step_record_uses_the_perceived_scene_and_chain_the_executive_leaves(tmp_path):
    import json

    from executive.messages import GraspStep, Plan, Relation, SceneObject
    from plugins.robots.sapien_ur5e.step_report import PERCEIVED_SCENE_FILE, PLAN_FILE, write_robot_step

    steps = tmp_path / "steps"
    steps.mkdir()
    scene = SceneGraph(objects=(SceneObject(0, "plate", bbox=(10, 10, 60, 50)), SceneObject(1, "apple", bbox=(20, 15, 40, 35))),
                       relations=(Relation(0, 1, "stable"),))
    plan = Plan(planner="hsrn_pomdp", targets=(0,), chain=(GraspStep(0, "target", (1,)),))
    (steps / PERCEIVED_SCENE_FILE).write_text(scene.to_json())
    (steps / PLAN_FILE).write_text(plan.to_json())
    obs = Observation(rgb=np.zeros((64, 80, 3), np.uint8), depth=np.zeros((64, 80), np.uint16), intrinsics=np.eye(3),
                      camera_pose=np.eye(4), stamp=1.5)
    action = GraspAction.from_step(plan.first, scene)
    result = GraspResult(success=True, duration_s=7.0, moved=("obj00_plate", "obj01_apple"))
    path = write_robot_step(tmp_path, 1, obs, None, action, result, {"grasp": {"kind": "rim"}})
    assert path.exists() and path.stat().st_size > 0
    record = json.loads((steps / "robot_steps.jsonl").read_text().splitlines()[0])
    assert record["plan"]["chain"][0]["carries"] == [1]
    assert record["perceived_scene"]["relations"][0]["kind"] == "stable"


def test_paired_time_saving_compares_only_tasks_both_planners_completed():
    from experiments.episode_outcomes import paired_saving

    def ep(planner, seed, success, sim_s):
        return {"task": "ST", "planner": planner, "seed": seed, "success": success, "sim_s": sim_s}

    episodes = [ep("traversal", 0, True, 20.0), ep("hsrn_pomdp", 0, True, 15.0),
                ep("traversal", 1, True, 30.0), ep("hsrn_pomdp", 1, False, 90.0),  # ours failed: left out
                ep("traversal", 2, False, 80.0), ep("hsrn_pomdp", 2, True, 10.0)]  # baseline failed: left out
    paired = paired_saving(episodes, ["ST", "MT"], "hsrn_pomdp", "traversal")
    assert paired["ST"]["scenes"] == 1 and paired["ST"]["percent"] == 25.0
    assert "MT" not in paired and paired["mean"] == 25.0


class _StackSetupRobot:
    """Stands in for the simulated robot in the stack calibrations: a fixed scene (``truth``),
    grasps scripted by ``execute``; each instance is kept in the subclass's ``made``."""

    made: list = []
    truth: SceneGraph | None = None

    def __init__(self, **options):
        self.placements, self.grasped = {}, []
        self.made.append(self)

    def reset(self, spec):
        self.placements = {}

    def observe(self):
        return None

    def ground_truth(self):
        return self.truth

    def close(self):
        pass


def test_carry_calibration_counts_only_lifts_of_the_supporter_itself(monkeypatch):
    # a plate stack: the pads held the top plate's wall and lifted it alone, and the robot
    # reported success; that is no carry of the stack
    from executive.messages import Relation, SceneObject
    from experiments import grasp_calibration as calibration
    from plugins.robots.sapien_ur5e import robot_plugin

    class StackRobot(_StackSetupRobot):
        made: list = []
        # the top plate first: the bottom one is the supporter whatever the order
        truth = SceneGraph(objects=(SceneObject(1, "plate", 1.0, (0, 0, 9, 9)), SceneObject(0, "plate", 1.0, (0, 0, 9, 9))),
                           relations=(Relation(0, 1, "stable"),))

        def execute(self, action):
            self.grasped.append(action.object)
            self.placements = {1: "target"}  # only the child left the table
            return GraspResult(success=True, duration_s=7.0, moved=("obj01_plate",))

    monkeypatch.setattr(robot_plugin, "SapienUR5eRobot", StackRobot)
    result = calibration.measure_carry([("plate", "plate")], trials=3, seed=0, progress=None)
    entry = result["plate"]["kinds"]["plate"]
    assert entry["trials"] == 3 and entry["lifts"] == 3 and entry["stays"] == 0  # three failed carries
    assert entry["outcomes"] == {"the supporter stayed: only its child was lifted": 3}
    assert StackRobot.made[0].grasped == [0, 0, 0]  # the bottom plate, carrying the top one


def test_a_calibration_where_no_carry_kept_its_child_still_writes_valid_rates(tmp_path):
    from plugins.planners.capabilities import Capabilities
    from experiments.grasp_calibration import write_rates_file

    results = {"saucer": {"trials": 2, "successes": 0, "durations_s": [], "failures": {}}}
    carry = {"saucer": {"trials": 2, "lifts": 2, "stays": 0, "outcomes": {},
                        "kinds": {"cup": {"trials": 2, "lifts": 2, "stays": 0, "outcomes": {}, "children": ["cup"]}}}}
    write_rates_file(tmp_path / "rates.json", results, trials=2, seed=0, wall_s=1.0, carry=carry, carry_trials=2)
    caps = Capabilities.load(tmp_path / "rates.json")
    assert caps.default_carry == 0.25 and caps.carry("saucer", "cup") == 0.25 and caps.grasp("saucer") == 0.25


def test_a_calibration_of_some_categories_replaces_only_their_entries_and_recounts_the_defaults(tmp_path):
    from plugins.planners.capabilities import Capabilities
    from experiments.grasp_calibration import merged_rates, write_rates_file

    old = write_rates_file(tmp_path / "old.json", {
        "saucer": {"trials": 20, "successes": 2, "durations_s": [], "failures": {}},
        "bowl": {"trials": 20, "successes": 20, "durations_s": [], "failures": {}}}, trials=20, seed=0, wall_s=1.0,
        carry={"bowl": {"trials": 10, "lifts": 10, "stays": 9, "outcomes": {}, "kinds": {}}}, carry_trials=10)
    new = write_rates_file(tmp_path / "new.json", {"saucer": {"trials": 20, "successes": 16, "durations_s": [],
                                                              "failures": {}}}, trials=20, seed=0, wall_s=2.0,
                           carry={"saucer": {"trials": 10, "lifts": 9, "stays": 0, "outcomes": {}, "kinds": {}}},
                           carry_trials=10)
    merged = merged_rates(old, new)
    assert merged["categories"]["bowl"] == old["categories"]["bowl"]
    assert merged["categories"]["saucer"] == new["categories"]["saucer"]
    assert merged["default"]["grasp"] == 0.9 and merged["default"]["carry_lifts"] == 19  # (16 + 20) / 40; 10 + 9
    assert merged["updated"][-1]["categories"] == ["saucer"]
    (tmp_path / "merged.json").write_text(__import__("json").dumps(merged))
    assert Capabilities.load(tmp_path / "merged.json").grasp("saucer") == 0.8


def test_a_success_that_put_a_non_target_with_the_targets_is_not_clean():
    from experiments.episode_outcomes import summarise

    def ep(success, misplaced):
        return {"task": "MT", "planner": "traversal", "seed": 0, "success": success, "grasps": 3, "sim_s": 20.0,
                "wall_s": 5.0, "non_targets_in_target_area": misplaced}

    row = summarise([ep(True, 0), ep(True, 2), ep(False, 0)], ["MT"], ["traversal"])["MT"]["traversal"]
    assert row["successes"] == 2 and row["clean_successes"] == 1 and row["episodes"] == 3


def test_failed_episodes_are_listed_with_their_cause():
    from experiments.episode_outcomes import failure_cause

    budget = {"seed": 3, "task": "ST", "planner": "hsrn_pomdp", "grasps": 15, "status": "FAILURE", "placements": {},
              "objects": {"3": "obj03_saucer"},
              "failures": ["ExecuteGrasp: grasp of object 3 failed: the gripper closed on nothing",
                           "GraspBudgetLeft: grasp guard: 15 of at most 15 grasps used and the task is not done"]}
    assert failure_cause(budget) == ("scene 3 ST hsrn_pomdp (15 grasps): grasp budget used up; before: "
                                     "ExecuteGrasp: grasp of object 3 failed: the gripper closed on nothing [obj03_saucer]")
    dropped = {"seed": 1, "task": "ST", "planner": "traversal", "grasps": 2, "status": "SUCCESS", "failures": [],
               "placements": {"obj00_plate": "dropped", "obj01_plate": "non_target"}}
    assert "not every target" in failure_cause(dropped) and "obj00_plate" in failure_cause(dropped)
    held = {"seed": 8, "task": "TC", "planner": "traversal", "grasps": 6, "status": "SUCCESS", "failures": [],
            "placements": {"obj00_plate": "target"}, "targets_left_at": {"obj01_plate": [-0.38, 0.0, 0.41]}}
    assert "obj01_plate at height 0.41 m (hanging in the gripper)" in failure_cause(held)


def test_child_alone_calibration_counts_held_grasps_and_supporters_lifted_along(monkeypatch, tmp_path):
    # a nest: the inner bowl is grasped alone; the first two grasps take the outer bowl along,
    # the third fails to hold
    from executive.messages import Relation, SceneObject
    from plugins.planners.capabilities import Capabilities
    from experiments import grasp_calibration as calibration
    from plugins.robots.sapien_ur5e import robot_plugin

    class NestRobot(_StackSetupRobot):
        made: list = []
        truth = SceneGraph(objects=(SceneObject(0, "bowl", 1.0, (0, 0, 9, 9)), SceneObject(1, "bowl", 1.0, (2, 2, 7, 7))),
                           relations=(Relation(0, 1, "stable"),))

        def execute(self, action):
            self.grasped.append((action.object, action.destination, tuple(action.carries)))
            if len(self.grasped) == 3:
                return GraspResult(success=False, duration_s=5.0, failure_reason="the gripper closed on nothing")
            self.placements = {0: "non_target", 1: "non_target"}
            return GraspResult(success=True, duration_s=7.0, moved=("obj00_bowl", "obj01_bowl"))

    monkeypatch.setattr(robot_plugin, "SapienUR5eRobot", NestRobot)
    alone = calibration.measure_child_alone([("bowl", "bowl")], trials=3, seed=0, progress=None)
    entry = alone["bowl"]["bowl"]
    assert (entry["setups"], entry["grasps"], entry["dragged"]) == (3, 2, 2)
    assert NestRobot.made[0].grasped == [(1, "non_target", ())] * 3  # the child, carrying nothing
    results = {"bowl": {"trials": 2, "successes": 2, "durations_s": [], "failures": {}}}
    calibration.write_rates_file(tmp_path / "rates.json", results, trials=2, seed=0, wall_s=1.0, alone=alone)
    caps = Capabilities.load(tmp_path / "rates.json")
    assert caps.grasp_alone("bowl", "bowl") == pytest.approx(2 / 3, abs=1e-4) and caps.drag("bowl", "bowl") == 1.0
    assert caps.grasp("bowl") == 1.0  # the isolated rate is its own


def test_ideal_grasps_count_what_the_plans_alone_need():
    from executive.messages import Relation, SceneObject
    from executive.plugins import load_plugin
    from experiments.episode_run import ideal_grasps

    # a plate, a bowl resting stably on it, an apple in the bowl
    truth = SceneGraph(objects=(SceneObject(0, "plate", 1.0, None), SceneObject(1, "bowl", 1.0, None),
                                SceneObject(2, "apple", 1.0, None)),
                       relations=(Relation(0, 1, "stable"), Relation(1, 2, "stable")))
    traversal = load_plugin("planner", "traversal")
    ideal_pomdp = load_plugin("planner", "hsrn_pomdp", ideal_robot=True)
    assert ideal_grasps(traversal, truth, [0]) == 3  # apple, bowl, plate
    assert ideal_grasps(ideal_pomdp, truth, [0]) == 2  # the bowl with its apple, then the plate
    assert ideal_grasps(traversal, truth, "all") == 3
    assert ideal_grasps(ideal_pomdp, truth, "all") == 1  # the stack in one grasp


def test_the_depth_check_tells_a_lifted_object_from_one_whose_load_alone_was_lifted():
    from plugins.robots.sapien_ur5e.outcome import object_stayed

    # a camera 0.5 m above the table looking straight down; the box shows the object in its
    # middle and what it stands on around it
    intrinsics = np.array([[500.0, 0, 40], [0, 500.0, 32], [0, 0, 1]])
    pose = np.array([[1.0, 0, 0, 0], [0, -1, 0, 0], [0, 0, -1, 0.5], [0, 0, 0, 1]])
    box = (16, 12, 64, 52)

    def frame(height_mm, support_mm=0, load_mm=None):
        d = np.full((64, 80), 500, np.uint16)
        d[8:56, 12:68] = 500 - support_mm
        d[16:48, 20:60] = 500 - height_mm
        if load_mm is not None:
            d[24:40, 30:50] = 500 - load_mm
        return Observation(rgb=np.zeros((64, 80, 3), np.uint8), depth=d, intrinsics=intrinsics, camera_pose=pose)

    # a 20 mm high object on the table, after the grasp: gone, a 3 mm crumb, or still there
    for after_mm, stayed in ((0, False), (3, False), (10, True), (20, True)):
        assert object_stayed(frame(20), frame(after_mm), box) is stayed, after_mm
    # a bowl standing on a plate (its floor 6 mm up) with an apple in it: the bowl and the apple
    # went, and the plate's floor is left; or the apple alone went, and the bowl is left
    before = frame(40, support_mm=6, load_mm=60)
    assert not object_stayed(before, frame(6, support_mm=6), box)
    assert object_stayed(before, frame(40, support_mm=6), box)


def test_a_side_grasp_presses_a_vessel_with_a_bounded_squeeze_not_the_force_limit():
    import dataclasses

    from plugins.robots.sapien_ur5e.arm import JAW_CLOSE_TARGET, SIDE_SQUEEZE_DEPTH, close_target

    glass = dataclasses.replace(_candidate(kind="side"), object_width=0.075, squeeze_width=0.075)
    assert close_target(glass) == pytest.approx(0.0375 - SIDE_SQUEEZE_DEPTH)
    assert close_target(_candidate()) == JAW_CLOSE_TARGET  # a body from above: the force limit
    assert close_target(glass, cutlery=True) == 0.0
    banana = dataclasses.replace(_candidate(), squeeze_width=0.034)  # a lying body from above
    assert close_target(banana) == pytest.approx(0.017 - SIDE_SQUEEZE_DEPTH)


@contextlib.contextmanager
def _isolated(category: str, trial_seed: int, place: tuple[float, float] | None = None):
    """(robot, the object, its GraspView) of an isolated trial as `executive calibrate grasps` sets it
    up (``place``: at that table x, y instead of the trial's own)."""
    from plugins.robots.sapien_ur5e.grasp.candidate import GraspView
    from plugins.robots.sapien_ur5e.robot_plugin import SapienUR5eRobot
    from plugins.robots.sapien_ur5e.scene_options import isolated_plan

    robot = SapienUR5eRobot(objects=1)
    try:
        options = ({"isolated": category} if place is None else
                   {"plan": isolated_plan(category, trial_seed, x_range=(place[0],) * 2, y_range=(place[1],) * 2)})
        robot.reset(SceneSpec(seed=trial_seed, options=options))
        robot.observe()
        [obj] = robot.ground_truth().objects
        yield robot, obj, GraspView.of(robot._observation, category, obj.bbox, robot_xy=robot._arm.base_xy())
    finally:
        robot.close()


def _fetched(robot, obj) -> None:
    result = robot.execute(GraspAction(object=obj.id, category=obj.category, bbox=obj.bbox, destination="target"))
    assert result.success, result.failure_reason
    assert robot.placements.get(obj.id) == "target"


@contextlib.contextmanager
def _scene(seed: int, scene_set: str):
    """(robot, the true scene) of Table III's scene ``seed`` of ``scene_set``, looked at once."""
    from plugins.robots.sapien_ur5e.robot_plugin import SapienUR5eRobot

    robot = SapienUR5eRobot(objects="3-6", scene_set=scene_set)
    try:
        robot.reset(SceneSpec(seed=seed))
        robot.observe()
        yield robot, robot.ground_truth()
    finally:
        robot.close()


def _fetched_with(robot, obj, loads) -> None:
    """``obj`` grasped into the target area carrying ``loads``: a success, and all of them there."""
    result = robot.execute(GraspAction(object=obj.id, category=obj.category, bbox=obj.bbox, destination="target",
                                       carries=tuple(loads)))
    assert result.success, result.failure_reason
    assert all(robot.placements.get(k) == "target" for k in (obj.id, *loads))


def test_a_bowl_lifted_off_a_plate_with_its_load_is_a_success_not_only_the_load():
    # scene 5 of the random set: a bowl on a plate with a lemon in it, all taken together; the
    # plate's floor, 6 mm above the table, still rose where the bowl had stood, and the depth
    # check called the bowl left behind
    with _scene(5, "random") as (robot, truth):
        [bowl] = [o for o in truth.objects if o.category == "bowl"]
        assert [truth.objects[r.parent].category for r in truth.relations if r.child == bowl.id] == ["plate"]
        loads = [r.child for r in truth.relations if r.parent == bowl.id and r.kind == "stable"]
        assert loads
        _fetched_with(robot, bowl, loads)


def test_a_grasp_whose_lift_would_drive_the_wrist_into_the_table_gives_way_to_one_that_lifts_clear():
    # paper-like scene 3: a bowl with a pear in it near the base; its side grasp's pre-grasp has
    # only a folded arm pose, whose straight lift pressed the wrist into the table, and neither
    # the carry nor the way home could be planned from there ("the start configuration is in
    # collision"); the rim pinch lifts clear
    with _scene(3, "paper") as (robot, truth):
        bowl = truth.objects[3]
        assert bowl.category == "bowl" and [r.child for r in truth.relations if r.parent == 3] == [4]
        _fetched_with(robot, bowl, [4])


def test_a_side_grasp_comes_down_to_its_pre_grasp_from_above_and_leaves_the_cup_standing():
    # isolated cup trial 3003: the path straight to the low pre-grasp swept the hand through the
    # cup (the planner knows the table and the bins only) and knocked it onto its side
    with _isolated("cup", 3003) as (robot, cup, _):
        _fetched(robot, cup)


def test_a_plate_rim_grasp_brings_its_inner_pad_down_inside_the_foot():
    # isolated trial 4: opened 60 mm, the inner pad came down on the plate's wall outside its
    # foot, tipped the plate 13 degrees, and the jaws closed on nothing
    from plugins.robots.sapien_ur5e.grasp.rim import plate_rim

    with _isolated("plate", 4) as (robot, plate, view):
        assert plate_rim(view)[0].opening == pytest.approx(0.09)
        _fetched(robot, plate)


def test_a_saucer_held_by_its_chord_with_a_light_squeeze_arrives_in_the_target_area():
    # isolated trial 12000: squeezed with the gripper's default 60 N, the oblique contacts turned
    # the saucer about them while the arm held still after the lift, and it slid out in the carry
    from plugins.robots.sapien_ur5e.grasp.chord import saucer_chord
    from plugins.robots.sapien_ur5e.ur5e_agent import GRIPPER_FORCE

    with _isolated("saucer", 12000) as (robot, saucer, view):
        assert saucer_chord(view)[0].grip_force < GRIPPER_FORCE
        _fetched(robot, saucer)


def test_the_top_plate_of_a_stack_is_taken_alone_with_a_light_squeeze():
    # the child-alone calibration's trial 50000: at the default 60 N the pinch of the top plate's
    # sloped wall pushed it out between the pads in the lift
    from experiments.grasp_calibration import _stack_trial
    from plugins.robots.sapien_ur5e.robot_plugin import SapienUR5eRobot

    robot = SapienUR5eRobot(objects=2)
    try:
        truth, bottom = _stack_trial(robot, "plate", "plate", 50000)
        [top] = [truth.objects[r.child] for r in truth.relations if r.parent == bottom.id and r.kind == "stable"]
        result = robot.execute(GraspAction(object=top.id, category="plate", bbox=top.bbox, destination="non_target"))
        assert result.success, result.failure_reason
        assert robot.placements == {top.id: "non_target"}  # the plate under it stayed on the table
    finally:
        robot.close()


@pytest.mark.parametrize("category, trial_seed, place, cut_by", [
    ("orange", 7102, (-0.193, -0.279), "the image's corner"),
    ("apple", 7100, (-0.22, 0.0), "the robot's own fingers"),
])
def test_a_fruit_the_image_shows_only_part_of_is_taken_with_the_jaws_wide_open(category, trial_seed, place, cut_by):
    # opened to the width of the part it saw (48 mm for a 74 mm orange in the corner), the jaws
    # came down on the fruit and wedged it against a finger's outside, where it stayed through
    # the release; an apple under the fingers in the image closed on nothing
    from plugins.robots.sapien_ur5e.grasp.candidate import MAX_STROKE
    from plugins.robots.sapien_ur5e.grasp.points import cut_off
    from plugins.robots.sapien_ur5e.grasp.top_down import top_down_centre

    with _isolated(category, trial_seed, place) as (robot, fruit, view):
        assert cut_off(view), cut_by
        h, w = view.depth.shape
        x1, y1, x2, y2 = view.bbox
        assert (min(x1, y1) <= 2 or x2 >= w - 2 or y2 >= h - 2) == (cut_by == "the image's corner")
        assert top_down_centre(view)[0].opening == pytest.approx(MAX_STROKE)
        _fetched(robot, fruit)


def test_a_saucer_the_image_cuts_off_is_held_by_a_chord_measured_from_its_visible_arc():
    # the main job's seed 2 gave up on a saucer at the image's corner: with the clearance of a
    # saucer seen whole, the pads closed on a chord so far out that it fell out in the carry
    from plugins.robots.sapien_ur5e.grasp.points import cut_off

    with _isolated("saucer", 7000, place=(-0.16, 0.25)) as (robot, saucer, view):
        assert cut_off(view)
        _fetched(robot, saucer)


def test_a_banana_pressed_with_a_bounded_squeeze_holds_through_the_lift():
    # isolated trial 15: squeezed with the force limit, the pads sank into the banana in the
    # solver (the jaws went on closing from 35 mm to 8 mm), it turned 40 degrees in the grip and
    # slipped out in the lift
    from plugins.robots.sapien_ur5e.grasp.top_down import top_down_centre

    with _isolated("banana", 15) as (robot, banana, view):
        diameter = robot.env.plan.objects[banana.id].model.height  # lying on its side: its height is its thickness
        assert top_down_centre(view)[0].squeeze_width == pytest.approx(diameter, abs=0.006)
        _fetched(robot, banana)


def test_a_glass_taken_from_the_side_leaves_the_gripper_over_the_bin():
    # the main job's seed 3: squeezed with the force limit, a finger tunnelled through the glass's
    # wall and the glass stayed on it when the jaws opened; every later grasp then failed
    from plugins.robots.sapien_ur5e.robot_plugin import SapienUR5eRobot

    robot = SapienUR5eRobot()
    try:
        robot.reset(SceneSpec(seed=3))
        robot.observe()
        [glass] = [o for o in robot.ground_truth().objects if o.category == "glass"]
        result = robot.execute(GraspAction(object=glass.id, category="glass", bbox=glass.bbox, destination="target"))
        assert result.success, result.failure_reason
        assert any("glass" in name for name in result.moved)
        assert robot.env.agent.gripper_opening() > 0.1  # open, and nothing left in it
        assert robot.placements.get(glass.id) == "target"
    finally:
        robot.close()

