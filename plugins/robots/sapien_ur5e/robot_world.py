"""The dining table with the UR5e at its -x edge and the two drop-off areas beside it.

``DiningTableUR5e-v1`` is ``DiningTable-v1`` with the ``ur5e_2f140`` agent and two open bins
on the floor side of the table, left and right of the robot: the **target area** (+y) and the
**non-target area** (-y).  The arm starts every episode at its rest keyframe, which is the
observation pose, *before* the objects settle, so an arm that spawns stretched out can never
sweep the table.
"""

from __future__ import annotations

import numpy as np
import sapien
import sapien.physx as physx

from mani_skill.utils.registration import register_env

from . import ur5e_agent  # noqa: F401  (registers the agent uid)
from .world.dining_table_env import TABLE_HALF_SIZE, DiningTableEnv
from .world.scene_sampler import PlacedObject, ScenePlan
from .world.tableware import CUTLERY, make_object

__all__ = ["ROBOT_ENV_ID", "AREAS", "BIN_HALF_SIZE", "BIN_TOP_Z", "DiningTableUR5eEnv", "isolated_plan", "area_of"]

ROBOT_ENV_ID = "DiningTableUR5e-v1"
# bin centres (x, y); beside the robot, out of the wrist camera's view at the observation pose.
# 300 mm square: the largest plate (286 mm) lands flat inside (a 240 mm bin made a released plate
# land on its wall and slide out to the floor)
AREAS = {"target": (-0.64, 0.45), "non_target": (-0.64, -0.45)}
BIN_HALF_SIZE = (0.15, 0.15, 0.06)
BIN_TOP_Z = -0.06  # the rim sits below the table top: objects drop in from the carry height
_WALL = 0.01


def area_of(position) -> str | None:
    """The area whose bin contains ``position`` (world), or None."""
    for name, (x, y) in AREAS.items():
        if abs(position[0] - x) <= BIN_HALF_SIZE[0] + 0.03 and abs(position[1] - y) <= BIN_HALF_SIZE[1] + 0.03 \
                and position[2] < BIN_TOP_Z + 0.05:
            return name
    return None


def isolated_plan(category: str, seed: int, x_range=(-0.15, 0.1), y_range=(-0.2, 0.2)) -> ScenePlan:
    """One instance of ``category`` alone on the table at a seeded place and heading (calibration)."""
    rng = np.random.default_rng(seed)
    model = make_object(category, rng)
    yaw = rng.uniform(-np.pi, np.pi) if category in CUTLERY or category in ("banana", "bread", "mug") else 0.0
    quaternion = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
    position = np.array([rng.uniform(*x_range), rng.uniform(*y_range), 0.004])
    return ScenePlan(objects=[PlacedObject(model, position, quaternion)], mode="orderly", seed=seed, patterns=["single"])


@register_env(ROBOT_ENV_ID, max_episode_steps=10_000)
class DiningTableUR5eEnv(DiningTableEnv):
    SUPPORTED_ROBOTS = [ur5e_agent.AGENT_UID]

    def __init__(self, *args, robot_uids=ur5e_agent.AGENT_UID, **kwargs):
        super().__init__(*args, robot_uids=robot_uids, **kwargs)

    def _load_scene(self, options: dict):
        super()._load_scene(options)
        self.bins = {name: self._build_bin(name, xy) for name, xy in AREAS.items()}

    def _build_bin(self, name: str, xy):
        hx, hy, hz = BIN_HALF_SIZE
        cz = BIN_TOP_Z - hz
        builder = self.scene.create_actor_builder()
        material = physx.PhysxMaterial(0.6, 0.5, 0.0)
        colour = [0.2, 0.55, 0.25, 1.0] if name == "target" else [0.55, 0.25, 0.2, 1.0]
        render = sapien.render.RenderMaterial(base_color=colour)
        parts = [
            ([0, 0, -hz + _WALL / 2], [hx, hy, _WALL / 2]),
            ([hx - _WALL / 2, 0, 0], [_WALL / 2, hy, hz]),
            ([-hx + _WALL / 2, 0, 0], [_WALL / 2, hy, hz]),
            ([0, hy - _WALL / 2, 0], [hx, _WALL / 2, hz]),
            ([0, -hy + _WALL / 2, 0], [hx, _WALL / 2, hz]),
        ]
        for p, half in parts:
            builder.add_box_collision(pose=sapien.Pose(p=p), half_size=half, material=material)
            builder.add_box_visual(pose=sapien.Pose(p=p), half_size=half, material=render)
        builder.initial_pose = sapien.Pose(p=[xy[0], xy[1], cz])
        return builder.build_static(name=f"{name}_area")

    def _initialize_episode(self, env_idx, options: dict):
        self.agent.rest()
        super()._initialize_episode(env_idx, options)

    def on_table(self, index: int) -> bool:
        p = self.objects[index]._objs[0].get_pose().p
        hx, hy = TABLE_HALF_SIZE
        return bool(p[2] > -0.02 and abs(p[0]) <= hx and abs(p[1]) <= hy)

    def planning_boxes(self) -> dict:
        """Obstacles for the motion planner: name -> (half size, world position)."""
        hx, hy = TABLE_HALF_SIZE
        boxes = {"table": ((hx, hy, 0.02), (0.0, 0.0, -0.025))}
        for name, (x, y) in AREAS.items():
            boxes[f"{name}_area"] = ((BIN_HALF_SIZE[0], BIN_HALF_SIZE[1], BIN_HALF_SIZE[2]), (x, y, BIN_TOP_Z - BIN_HALF_SIZE[2]))
        return boxes
