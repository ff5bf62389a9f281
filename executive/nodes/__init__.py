"""Built-in action, condition and decorator nodes of the executive's task trees."""

from .plugin_actions import PLUGIN_ACTIONS, BeginTask, ExecuteGrasp, Observe, Perceive, Plan, PluginAction, ResetRobot
from .recovery import RECOVERY_NODES, NodeUnchanged, RetryAfterReconnect
from .abandoned import ABANDONED_NODES, RememberAbandoned, abandoned_ids
from .task_nodes import TASK_NODES, CheckTargetCount, PlanIsDone, UpdateTargets, match_targets, parse_target_spec
from .grasp_guards import GRASP_GUARDS, GraspBudgetLeft, GraspMovedNothing, GraspNotAbandoned

EXECUTIVE_NODES = PLUGIN_ACTIONS + TASK_NODES + GRASP_GUARDS + ABANDONED_NODES + RECOVERY_NODES

__all__ = [
    "EXECUTIVE_NODES", "PluginAction", "ResetRobot", "Observe", "Perceive", "BeginTask", "Plan", "ExecuteGrasp",
    "UpdateTargets", "PlanIsDone", "CheckTargetCount", "GraspBudgetLeft", "GraspNotAbandoned", "GraspMovedNothing", "RememberAbandoned",
    "abandoned_ids", "match_targets",
    "parse_target_spec", "RetryAfterReconnect", "NodeUnchanged",
]
