"""PD tracking in the simulator: an arm trajectory (:mod:`.motion`), the jaws, holding still.

The sim is stepped directly, one target per physics step (no observation or rendering per
step); each call reports the simulated seconds it took.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import torch

from .motion import ARM_DOF, Trajectory
from .ur5e_agent import GRIPPER_SPEED

__all__ = ["ExecutionReport", "actuate_gripper", "execute_trajectory", "hold"]


@dataclass(frozen=True)
class ExecutionReport:
    sim_seconds: float  # simulated time the motion took, settling included
    wall_seconds: float
    final_error: float  # max |q - goal| over the arm joints at the end, rad
    max_tracking_error: float  # max |q - q_ref| during the motion, rad
    steps: int


def _agent_parts(env):
    base = env.unwrapped if hasattr(env, "unwrapped") else env
    return base, base.agent


def _numpy(x) -> np.ndarray:
    return x.cpu().numpy() if hasattr(x, "cpu") else np.asarray(x)


def _arm_target(agent) -> np.ndarray:
    return _numpy(agent.controller.controllers["arm"]._target_qpos).reshape(-1)[:ARM_DOF].astype(np.float64)


def _send(agent, q: np.ndarray, qd: np.ndarray, gripper: float) -> None:
    if agent.control_mode == "pd_joint_pos_vel":
        action = np.concatenate([q, qd, [gripper]])
    else:
        action = np.concatenate([q, [gripper]])
    agent.set_action(torch.as_tensor(action[None], dtype=torch.float32))


def _sim_step(base, agent) -> None:
    agent.before_simulation_step()
    base.scene.step()


def execute_trajectory(env, trajectory: Trajectory, *, gripper: float | None = None, settle_tolerance: float = 2e-3,
                       max_settle_s: float = 0.5) -> ExecutionReport:
    """Track ``trajectory`` with the arm's PD controller, one target per physics step.

    ``gripper`` is the jaw target (metres per side, the controller's unit);
    None keeps the current one.  The sim is stepped directly (no observation
    or rendering per step).  After the trajectory the final target is held
    until every arm joint is within ``settle_tolerance`` rad of the goal and
    nearly at rest, or ``max_settle_s`` passed.  Simulated seconds include
    that settling.
    """
    base, agent = _agent_parts(env)
    started = time.perf_counter()
    dt = 1.0 / base.sim_freq
    jaw = agent.jaw_target() if gripper is None else float(gripper)
    steps = 0
    worst = 0.0
    n = int(math.ceil(trajectory.duration / dt))
    for k in range(1, n + 1):
        q_ref, qd_ref = trajectory.sample(k * dt)
        _send(agent, q_ref, qd_ref, jaw)
        _sim_step(base, agent)
        steps += 1
        worst = max(worst, float(np.abs(agent.arm_qpos() - q_ref).max()))
    goal = trajectory.goal
    _send(agent, goal, np.zeros(ARM_DOF), jaw)
    for _ in range(int(max_settle_s / dt)):
        q = agent.arm_qpos()
        qd = _numpy(agent.robot.get_qvel()).reshape(-1)[:ARM_DOF]
        if np.abs(q - goal).max() < settle_tolerance and np.abs(qd).max() < 0.02:
            break
        _sim_step(base, agent)
        steps += 1
    final = float(np.abs(agent.arm_qpos() - goal).max())
    return ExecutionReport(sim_seconds=steps * dt, wall_seconds=time.perf_counter() - started, final_error=final,
                           max_tracking_error=worst, steps=steps)


def actuate_gripper(env, target: float, *, speed: float = GRIPPER_SPEED, max_s: float = 1.5, stall_s: float = 0.1) -> ExecutionReport:
    """Move the jaws to ``target`` (metres per side, below 0 squeezes) at ``speed``, arm held.

    Stops when the jaws reach the target or have not moved for ``stall_s``
    (they closed on an object).  ``final_error`` is the remaining jaw error in metres.
    """
    base, agent = _agent_parts(env)
    started = time.perf_counter()
    dt = 1.0 / base.sim_freq
    hold_q = _arm_target(agent)
    jaw = agent.jaw_target()
    steps = 0
    still = 0
    last = agent.gripper_opening()
    for _ in range(int(max_s / dt)):
        jaw += float(np.clip(target - jaw, -speed * dt, speed * dt))
        _send(agent, hold_q, np.zeros(ARM_DOF), jaw)
        _sim_step(base, agent)
        steps += 1
        opening = agent.gripper_opening()
        reached = abs(opening / 2 - max(target, 0.0)) < 5e-4
        still = still + 1 if abs(opening - last) < 2e-5 else 0
        last = opening
        if (reached and jaw == target) or (jaw == target and still * dt >= stall_s):
            break
    return ExecutionReport(sim_seconds=steps * dt, wall_seconds=time.perf_counter() - started,
                           final_error=abs(agent.gripper_opening() / 2 - max(target, 0.0)), max_tracking_error=0.0, steps=steps)


def hold(env, seconds: float) -> float:
    """Step the sim with the current targets for ``seconds``; returns simulated seconds."""
    base, agent = _agent_parts(env)
    steps = int(round(seconds * base.sim_freq))
    for _ in range(steps):
        _sim_step(base, agent)
    return steps / base.sim_freq
