"""The simulated UR5e as a robot plugin: dining-table scenes, wrist RGB-D, grasps from perception.

Verbs (``executive.plugins.RobotPlugin``):

* ``reset(SceneSpec)`` builds the scene of ``spec.seed`` (3-6 objects by default;
  :mod:`.scene_options`) with the arm at its observation pose and lets the objects settle.
  Nothing of an earlier episode survives it: the env rebuilds its PhysX scene, agent and
  sensors, and the robot's own state (camera noise draws and looks, the wide look's IK, the
  retries' memory, the motion planner and the generators it draws from, the clock) starts
  again from the seed, so an episode's result depends on its seed alone;
* ``observe()`` returns the wrist camera's frame at the observation pose (the arm goes there
  first if it is elsewhere; every second look without a grasp between is the wide look,
  :mod:`.camera`): RGB, depth in mm (D435i-like noise unless ``camera_noise=false``),
  intrinsics, world-from-camera pose (OpenCV axes), stamp = simulated seconds since reset;
* ``execute(GraspAction)`` grasps from the action's **box and the last observation's depth**
  (:mod:`.grasp`; no ground truth), lifts, carries to the target or non-target bin beside the
  table, releases and returns to the observation pose (:mod:`.arm`).  Success is the gripper's
  state (the jaws stopped on something and still hold it after the lift) and whether the object
  left the table (:mod:`.outcome`); a retry varies the pose (:mod:`.retries`); a bad action
  comes back as a failed GraspResult with the reason, never as an exception;
* ``ground_truth()`` is the PRIVILEGED channel (oracle perception, evaluation): the objects
  still on the table that the last observation shows, ids = the env's object indices (stable
  over an episode), their visible boxes in that image, and the support relations from physics
  (:mod:`.world.physics_labels`).

``report_dir`` (option) makes the robot write, per executed grasp, the observation with the
grasped box and grasp point, the ground-truth SRT and the result under ``<report_dir>/steps/``
(see :mod:`.step_report`).
"""

from __future__ import annotations

import gc
import time
from pathlib import Path
from typing import Any

import numpy as np

from executive.messages import GraspAction, GraspResult, Observation, SceneGraph, SceneSpec
from executive.plugins import PluginError, RobotPlugin

from . import CAPABILITIES_FILE
from .grasp.candidate import GraspError, GraspView
from .grasp.strategies import GRASP_TABLES, grasp_groups
from .outcome import ONLY_LOAD_LIFTED, object_stayed
from .retries import MAX_TRIES_PER_OBJECT, FailedGrasps, footprint, varied
from .scene_options import SceneOptions
from .step_report import write_robot_step
from .world.tableware import CUTLERY

__all__ = ["SapienUR5eRobot"]

# where grasp poses come from, both from the box and the depth image only (:mod:`.grasp.strategies`)
GRASP_PLANNERS = tuple(GRASP_TABLES)


class SapienUR5eRobot(RobotPlugin):
    """UR5e + 140 mm gripper + wrist D435i on a procedurally generated dining table (SAPIEN, CPU).

    Options: ``objects`` (count or range, default ``"3-6"``), ``image_width`` / ``image_height``
    (default 640 x 480, the D435i colour stream; smaller sizes are resized with intrinsics
    scaled), ``camera_noise`` (depth noise and dropouts, default true), ``seed`` (camera noise
    draws: 0, the default, draws each scene's from its seed alone, another value from both), ``clutter_probability`` (share of unordered scenes, default 0: the tasks are about
    orderly stacking), ``scene_set`` (``random``: every category in the sampler's pattern mix;
    ``paper``: bowls, mugs, cutlery and fruit in stacks, the paper's Fig. 8; a reset's
    ``scene_set`` option overrides it), ``include`` (categories every scene has), ``settle_time``
    (s), ``min_visible_pixels`` (ground truth lists only objects the image shows with at least
    this many pixels), ``grasp_planner`` (``grasp_pose``: the measured grasps first, the
    support-level ones as fallbacks; ``perception_grasp``: the support-level ones alone),
    ``report_dir`` (per-step records).
    """

    CAPABILITIES_FILE = CAPABILITIES_FILE

    def __init__(self, objects: Any = "3-6", image_width: int = 640, image_height: int = 480,
                 camera_noise: bool = True, seed: int = 0, clutter_probability: float = 0.0,
                 settle_time: float = 2.5, min_visible_pixels: int = 60, report_dir: str | None = None,
                 include: Any = None, grasp_planner: str = "grasp_pose", scene_set: str = "random"):
        self.scene_options = SceneOptions.parse(objects, scene_set, clutter_probability, include)
        self.image_size = (int(image_width), int(image_height))
        if not (16 <= self.image_size[0] <= 1920 and 16 <= self.image_size[1] <= 1080):
            raise PluginError(f"image size {self.image_size[0]}x{self.image_size[1]} is out of range")
        self.camera_noise = bool(camera_noise)
        self.seed = int(seed)
        self.settle_time = float(settle_time)
        self.min_visible_pixels = int(min_visible_pixels)
        self.report_dir = Path(report_dir) if report_dir else None
        if grasp_planner not in GRASP_PLANNERS:
            raise PluginError(f"unknown grasp_planner {grasp_planner!r} (one of {', '.join(GRASP_PLANNERS)})")
        self.grasp_planner = grasp_planner
        self._env = None
        self._arm = None  # the arm and the camera come with the env, at the first reset
        self._camera = None
        self._observation: Observation | None = None
        self._segmentation: np.ndarray | None = None  # env object index per pixel of the last observation
        self._labels = None
        self._truth: SceneGraph | None = None  # the last ground truth handed out, for the step record
        self._step = 0
        self._seed = None
        self._failed = FailedGrasps()  # since the last reset
        self._observation_qpos = None  # the arm pose of the last observation (None: the usual one)

    # ------------------------------------------------------------------ world
    def _start(self) -> None:
        # the simulator (SAPIEN, ManiSkill, mplib) loads with the first scene, not with this class:
        # `executive run` also loads the class for its capability file where the robot runs elsewhere
        from .arm import Arm
        from .camera import WristCamera
        from .robot_world import make_env

        # what the imports made lives as long as the process: out of the collector's scans, which
        # ManiSkill runs at every scene rebuild
        gc.freeze()
        self._env = make_env(num_objects=self.scene_options.object_range,
                             clutter_probability=self.scene_options.clutter_probability, settle_time=self.settle_time)
        self._arm = Arm(self._env)
        self._camera = WristCamera(self.image_size, self.camera_noise, self.seed)

    @property
    def env(self):
        if self._env is None:
            raise PluginError("the robot has no scene yet: reset it first")
        return self._env

    def reset(self, spec: SceneSpec) -> None:
        """The scene of ``spec`` in a fully reset simulator: what happens next depends on the seed alone."""
        if self._env is None:
            self._start()
        from .motion import seed_motion

        config, plan = self.scene_options.for_reset(spec)
        options = {"sampler_config": config}
        if plan is not None:
            options["plan"] = plan
        seed = int(spec.seed)
        # every reset reconfigures (DiningTable-v1): a new PhysX scene, agent, controllers and sensors
        self._env.reset(seed=seed, options=options)
        self._seed = seed
        seed_motion(seed)  # IK restarts and RRT samples: the episode's own, whatever ran before
        self._arm.reset(self._env.settle_report.get("seconds", 0.0))
        self._camera.reset(seed)
        self._observation = None
        self._segmentation = None
        self._labels = None
        self._truth = None
        self._step = 0
        self._failed.clear()
        self._observation_qpos = None

    # ------------------------------------------------------------------ observe
    def observe(self) -> Observation:
        """A frame from the observation pose; every second look without a grasp between looks wider."""
        env, arm, camera = self.env, self._arm, self._camera
        arm.go_to_view()
        qpos = camera.next_look(arm)
        if qpos is not None:
            arm.go_to_view(qpos)
        self._observation_qpos = qpos
        frame = camera.frame(env)
        if qpos is None:
            camera.usual_pose = frame.camera_pose
        self._segmentation = frame.segmentation
        self._truth = None
        self._observation = Observation(rgb=frame.rgb, depth=frame.depth, intrinsics=frame.intrinsics,
                                        camera_pose=frame.camera_pose, stamp=round(arm.seconds, 4), frame_id="wrist_camera",
                                        robot_mask=frame.robot_mask)
        return self._observation

    # ------------------------------------------------------------------ ground truth (privileged)
    def visible_boxes(self) -> dict[int, tuple[int, int, int, int]]:
        """Env index -> visible box (x1 y1 x2 y2) in the last observation, for objects still on the table."""
        if self._segmentation is None:
            return {}
        boxes = {}
        for k in self.env.present:
            mask = self._segmentation == k
            if int(mask.sum()) < self.min_visible_pixels:
                continue
            ys, xs = np.nonzero(mask)
            boxes[k] = (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)
        return boxes

    def ground_truth(self) -> SceneGraph:
        if self._observation is None:
            self.observe()
        if self._labels is None:
            self._labels = self.env.support_labels()
        labels = self._labels
        boxes = self.visible_boxes()
        visible = [k for k in labels.indices if k in boxes]
        categories = {k: self.env.plan.objects[k].category for k in labels.indices}
        self._truth = labels.scene_graph(categories, boxes, subset=visible)
        return self._truth

    @property
    def placements(self) -> dict[int, str]:
        """Env index -> area ("target", "non_target", "dropped") of the objects that left the table."""
        return {} if self._env is None else self._env.placements

    @property
    def sim_time(self) -> float:
        """Simulated seconds since the last reset (settling included)."""
        return 0.0 if self._arm is None else self._arm.seconds

    def object_name(self, index: int) -> str:
        return self.env.objects[index].name

    def object_position(self, index: int) -> np.ndarray:
        """World position of an object (privileged: for evaluation)."""
        return self.env.position(index)

    # ------------------------------------------------------------------ execute
    def execute(self, action: GraspAction) -> GraspResult:
        started_sim = self.sim_time
        started_wall = time.perf_counter()
        frame, truth = self._observation, self._truth
        if self._camera is not None:
            self._camera.looks_since_grasp = 0  # after a grasp the next look is the usual one
        try:
            result, detail = self._execute(action)
        except Exception as exc:  # a robot must answer, whatever broke inside the simulation
            result, detail = GraspResult(success=False, duration_s=round(self.sim_time - started_sim, 3),
                                         failure_reason=f"internal error: {type(exc).__name__}: {exc}"), {}
        detail["wall_s"] = round(time.perf_counter() - started_wall, 3)
        if self._env is not None and "tried" in detail:  # this object was tried: its retry varies the pose
            self._failed.remember(action.category, detail.pop("footprint"), result.success)
        if self.report_dir is not None and self._env is not None:
            self._step += 1
            write_robot_step(self.report_dir, self._step, frame, truth, action, result, detail, seed=self._seed)
        return result

    def set_report_dir(self, path: Path | None) -> None:
        """Write every grasp's step report (camera image, scene, plan, grasp) under ``path``; None stops."""
        self.report_dir = None if path is None else Path(path)

    def _fail(self, started: float, reason: str, detail: dict, moved=(), gave_up: bool = False) -> tuple[GraspResult, dict]:
        detail["failure_reason"] = reason
        detail["gave_up"] = gave_up
        return GraspResult(success=False, duration_s=round(self.sim_time - started, 3), moved=tuple(moved),
                           failure_reason=reason, gave_up=gave_up), detail

    def _execute(self, action: GraspAction) -> tuple[GraspResult, dict]:
        started = self.sim_time
        detail: dict = {"action": action.to_dict()}
        if self._env is None:
            return self._fail(started, "the robot has no scene yet: reset it first", detail)
        observation = self._observation
        if observation is None:
            return self._fail(started, "no observation to grasp from: observe first", detail)
        h, w = observation.depth.shape
        x1, y1, x2, y2 = action.bbox
        if x2 <= 0 or y2 <= 0 or x1 >= w or y1 >= h or x2 - x1 < 2 or y2 - y1 < 2:
            return self._fail(started, f"box {list(action.bbox)} lies outside the {w}x{h} image or is empty", detail)
        where = footprint(observation, action.bbox)
        attempt = self._failed.attempts(action.category, where)
        if attempt >= MAX_TRIES_PER_OBJECT:  # varied poses did not help: say so, do not spend the budget
            return self._fail(started, f"cannot take object {action.object} ({action.category}): {attempt} tries "
                                       "of it failed; giving up on it", detail, gave_up=True)
        detail["tried"] = True
        detail["footprint"] = where
        detail["footprint_m"] = [round(v, 3) for v in (where.x1, where.y1, where.x2, where.y2)]
        arm = self._arm
        view = GraspView.of(observation, action.category, action.bbox, robot_xy=arm.base_xy(), carries=bool(action.carries))
        try:
            groups = grasp_groups(view, self.grasp_planner, attempt)
        except GraspError as exc:
            return self._fail(started, f"no grasp for object {action.object}: {exc}", detail)
        detail["attempt"] = attempt
        groups = [[varied(c, action.category, attempt) for c in group] for group in groups]
        reached = arm.reach(groups)
        if reached is None:
            tried = ", ".join(f"{g[0].kind} at ({g[0].position[0]:.2f}, {g[0].position[1]:.2f}, {g[0].position[2]:.2f}) m"
                              for g in groups if g)
            return self._fail(started, f"out of reach: no IK solution for a {tried}", detail, gave_up=True)
        candidate, q_pre, detail["tilt_deg"] = reached
        detail["grasp"] = {"kind": candidate.kind, "position": [round(float(v), 4) for v in candidate.position],
                           "opening": round(candidate.opening, 4), "support_z": round(candidate.support_z, 4),
                           "top_z": round(candidate.top_z, 4)}
        before = set(self._env.present)
        held = arm.take(candidate, q_pre, action.destination, detail, cutlery=action.category in CUTLERY)
        arm.go_to_view()
        arm.hold(0.3)
        landed = self._env.take_off(before)
        moved = list(landed)
        detail["moved_areas"] = {self.object_name(k): area for k, area in landed.items()}
        if moved:
            # the scene changed: the next grasp needs a fresh frame (a retry of a grasp that moved
            # nothing off the table may reuse the old one, as the task tree's retry intends)
            self._observation = None
            self._segmentation = None
            self._truth = None
        self._labels = None
        names = tuple(self.object_name(k) for k in moved)
        if held is None:
            return self._fail(started, f"motion planning failed: {detail['planning_error']}", detail, names)
        if not held:
            return self._fail(started, detail.get("slip", "the gripper closed on nothing"), detail, names)
        if not moved:
            reason = detail.get("slip", "the gripper held something but nothing left the table")
            return self._fail(started, reason, detail, names)
        if action.carries:
            # the same box in a frame from the pose the object was seen from (the wide look's too)
            arm.go_to_view(self._observation_qpos)
        if action.carries and object_stayed(observation, self._camera.frame(self._env), action.bbox):
            return self._fail(started, ONLY_LOAD_LIFTED, detail, names)
        return GraspResult(success=True, duration_s=round(self.sim_time - started, 3), moved=names), detail

    def close(self) -> None:
        if self._env is not None:
            self._env.close()
            self._env = None
