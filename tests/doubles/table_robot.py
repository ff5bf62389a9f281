"""Test doubles for the plugin contract: a robot over a known scene, and perceptions of it.

They stand in for the simulator so that the executive's trees, nodes and bus can be tested in
milliseconds.  They live under tests/, never under plugins/.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Sequence

import numpy as np

from examples.leaf_first_planner import LeafFirstPlanner
from executive.messages import GraspAction, GraspResult, Observation, Plan, SceneGraph, SceneSpec
from executive.plugins import PeerCalls, PerceptionPlugin, PluginError, RobotPlugin

# plate 0 carries bowl 1 (stable) which holds spoon 2 (stable); apple 3 stands alone;
# knife 4 lies across plate 0 and apple 3 (weak on both).
DEFAULT_SCENE = {
    "version": 1,
    "objects": [
        {"id": 0, "category": "plate", "bbox": [10, 10, 60, 40]},
        {"id": 1, "category": "bowl", "bbox": [20, 12, 50, 36]},
        {"id": 2, "category": "spoon", "bbox": [30, 14, 44, 30]},
        {"id": 3, "category": "apple", "bbox": [70, 20, 90, 40]},
        {"id": 4, "category": "knife", "bbox": [40, 30, 80, 34]},
    ],
    "relations": [
        {"parent": 0, "child": 1, "kind": "stable"},
        {"parent": 1, "child": 2, "kind": "stable"},
        {"parent": 0, "child": 4, "kind": "weak"},
    ],
    "pair_probs": None,
}


class TableRobot(RobotPlugin):
    """A robot whose world is a certain SceneGraph.

    Grasping an object lifts it together with every stable descendant; it fails when anything
    else still lies on it (or on what it carries).  ``fail_grasps`` makes the first N grasps fail
    without changing the scene, as a slipped grasp would.  ``execute_delay_s`` makes a grasp take
    wall time, so that tests can kill the node mid-request.  ``unreachable`` (comma-separated
    category names) are objects it gives up on at once, as a robot does on one out of reach.
    ``drags`` (category names): the first grasp of such an object fails but drags the last other
    object off the table, as a grasp that caught a neighbour's wall does.
    """

    def __init__(self, fail_grasps: int = 0, execute_delay_s: float = 0.0, unreachable: str = "", drags: str = ""):
        self.fail_grasps = int(fail_grasps)
        self.drags = {c.strip() for c in str(drags).split(",") if c.strip()}
        self.unreachable = {c.strip() for c in str(unreachable).split(",") if c.strip()}
        self.execute_delay_s = float(execute_delay_s)
        self.scene = SceneGraph.from_dict(DEFAULT_SCENE)
        self.grasps: list[GraspAction] = []
        self.clock = 0.0

    def reset(self, spec: SceneSpec) -> None:
        self.scene = SceneGraph.from_dict(spec.options.get("scene", DEFAULT_SCENE))
        self.fail_grasps = int(spec.options.get("fail_grasps", self.fail_grasps))
        self.grasps = []
        self.clock = 0.0

    def observe(self) -> Observation:
        return Observation(
            rgb=np.zeros((48, 64, 3), np.uint8),
            depth=np.full((48, 64), 900, np.uint16),
            intrinsics=np.array([[60.0, 0, 32], [0, 60.0, 24], [0, 0, 1]]),
            camera_pose=np.eye(4),
            stamp=self.clock,
        )

    def execute(self, action: GraspAction) -> GraspResult:
        if self.execute_delay_s:
            time.sleep(self.execute_delay_s)
        self.grasps.append(action)
        self.clock += 10.0
        if action.object not in self.scene.ids:
            return GraspResult(success=False, duration_s=1.0, failure_reason=f"no object {action.object} on the table")
        if action.category in self.unreachable:
            return GraspResult(success=False, failure_reason=f"out of reach: the {action.category} is too far",
                               gave_up=True)
        lifted = self._stable_closure(action.object)
        if action.category in self.drags:
            self.drags.discard(action.category)
            dragged = [o.id for o in self.scene.objects if o.id not in lifted][-1:]
            names = [f"{self.scene.object(o).category}_{o}" for o in dragged]
            self._take_off(set(dragged))
            return GraspResult(success=False, duration_s=6.0, failure_reason="the gripper closed on nothing",
                               moved=tuple(names))
        blockers = [r.child for o in lifted for r in self.scene.children(o) if r.child not in lifted]
        if blockers:
            return GraspResult(success=False, duration_s=5.0, failure_reason=f"object {blockers[0]} lies on it")
        if self.fail_grasps > 0:
            self.fail_grasps -= 1
            return GraspResult(success=False, duration_s=8.0, failure_reason="gripper closed on nothing")
        names = [f"{self.scene.object(o).category}_{o}" for o in sorted(lifted)]
        self._take_off(lifted)
        return GraspResult(success=True, duration_s=10.0, moved=tuple(names))

    def _take_off(self, ids: set[int]) -> None:
        self.scene = SceneGraph(
            objects=tuple(o for o in self.scene.objects if o.id not in ids),
            relations=tuple(r for r in self.scene.relations if r.parent not in ids and r.child not in ids),
        )

    def ground_truth(self) -> SceneGraph:
        return self.scene

    def _stable_closure(self, root: int) -> set[int]:
        lifted, frontier = {root}, [root]
        while frontier:
            node = frontier.pop()
            for rel in self.scene.children(node):
                # a stable child with no other supporter comes along
                if rel.kind == "stable" and len(self.scene.parents(rel.child)) == 1 and rel.child not in lifted:
                    lifted.add(rel.child)
                    frontier.append(rel.child)
        return lifted


class GroundTruthPerception(PerceptionPlugin):
    """Perception that asks the robot's privileged channel, like the oracle plugin does."""

    PEER_KINDS = ("robot",)

    def __init__(self) -> None:
        self.peers: PeerCalls | None = None

    def bind_peers(self, peers: PeerCalls) -> None:
        self.peers = peers

    def perceive(self, observation: Observation) -> SceneGraph:
        assert self.peers is not None, "bind_peers was not called"
        return self.peers.call("robot", "ground_truth")


class SlowPlanner(LeafFirstPlanner):
    """Takes ``delay_s`` of wall time per plan (for halting and timeout tests)."""

    def __init__(self, delay_s: float = 5.0):
        self.delay_s = float(delay_s)

    def plan(self, scene: SceneGraph, targets: Sequence[int]) -> Plan:
        time.sleep(self.delay_s)
        return super().plan(scene, targets)


class TaskPlanner(LeafFirstPlanner):
    """Plans only within a task: ``plan`` before ``begin_task`` is refused, as a planner that lost
    its task's looks must be told again (tests of a restarted planner); ``delay_s`` of wall time
    per plan, so that a test can kill it mid-request."""

    def __init__(self, delay_s: float = 0.0):
        self.delay_s = float(delay_s)
        self.begun = False

    def begin_task(self) -> None:
        self.begun = True

    def plan(self, scene: SceneGraph, targets: Sequence[int]) -> Plan:
        if not self.begun:
            raise PluginError("no task begun: call begin_task first")
        time.sleep(self.delay_s)
        return super().plan(scene, targets)


class ApartGroundTruthPerception(GroundTruthPerception):
    """GroundTruthPerception that a run starts in a process of its own (``Plugin.START_APART``)."""

    START_APART = True


class MeasuredGroundTruthPerception(GroundTruthPerception):
    """GroundTruthPerception that declares a measured recall file (``PerceptionPlugin.RECALL_FILE``)."""

    RECALL_FILE = Path(__file__).resolve().parent.parent / "data" / "recall_lemon_low.json"
