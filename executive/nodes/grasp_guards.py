"""Conditions on a task's grasps: the grasp guard, and what the last GraspResult says about the
next try (the robot gave up on the object; the grasp moved something, so the scene changed)."""

from __future__ import annotations

from ..tree import Condition, InputPort

__all__ = ["GRASP_GUARDS", "GraspBudgetLeft", "GraspNotAbandoned", "GraspMovedNothing"]


class GraspBudgetLeft(Condition):
    """SUCCESS while fewer than ``limit`` grasps were tried; FAILURE (with the reason) after."""

    description = "the grasp guard of a task tree"
    ports = [
        InputPort("used", int, required=True, description="grasps tried so far"),
        InputPort("limit", int, required=True, description="most grasps a task may take"),
    ]

    def check(self) -> bool:
        used, limit = self.get_input("used"), self.get_input("limit")
        if used < limit:
            return True
        self.fail(f"grasp guard: {used} of at most {limit} grasps used and the task is not done")
        return False


class GraspNotAbandoned(Condition):
    """SUCCESS unless the robot's last GraspResult says it gave up on the object (out of reach, or
    too many failed tries); then FAILURE with the robot's reason, so that the task ends honestly
    instead of spending its grasp budget on an object the robot cannot take."""

    description = "the robot has not given up on the last grasp's object"
    ports = [InputPort("result", object, default=None, description="the last GraspResult (none yet: SUCCESS)")]

    def check(self) -> bool:
        result = self.get_input("result")
        if result is None or result.success or not getattr(result, "gave_up", False):
            return True
        self.fail(f"the robot gave up: {result.failure_reason}")
        return False


class GraspMovedNothing(Condition):
    """SUCCESS unless the robot's last GraspResult moved something off the table (a failed grasp
    that lifted only the load, or dragged a neighbour along); then FAILURE: the scene changed,
    the robot no longer grasps from the frame the plan was made on, and the next step must look
    afresh instead of retrying (and counting) a grasp the robot will refuse."""

    description = "the last grasp left the scene as it was"
    ports = [InputPort("result", object, default=None, description="the last GraspResult (none yet: SUCCESS)")]

    def check(self) -> bool:
        result = self.get_input("result")
        return result is None or not getattr(result, "moved", ())


GRASP_GUARDS = (GraspBudgetLeft, GraspNotAbandoned, GraspMovedNothing)
