"""The dining table with the UR5e at its -x edge and the two drop-off areas beside it.

``DiningTableUR5e-v1`` is ``DiningTable-v1`` with the ``ur5e_2f140`` agent and two open bins
on the floor side of the table, left and right of the robot: the **target area** (+y) and the
**non-target area** (-y).  The arm starts every episode at its rest keyframe, which is the
observation pose, *before* the objects settle, so an arm that spawns stretched out can never
sweep the table.

An object that left the table is taken out of the physics (:meth:`DiningTableUR5eEnv.take_off`)
with the area it landed in recorded in ``placements``.  ``evaluate()`` reports what the robot's
checks use: per object whether it is on the table or in either area, the gripper's opening, and
whether the jaws closed on something.
"""

from __future__ import annotations

from .world import lean_imports  # noqa: F401  (first: ManiSkill loads without its task zoo)

import gymnasium as gym
import sapien
import sapien.physx as physx
import torch

from mani_skill.utils.registration import register_env

from . import ur5e_agent  # noqa: F401  (registers the agent uid)
from .outcome import HOLD_MIN_OPENING
from .world.dining_table_env import TABLE_HALF_SIZE, DiningTableEnv

__all__ = ["ROBOT_ENV_ID", "AREAS", "BIN_HALF_SIZE", "BIN_TOP_Z", "DiningTableUR5eEnv", "area_of", "make_env"]

ROBOT_ENV_ID = "DiningTableUR5e-v1"
# bin centres (x, y); beside the robot, out of the wrist camera's view at the observation pose.
# 300 mm square: the largest plate (286 mm) lands flat inside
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


def make_env(**kwargs) -> "DiningTableUR5eEnv":
    """A ``DiningTableUR5e-v1`` env on the CPU, without observations (``kwargs``: DiningTable-v1's)."""
    return gym.make(ROBOT_ENV_ID, sim_backend="cpu", render_backend="cpu", obs_mode="none", **kwargs).unwrapped


@register_env(ROBOT_ENV_ID, max_episode_steps=10_000)
class DiningTableUR5eEnv(DiningTableEnv):
    SUPPORTED_ROBOTS = [ur5e_agent.AGENT_UID]

    def __init__(self, *args, robot_uids=ur5e_agent.AGENT_UID, **kwargs):
        self.placements: dict[int, str] = {}  # object index -> "target", "non_target" or "dropped", once taken off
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
        self.placements = {}
        super()._initialize_episode(env_idx, options)

    def take_off(self, indices) -> dict[int, str]:
        """Those of ``indices`` that left the table, each with where it landed; they leave the physics.

        Parked out of the scene, a bin need not hold a growing pile; ``placements`` keeps the
        area ("target", "non_target", or "dropped" anywhere else) for the rest of the episode.
        """
        landed = {}
        for k in sorted(indices):
            if not self.on_table(k):
                landed[k] = self.placements[k] = area_of(self.position(k)) or "dropped"
                self.park(k)
        return landed

    def area_now(self, index: int) -> str | None:
        """Where object ``index`` is: the area it was taken off to, else the bin it lies in now (None: neither)."""
        if index in self.placements:
            return self.placements[index]
        return None if self.on_table(index) else area_of(self.position(index))

    def evaluate(self):
        info = super().evaluate()
        areas = [self.area_now(k) for k in range(len(self.objects))]
        opening = self.agent.gripper_opening()
        for name in AREAS:
            info[f"in_{name}_area"] = torch.tensor([[a == name for a in areas]], dtype=torch.bool).reshape(self.num_envs, -1)
        info["gripper_opening"] = torch.full((self.num_envs,), opening)
        # the jaws were told to close and stopped on something (their target lies inside where
        # they stand), the robot's own test after closing
        holding = self.agent.jaw_target() < opening / 2 - HOLD_MIN_OPENING and opening >= HOLD_MIN_OPENING
        info["holding"] = torch.full((self.num_envs,), holding, dtype=torch.bool)
        return info

    def planning_boxes(self) -> dict:
        """Obstacles for the motion planner: name -> (half size, world position)."""
        hx, hy = TABLE_HALF_SIZE
        boxes = {"table": ((hx, hy, 0.02), (0.0, 0.0, -0.025))}
        for name, (x, y) in AREAS.items():
            boxes[f"{name}_area"] = ((BIN_HALF_SIZE[0], BIN_HALF_SIZE[1], BIN_HALF_SIZE[2]), (x, y, BIN_TOP_Z - BIN_HALF_SIZE[2]))
        return boxes
