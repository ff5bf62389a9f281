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
into the unsplit run's table (:mod:`.episode_shards`), and ``--workers N`` / ``--fleet`` hand the
episodes to worker processes on the bus (:mod:`.episode_fleet`). One episode and what the run
shares live in :mod:`.episode_run`.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from executive.bus.session import add_bus_arguments
from executive.plugins import Command

from .episode_outcomes import write_table3
from .episode_run import (TASK_TREES, by_name, evaluation_settings, open_evaluation, parse_systems, progress_line,
                          run_job, table3_scenes)
from .episode_shards import merge_runs, parse_shard, shard_seeds

__all__ = ["EvalEpisodes"]


class EvalEpisodes(Command):
    help = "closed-loop episodes on the simulated UR5e for ST, MT, TC and each planner (paper Table III)"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--scenes", type=int, default=None,
                            help="number of scenes (default: 12, as the paper); with --merge, keep only the "
                                 "--scenes from --seed of the runs (the first 12 of a 48-scene run)")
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
        args.scenes = 12 if args.scenes is None else args.scenes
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
            if args.scenes is not None and args.scenes < 1:
                raise ValueError("--scenes must be at least 1")
            only = shard_seeds(args.seed, args.scenes) if args.scenes is not None else None
            merged, episodes = merge_runs(args.merge, args.out, only)
        except ValueError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        (args.out / "episodes.json").write_text(json.dumps(episodes, indent=2, default=str))
        systems = {name: tuple(pair) for name, pair in merged["systems"].items()}
        settings = argparse.Namespace(out=args.out, seed=merged["first_seed"], shard=None,
                                      **{k: merged[k] for k in ("scenes", "scene_seeds", "noise", "objects", "scene_set",
                                                                "success_rates", "max_grasps", "image_size")})
        write_table3(settings, episodes, merged["tasks"], list(systems), merged["wall_s"], merged["privileged"], systems,
                    peak_mb=merged["peak_rss_mb"], merged_from=merged["merged_from"],
                    selected_from=merged.get("selected_from"))
        return 0
