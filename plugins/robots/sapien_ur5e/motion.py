"""Motion for the UR5e: IK and collision-aware planning (mplib) and time-optimal
parameterisation (toppra); :mod:`.tracking` runs the trajectories in the simulator.

The pieces, in the order a grasp uses them::

    planner = MotionPlanner(base_pose=env.agent.robot.pose)      # world pose of the robot base
    planner.add_box("table", half_size, pose)                    # obstacles the planner avoids
    q_goal = planner.ik(grasp_pose, seed=q_now)                  # 6 arm joints or None
    traj = planner.plan_to_qpos(q_now, q_goal)                   # RRTConnect (or a straight joint line) + TOPP
    line = planner.plan_line(q_goal, lift_pose)                  # straight Cartesian line for approach / lift
    report = tracking.execute_trajectory(env, traj, gripper=0.07)  # PD tracking, simulated seconds
    report = tracking.actuate_gripper(env, 0.0)                    # close the jaws

Poses are ``(position (3,), quaternion (4,) wxyz)`` of the TCP (the point
between the finger pads) in the world frame, or a ``sapien.Pose``.

Randomness: mplib's IK restarts come from libc's ``rand()`` (pinocchio's random
configurations) and RRTConnect from OMPL's process-wide seed generator; neither is
per planner, so :func:`seed_motion` seeds both (the robot does at every reset).

Pitfalls of mplib 0.1.1 handled here (docs/design.md section 6): the planner is
always given the explicit SRDF; it plans in a model with +-pi joint limits
(its IK wraps solutions into [lower, lower + 2 pi)), and paths are shifted
back by whole turns to start where the simulated arm really is; a TOPP result
short enough to be a single sample gets the goal appended.
"""

from __future__ import annotations

import ctypes
import math
import time
from dataclasses import dataclass, field
from typing import Sequence

from .world import lean_imports  # noqa: F401  (first: toppra, under mplib, imports pyplot)

import mplib
import numpy as np
import toppra as ta
import toppra.algorithm as algo
import toppra.constraint as constraint
from mplib.pymp.collision_detection import fcl

from .rotations import matrix_to_quat, quat_to_matrix
from .ur5e_agent import (
    ARM_JOINTS,
    GRIPPER_MAX_OPENING,
    JOINT_ACCELERATION_LIMITS,
    JOINT_VELOCITY_LIMITS,
    PLANNING_SRDF_PATH,
    PLANNING_URDF_PATH,
    TCP_LINK,
)

__all__ = [
    "PlanningError",
    "Trajectory",
    "MotionPlanner",
    "time_parameterize",
    "pose_tuple",
    "seed_motion",
]

ARM_DOF = len(ARM_JOINTS)
_TWO_PI = 2 * math.pi
# The simulated robot's joint limits (the planning model's are +-pi)
SIM_LIMITS = np.array([_TWO_PI, _TWO_PI, math.pi, _TWO_PI, _TWO_PI, _TWO_PI])


def _ompl_set_seed():
    """OMPL's ``ompl::RNG::setSeed`` from the library mplib bundles (None where it is not found)."""
    from pathlib import Path

    package = Path(mplib.__file__).resolve().parent
    # the wheel bundles OMPL beside the package; a build that links it in has it in the extension
    for library in [*sorted((package.parent / "mplib.libs").glob("libompl*.so*")), *sorted(package.glob("pymp*.so"))]:
        try:
            set_seed = ctypes.CDLL(str(library))._ZN4ompl3RNG7setSeedEm
        except (OSError, AttributeError):
            continue
        set_seed.argtypes, set_seed.restype = [ctypes.c_ulong], None
        return set_seed
    return None


_OMPL_SET_SEED = _ompl_set_seed()


def seed_motion(seed: int) -> None:
    """Seed the process-wide generators motion planning draws from, from ``seed`` alone.

    libc's ``rand()`` (the IK restarts) gets ``srand(seed + 1)``: seed 0 leaves it as a fresh
    process has it (glibc starts as ``srand(1)``), so a process's first episode draws as before.
    OMPL's seed generator (RRTConnect's samplers) gets a seed > 0, as OMPL requires; OMPL seeds
    every sampler it makes from then on from that generator, so each episode's paths are its own.
    """
    ctypes.CDLL(None).srand(ctypes.c_uint((int(seed) + 1) & 0xFFFFFFFF))
    if _OMPL_SET_SEED is not None:
        _OMPL_SET_SEED(int(seed) % 0xFFFFFFFF + 1)


class PlanningError(RuntimeError):
    """No IK solution, no collision-free path, or a path TOPP cannot time."""


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A time-parameterised arm trajectory, densely sampled (``times`` strictly increasing)."""

    times: np.ndarray  # (n,)
    positions: np.ndarray  # (n, 6)
    velocities: np.ndarray  # (n, 6)
    waypoints: np.ndarray = field(default_factory=lambda: np.zeros((0, ARM_DOF)))  # the geometric path it times
    planning_seconds: float = 0.0  # wall time of IK + path search
    topp_seconds: float = 0.0  # wall time of the time parameterisation

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    @property
    def start(self) -> np.ndarray:
        return self.positions[0]

    @property
    def goal(self) -> np.ndarray:
        return self.positions[-1]

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity at time ``t`` (held at the ends)."""
        if t <= 0.0:
            return self.positions[0].copy(), np.zeros(ARM_DOF)
        if t >= self.duration:
            return self.positions[-1].copy(), np.zeros(ARM_DOF)
        k = int(np.searchsorted(self.times, t, side="right")) - 1
        w = (t - self.times[k]) / (self.times[k + 1] - self.times[k])
        q = (1 - w) * self.positions[k] + w * self.positions[k + 1]
        qd = (1 - w) * self.velocities[k] + w * self.velocities[k + 1]
        return q, qd


def pose_tuple(pose) -> tuple[np.ndarray, np.ndarray]:
    """``(p, q_wxyz)`` from a sapien/ManiSkill Pose, a 7-vector or a (p, q) pair."""
    if hasattr(pose, "p") and hasattr(pose, "q"):
        p, q = pose.p, pose.q
        p = p.cpu().numpy() if hasattr(p, "cpu") else np.asarray(p)
        q = q.cpu().numpy() if hasattr(q, "cpu") else np.asarray(q)
        return np.asarray(p, dtype=np.float64).reshape(-1)[:3], np.asarray(q, dtype=np.float64).reshape(-1)[:4]
    if isinstance(pose, (tuple, list)) and len(pose) == 2:
        return np.asarray(pose[0], dtype=np.float64), np.asarray(pose[1], dtype=np.float64)
    flat = np.asarray(pose, dtype=np.float64).reshape(-1)
    return flat[:3], flat[3:7]


def _slerp(q0: np.ndarray, q1: np.ndarray, w: float) -> np.ndarray:
    dot = float(np.dot(q0, q1))
    if dot < 0:
        q1, dot = -q1, -dot
    if dot > 0.9995:
        q = q0 + w * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = math.acos(dot)
    return (math.sin((1 - w) * theta) * q0 + math.sin(w * theta) * q1) / math.sin(theta)


def _wrap(q: np.ndarray) -> np.ndarray:
    """Angles into [-pi, pi), the planning model's range."""
    return (np.asarray(q, dtype=np.float64) + math.pi) % _TWO_PI - math.pi


def _densify(path: np.ndarray, max_step: float) -> np.ndarray:
    """Linear interpolation so that no joint moves more than ``max_step`` between samples."""
    out = [path[0]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(math.ceil(np.abs(b - a).max() / max_step)))
        for k in range(1, n + 1):
            out.append(a + (b - a) * k / n)
    return np.asarray(out)


def time_parameterize(path: np.ndarray, velocity_limits: Sequence[float] = JOINT_VELOCITY_LIMITS,
                      acceleration_limits: Sequence[float] = JOINT_ACCELERATION_LIMITS, dt: float = 1.0 / 240.0,
                      densify: float | None = 0.05) -> Trajectory:
    """Time-optimal trajectory along a joint path under velocity and acceleration limits (toppra).

    The path is densified and splined over its arc length, so corners of an
    RRT path are rounded only slightly.  Samples are ``dt`` apart; the goal is
    always the last sample, even when the motion is shorter than ``dt``.
    """
    started = time.perf_counter()
    path = np.asarray(path, dtype=np.float64)
    if path.ndim != 2 or path.shape[1] != ARM_DOF or len(path) < 1:
        raise PlanningError(f"a path is an (n, {ARM_DOF}) array, got shape {path.shape}")
    if densify:
        path = _densify(path, densify)
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    keep = np.concatenate([[True], steps > 1e-9])
    path = path[keep]
    if len(path) == 1:
        q = path[0]
        return Trajectory(np.array([0.0]), q[None].copy(), np.zeros((1, ARM_DOF)), waypoints=path, topp_seconds=time.perf_counter() - started)
    ss = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    ss = ss / ss[-1]
    ta.setup_logging("WARNING")
    spline = ta.SplineInterpolator(ss, path)
    instance = algo.TOPPRA(
        [constraint.JointVelocityConstraint(np.asarray(velocity_limits, dtype=np.float64)),
         constraint.JointAccelerationConstraint(np.asarray(acceleration_limits, dtype=np.float64))],
        spline, parametrizer="ParametrizeConstAccel", gridpoints=np.linspace(0, 1, max(50, min(400, 4 * len(path)))),
    )
    timed = instance.compute_trajectory()
    if timed is None:
        raise PlanningError("TOPP could not parameterise the path")
    duration = float(timed.duration)
    n = int(math.floor(duration / dt)) + 1
    times = np.arange(n) * dt
    if times[-1] < duration - 1e-9:
        times = np.append(times, duration)  # a short motion would otherwise be one sample with no goal
    positions = np.asarray(timed(times), dtype=np.float64).reshape(len(times), ARM_DOF)
    velocities = np.asarray(timed(times, 1), dtype=np.float64).reshape(len(times), ARM_DOF)
    positions[-1] = path[-1]
    velocities[-1] = 0.0
    return Trajectory(times, positions, velocities, waypoints=path, topp_seconds=time.perf_counter() - started)


class MotionPlanner:
    """IK, joint-space planning and Cartesian lines for the UR5e's TCP, around box obstacles.

    ``base_pose`` is the world pose of the robot's base link; goals are TCP
    poses in the world frame.  Joint vectors are the 6 arm joints, in the
    simulated robot's range (+-2 pi; paths keep the start's turn).
    """

    def __init__(self, base_pose=None, *, move_group: str = TCP_LINK, velocity_limits=JOINT_VELOCITY_LIMITS,
                 acceleration_limits=JOINT_ACCELERATION_LIMITS, gripper_opening: float = GRIPPER_MAX_OPENING):
        self._fcl = fcl
        self.velocity_limits = np.asarray(velocity_limits, dtype=np.float64)
        self.acceleration_limits = np.asarray(acceleration_limits, dtype=np.float64)
        self.planner = mplib.Planner(
            urdf=str(PLANNING_URDF_PATH), srdf=str(PLANNING_SRDF_PATH), move_group=move_group,
            joint_vel_limits=self.velocity_limits, joint_acc_limits=self.acceleration_limits,
        )
        self._model = self.planner.pinocchio_model
        self._ee = self.planner.link_name_2_idx[move_group]
        self._n_full = len(self.planner.user_joint_names)
        self._fingers = np.full(self._n_full - ARM_DOF, gripper_opening / 2)
        base_p, base_q = (np.zeros(3), np.array([1.0, 0, 0, 0])) if base_pose is None else pose_tuple(base_pose)
        self.base_p, self.base_q = base_p, base_q
        self._base = np.eye(4)
        self._base[:3, :3] = quat_to_matrix(base_q)
        self._base[:3, 3] = base_p
        self._base_inv = np.linalg.inv(self._base)
        self.planner.set_base_pose(np.concatenate([base_p, base_q]))
        self.obstacles: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    # ------------------------------------------------------------------ world
    def add_box(self, name: str, half_size, pose) -> None:
        """A box obstacle (world frame); the same name replaces it."""
        p, q = pose_tuple(pose)
        half = np.asarray(half_size, dtype=np.float64)
        obj = self._fcl.CollisionObject(self._fcl.Box(*(2 * half)), p, q)
        self.planner.set_normal_object(name, obj)
        self.obstacles[name] = (half, p, q)

    def remove(self, name: str) -> None:
        self.planner.remove_normal_object(name)
        self.obstacles.pop(name, None)

    def set_gripper_opening(self, opening: float) -> None:
        """The jaw opening the planner assumes for collision checks (metres between the pads)."""
        self._fingers[:] = float(np.clip(opening, 0.0, GRIPPER_MAX_OPENING)) / 2

    # ------------------------------------------------------------------ kinematics
    def _full(self, q_arm: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(q_arm, dtype=np.float64), self._fingers])

    def fk(self, q_arm) -> tuple[np.ndarray, np.ndarray]:
        """World pose ``(p, q_wxyz)`` of the TCP at arm joints ``q_arm``."""
        self._model.compute_forward_kinematics(self._full(q_arm))
        local = np.asarray(self._model.get_link_pose(self._ee), dtype=np.float64)
        T = np.eye(4)
        T[:3, :3] = quat_to_matrix(local[3:])
        T[:3, 3] = local[:3]
        W = self._base @ T
        return W[:3, 3].copy(), matrix_to_quat(W[:3, :3])

    def _to_base(self, pose) -> np.ndarray:
        p, q = pose_tuple(pose)
        T = np.eye(4)
        T[:3, :3] = quat_to_matrix(q)
        T[:3, 3] = p
        B = self._base_inv @ T
        return np.concatenate([B[:3, 3], matrix_to_quat(B[:3, :3])])

    def in_collision(self, q_arm) -> bool:
        self.planner.robot.set_qpos(self._full(_wrap(q_arm)), True)
        return len(self.planner.planning_world.collide_full()) > 0

    def ik(self, pose, seed=None, *, n_seeds: int = 12, threshold: float = 1e-3) -> np.ndarray | None:
        """Collision-free arm joints reaching ``pose``, closest to ``seed``; None when unreachable.

        The result is expressed in the seed's turn (each joint within pi of it
        where the simulated limits allow), so executing it from ``seed`` does not
        spin a wrist by a full turn.
        """
        goal = self._to_base(pose)
        seed = np.zeros(ARM_DOF) if seed is None else np.asarray(seed, dtype=np.float64)
        results = []
        # mplib draws its restarts at random: a pose near the edge of the workspace can miss
        # with a few seeds and be found with more, so a miss is retried once with four times as many
        for attempt_seeds in (n_seeds, 4 * n_seeds):
            status, results = self.planner.IK(goal, self._full(_wrap(seed)), n_init_qpos=attempt_seeds, threshold=threshold)
            if status == "Success" and results:
                break
        if not results:
            return None
        best = None
        for result in results:
            q = self._unwrap_towards(np.asarray(result[:ARM_DOF], dtype=np.float64), seed)
            if best is None or np.abs(q - seed).sum() < np.abs(best - seed).sum():
                best = q
        return best

    @staticmethod
    def _unwrap_towards(q: np.ndarray, reference: np.ndarray) -> np.ndarray:
        out = q + _TWO_PI * np.round((reference - q) / _TWO_PI)
        # the elbow (and anything pushed past +-2 pi) must stay inside the simulated limits
        return np.where(np.abs(out) <= SIM_LIMITS + 1e-9, out, _wrap(q))

    # ------------------------------------------------------------------ planning
    def _segment_free(self, a: np.ndarray, b: np.ndarray, step: float = 0.03) -> bool:
        n = max(2, int(math.ceil(np.abs(b - a).max() / step)) + 1)
        return not any(self.in_collision(a + (b - a) * w) for w in np.linspace(0.0, 1.0, n))

    def plan_path(self, start, goal, *, planning_time: float = 1.0, rrt_range: float = 0.3) -> np.ndarray:
        """A collision-free joint path (waypoints, (n, 6)) from ``start`` to ``goal``.

        A straight joint-space line is tried first; RRTConnect (OMPL) runs only
        when that line collides.  Planning happens in the +-pi model, then the
        path is shifted by whole turns so that it begins at ``start``.
        """
        start = np.asarray(start, dtype=np.float64)
        goal = np.asarray(goal, dtype=np.float64)
        offset = start - _wrap(start)
        ws, wg = _wrap(start), goal - offset
        if np.any(np.abs(wg) > math.pi + 1e-6):
            # the goal lies in another turn than the start: plan to its wrapped twin, which the model can reach
            wg = _wrap(goal)
            offset_goal = goal - wg
        else:
            offset_goal = offset
        if self.in_collision(ws):
            raise PlanningError("the start configuration is in collision")
        if self.in_collision(wg):
            raise PlanningError("the goal configuration is in collision")
        if self._segment_free(ws, wg):
            path = np.stack([ws, wg])
        else:
            self.planner.robot.set_qpos(self._full(ws), True)
            status, path = self.planner.planner.plan(
                ws, [wg], range=rrt_range, time=planning_time, fixed_joints=set(), planner_name="RRTConnect", verbose=False,
            )
            if status != "Exact solution":
                raise PlanningError(f"RRTConnect found no path: {status}")
            path = np.asarray(path, dtype=np.float64)
        path = path + offset
        if not np.allclose(offset, offset_goal):
            path[-1] = goal  # same configuration, the goal's own turn
        return path

    def plan_to_qpos(self, start, goal, **kwargs) -> Trajectory:
        started = time.perf_counter()
        path = self.plan_path(start, goal, **kwargs)
        planning = time.perf_counter() - started
        traj = time_parameterize(path, self.velocity_limits, self.acceleration_limits)
        return Trajectory(traj.times, traj.positions, traj.velocities, waypoints=path, planning_seconds=planning, topp_seconds=traj.topp_seconds)

    def plan_to_pose(self, start, pose, **kwargs) -> Trajectory:
        started = time.perf_counter()
        goal = self.ik(pose, seed=start)
        if goal is None:
            raise PlanningError("no collision-free IK solution for the goal pose")
        traj = self.plan_to_qpos(start, goal, **kwargs)
        return Trajectory(traj.times, traj.positions, traj.velocities, waypoints=traj.waypoints,
                          planning_seconds=time.perf_counter() - started - traj.topp_seconds, topp_seconds=traj.topp_seconds)

    def line_path(self, start, pose, *, step: float = 0.01, check_collisions: bool = True,
                  max_joint_step: float = 0.25) -> np.ndarray:
        """Joint waypoints that move the TCP on a straight line (slerped orientation) to ``pose``.

        IK is solved every ``step`` metres, each seeded with the previous
        solution, so the arm follows the line instead of jumping between
        solution branches; a jump larger than ``max_joint_step`` fails.
        """
        start = np.asarray(start, dtype=np.float64)
        p0, q0 = self.fk(start)
        p1, q1 = pose_tuple(pose)
        angle = 2 * math.acos(min(1.0, abs(float(np.dot(q0, q1 / np.linalg.norm(q1))))))
        n = max(2, int(math.ceil(max(np.linalg.norm(p1 - p0) / step, angle / 0.05))) + 1)
        mask = [False] * ARM_DOF + [True] * (self._n_full - ARM_DOF)
        path = [start]
        q = start.copy()
        for w in np.linspace(0.0, 1.0, n)[1:]:
            target = self._to_base((p0 + w * (p1 - p0), _slerp(q0, q1 / np.linalg.norm(q1), w)))
            result, ok, err = self._model.compute_IK_CLIK(self._ee, target, self._full(q), mask)
            q_next = np.asarray(result[:ARM_DOF], dtype=np.float64)
            if not ok or np.linalg.norm(err) > 1e-3:
                raise PlanningError(f"the line leaves the workspace at {100 * w:.0f}% of the way")
            if np.abs(q_next - q).max() > max_joint_step:
                raise PlanningError(f"the line passes a singularity at {100 * w:.0f}% of the way")
            if np.any(np.abs(q_next) > SIM_LIMITS):
                raise PlanningError("the line needs a joint beyond its limit")
            if check_collisions and self.in_collision(q_next):
                raise PlanningError(f"the line collides at {100 * w:.0f}% of the way")
            path.append(q_next)
            q = q_next
        return np.asarray(path)

    def plan_line(self, start, pose, **kwargs) -> Trajectory:
        """Time-optimal trajectory along :meth:`line_path` (approach and lift moves)."""
        started = time.perf_counter()
        path = self.line_path(start, pose, **kwargs)
        planning = time.perf_counter() - started
        # the Cartesian line is already dense; densifying further would only round it off less
        traj = time_parameterize(path, self.velocity_limits, self.acceleration_limits, densify=None)
        return Trajectory(traj.times, traj.positions, traj.velocities, waypoints=path, planning_seconds=planning, topp_seconds=traj.topp_seconds)
