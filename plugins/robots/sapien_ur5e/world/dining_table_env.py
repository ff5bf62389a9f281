"""The dining-table world as a ManiSkill task: table, sampled tableware, camera.

``gym.make("DiningTable-v1", sim_backend="cpu", render_backend="cpu")``
builds a procedural dining table (top at z = 0), samples a scene plan from
the episode seed (:mod:`.scene_sampler`), builds every object as one actor
(:mod:`.tableware`) and lets them settle under physics before the episode
starts.  An object that fell off the table while settling is taken out of the
scene (moved far away and frozen); ``present`` lists the ones left.

There is no robot by default (``robot_uids="none"``): the dataset path needs
none.  A robot issue adds an agent by passing ``robot_uids``; the table leaves
room for a base at ``ROBOT_BASE_POSE`` on its -x side, and the camera's
default pose is the overhead-oblique observation pose a wrist camera has
above the table.

Keyword arguments (all optional):
  num_objects=(3, 6)        inclusive range of objects per scene
  clutter_probability=0.15  share of scenes with no order (negative samples)
  categories=CATEGORIES     categories the sampler may use
  camera_width=320, camera_height=240, camera_fovy=1.0 (radians)
  camera_intrinsics=None    a 3x3 pinhole matrix that replaces camera_fovy (the wrist
                            camera's own, for views that match the robot's)
  settle_time=2.5           most simulated seconds to let objects come to rest
Reset options: ``{"sampler_config": SceneSamplerConfig}`` samples this episode's scene with
that config instead of the one the keyword arguments made; ``{"plan": ScenePlan}`` gives the
scene explicitly (hand-built test scenes) and reconfigures with exactly those objects;
``{"clutter": True | False}`` forces a cluttered or orderly scene.  Every reset reconfigures
(``reconfiguration_freq=1``), so the options of each reset decide its scene.

``evaluate()`` reports which objects are still on the table (``on_table``), what the robot's
grasp and task checks build on.
"""

from __future__ import annotations

from . import lean_imports  # noqa: F401  (first: ManiSkill loads without its task zoo)

from typing import Any

import numpy as np
import sapien
import sapien.physx as physx
import torch

from mani_skill.envs.sapien_env import BaseEnv
from mani_skill.sensors.camera import CameraConfig
from mani_skill.utils import sapien_utils
from mani_skill.utils.registration import register_env
from mani_skill.utils.structs.types import SceneConfig, SimConfig

from .brdf_lut import give_cameras_the_lut
from .scene_sampler import ScenePlan, SceneSamplerConfig, sample_scene
from .actors import build_actor
from .physics_labels import LabelConfig, SupportLabels, label_scene
from .tableware import CATEGORIES, FRUIT

__all__ = ["DiningTableEnv", "ENV_ID", "TABLE_HALF_SIZE", "OBSERVATION_EYE", "OBSERVATION_TARGET", "ROBOT_BASE_POSE"]

ENV_ID = "DiningTable-v1"
TABLE_HALF_SIZE = (0.45, 0.6)  # x, y of the table top; top surface at z = 0
TABLE_THICKNESS = 0.04
TABLE_HEIGHT = 0.75
ROBOT_BASE_POSE = sapien.Pose(p=[-0.62, 0.0, 0.0])  # beside the table's -x edge, for a later agent
OBSERVATION_EYE = (-0.38, 0.0, 0.58)  # the wrist camera above the table at the observation pose
OBSERVATION_TARGET = (0.03, 0.0, 0.0)
LOST_PARKING_X = 40.0
ANGULAR_DAMPING = 0.8
FRUIT_ANGULAR_DAMPING = 3.0  # real fruit is not round enough to roll far
LINEAR_DAMPING = 0.05
MAX_DEPENETRATION_VELOCITY = 0.3  # where objects that fell off the table are parked


@register_env(ENV_ID, max_episode_steps=200)
class DiningTableEnv(BaseEnv):
    SUPPORTED_ROBOTS = ["none"]

    def __init__(
        self,
        *args,
        robot_uids: Any = "none",
        num_objects: tuple[int, int] = (3, 6),
        clutter_probability: float = 0.15,
        categories: tuple[str, ...] = CATEGORIES,
        camera_width: int = 320,
        camera_height: int = 240,
        camera_fovy: float = 1.0,
        camera_intrinsics: Any = None,
        settle_time: float = 2.5,
        reconfiguration_freq: int = 1,
        **kwargs,
    ):
        self.sampler_config = SceneSamplerConfig(
            num_objects=tuple(num_objects), clutter_probability=clutter_probability, categories=tuple(categories)
        )
        self.camera_width = int(camera_width)
        self.camera_height = int(camera_height)
        self.camera_fovy = float(camera_fovy)
        self.camera_intrinsics = None if camera_intrinsics is None else np.asarray(camera_intrinsics, dtype=np.float64).reshape(3, 3)
        self.settle_time = float(settle_time)
        self.plan: ScenePlan | None = None
        self.objects: list = []  # ManiSkill actors, in plan order
        self.present: list[int] = []  # indices of objects still on the table after settling
        self.settle_report: dict = {}
        super().__init__(*args, robot_uids=robot_uids, reconfiguration_freq=reconfiguration_freq, **kwargs)

    # ------------------------------------------------------------------ config
    @property
    def _default_sim_config(self):
        # 240 Hz and a small contact offset: thin cutlery and shell walls need
        # a fine step, and few far-away contact pairs keep the CPU solver fast
        return SimConfig(
            sim_freq=240,
            control_freq=20,
            scene_config=SceneConfig(contact_offset=0.004, solver_position_iterations=20, solver_velocity_iterations=2, bounce_threshold=0.5),
        )

    @property
    def _default_sensor_configs(self):
        pose = sapien_utils.look_at(eye=list(OBSERVATION_EYE), target=list(OBSERVATION_TARGET))
        lens = {"fov": self.camera_fovy} if self.camera_intrinsics is None else {"intrinsic": self.camera_intrinsics.copy()}
        return [CameraConfig("observation", pose=pose, width=self.camera_width, height=self.camera_height, near=0.01, far=5.0, **lens)]

    @property
    def _default_human_render_camera_configs(self):
        pose = sapien_utils.look_at([-0.6, 0.7, 0.8], [0.0, 0.0, 0.0])
        return CameraConfig("render_camera", pose=pose, width=512, height=384, fov=1.0, near=0.01, far=10)

    def _load_agent(self, options: dict):
        super()._load_agent(options, ROBOT_BASE_POSE)

    def _setup_sensors(self, options: dict):
        super()._setup_sensors(options)
        give_cameras_the_lut(self)  # spares the renderer's own table: ~6 s on the CPU (brdf_lut.py)

    def _load_lighting(self, options: dict):
        self.scene.set_ambient_light([0.35, 0.35, 0.35])
        self.scene.add_directional_light([0.3, 0.4, -1.0], [0.9, 0.9, 0.85], shadow=self.enable_shadow, shadow_scale=2, shadow_map_size=1024)
        self.scene.add_directional_light([-0.5, -0.2, -1.0], [0.35, 0.35, 0.4])

    # ------------------------------------------------------------------ scene
    def _build_table(self):
        builder = self.scene.create_actor_builder()
        hx, hy = TABLE_HALF_SIZE
        top = sapien.Pose(p=[0, 0, -TABLE_THICKNESS / 2])
        material = physx.PhysxMaterial(0.6, 0.5, 0.0)
        builder.add_box_collision(pose=top, half_size=[hx, hy, TABLE_THICKNESS / 2], material=material)
        wood = sapien.render.RenderMaterial(base_color=[0.55, 0.38, 0.24, 1.0], roughness=0.7)
        builder.add_box_visual(pose=top, half_size=[hx, hy, TABLE_THICKNESS / 2], material=wood)
        leg_h = (TABLE_HEIGHT - TABLE_THICKNESS) / 2
        for sx in (-1, 1):
            for sy in (-1, 1):
                p = [sx * (hx - 0.05), sy * (hy - 0.05), -TABLE_THICKNESS - leg_h]
                builder.add_box_visual(pose=sapien.Pose(p=p), half_size=[0.025, 0.025, leg_h], material=wood)
        builder.initial_pose = sapien.Pose()
        self.table = builder.build_static(name="dining_table")
        floor = self.scene.create_actor_builder()
        floor.add_plane_collision(pose=sapien.Pose(p=[0, 0, -TABLE_HEIGHT], q=[0.7071068, 0, -0.7071068, 0]))
        floor.add_box_visual(pose=sapien.Pose(p=[0, 0, -TABLE_HEIGHT - 0.01]), half_size=[3, 3, 0.01],
                             material=sapien.render.RenderMaterial(base_color=[0.6, 0.6, 0.58, 1.0]))
        floor.initial_pose = sapien.Pose()
        self.floor = floor.build_static(name="floor")

    def _load_scene(self, options: dict):
        self._build_table()
        plan = options.get("plan")
        if plan is None:
            rng = np.random.default_rng(int(self._episode_seed[0]))
            config = options.get("sampler_config", self.sampler_config)
            plan = sample_scene(rng, config, seed=int(self._episode_seed[0]), clutter=options.get("clutter"))
        self.plan = plan
        self.objects = []
        for k, obj in enumerate(plan.objects):
            pose = sapien.Pose(p=obj.position.astype(np.float32), q=obj.quaternion.astype(np.float32))
            actor = build_actor(self.scene, obj.model, f"obj{k:02d}_{obj.category}", pose)
            # PhysX has no rolling resistance: without damping an apple rolls
            # off the table instead of coming to rest against its neighbour
            component = self.rigid_component(actor)
            component.set_angular_damping(FRUIT_ANGULAR_DAMPING if obj.category in FRUIT else ANGULAR_DAMPING)
            component.set_linear_damping(LINEAR_DAMPING)
            # shells of many convex pieces can start a hair inside each other;
            # resolve that gently instead of flinging the object away
            component.set_max_depenetration_velocity(MAX_DEPENETRATION_VELOCITY)
            self.objects.append(actor)

    def _initialize_episode(self, env_idx: torch.Tensor, options: dict):
        for actor, obj in zip(self.objects, self.plan.objects):
            component = self.rigid_component(actor)
            component.set_kinematic(False)
            component.set_linear_velocity(np.zeros(3))
            component.set_angular_velocity(np.zeros(3))
            actor._objs[0].set_pose(sapien.Pose(p=obj.position.astype(np.float32), q=obj.quaternion.astype(np.float32)))
        self.present = list(range(len(self.objects)))
        # a dropped pile takes longer to come to rest than placed tableware
        self.settle_report = self.settle(self.settle_time * (2.0 if self.plan.mode == "clutter" else 1.0))

    # ------------------------------------------------------------------ physics helpers
    @staticmethod
    def rigid_component(actor) -> physx.PhysxRigidDynamicComponent:
        return actor._objs[0].find_component_by_type(physx.PhysxRigidDynamicComponent)

    @property
    def physx_system(self):
        return self.scene.px

    def step_physics(self, steps: int) -> None:
        for _ in range(steps):
            self.scene.px.step()

    def settle(self, max_time: float, rest_speed: float = 0.005, check_every: int = 24) -> dict:
        """Step until every object rests (or ``max_time``), then take out what fell off the table."""
        steps = 0
        max_steps = int(max_time * self.sim_freq)
        min_steps = int(0.4 * self.sim_freq)
        while steps < max_steps:
            self.step_physics(check_every)
            steps += check_every
            if steps >= min_steps and self.max_speed() < rest_speed:
                break
        lost = []
        hx, hy = TABLE_HALF_SIZE
        for k in list(self.present):
            p = self.objects[k]._objs[0].get_pose().p
            if p[2] < -0.02 or abs(p[0]) > hx or abs(p[1]) > hy:
                lost.append(k)
        for k in lost:
            self.park(k)
        return {"steps": steps, "seconds": steps / self.sim_freq, "max_speed": self.max_speed(), "lost": lost}

    def max_speed(self) -> float:
        speeds = [0.0]
        for k in self.present:
            c = self.rigid_component(self.objects[k])
            speeds.append(float(np.linalg.norm(c.get_linear_velocity())) + 0.05 * float(np.linalg.norm(c.get_angular_velocity())))
        return max(speeds)

    def park(self, index: int) -> None:
        """Take an object out of the scene: frozen far from the table, out of every view."""
        component = self.rigid_component(self.objects[index])
        component.set_kinematic(True)
        self.objects[index]._objs[0].set_pose(sapien.Pose(p=[LOST_PARKING_X + 2.0 * index, 0.0, -5.0]))
        if index in self.present:
            self.present.remove(index)

    def position(self, index: int) -> np.ndarray:
        """World position (3,) of object ``index``."""
        return np.asarray(self.objects[index]._objs[0].get_pose().p, dtype=float).reshape(-1)[:3]

    def on_table(self, index: int) -> bool:
        """Whether object ``index`` lies on the table top (not fallen off, taken away or parked)."""
        p = self.objects[index]._objs[0].get_pose().p
        hx, hy = TABLE_HALF_SIZE
        return bool(p[2] > -0.02 and abs(p[0]) <= hx and abs(p[1]) <= hy)

    def support_labels(self, config: LabelConfig = LabelConfig()) -> SupportLabels:
        """Support and stability of the present objects by physics (:mod:`.physics_labels`); the scene is left as found."""
        return label_scene(self, config)

    @property
    def camera(self):
        """The observation camera (a ManiSkill sensor); :mod:`.rendering` moves it between views."""
        return self._sensors["observation"]

    # ------------------------------------------------------------------ task API
    def get_state_dict(self):
        # ManiSkill 3.0.1 asks the agent for its controller state even when
        # there is none; without a robot the state is the simulation's alone
        if self.agent is None:
            return self.scene.get_sim_state()
        return super().get_state_dict()

    def evaluate(self):
        # no "success" or "fail": which object has to go where is the task's, and the executive's
        # tree judges it; the world reports what it rests on, per object in plan order
        on_table = [self.on_table(k) for k in range(len(self.objects))]
        return {"on_table": torch.tensor([on_table], dtype=torch.bool).reshape(self.num_envs, len(self.objects))}

    def _get_obs_extra(self, info: dict):
        return dict()

    def compute_dense_reward(self, obs: Any, action: torch.Tensor, info: dict):
        return torch.zeros(self.num_envs)

    def compute_normalized_dense_reward(self, obs: Any, action: torch.Tensor, info: dict):
        return torch.zeros(self.num_envs)
