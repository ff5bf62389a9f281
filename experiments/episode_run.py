"""One closed-loop episode of Table III on the simulated UR5e, and what a run of them shares.

:func:`run_episode` runs a task tree over the bus on a fresh reset of a scene, with one system
(a perception plugin and a planner) served by :class:`EpisodeBus`; :func:`open_evaluation` builds
the simulator and the systems from a run's settings (:func:`evaluation_settings`), so the
single-process loop (:mod:`.episode_table`) and a fleet worker (:mod:`.episode_fleet`) run every
episode the same way; :func:`run_job` adds the ideal-robot grasps of the same scene; targets come
from the scene's ground truth (:func:`choose_targets`).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

from executive.plugins import PerceptionPlugin, PlannerPlugin, RobotPlugin

from .episode_outcomes import score_look

__all__ = ["EpisodeBus", "by_name", "choose_targets", "evaluation_settings", "ideal_grasps", "open_evaluation",
           "parse_systems", "progress_line", "run_episode", "run_job", "table3_scenes", "target_names",
           "TASK_TREES", "TREES_DIR"]

TASK_TREES = {"ST": "single_target.xml", "MT": "multiple_targets.xml", "TC": "clear_table.xml"}
TREES_DIR = Path(__file__).resolve().parents[1] / "trees"


class _Borrowed(RobotPlugin):
    """The evaluation's robot, lent to the bus: the bus's shutdown must not close its simulator."""

    def __init__(self, robot, on_execute=None):
        self.robot = robot
        self.on_execute = on_execute

    def reset(self, spec):
        return self.robot.reset(spec)

    def observe(self):
        return self.robot.observe()

    def execute(self, action):
        result = self.robot.execute(action)
        if self.on_execute is not None:
            self.on_execute(action, result)
        return result

    def ground_truth(self):
        return self.robot.ground_truth()


class _PlannerSwitch(PlannerPlugin):
    """Serves whichever of the loaded planners the current episode uses, behind one bus node.

    Opening and closing zenoh sessions for every one of 72 episodes is slow and, on a loaded
    machine, a session's close can time out; one bus for the whole evaluation avoids both.
    """

    def __init__(self, planners: dict):
        self.planners = planners
        self.current = next(iter(planners))

    def plan(self, scene, targets):
        return self.planners[self.current].plan(scene, targets)

    def begin_task(self) -> None:
        self.planners[self.current].begin_task()

    def close(self) -> None:
        for planner in self.planners.values():
            planner.close()


class _PerceptionSwitch(PerceptionPlugin):
    """Serves the current system's perception and scores each of its looks against the truth.

    The score is the evaluation's, privileged: the robot's ground truth of the same frame, matched
    as Table I matches (category and IoU > 0.5), gives the true objects the look missed, the
    detections that match nothing, and the pairs whose relation class is wrong.
    """

    def __init__(self, perceptions: dict, robot):
        self.perceptions = perceptions
        self.current = next(iter(perceptions))
        self.robot = robot
        self.looks: list[dict] = []

    def bind_peers(self, peers) -> None:
        for perception in self.perceptions.values():
            perception.bind_peers(peers)

    def perceive(self, observation):
        scene = self.perceptions[self.current].perceive(observation)
        self.looks.append(score_look(self.robot.ground_truth(), scene))
        return scene

    def close(self) -> None:
        for perception in self.perceptions.values():
            perception.close()


def parse_systems(text: str) -> list[tuple[str, str]]:
    """``"ggnn_vmrn+traversal,hsrn+hsrn_pomdp"`` -> ``[("ggnn_vmrn", "traversal"), ("hsrn", "hsrn_pomdp")]``."""
    systems = []
    for item in (s.strip() for s in text.split(",")):
        perception, sep, planner = item.partition("+")
        if not item or not sep or not perception or not planner:
            raise ValueError(f"system {item!r} is not PERCEPTION+PLANNER (e.g. hsrn+hsrn_pomdp)")
        systems.append((perception, planner))
    return systems


class EpisodeBus:
    """The systems' perceptions and planners and the shared robot on one bus, for many episodes.

    ``systems``: ``{row name: (perception, planner)}``; each episode serves one of them.
    """

    def __init__(self, robot, systems: dict[str, tuple[str, str]], noise: str, success_rates=None):
        from executive.hosting import PluginSet
        from executive.plugins import load_plugin, perception_recall_file, read_recall_file, with_perception_recall

        planners, perceptions = {}, {}
        # each system's planner, under the key of its planner and its perception's recall: a
        # planner that models perception reads the measured recall of the system's perception,
        # as `executive run` gives it
        self.planner_keys: dict[str, str] = {}
        self.recalls: dict[str, dict | None] = {}
        for name, (perception, planner) in systems.items():
            options = with_perception_recall({"perception": perception, "planner": planner}, {}).get("planner", {})
            key = f"{planner}@{perception}" if options else planner
            self.planner_keys[name] = key
            self.recalls[name] = read_recall_file(perception_recall_file({"perception": perception}))
            if key not in planners:
                if success_rates and planner.startswith("hsrn"):
                    options["success_rates_file"] = str(success_rates)
                planners[key] = load_plugin("planner", planner, **options)
            if perception not in perceptions:
                options = {"noise": noise} if perception == "oracle" else {}
                perceptions[perception] = load_plugin("perception", perception, **options)
        self.systems = dict(systems)
        self.robot = robot
        self.switch = _PlannerSwitch(planners)
        self.perception = _PerceptionSwitch(perceptions, robot)
        self.privileged = sorted(name for name, p in perceptions.items() if p.PRIVILEGED)
        names = {"perception": "episode_perception", "planner": "episode_planner", "robot": "sapien_ur5e"}
        self.grasps: list[dict] = []
        self.plugins = PluginSet.start(names, instances={"robot": _Borrowed(robot, self._executed),
                                                         "perception": self.perception, "planner": self.switch})

    def _executed(self, action, result) -> None:
        # the look the grasp was planned from: the last one before it
        self.grasps.append({"object": action.object, "look": len(self.perception.looks) - 1,
                            "success": bool(result.success)})

    def use(self, system: str, seed: int) -> None:
        """Serve ``system`` for the next episode; the oracle's noise draws restart from ``seed``."""
        perception, planner = self.systems[system]
        self.switch.current, self.perception.current = self.planner_keys[system], perception
        self.plugins.perception_recall = self.recalls[system]  # for the tree's target tracking
        current = self.perception.perceptions[perception]
        if hasattr(current, "rng"):
            current.rng = np.random.default_rng(seed)  # the same noise draws for every planner
        self.perception.looks = []
        self.grasps = []

    def close(self) -> None:
        self.plugins.close()


def choose_targets(truth, seed: int, by_name: bool = False) -> dict[str, Any]:
    """Targets per task from the scene's ground truth (ids = the robot's stable object ids).

    ``by_name``: only objects whose category is unique in the scene, so that the task can be
    given by category name to a perception that numbers objects its own way (a learned one).
    """
    rng = np.random.default_rng(seed)
    counts: dict[str, int] = {}
    for o in truth.objects:
        counts[o.category] = counts.get(o.category, 0) + 1
    pool = [o for o in truth.objects if counts[o.category] == 1] if by_name else list(truth.objects)
    pool = pool or list(truth.objects)
    ids = [o.id for o in pool]
    above = [o.id for o in pool if truth.children(o.id)]
    st = int(rng.choice(above)) if above else int(rng.choice(ids))
    mt = sorted(int(i) for i in rng.choice(ids, size=min(2, len(ids)), replace=False))
    return {"ST": [st], "MT": mt, "TC": "all"}


def target_names(truth, targets) -> Any:
    """The same targets as category names (``all`` stays ``all``)."""
    if targets == "all":
        return targets
    category = {o.id: o.category for o in truth.objects}
    return ",".join(category[t] for t in targets)


def table3_scenes(robot, seeds, by_name: bool = False):
    """Table III's scenes of ``seeds`` on ``robot``: (seed, ground truth, targets per task), empty tables skipped."""
    from executive.messages import SceneSpec

    for seed in seeds:
        robot.reset(SceneSpec(seed=seed))
        robot.observe()
        truth = robot.ground_truth()
        if truth.objects:
            yield seed, truth, choose_targets(truth, seed, by_name)


def ideal_grasps(planner: PlannerPlugin, truth, targets) -> int:
    """Grasps ``planner`` needs for the task on the true scene with an ideal robot and perception."""
    from experiments.rollout import closed_loop

    planner.begin_task()
    ids = list(truth.ids) if targets == "all" else list(targets)
    return len(closed_loop(planner, truth, ids, lambda scene, rng: scene, np.random.default_rng(0)).executed)


def run_episode(bus: EpisodeBus, system: str, task: str, targets, seed: int, max_grasps: int,
                timeout_s: float = 900.0, spec: Any = None, report_dir: Path | None = None) -> dict:
    """One closed-loop episode of the task tree over the bus with ``system``; returns its record.

    ``targets``: true ids, for the success check; ``spec``: what the tree is told (default the ids;
    category names for a perception with its own numbering); ``report_dir``: the episode's own run
    report there (tree log, plans, grasps, ``index.html``), as ``executive run --out`` writes it."""
    from executive.runner import RunReport, executive_registry
    from executive.tree import load_tree

    robot = bus.robot
    bus.use(system, seed)
    tree_path = TREES_DIR / TASK_TREES[task]
    inputs = {"targets": targets if spec is None else spec, "seed": seed, "max_grasps": max_grasps}
    started = time.monotonic()
    report = RunReport(report_dir, progress=None) if report_dir is not None else None
    tree = load_tree(str(tree_path), executive_registry(), context={"plugins": bus.plugins}, inputs=inputs,
                     status_listener=report.status_change if report is not None else None)
    if report is not None:
        report.tree = tree
    status = tree.tick_until_done(period_s=0.005, timeout_s=timeout_s)
    grasps = tree.blackboard.get("grasps", None)
    failures = [f"{node}: {reason}" for node, reason in tree.failures]
    wall = time.monotonic() - started
    truth_ids = list(robot.episode_objects) if targets == "all" else list(targets)
    placed = dict(robot.placements)
    fetched = all(placed.get(t) == "target" for t in truth_ids)
    # where the targets that were not delivered ended (privileged, for the failure list): an
    # object high above the table at the end hangs in the gripper, out of the camera's sight
    left = {robot.object_name(t): [round(float(v), 3) for v in robot.object_position(t)]
            for t in truth_ids if t not in placed}
    perception, planner = bus.systems[system]
    if report is not None:
        report.finish({"tree": str(tree_path.relative_to(TREES_DIR.parent)), "status": status.name,
                       "ticks": tree.tick_count, "wall_s": round(wall, 3), "grasps": grasps,
                       "grasp_seconds": round(report.grasp_seconds, 3), "scene_seed": seed, "task": task,
                       "system": system, "privileged_plugins": ["perception"] if perception in bus.privileged else [],
                       "failures": failures})
    return {
        "task": task, "planner": system, "perception": perception, "planner_plugin": planner,
        "seed": seed, "targets": targets if spec is None else spec, "target_ids": truth_ids,
        "status": status.name, "success": bool(status.name == "SUCCESS" and fetched),
        "grasps": grasps, "sim_s": round(robot.sim_time - robot.episode_start, 3), "wall_s": round(wall, 2),
        "placements": {robot.object_name(k): v for k, v in placed.items()},
        "placements_by_id": {str(k): v for k, v in placed.items()},
        "objects": {str(k): robot.object_name(k) for k in robot.episode_objects},
        "non_targets_in_target_area": sum(1 for k, v in placed.items() if v == "target" and k not in truth_ids),
        "targets_left_at": left,
        "failures": failures,  # every failure of the tree, in order (the last says why it stopped)
        "looks": list(bus.perception.looks),  # each look's perception errors against the truth
        "grasp_log": list(bus.grasps),  # each grasp's object (perception id), the look it came from, success
    }


class _EpisodeRobot:
    """The simulator every episode resets (to its own seed, fully) plus what an episode's
    bookkeeping needs (start clock, object ids)."""

    def __init__(self, robot):
        self._robot = robot
        self.episode_start = 0.0
        self.episode_objects: list[int] = []

    def __getattr__(self, name):
        return getattr(self._robot, name)

    def reset(self, spec):
        self._robot.reset(spec)
        self.episode_start = self._robot.sim_time
        self.episode_objects = list(self._robot.env.present)


def evaluation_settings(args: argparse.Namespace, systems: dict[str, tuple[str, str]]) -> dict[str, Any]:
    """What every episode of a run shares, as JSON: the simulator, the systems and the guard. A
    fleet worker builds its evaluation from this alone (:func:`open_evaluation`)."""
    return {"objects": args.objects, "image_size": args.image_size, "scene_set": args.scene_set,
            "systems": {name: list(pair) for name, pair in systems.items()}, "noise": args.noise,
            "success_rates": str(args.success_rates), "max_grasps": args.max_grasps,
            "step_reports": str((args.out / "episodes").resolve()) if args.step_reports else None}


def open_evaluation(settings: dict[str, Any]) -> tuple[_EpisodeRobot, EpisodeBus]:
    """The simulator and the systems' bus of ``settings``; raises (the simulator closed) when a
    plugin cannot be loaded."""
    from plugins.robots.sapien_ur5e.robot_plugin import SapienUR5eRobot

    width, _, height = settings["image_size"].partition("x")
    # the robot's own seed stays the default: a scene's camera noise is drawn from its seed alone,
    # whichever run (--seed, --scenes, --shard, a fleet worker) it is part of
    robot = _EpisodeRobot(SapienUR5eRobot(objects=settings["objects"], image_width=int(width), image_height=int(height),
                                          scene_set=settings["scene_set"]))
    systems = {name: tuple(pair) for name, pair in settings["systems"].items()}
    try:
        return robot, EpisodeBus(robot, systems, settings["noise"], settings["success_rates"])
    except Exception:
        robot._robot.close()
        raise


def by_name(settings: dict[str, Any]) -> bool:
    """Whether the tree is told its targets by category name (a learned perception numbers objects its own way)."""
    return any(perception != "oracle" for perception, _ in settings["systems"].values())


def run_job(robot: _EpisodeRobot, bus: EpisodeBus, settings: dict[str, Any], seed: int, task: str, system: str,
            truth, chosen: dict[str, Any]) -> dict:
    """One episode of the run (scene ``seed``, ``task``, ``system``) with its ideal-robot grasps."""
    ideal = ideal_grasps(bus.switch.planners[bus.planner_keys[system]], truth, chosen[task])
    report_dir = None
    if settings["step_reports"]:
        report_dir = Path(settings["step_reports"]) / f"scene{seed:02d}_{task}_{system}"
        robot.set_report_dir(report_dir)
    spec = target_names(truth, chosen[task]) if by_name(settings) else None
    record = run_episode(bus, system, task, chosen[task], seed, settings["max_grasps"], spec=spec, report_dir=report_dir)
    record["ideal_grasps"] = ideal
    return record


def progress_line(elapsed_s: float, record: dict, where: str = "") -> str:
    return (f"[{elapsed_s:7.1f} s] scene {record['seed']} {record['task']} {record['planner']}: "
            f"{'success' if record['success'] else 'FAILED'} grasps={record['grasps']} "
            f"sim={record['sim_s']:.1f} s wall={record['wall_s']:.1f} s{where}")
