"""Built-in action and condition nodes of the executive's task trees."""

from .plugin_actions import PLUGIN_ACTIONS, BeginTask, ExecuteGrasp, Observe, Perceive, Plan, PluginAction, ResetRobot
from .task_nodes import TASK_NODES, CheckTargetCount, GraspBudgetLeft, GraspNotAbandoned, PlanIsDone, UpdateTargets, match_targets, parse_target_spec

EXECUTIVE_NODES = PLUGIN_ACTIONS + TASK_NODES

__all__ = [
    "EXECUTIVE_NODES", "PluginAction", "ResetRobot", "Observe", "Perceive", "BeginTask", "Plan", "ExecuteGrasp",
    "UpdateTargets", "PlanIsDone", "CheckTargetCount", "GraspBudgetLeft", "GraspNotAbandoned", "match_targets",
    "parse_target_spec",
]
