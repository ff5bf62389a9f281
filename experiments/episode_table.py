"""``executive eval episodes``: closed-loop episodes on the simulated UR5e (paper Table III).

For each of ``--scenes`` scenes (3-6 objects, seeds ``--seed`` on, from the ``--scene-set``:
``random``, the sampler's mix over every category, or ``paper``, bowls, mugs, cutlery and fruit
stacked in order as in the paper's robot experiment) and each task -- ST (one
target), MT (two targets), TC (clear the table) -- every system runs the task tree of that
task (``trees/single_target.xml``, ``multiple_targets.xml``, ``clear_table.xml``) over the bus,
exactly as ``executive run`` does, on a fresh reset of the same scene.  A system is a perception
plugin with a planner (``--systems hsrn+hsrn_pomdp,ggnn_vmrn+traversal``, the paper's Table III
comparison); ``--planners`` pairs each planner with the ORACLE perception (privileged: ground
truth through the noise model, ``--noise`` moderate by default).  Every look is scored against
the simulator's truth (missed objects, phantoms, wrong relations), so a failed episode is put
down to perception, planning or grasping (:func:`failure_class`).

Targets are chosen once per scene from the simulator's ground truth, the same for every
planner: ST prefers an object with something on top of it (the interesting case), MT draws two.
An episode **succeeds** when the tree returned SUCCESS and every target lies in the target area.
Per task and planner: success rate, mean grasps, mean simulated time (seconds on the robot's
clock from the first observation to the end, every motion included) and wall time.  Beside
them, the grasps the same planner needs on the same scene with an *ideal robot* (every grasp
holds and exactly what rests stably on the grasped object comes along; perfect perception;
``experiments.rollout.closed_loop``): what the plans alone can save, before any grasp fails.  Writes
``episodes.json`` (every episode), ``table3.json``, ``table3.md`` and ``table3.png``; with
``--step-reports`` also every grasp's step report (the paper's Fig. 7: camera image with the
detections, the scene, the plan, the grasp) per episode, to look at a failure.

Every episode depends on its own scene seed only (the robot's reset starts it from that seed),
so ``--shard K/N`` runs a share of the scenes and ``--merge DIR ...`` joins the shards' outputs
into the unsplit run's table (:mod:`.episode_shards`).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from executive.bus.session import add_bus_arguments
from executive.plugins import Command, PerceptionPlugin, PlannerPlugin, RobotPlugin

from .episode_outcomes import score_look, write_table3
from .episode_shards import merge_runs, parse_shard, shard_seeds

__all__ = ["EvalEpisodes", "EpisodeBus", "choose_targets", "evaluation_settings", "ideal_grasps", "open_evaluation",
           "run_episode", "run_job", "table3_scenes"]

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
        from executive.plugins import load_plugin

        planners, perceptions = {}, {}
        for perception, planner in systems.values():
            if planner not in planners:
                options = {"success_rates_file": str(success_rates)} if success_rates and planner.startswith("hsrn") else {}
                planners[planner] = load_plugin("planner", planner, **options)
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
        self.switch.current, self.perception.current = planner, perception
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
    ideal = ideal_grasps(bus.switch.planners[bus.systems[system][1]], truth, chosen[task])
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


class EvalEpisodes(Command):
    help = "closed-loop episodes on the simulated UR5e for ST, MT, TC and each planner (paper Table III)"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--scenes", type=int, default=12, help="number of scenes (default: 12, as the paper)")
        parser.add_argument("--seed", type=int, default=0, help="first scene seed")
        parser.add_argument("--tasks", default="ST,MT,TC", help="tasks, comma-separated (default: ST,MT,TC)")
        parser.add_argument("--planners", default="traversal,hsrn_pomdp",
                            help="planners, comma-separated, each with the oracle perception (default: traversal,hsrn_pomdp)")
        parser.add_argument("--systems", default=None, metavar="PERCEPTION+PLANNER,...",
                            help="whole systems instead of --planners, e.g. ggnn_vmrn+traversal,hsrn+hsrn_pomdp: each "
                                 "perception plugin with its planner; the last with hsrn_pomdp is ours, the others "
                                 "its baselines")
        parser.add_argument("--noise", default="moderate", help="oracle noise level (default: moderate)")
        parser.add_argument("--objects", default="3-6", help="objects per scene (default: 3-6)")
        parser.add_argument("--scene-set", default="random",
                            help="random: every category in the sampler's pattern mix (default); paper: bowls, mugs, "
                                 "cutlery and fruit stacked in order, as the paper's robot experiment (its Fig. 8)")
        parser.add_argument("--max-grasps", type=int, default=15, help="grasp guard per episode (default: 15)")
        parser.add_argument("--image-size", default="640x480", help="camera image WxH (default: 640x480)")
        parser.add_argument("--success-rates", type=Path, default=None,
                            help="capability file for the HSRN planners (default: the robot's own, "
                                 "plugins/robots/sapien_ur5e/grasp_success_rates.json), e.g. one `executive "
                                 "calibrate grasps` wrote")
        parser.add_argument("--out", type=Path, default=Path("out/eval_episodes"), help="output directory")
        parser.add_argument("--step-reports", action="store_true",
                            help="write each episode's grasp steps (camera image with detections, scene, plan, grasp) "
                                 "under OUT/episodes/scene<seed>_<task>_<planner>/steps/")
        parser.add_argument("--shard", default=None, metavar="K/N",
                            help="run only shard K of N of the scenes (every N-th seed from the K-th), e.g. one "
                                 "process or machine each for K = 1..N; --merge joins their outputs into the table "
                                 "the unsplit run writes")
        parser.add_argument("--workers", type=int, default=None, metavar="N",
                            help="run the episodes on N worker processes started on this machine (`executive eval "
                                 "worker`, joined over an owner-only Unix socket), each taking the next episode "
                                 "when it is free; the table is the one a single process writes")
        parser.add_argument("--fleet", action="store_true",
                            help="also (or only, without --workers) use the workers that join over the bus "
                                 "options (--listen, --zenoh-config) from other hosts: `executive eval worker "
                                 "--connect ENDPOINT` there; a worker that dies loses only its episode, which "
                                 "another runs again")
        add_bus_arguments(parser)
        parser.add_argument("--merge", type=Path, nargs="+", default=None, metavar="DIR",
                            help="run nothing: join the outputs (episodes.json, table3.json) of runs with the same "
                                 "settings and disjoint scenes, e.g. the shards of one run, into one table under --out")

    def run(self, args: argparse.Namespace) -> int:
        if args.merge:
            return self._merge(args)
        from plugins.robots.sapien_ur5e.robot_plugin import SapienUR5eRobot

        tasks = [t.strip() for t in args.tasks.split(",") if t.strip()]
        if args.systems:
            try:
                systems = {f"{p}+{q}": (p, q) for p, q in parse_systems(args.systems)}
            except ValueError as exc:
                print(f"error: --systems: {exc}", file=sys.stderr)
                return 2
        else:
            systems = {q: ("oracle", q) for q in (p.strip() for p in args.planners.split(",")) if q}
        from executive.plugins import available_plugins

        known = available_plugins()
        unknown = [f"{kind} {name!r}" for pair in systems.values() for kind, name in zip(("perception", "planner"), pair)
                   if name not in known[kind]]
        if unknown:
            print(f"error: unknown {unknown[0]} (perception: {', '.join(known['perception'])}; planner: "
                  f"{', '.join(known['planner'])})", file=sys.stderr)
            return 2
        planners = list(systems)
        bad = [t for t in tasks if t not in TASK_TREES]
        if bad or args.scenes < 1:
            print(f"error: {'unknown task ' + bad[0] + ' (tasks: ST, MT, TC)' if bad else '--scenes must be at least 1'}",
                  file=sys.stderr)
            return 2
        try:
            args.scene_seeds = shard_seeds(args.seed, args.scenes, parse_shard(args.shard) if args.shard else None)
        except ValueError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        if not args.scene_seeds:
            print(f"error: --shard {args.shard} of {args.scenes} scenes has no scene", file=sys.stderr)
            return 2
        # checked here, not by the parser: the scene sampler (scipy) stays out of every CLI start
        from plugins.robots.sapien_ur5e.world.scene_sampler import SCENE_SETS

        if args.scene_set not in SCENE_SETS:
            print(f"error: unknown scene set {args.scene_set!r} (one of {', '.join(SCENE_SETS)})", file=sys.stderr)
            return 2
        args.out.mkdir(parents=True, exist_ok=True)
        if args.success_rates is None:
            args.success_rates = SapienUR5eRobot.CAPABILITIES_FILE
        settings = evaluation_settings(args, systems)
        if args.workers is not None or args.fleet:
            from .episode_fleet import run_on_fleet

            return run_on_fleet(args, settings, tasks, planners)
        started = time.monotonic()
        episodes: list[dict] = []
        try:
            robot, bus = open_evaluation(settings)
        except Exception as exc:  # an unknown plugin or bad weights: one line, nothing run
            print(f"error: {exc}", file=sys.stderr)
            return 2
        try:
            for seed, truth, chosen in table3_scenes(robot, args.scene_seeds, by_name(settings)):
                for task in tasks:
                    for planner in planners:
                        record = run_job(robot, bus, settings, seed, task, planner, truth, chosen)
                        episodes.append(record)
                        print(progress_line(time.monotonic() - started, record), file=sys.stderr, flush=True)
                        (args.out / "episodes.json").write_text(json.dumps(episodes, indent=2, default=str))
            write_table3(args, episodes, tasks, planners, time.monotonic() - started, bus.privileged, systems)
        finally:
            # results are on disk before the bus and the simulator go down
            bus.close()
            robot._robot.close()
        return 0

    def _merge(self, args: argparse.Namespace) -> int:
        """``--merge DIR ...``: the runs' episodes in one table under ``--out``, as one run would write it."""
        args.out.mkdir(parents=True, exist_ok=True)
        try:
            merged, episodes = merge_runs(args.merge, args.out)
        except ValueError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        (args.out / "episodes.json").write_text(json.dumps(episodes, indent=2, default=str))
        systems = {name: tuple(pair) for name, pair in merged["systems"].items()}
        settings = argparse.Namespace(out=args.out, seed=merged["first_seed"], shard=None,
                                      **{k: merged[k] for k in ("scenes", "scene_seeds", "noise", "objects", "scene_set",
                                                                "success_rates", "max_grasps", "image_size")})
        write_table3(settings, episodes, merged["tasks"], list(systems), merged["wall_s"], merged["privileged"], systems,
                    peak_mb=merged["peak_rss_mb"], merged_from=merged["merged_from"])
        return 0
