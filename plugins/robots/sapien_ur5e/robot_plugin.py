"""The simulated UR5e as a robot plugin: dining-table scenes, wrist RGB-D, grasps from perception.

Verbs (``executive.plugins.RobotPlugin``):

* ``reset(SceneSpec)`` builds the scene of ``spec.seed`` (3-6 objects by default) with the arm at
  its observation pose and lets the objects settle;
* ``observe()`` returns the wrist camera's frame at the observation pose (the arm goes there
  first if it is elsewhere): RGB, depth in mm (D435i-like noise unless ``camera_noise=false``),
  intrinsics, world-from-camera pose (OpenCV axes), stamp = simulated seconds since reset;
* ``execute(GraspAction)`` grasps from the action's **box and the last observation's depth**
  (:mod:`.perception_grasp`; no ground truth), lifts, carries to the target or non-target bin
  beside the table, releases and returns to the observation pose.  Success is the gripper's
  state (the jaws stopped on something and still hold it after the lift) and whether the object
  left the table; a bad action comes back as a failed GraspResult with the reason, never as an
  exception;
* ``ground_truth()`` is the PRIVILEGED channel (oracle perception, evaluation): the objects
  still on the table that the last observation shows, ids = the env's object indices (stable
  over an episode), their visible boxes in that image, and the support relations from physics
  (:mod:`.physics_labels`).

``report_dir`` (option) makes the robot write, per executed grasp, the observation with the
grasped box and grasp point, the ground-truth SRT and the result under ``<report_dir>/steps/``
(see :mod:`.step_report`).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from executive.messages import GraspAction, GraspResult, Observation, SceneGraph, SceneSpec
from executive.plugins import PluginError, RobotPlugin

from . import CAPABILITIES_FILE

__all__ = ["SapienUR5eRobot", "parse_object_range"]

OBSERVE_TOLERANCE = 0.02  # rad: the arm counts as at the observation pose within this
PREGRASP_DISTANCE = 0.10
LIFT_HEIGHT = 0.15
CARRY_HEIGHT = 0.22
CARRY_SPEED_SCALE = 0.5
HOLD_MIN_OPENING = 0.002  # m: jaws closed further than this hold nothing
JAW_CLOSE_TARGET = -0.01  # per side; past closed keeps squeezing with the force limit
# cutlery, whether pinched across a handle's 4.5 mm or gripped by its 11-24 mm wide edges:
# squeezing past closed pushes the pads through so thin a piece in the solver (they closed to
# under a millimetre on a fork, or it slipped out during the lift: top-down grips of cutlery in
# the paper-like scenes, 6 of 14 held); a target of closed still presses with the jaws'
# stiffness (about 9 N), and 14 of the same 14 held
CUTLERY_SQUEEZE_TARGET = 0.0
# a top-down body grasp (fruit, bread) closed below this share of the object's measured width
# and below the absolute limit holds a wall (a bowl's is 6 mm), not the body: the smallest fruit
# body is about 30 mm, and the absolute limit keeps a width measured too large (the box takes in
# the saucer under a banana) from calling a good grasp thin
THIN_HOLD_SHARE = 0.4
THIN_HOLD_MAX = 0.015
# a retry of the same object does not repeat the pose that failed: per failed attempt the next
# variation of the grasp, cycling (cutlery: along the utensil; other top-down grasps: the jaws
# turned about the vertical and lower; rim and side grasps: other heights on the wall)
RETRY_VARIATIONS = {
    "cutlery": [(0.0, 0.0, 0.0), (0.0, 0.0, 0.02), (0.0, 0.0, -0.02), (0.0, 0.0, 0.035), (0.0, 0.0, -0.035)],
    "top_down": [(0.0, 0.0, 0.0), (90.0, 0.0, 0.0), (0.0, -0.008, 0.0), (90.0, -0.008, 0.0), (45.0, 0.005, 0.0)],
    "rim": [(0.0, 0.0, 0.0), (0.0, -0.004, 0.0), (0.0, 0.004, 0.0), (0.0, -0.008, 0.0), (0.0, 0.008, 0.0)],
    "side": [(0.0, 0.0, 0.0), (0.0, -0.01, 0.0), (0.0, 0.01, 0.0), (0.0, -0.02, 0.0), (0.0, 0.02, 0.0)],
    "handle_end": [(0.0, 0.0, 0.0), (0.0, -0.004, 0.0), (0.0, 0.004, 0.0)],
}  # (yaw about the vertical in degrees, height change m, shift along the jaws' x axis m)
# failed tries of one object (each with a varied pose) after which the robot gives up on it
MAX_TRIES_PER_OBJECT = 6
# objects far from the base are out of reach straight down: the approach leans away from the
# robot by these angles (degrees) until the arm reaches
APPROACH_TILTS = (0.0, 15.0, 30.0, 45.0)
SAME_OBJECT_SHIFT = 0.5  # a box whose centre moved less than this share of its diagonal is the same object
# after a grasp that was to carry something: depth pixels of the grasped object's box this high
# above the table, and the share of them still there that says the object itself stayed
STAYED_MIN_HEIGHT = 0.005
STAYED_SHARE = 0.5
ONLY_LOAD_LIFTED = "only what lay on the object was lifted: the object itself stayed on the table"
# where grasp poses come from, both from the box and the depth image only: the world's
# grasp_pose module (side grasps low on bowls) or this plugin's perception_grasp (bowls by the rim)
GRASP_PLANNERS = ("grasp_pose", "perception_grasp")


def parse_object_range(value: Any) -> tuple[int, int]:
    """``"3-6"`` / ``4`` / ``[3, 6]`` -> ``(3, 6)``."""
    if isinstance(value, bool):
        raise PluginError(f"objects must be a count or a range like 3-6, got {value!r}")
    if isinstance(value, int):
        low = high = value
    elif isinstance(value, str) and "-" in value:
        low_text, _, high_text = value.partition("-")
        try:
            low, high = int(low_text), int(high_text)
        except ValueError:
            raise PluginError(f"objects must be a count or a range like 3-6, got {value!r}") from None
    elif isinstance(value, str) and value.strip().isdigit():
        low = high = int(value)
    elif isinstance(value, (list, tuple)) and len(value) == 2:
        low, high = int(value[0]), int(value[1])
    else:
        raise PluginError(f"objects must be a count or a range like 3-6, got {value!r}")
    if not 1 <= low <= high <= 12:
        raise PluginError(f"objects range must lie within 1-12, got {low}-{high}")
    return low, high


def _category_list(value: Any) -> list[str]:
    """``"bowl,apple"`` / ``["bowl", "apple"]`` / None -> category names (ids are not categories)."""
    if value is None or value == "":
        return []
    items = value.replace(";", ",").split(",") if isinstance(value, str) else list(value)
    return [str(i).strip() for i in items if str(i).strip() and not str(i).strip().lstrip("-").isdigit()]


def _scene_set(name: str) -> dict:
    """The scene sampler's set ``name`` (categories, pattern weights), or a clear error."""
    from .world.scene_sampler import SCENE_SETS

    if name not in SCENE_SETS:
        raise PluginError(f"unknown scene_set {name!r} (one of {', '.join(SCENE_SETS)})")
    return SCENE_SETS[name]


def _numpy(x) -> np.ndarray:
    return x.cpu().numpy() if hasattr(x, "cpu") else np.asarray(x)


def holds_a_wall(candidate, closed: float) -> bool:
    """Whether jaws closed to ``closed`` metres on ``candidate`` hold a thin wall, not its body."""
    return (candidate.kind == "top_down" and candidate.object_width is not None
            and HOLD_MIN_OPENING <= closed < min(THIN_HOLD_SHARE * candidate.object_width, THIN_HOLD_MAX))


def _varied(candidate, category: str, attempt: int):
    """``candidate`` with the ``attempt``-th retry variation (:data:`RETRY_VARIATIONS`)."""
    import dataclasses

    from .perception_grasp import PAD_HALF_LENGTH
    from .world.tableware import CUTLERY

    key = "cutlery" if category in CUTLERY and candidate.kind == "top_down" else candidate.kind
    variations = RETRY_VARIATIONS.get(key)
    if not variations or attempt <= 0:
        return candidate
    yaw_deg, dz, shift = variations[attempt % len(variations)]
    from .rotations import yaw_matrix

    rotation = yaw_matrix(math.radians(yaw_deg)) @ candidate.rotation
    position = candidate.position + shift * rotation[:, 0] + np.array([0.0, 0.0, dz])
    if candidate.kind in ("top_down", "rim"):
        # never lower than the table allows: the fingertips stay at most a millimetre into it
        position[2] = max(position[2], candidate.support_z + PAD_HALF_LENGTH - 0.001)
    elif candidate.kind == "side":
        position[2] = float(np.clip(position[2], candidate.support_z + 0.045, max(candidate.top_z - 0.01,
                                                                                   candidate.support_z + 0.045)))
    return dataclasses.replace(candidate, position=position, rotation=rotation, approach=rotation[:, 2])


def _tilted(candidate, degrees: float, base_xy):
    """``candidate`` with its approach leaned ``degrees`` away from the robot about the grasp point.

    The TCP stays where it was; when the lean brings a fingertip lower than before, the grasp
    rises by that much, so no pad goes deeper into the table than the upright grasp did.
    """
    import dataclasses

    from scipy.spatial.transform import Rotation

    from .perception_grasp import PAD_HALF_LENGTH

    radial = np.array([candidate.position[0] - base_xy[0], candidate.position[1] - base_xy[1], 0.0])
    radial /= max(np.linalg.norm(radial), 1e-9)
    axis = np.cross(radial, [0.0, 0.0, 1.0])  # rotating (0, 0, -1) about it tips the approach towards +radial
    rotation = Rotation.from_rotvec(math.radians(degrees) * axis).as_matrix() @ candidate.rotation

    def lowest(r):
        half_open = candidate.opening / 2
        corners = [r @ np.array([x, y, PAD_HALF_LENGTH]) for x in (-0.011, 0.011) for y in (-half_open, half_open)]
        return min(c[2] for c in corners)

    position = candidate.position.copy()
    position[2] += max(0.0, lowest(candidate.rotation) - lowest(rotation))
    return dataclasses.replace(candidate, position=position, rotation=rotation, approach=rotation[:, 2])


class SapienUR5eRobot(RobotPlugin):
    """UR5e + 140 mm gripper + wrist D435i on a procedurally generated dining table (SAPIEN, CPU).

    Options: ``objects`` (count or range, default ``"3-6"``), ``image_width`` / ``image_height``
    (default 640 x 480, the D435i colour stream; smaller sizes are resized with intrinsics
    scaled), ``camera_noise`` (depth noise and dropouts, default true), ``seed`` (camera noise
    draws), ``clutter_probability`` (share of unordered scenes, default 0: the tasks are about
    orderly stacking), ``scene_set`` (``random``: every category in the sampler's pattern mix;
    ``paper``: bowls, mugs, cutlery and fruit in stacks, the paper's Fig. 8; a reset's
    ``scene_set`` option overrides it), ``settle_time`` (s), ``min_visible_pixels`` (ground truth lists only objects
    the image shows with at least this many pixels), ``report_dir`` (per-step records).
    """

    CAPABILITIES_FILE = CAPABILITIES_FILE

    def __init__(self, objects: Any = "3-6", image_width: int = 640, image_height: int = 480,
                 camera_noise: bool = True, seed: int = 0, clutter_probability: float = 0.0,
                 settle_time: float = 2.5, min_visible_pixels: int = 60, report_dir: str | None = None,
                 include: Any = None, grasp_planner: str = "grasp_pose", scene_set: str = "random"):
        self.object_range = parse_object_range(objects)
        _scene_set(scene_set)
        self.scene_set = scene_set
        self.image_size = (int(image_width), int(image_height))
        if not (16 <= self.image_size[0] <= 1920 and 16 <= self.image_size[1] <= 1080):
            raise PluginError(f"image size {self.image_size[0]}x{self.image_size[1]} is out of range")
        self.camera_noise = bool(camera_noise)
        self.rng = np.random.default_rng(seed)
        self.clutter_probability = float(clutter_probability)
        self.settle_time = float(settle_time)
        self.min_visible_pixels = int(min_visible_pixels)
        self.report_dir = Path(report_dir) if report_dir else None
        self.include = _category_list(include)
        if grasp_planner not in GRASP_PLANNERS:
            raise PluginError(f"unknown grasp_planner {grasp_planner!r} (one of {', '.join(GRASP_PLANNERS)})")
        self.grasp_planner = grasp_planner
        self._env = None
        self._planner = None
        self._sim_time = 0.0
        self._observation: Observation | None = None
        self._segmentation: np.ndarray | None = None  # env object index per pixel of the last observation
        self._labels = None
        self._truth: SceneGraph | None = None  # the last ground truth handed out, for the step record
        self._step = 0
        self._seed = None
        self.placements: dict[int, str] = {}  # env index -> area ("target", "non_target", "dropped") of objects that left
        self._failed: list[dict] = []  # category and box of each failed grasp since the last reset
        self._looks_since_grasp = 0  # observations since the last grasp: every second one looks wider
        self._usual_camera_pose: np.ndarray | None = None  # the camera at the usual observation pose
        self._observation_qpos = None  # the arm pose of the last observation (None: the usual one)
        self._wide_qpos = None  # the wide look's arm pose, once computed (False: out of reach)

    # ------------------------------------------------------------------ world
    def _make_env(self):
        import gymnasium as gym

        from . import robot_world

        self._env = gym.make(
            robot_world.ROBOT_ENV_ID, sim_backend="cpu", render_backend="cpu", obs_mode="none",
            num_objects=self.object_range, clutter_probability=self.clutter_probability, settle_time=self.settle_time,
        ).unwrapped

    @property
    def env(self):
        if self._env is None:
            raise PluginError("the robot has no scene yet: reset it first")
        return self._env

    def reset(self, spec: SceneSpec) -> None:
        from .world.scene_sampler import SceneSamplerConfig
        from .world.tableware import CATEGORIES

        if self._env is None:
            self._make_env()
        options = dict(spec.options)
        plan = options.pop("plan", None)
        if "isolated" in options:
            from .robot_world import isolated_plan

            plan = isolated_plan(str(options.pop("isolated")), spec.seed)
        low, high = parse_object_range(options.pop("objects", list(self.object_range)))
        drawn_from = _scene_set(str(options.pop("scene_set", self.scene_set)))
        # every reset starts from the set's categories: an earlier reset's choice does not stick
        categories = tuple(options.pop("categories", drawn_from.get("categories", CATEGORIES)))
        unknown = [c for c in categories if c not in CATEGORIES]
        if unknown or not categories:
            raise PluginError(f"unknown categories: {', '.join(unknown) or 'none given'}")
        include = _category_list(options.pop("include", None)) or self.include
        if options:
            raise PluginError(f"unknown scene options: {', '.join(sorted(options))} "
                              "(known: objects, scene_set, categories, include, isolated)")
        self._env.sampler_config = SceneSamplerConfig(num_objects=(low, high), clutter_probability=self.clutter_probability,
                                                      categories=categories, area=self._env.sampler_config.area,
                                                      pattern_weights=drawn_from.get("pattern_weights"))
        if plan is None and include:
            plan = self._plan_including(spec.seed, include)
        self._env.reset(seed=int(spec.seed), options={} if plan is None else {"plan": plan})
        self._seed = int(spec.seed)
        self._planner = None
        self._sim_time = float(self._env.settle_report.get("seconds", 0.0))
        self._observation = None
        self._segmentation = None
        self._labels = None
        self._truth = None
        self._step = 0
        self.placements = {}
        self._failed = []
        self._looks_since_grasp = 0
        self._observation_qpos = None

    def _plan_including(self, seed: int, include: list[str]):
        """The first scene plan, from ``seed`` on through derived seeds, that has every ``include`` category."""
        from .world.scene_sampler import sample_scene

        config = self._env.sampler_config
        unknown = [c for c in include if c not in config.categories]
        if unknown:
            raise PluginError(f"cannot include {', '.join(unknown)}: not among the scene categories")
        for attempt in range(500):
            draw = int(seed) if attempt == 0 else int(seed) * 1000 + attempt
            plan = sample_scene(np.random.default_rng(draw), config, seed=draw)
            present = {o.category for o in plan.objects}
            if all(c in present for c in include):
                return plan
        raise PluginError(f"no scene of {config.num_objects[0]}-{config.num_objects[1]} objects with "
                          f"{', '.join(include)} in 500 draws from seed {seed}")

    def _motion_planner(self):
        if self._planner is None:
            from .motion import MotionPlanner

            planner = MotionPlanner(base_pose=self.env.agent.robot.pose)
            for name, (half, p) in self.env.planning_boxes().items():
                planner.add_box(name, half, (np.asarray(p, dtype=float), np.array([1.0, 0, 0, 0])))
            self._planner = planner
        return self._planner

    # ------------------------------------------------------------------ observe
    def _at(self, qpos) -> bool:
        return bool(np.abs(self.env.agent.arm_qpos() - qpos).max() < OBSERVE_TOLERANCE)

    def _go_to_observation_pose(self, qpos=None) -> float:
        """Move to the observation pose (``qpos``: the wide look's, default the usual one); sim seconds."""
        from .motion import PlanningError, execute_trajectory
        from .ur5e_agent import REST_QPOS

        qpos = REST_QPOS[:6] if qpos is None else qpos
        if self._at(qpos):
            return 0.0
        try:
            traj = self._motion_planner().plan_to_qpos(self.env.agent.arm_qpos(), qpos)
        except PlanningError:
            # a collision-free path home is not always found from an odd pose; the direct joint
            # move is what a teach pendant's "home" would do
            from .motion import time_parameterize

            traj = time_parameterize(np.stack([self.env.agent.arm_qpos(), qpos]))
        return execute_trajectory(self.env, traj).sim_seconds

    def _wide_look_qpos(self, camera_pose: np.ndarray):
        """The arm pose that puts the wrist camera ``WIDE_LOOK_BACK`` further back along its view (None: no IK).

        Computed once, from a frame taken at the usual observation pose: the camera's mount on the
        gripper is what that frame and the arm's forward kinematics say it is.
        """
        if self._wide_qpos is None:
            from .rotations import matrix_to_quat, quat_to_matrix
            from .world.wrist_view import WIDE_LOOK_BACK

            planner = self._motion_planner()
            p, q = planner.fk(self.env.agent.arm_qpos())
            tcp = np.eye(4)
            tcp[:3, :3], tcp[:3, 3] = quat_to_matrix(q), p
            mount = np.linalg.inv(tcp) @ camera_pose
            wide = camera_pose.copy()
            wide[:3, 3] = camera_pose[:3, 3] - camera_pose[:3, 2] * WIDE_LOOK_BACK
            target = wide @ np.linalg.inv(mount)
            qpos = planner.ik((target[:3, 3], matrix_to_quat(target[:3, :3])), seed=self.env.agent.arm_qpos())
            self._wide_qpos = False if qpos is None else np.asarray(qpos, dtype=float)
        return None if self._wide_qpos is False else self._wide_qpos

    def _capture(self):
        from .world.rendering import capture_view

        view = capture_view(self.env, self.env._sensors["wrist_camera"])
        return view.rgb, view.depth_mm, view.segmentation, view.intrinsics, view.camera_pose

    def _depth_noise(self, depth: np.ndarray) -> np.ndarray:
        """D435i-like: error grows with the square of the range, a few pixels read nothing."""
        z = depth.astype(np.float64) / 1000.0
        sigma_mm = 0.8 + 2.5 * z ** 2
        noisy = depth + self.rng.normal(0.0, 1.0, depth.shape) * sigma_mm
        noisy[self.rng.random(depth.shape) < 0.005] = 0
        noisy[depth == 0] = 0
        return np.clip(np.round(noisy), 0, 65535).astype(np.uint16)

    def observe(self) -> Observation:
        """A frame from the observation pose; every second look without a grasp between looks wider.

        The task trees look again when a target is out of sight, and a second look from the same
        place sees the same: an object pushed to the table's edge, or close to the robot under
        the camera, stays out of the frame.  The wide look's camera is further back along the
        same view, so the frame covers about 1.4 times the table in each direction.
        """
        self._sim_time += self._go_to_observation_pose()
        qpos = None
        if self._looks_since_grasp % 2 == 1 and self._usual_camera_pose is not None:
            qpos = self._wide_look_qpos(self._usual_camera_pose)
            if qpos is not None:
                self._sim_time += self._go_to_observation_pose(qpos)
        self._looks_since_grasp += 1
        self._observation_qpos = qpos
        rgb, depth, segmentation, intrinsics, camera_pose = self._frame()
        if qpos is None:
            self._usual_camera_pose = camera_pose
        self._segmentation = segmentation
        self._truth = None
        self._observation = Observation(rgb=rgb, depth=depth, intrinsics=intrinsics, camera_pose=camera_pose,
                                        stamp=round(self._sim_time, 4), frame_id="wrist_camera")
        return self._observation

    def _frame(self):
        """The wrist camera's frame at the image size, with the depth noise: rgb, depth, segmentation, K, pose."""
        import cv2

        rgb, depth, segmentation, intrinsics, camera_pose = self._capture()
        width, height = self.image_size
        if (width, height) != (rgb.shape[1], rgb.shape[0]):
            sx, sy = width / rgb.shape[1], height / rgb.shape[0]
            rgb = cv2.resize(rgb, (width, height), interpolation=cv2.INTER_AREA)
            depth = cv2.resize(depth, (width, height), interpolation=cv2.INTER_NEAREST)
            segmentation = cv2.resize(segmentation, (width, height), interpolation=cv2.INTER_NEAREST)
            intrinsics = intrinsics.copy()
            intrinsics[0, :] *= sx
            intrinsics[1, :] *= sy
        if self.camera_noise:
            depth = self._depth_noise(depth)
        return rgb, depth, segmentation, intrinsics, camera_pose

    def _object_stayed(self, before: Observation, bbox) -> bool:
        """Whether the grasped object still lies in its box, by the wrist camera's depth.

        A grasp meant to carry what lies on the object can lift only that (the pads caught the
        child's wall, or the top plate's rim): the gripper held something and it left the table,
        yet the object is where it was.  At the observation pose again, the box's pixels that
        rose above the table before are compared with a new depth frame; if most of them still
        do, the object stayed.  Only for grasps that carry something: a child's own box holds its
        supporter's pixels, which stay.
        """
        from .grasp_pose import backproject_box

        _, depth, _, intrinsics, camera_pose = self._frame()

        def raised(depth_mm, k, pose) -> int:
            points = backproject_box(depth_mm, k, pose, bbox)
            return int(np.count_nonzero(points[:, 2] > STAYED_MIN_HEIGHT)) if len(points) else 0

        was = raised(before.depth, before.intrinsics, before.camera_pose)
        return was > 0 and raised(depth, intrinsics, camera_pose) >= STAYED_SHARE * was

    # ------------------------------------------------------------------ ground truth (privileged)
    def _physics_labels(self):
        if self._labels is None:
            from .world.physics_labels import label_scene

            self._labels = label_scene(self.env)
        return self._labels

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
        labels = self._physics_labels()
        boxes = self.visible_boxes()
        visible = [k for k in labels.indices if k in boxes]
        categories = {k: self.env.plan.objects[k].category for k in labels.indices}
        self._truth = labels.scene_graph(categories, boxes, subset=visible)
        return self._truth

    @property
    def sim_time(self) -> float:
        """Simulated seconds since the last reset (settling included)."""
        return self._sim_time

    def object_name(self, index: int) -> str:
        return self.env.objects[index].name

    def object_position(self, index: int) -> np.ndarray:
        """World position of an object (privileged: for evaluation)."""
        return np.asarray(_numpy(self.env.objects[index]._objs[0].get_pose().p), dtype=float).reshape(-1)[:3]

    # ------------------------------------------------------------------ execute
    def execute(self, action: GraspAction) -> GraspResult:
        started_sim = self._sim_time
        started_wall = time.perf_counter()
        frame, truth = self._observation, self._truth
        self._looks_since_grasp = 0  # after a grasp the next look is the usual one
        try:
            result, detail = self._execute(action)
        except Exception as exc:  # a robot must answer, whatever broke inside the simulation
            result, detail = GraspResult(success=False, duration_s=round(self._sim_time - started_sim, 3),
                                         failure_reason=f"internal error: {type(exc).__name__}: {exc}"), {}
        detail["wall_s"] = round(time.perf_counter() - started_wall, 3)
        if self._env is not None and "tried" in detail:  # this object was tried: its retry varies the pose
            self._remember(action, result.success)
        if self.report_dir is not None and self._env is not None:
            self._write_step(frame, truth, action, result, detail)
        return result

    def set_report_dir(self, path: Path | None) -> None:
        """Write every grasp's step report (camera image, scene, plan, grasp) under ``path``; None stops."""
        self.report_dir = None if path is None else Path(path)

    def _fail(self, started: float, reason: str, detail: dict, moved=(), gave_up: bool = False) -> tuple[GraspResult, dict]:
        detail["failure_reason"] = reason
        detail["gave_up"] = gave_up
        return GraspResult(success=False, duration_s=round(self._sim_time - started, 3), moved=tuple(moved),
                           failure_reason=reason, gave_up=gave_up), detail

    def _execute(self, action: GraspAction) -> tuple[GraspResult, dict]:
        from .motion import PlanningError
        from .perception_grasp import GraspError
        from .robot_world import AREAS
        from .world.tableware import CUTLERY

        started = self._sim_time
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
        attempt = self._failed_attempts(action)
        if attempt >= MAX_TRIES_PER_OBJECT:  # varied poses did not help: say so, do not spend the budget
            return self._fail(started, f"cannot take object {action.object} ({action.category}): {attempt} tries "
                                       "of it failed; giving up on it", detail, gave_up=True)
        detail["tried"] = True
        try:
            candidates = self._grasp_candidates(action, observation, attempt)
        except GraspError as exc:
            return self._fail(started, f"no grasp for object {action.object}: {exc}", detail)
        detail["attempt"] = attempt
        candidates = [[_varied(c, action.category, attempt) for c in group] for group in candidates]
        planner = self._motion_planner()
        agent = self.env.agent
        q_start = agent.arm_qpos()
        chosen = None
        for tilt in APPROACH_TILTS:
            for group in candidates:
                for candidate in group:
                    if tilt and candidate.kind == "handle_end":
                        continue  # its approach runs along the handle: leaning it would miss the handle
                    candidate = _tilted(candidate, tilt, self._base_xy()) if tilt else candidate
                    planner.set_gripper_opening(candidate.opening)
                    q_pre = planner.ik(candidate.offset(PREGRASP_DISTANCE), seed=q_start)
                    if q_pre is None:
                        continue
                    q_grasp = planner.ik(candidate.pose(), seed=q_pre)
                    if q_grasp is None:
                        continue
                    if chosen is None or np.abs(q_pre - q_start).sum() < np.abs(chosen[1] - q_start).sum():
                        chosen = (candidate, q_pre)
                if chosen is not None:
                    break
            if chosen is not None:
                detail["tilt_deg"] = tilt
                break
        if chosen is None:
            tried = ", ".join(f"{g[0].kind} at ({g[0].position[0]:.2f}, {g[0].position[1]:.2f}, {g[0].position[2]:.2f}) m"
                              for g in candidates if g)
            return self._fail(started, f"out of reach: no IK solution for a {tried}", detail, gave_up=True)
        candidate, q_pre = chosen
        detail["grasp"] = {"kind": candidate.kind, "position": [round(float(v), 4) for v in candidate.position],
                           "opening": round(candidate.opening, 4), "support_z": round(candidate.support_z, 4),
                           "top_z": round(candidate.top_z, 4)}
        before = set(self.env.present)
        try:
            held = self._grasp_and_lift(candidate, q_pre, detail, cutlery=action.category in CUTLERY)
            if held:
                self._carry_and_release(candidate, AREAS[action.destination], detail)
        except PlanningError as exc:
            detail["planning_error"] = str(exc)
            held = None
        self._sim_time += self._go_to_observation_pose()
        moved, areas = self._update_table(before)
        detail["moved_areas"] = areas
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
            self._sim_time += self._go_to_observation_pose(self._observation_qpos)
        if action.carries and self._object_stayed(observation, action.bbox):
            return self._fail(started, ONLY_LOAD_LIFTED, detail, names)
        return GraspResult(success=True, duration_s=round(self._sim_time - started, 3), moved=names), detail

    @staticmethod
    def _box_centre(bbox) -> np.ndarray:
        return np.array([(bbox[0] + bbox[2]) / 2, (bbox[1] + bbox[3]) / 2])

    def _same_object(self, failure: dict, action: GraspAction) -> bool:
        """A remembered failed grasp was of this object: same category, box about where it was."""
        diagonal = max(math.hypot(action.bbox[2] - action.bbox[0], action.bbox[3] - action.bbox[1]), 1.0)
        return (failure["category"] == action.category
                and np.linalg.norm(failure["centre"] - self._box_centre(action.bbox)) <= SAME_OBJECT_SHIFT * diagonal)

    def _failed_attempts(self, action: GraspAction) -> int:
        """How many grasps of this object failed since the reset."""
        return sum(1 for f in self._failed if self._same_object(f, action))

    def _remember(self, action: GraspAction, success: bool) -> None:
        if success:
            self._failed = [f for f in self._failed if not self._same_object(f, action)]
        else:
            self._failed.append({"category": action.category, "centre": self._box_centre(action.bbox)})

    def _grasp_candidates(self, action: GraspAction, observation: Observation, attempt: int = 0) -> list[list]:
        """Groups of grasp candidates from the action's box and the observation's depth, preferred first.

        The first group whose pre-grasp and grasp poses have IK solutions is used.  With
        ``grasp_planner=grasp_pose`` the world's grasp comes first and this plugin's own
        strategies follow as fallbacks: a rim pinch from above for a bowl, mug or cup too close
        for a horizontal approach, the plugin's own grasp of the same kind for the rest.  For
        cutlery the plugin's own grasp leads, because its fingertips go lower than a 4 mm fork
        (the world's stay 6 mm above the table), and so does the rim pinch when the side
        approach's fingers would run into something (``GraspPose.path_clear``) -- on the first
        and every other ``attempt`` only: what blocks the path may be the object itself (a bowl
        lying on its side), and then the side grasp is the one that holds.
        """
        from .perception_grasp import SIDE_GRASP, GraspCandidate, GraspError, grasp_candidates, refine_box
        from .world.tableware import CATEGORIES, CUTLERY

        if action.category not in CATEGORIES:
            raise GraspError(f"unknown category {action.category!r}: no grasp strategy (known: {', '.join(CATEGORIES)})")

        box = refine_box(action.bbox, observation.depth, observation.intrinsics, observation.camera_pose)

        def own(strategy=None) -> list:
            return grasp_candidates(action.category, box, observation.depth, observation.intrinsics,
                                    observation.camera_pose, robot_xy=self._base_xy(), strategy=strategy)

        if self.grasp_planner == "perception_grasp":
            groups = [own()]
            if action.category in SIDE_GRASP or action.category == "bowl":
                groups.append(own("rim") if action.category in SIDE_GRASP else own("side"))
            return groups
        from .grasp_pose import GraspPoseError, grasp_from_observation

        groups: list[list] = []
        errors: list[str] = []
        path_clear = True
        try:
            grasp = grasp_from_observation(observation, box, action.category, robot_base_xy=self._base_xy(),
                                           carry_stack=bool(action.carries))
            if not grasp.fits:
                raise GraspError(f"the object is {1000 * grasp.object_width:.0f} mm wide, more than the jaws open")
            rotation = grasp.rotation
            flipped = rotation @ np.diag([-1.0, -1.0, 1.0])  # the same grasp with the jaws swapped
            body_width = None if grasp.approach == "rim" or action.category in CUTLERY else float(grasp.object_width)
            groups.append([GraspCandidate(np.asarray(grasp.position, float), r, rotation[:, 2], float(grasp.opening),
                                          grasp.approach, float(grasp.measure.centre[2]), float(grasp.measure.top),
                                          object_width=body_width)
                           for r in (rotation, flipped)])
            path_clear = grasp.path_clear
        except (GraspPoseError, GraspError, ValueError) as exc:
            errors.append(str(exc))
        fallbacks = []
        if action.category in CUTLERY:
            fallbacks.append(None)
        elif action.category in SIDE_GRASP or action.category == "bowl":
            fallbacks.append("rim")
        else:
            fallbacks.append(None)  # the plugin's own take on the same approach, e.g. a curved banana
        for strategy in fallbacks:
            try:
                group = own(strategy)
            except GraspError as exc:
                errors.append(str(exc))
                continue
            # cutlery: the plugin's grasp goes lower; a side approach whose fingers would hit what
            # stands around (the bowl a nested bowl sits in) gives way to the rim pinch from above
            if action.category in CUTLERY or (strategy == "rim" and not path_clear and attempt % 2 == 0):
                groups.insert(0, group)
            else:
                groups.append(group)
        if action.category in CUTLERY:
            # a raised end is pinched across the handle's faces before any top-down grip
            try:
                end = own("handle_end")
            except GraspError as exc:
                errors.append(str(exc))
                end = []
            if end:
                groups.insert(0, end)
        if not groups:
            raise GraspError(f"no object in the box's depth points ({'; '.join(errors)})")
        return groups

    def _base_xy(self) -> tuple[float, float]:
        p = _numpy(self.env.agent.robot.pose.p).reshape(-1)
        return float(p[0]), float(p[1])

    def _run(self, traj, gripper=None) -> None:
        from .motion import execute_trajectory

        self._sim_time += execute_trajectory(self.env, traj, gripper=gripper).sim_seconds

    def _jaws(self, per_side: float) -> None:
        from .motion import actuate_gripper

        self._sim_time += actuate_gripper(self.env, per_side).sim_seconds

    def _line(self, q, pose):
        from .motion import PlanningError

        planner = self._motion_planner()
        try:
            return planner.plan_line(q, pose)
        except PlanningError:
            # the last centimetres to an object touch what lies around it; the planner's boxes
            # know only the table and bins, so a collision here is the table edge at worst
            return planner.plan_line(q, pose, check_collisions=False)

    def _grasp_and_lift(self, candidate, q_pre, detail: dict, cutlery: bool = False) -> bool:
        agent = self.env.agent
        planner = self._motion_planner()
        self._jaws(candidate.opening / 2)
        self._run(planner.plan_to_qpos(agent.arm_qpos(), q_pre))
        self._run(self._line(agent.arm_qpos(), candidate.pose()))
        self._jaws(CUTLERY_SQUEEZE_TARGET if cutlery else JAW_CLOSE_TARGET)
        closed = agent.gripper_opening()
        detail["closed_opening"] = round(closed, 4)
        thin = holds_a_wall(candidate, closed)
        if closed < HOLD_MIN_OPENING or thin:
            if thin:
                # a fruit's body cannot squeeze to a fraction of its width: the pads caught a thin
                # wall, that of the bowl or plate it lies in, and lifting would take that along
                detail["slip"] = (f"the jaws closed on something thin ({1000 * closed:.0f} mm for a "
                                  f"{1000 * candidate.object_width:.0f} mm wide object): the wall of what it lies in")
            # open before retreating: a thin handle wedged between the pads would come along
            self._jaws(candidate.opening / 2)
            self._run(self._line(agent.arm_qpos(), candidate.offset(PREGRASP_DISTANCE)))
            return False
        p, q = candidate.pose()
        self._run(self._line(agent.arm_qpos(), (p + np.array([0.0, 0.0, LIFT_HEIGHT]), q)))
        from .motion import hold

        self._sim_time += hold(self.env, 0.2)
        detail["lifted_opening"] = round(agent.gripper_opening(), 4)
        if agent.gripper_opening() < HOLD_MIN_OPENING:
            detail["slip"] = "the object slipped out of the gripper during the lift"
            # a knife wedged in the closed pads reads as nothing held: let go of it here, not over a bin
            self._jaws(candidate.opening / 2)
            return False
        return True

    def _carry_and_release(self, candidate, area_xy, detail: dict) -> None:
        from .motion import hold
        from .rotations import matrix_to_quat, quat_to_matrix, yaw_matrix

        agent = self.env.agent
        planner = self._motion_planner()
        base = np.asarray(self._base_xy())
        p_now, q_now = planner.fk(agent.arm_qpos())
        planner.set_gripper_opening(max(agent.gripper_opening(), 0.0))
        # first the grasp turned about the base's vertical axis (the arm keeps its shape, the pan
        # moves), then other headings and heights over the bin: any of them drops the load in
        yaw0 = math.atan2(area_xy[1] - base[1], area_xy[0] - base[0]) - math.atan2(p_now[1] - base[1], p_now[0] - base[0])
        goal = None
        for height in (CARRY_HEIGHT, CARRY_HEIGHT + 0.1):
            for extra in (0.0, 0.5, -0.5, 1.0, -1.0, 1.57, -1.57):
                yaw = yaw0 + extra
                place = (np.array([area_xy[0], area_xy[1], height]), matrix_to_quat(yaw_matrix(yaw) @ quat_to_matrix(q_now)))
                goal = planner.ik(place, seed=agent.arm_qpos())
                if goal is not None:
                    break
            if goal is not None:
                break
        if goal is None:
            detail["place"] = "no IK over the bin: swung the pan only"
            goal = agent.arm_qpos().copy()
            goal[0] += yaw0
        from .motion import time_parameterize

        # a loaded arm moves at half its speed limits: a swing at full speed flings fruit out of the jaws
        path = planner.plan_path(agent.arm_qpos(), goal)
        self._run(time_parameterize(path, CARRY_SPEED_SCALE * planner.velocity_limits,
                                    CARRY_SPEED_SCALE * planner.acceleration_limits))
        detail["carried_opening"] = round(agent.gripper_opening(), 4)
        if agent.gripper_opening() < HOLD_MIN_OPENING:
            detail["slip"] = "the object fell out of the gripper during the carry"
        self._jaws(candidate.opening / 2 + 0.01)
        self._sim_time += hold(self.env, 0.4)

    def _update_table(self, before: set[int]) -> tuple[list[int], dict]:
        from .motion import hold
        from .robot_world import area_of

        env = self.env
        self._sim_time += hold(env, 0.3)
        moved, areas = [], {}
        for k in sorted(before):
            if not env.on_table(k):
                p = self.object_position(k)
                moved.append(k)
                areas[self.object_name(k)] = area_of(p) or "dropped"
                self.placements[k] = areas[self.object_name(k)]
                env.park(k)  # out of the physics: bins need not hold a growing pile
        return moved, areas

    # ------------------------------------------------------------------ report
    def _write_step(self, frame, truth, action: GraspAction, result: GraspResult, detail: dict) -> None:
        from .step_report import write_robot_step

        self._step += 1
        write_robot_step(self.report_dir, self._step, frame, truth, action, result, detail, seed=self._seed)

    def close(self) -> None:
        if self._env is not None:
            self._env.close()
            self._env = None
