"""The arm's moves for the robot plugin: to the observation pose, into a grasp and up, over a bin and open.

:class:`Arm` steps the simulation for everything after the settling, and counts its simulated
seconds (``seconds``, since the reset, settling included).  A loaded arm moves at half its speed
limits: a swing at full speed flings fruit out of the jaws.
"""

from __future__ import annotations

import math

import numpy as np

from .motion import MotionPlanner, PlanningError, time_parameterize
from .outcome import HOLD_MIN_OPENING, holds_a_wall
from .retries import APPROACH_TILTS, tilted
from .robot_world import AREAS
from .rotations import matrix_to_quat, quat_to_matrix, yaw_matrix
from .tracking import actuate_gripper, execute_trajectory, hold
from .ur5e_agent import REST_QPOS

__all__ = ["Arm", "PREGRASP_DISTANCE"]

OBSERVE_TOLERANCE = 0.02  # rad: the arm counts as at the observation pose within this
PREGRASP_DISTANCE = 0.10
# a side grasp's pre-grasp pose is low beside the object: the arm goes first this far above it
# and then straight down, since a path straight there can sweep the hand through the object
# (the planner knows the table and the bins, not the tableware) and knock a cup over
ABOVE_SIDE_PREGRASP = 0.12
LIFT_HEIGHT = 0.15
CARRY_HEIGHT = 0.22
CARRY_SPEED_SCALE = 0.5
JAW_CLOSE_TARGET = -0.01  # per side; past closed keeps squeezing with the force limit
# cutlery, whether pinched across a handle's 4.5 mm or gripped by its 11-24 mm wide edges:
# squeezing past closed pushes the pads through so thin a piece in the solver; a target of closed
# still presses with the jaws' stiffness (about 9 N)
CUTLERY_SQUEEZE_TARGET = 0.0
# a side grasp of a vessel (its measured width between the jaws): the jaws aim this far inside
# the wall per side, so that they press with about 40 N (stiffness x depth) instead of the force
# limit; at the limit a finger tunnels through a glass's thin wall in the solver and the glass
# stays impaled on it when the jaws open over the bin
SIDE_SQUEEZE_DEPTH = 0.010


def _numpy(x) -> np.ndarray:
    return x.cpu().numpy() if hasattr(x, "cpu") else np.asarray(x)


def close_target(candidate, cutlery: bool = False) -> float:
    """Where the jaws aim when they close on ``candidate`` (metres per side from the tool axis)."""
    if cutlery:
        return CUTLERY_SQUEEZE_TARGET
    if candidate.squeeze_width is not None:  # a vessel from the side, a lying body from above
        return max(JAW_CLOSE_TARGET, candidate.squeeze_width / 2 - SIDE_SQUEEZE_DEPTH)
    return JAW_CLOSE_TARGET


class Arm:
    """The UR5e of ``env`` (the env lasts; its agent and scene are rebuilt by every reset)."""

    def __init__(self, env):
        self.env = env
        self.seconds = 0.0
        self._planner = None

    def reset(self, settle_seconds: float) -> None:
        """A new scene: the clock starts at its settling time, the planner is rebuilt for it."""
        self.seconds = float(settle_seconds)
        self._planner = None

    @property
    def planner(self) -> MotionPlanner:
        if self._planner is None:
            planner = MotionPlanner(base_pose=self.env.agent.robot.pose)
            for name, (half, p) in self.env.planning_boxes().items():
                planner.add_box(name, half, (np.asarray(p, dtype=float), np.array([1.0, 0, 0, 0])))
            self._planner = planner
        return self._planner

    def qpos(self) -> np.ndarray:
        return self.env.agent.arm_qpos()

    def base_xy(self) -> tuple[float, float]:
        p = _numpy(self.env.agent.robot.pose.p).reshape(-1)
        return float(p[0]), float(p[1])

    # ------------------------------------------------------------------ moves
    def hold(self, seconds: float) -> None:
        self.seconds += hold(self.env, seconds)

    def _run(self, traj, gripper=None) -> None:
        self.seconds += execute_trajectory(self.env, traj, gripper=gripper).sim_seconds

    def _jaws(self, per_side: float) -> None:
        self.seconds += actuate_gripper(self.env, per_side).sim_seconds

    def _line(self, q, pose):
        try:
            return self.planner.plan_line(q, pose)
        except PlanningError:
            # the last centimetres to an object touch what lies around it; the planner's boxes
            # know only the table and bins, so a collision here is the table edge at worst
            return self.planner.plan_line(q, pose, check_collisions=False)

    def go_to_view(self, qpos=None) -> None:
        """To the observation pose (``qpos``: the wide look's, default the usual one)."""
        qpos = REST_QPOS[:6] if qpos is None else qpos
        if bool(np.abs(self.qpos() - qpos).max() < OBSERVE_TOLERANCE):
            return
        try:
            traj = self.planner.plan_to_qpos(self.qpos(), qpos)
        except PlanningError:
            # a collision-free path home is not always found from an odd pose; the direct joint
            # move is what a teach pendant's "home" would do
            traj = time_parameterize(np.stack([self.qpos(), qpos]))
        self.seconds += execute_trajectory(self.env, traj).sim_seconds

    def reach(self, groups):
        """(candidate, pre-grasp arm pose, lean in degrees) of the first group the arm reaches and
        lifts clear from, or None.

        Straight down first, then leaning away from the robot (:data:`.retries.APPROACH_TILTS`);
        within a group the candidate whose pre-grasp is nearest the arm's pose in joint space.
        A group whose every reachable grasp lifts the wrist into the table (a low side grasp near
        the base takes a folded arm pose, from which neither the carry nor the way home can be
        planned) gives way to the next group or lean; only where none lifts clear is the first
        reachable grasp taken.
        """
        q_start = self.qpos()
        fallback = None
        for tilt in APPROACH_TILTS:
            for group in groups:
                found = self._nearest_in_group(group, tilt, q_start)
                if found is None:
                    continue
                candidate, q_pre, clear = found
                if clear:
                    return self._chosen(candidate, q_pre, tilt)
                if fallback is None:
                    fallback = (candidate, q_pre, tilt)
        return None if fallback is None else self._chosen(*fallback)

    def _chosen(self, candidate, q_pre, tilt: float):
        # the planner's collision checks assume the chosen grasp's opening, not the last one looked at
        self.planner.set_gripper_opening(candidate.opening)
        return candidate, q_pre, tilt

    def _nearest_in_group(self, group, tilt: float, q_start):
        """(candidate, pre-grasp arm pose, whether its lift is clear) of ``group`` leant by ``tilt``:
        the reachable candidate whose pre-grasp is nearest ``q_start``, a clear lift first; None
        where the arm reaches none."""
        planner = self.planner
        best = None
        for candidate in group:
            if tilt and candidate.kind == "handle_end":
                continue  # its approach runs along the handle: leaning it would miss the handle
            candidate = tilted(candidate, tilt, self.base_xy()) if tilt else candidate
            planner.set_gripper_opening(candidate.opening)
            q_pre = planner.ik(candidate.offset(PREGRASP_DISTANCE), seed=q_start)
            if q_pre is None:
                continue
            q_grasp = planner.ik(candidate.pose(), seed=q_pre)
            if q_grasp is None:
                continue
            clear = self._lift_clear(candidate, q_pre)
            if not clear:
                # the grasp's own IK may lie in another arm branch: the pre-grasp in that one
                q_other = planner.ik(candidate.offset(PREGRASP_DISTANCE), seed=q_grasp)
                if q_other is not None and self._lift_clear(candidate, q_other):
                    q_pre, clear = q_other, True
            key = (not clear, float(np.abs(q_pre - q_start).sum()))
            if best is None or key < best[0]:
                best = (key, candidate, q_pre, clear)
        return None if best is None else best[1:]

    def _lift_clear(self, candidate, q_pre) -> bool:
        """Whether the straight lift after the straight approach from ``q_pre`` (the moves
        :meth:`grasp_and_lift` makes, in the pre-grasp's arm branch) stays clear of the table and bins."""
        p, q = candidate.pose()
        try:
            q_grasp = self.planner.line_path(q_pre, (p, q), check_collisions=False)[-1]
            self.planner.line_path(q_grasp, (p + np.array([0.0, 0.0, LIFT_HEIGHT]), q))
        except PlanningError:
            return False
        return True

    def take(self, candidate, q_pre, destination: str, detail: dict, cutlery: bool = False) -> bool | None:
        """Grasp and lift; held, carry to ``destination``'s bin and let go.  Whether the jaws held
        something after the lift, None where a move could not be planned (``detail["planning_error"]``)."""
        try:
            held = self.grasp_and_lift(candidate, q_pre, detail, cutlery=cutlery)
            if held:
                self.carry_and_release(candidate, destination, detail)
        except PlanningError as exc:
            detail["planning_error"] = str(exc)
            held = None
        finally:
            self.env.agent.set_grip_force()  # the gripper's default for whatever comes next
        return held

    def grasp_and_lift(self, candidate, q_pre, detail: dict, cutlery: bool = False) -> bool:
        """Open, approach, close and lift; whether the jaws still hold something after the lift."""
        agent = self.env.agent
        self._jaws(candidate.opening / 2)
        if candidate.kind == "side":
            self._to_side_pregrasp(candidate, q_pre)
        else:
            self._run(self.planner.plan_to_qpos(agent.arm_qpos(), q_pre))
        self._run(self._line(agent.arm_qpos(), candidate.pose()))
        if candidate.grip_force is not None:
            agent.set_grip_force(candidate.grip_force)
            detail["grip_force"] = candidate.grip_force
        self._jaws(close_target(candidate, cutlery))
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
        self.hold(0.2)
        detail["lifted_opening"] = round(agent.gripper_opening(), 4)
        if agent.gripper_opening() < HOLD_MIN_OPENING:
            detail["slip"] = "the object slipped out of the gripper during the lift"
            # a knife wedged in the closed pads reads as nothing held: let go of it here, not over a bin
            self._jaws(candidate.opening / 2)
            return False
        return True

    def _to_side_pregrasp(self, candidate, q_pre) -> None:
        """To a side grasp's pre-grasp pose from above it (:data:`ABOVE_SIDE_PREGRASP`), else straight there."""
        agent = self.env.agent
        p, q = candidate.offset(PREGRASP_DISTANCE)
        above = (p + np.array([0.0, 0.0, ABOVE_SIDE_PREGRASP]), q)
        # the pose above as the end of the straight line up from the pre-grasp: the same arm
        # branch as the pre-grasp (a fresh IK may take another, whose lift ends in the table);
        # where that line is blocked, a fresh IK of it
        try:
            q_above = self.planner.line_path(q_pre, above)[-1]
        except PlanningError:
            q_above = self.planner.ik(above, seed=q_pre)
        if q_above is not None:
            self._run(self.planner.plan_to_qpos(agent.arm_qpos(), q_above))
            try:
                self._run(self._line(agent.arm_qpos(), (p, q)))
                return
            except PlanningError:
                pass  # no straight way down (a singularity): the planner's path from here
        self._run(self.planner.plan_to_qpos(agent.arm_qpos(), q_pre))

    def carry_and_release(self, candidate, destination: str, detail: dict) -> None:
        """Over the bin of ``destination`` ("target" or "non_target") and open."""
        area_xy = AREAS[destination]
        agent = self.env.agent
        planner = self.planner
        base = np.asarray(self.base_xy())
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
        path = planner.plan_path(agent.arm_qpos(), goal)
        self._run(time_parameterize(path, CARRY_SPEED_SCALE * planner.velocity_limits,
                                    CARRY_SPEED_SCALE * planner.acceleration_limits))
        detail["carried_opening"] = round(agent.gripper_opening(), 4)
        if agent.gripper_opening() < HOLD_MIN_OPENING:
            detail["slip"] = "the object fell out of the gripper during the carry"
        self._jaws(candidate.opening / 2 + 0.01)
        self.hold(0.4)
