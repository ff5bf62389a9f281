"""Grasps the plans alone save, over many Table III scenes (a measurement, not a test).

    .venv/bin/python benchmarks/ideal_grasp_saving.py [--scenes 48] [--seed 0] [--scene-set paper] [--out FILE.json]

For each scene of `executive eval episodes` (the same generator, seeds and targets per task),
the grasps each planner needs on the scene's physics labels with an ideal robot: every grasp
holds and exactly what rests stably on the grasped object comes along (the "grasps, ideal
robot" column of Table III, without running the episodes).  Prints the mean per task and
planner and the share of traversal's grasps that hsrn_pomdp saves: under one perception for
both planners, the most execution time the plans can save, since a grasp-and-place cycle takes
about the same simulated time whatever it carries.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from plugins.planners.hsrn_pomdp import HsrnPomdpPlanner
from plugins.planners.traversal import TraversalPlanner
from plugins.robots.sapien_ur5e import CAPABILITIES_FILE as UR5E_CAPABILITIES
from experiments.episode_outcomes import percent_saved
from experiments.episode_run import ideal_grasps, table3_scenes
from plugins.robots.sapien_ur5e.robot_plugin import SapienUR5eRobot
from plugins.robots.sapien_ur5e.world.scene_sampler import SCENE_SETS

TASKS = ("ST", "MT", "TC")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=48, help="number of scenes (default: 48)")
    parser.add_argument("--seed", type=int, default=0, help="first scene seed (default: 0, Table III's)")
    parser.add_argument("--scene-set", default="paper", choices=tuple(SCENE_SETS),
                        help="the scenes of `executive eval episodes --scene-set` (default: paper)")
    parser.add_argument("--out", type=Path, default=None, help="JSON file for the per-scene grasps")
    args = parser.parse_args()
    if args.scenes < 1:
        parser.error("--scenes must be at least 1")
    planners = {"traversal": TraversalPlanner(), "hsrn_pomdp": HsrnPomdpPlanner(success_rates_file=str(UR5E_CAPABILITIES))}
    robot = SapienUR5eRobot(objects="3-6", scene_set=args.scene_set)  # as `eval episodes` makes it
    rows, started = [], time.monotonic()
    try:
        for seed, truth, chosen in table3_scenes(robot, range(args.seed, args.seed + args.scenes)):
            row = {"seed": seed, "objects": len(truth.objects)}
            for task in TASKS:
                row[task] = {name: ideal_grasps(p, truth, chosen[task]) for name, p in planners.items()}
            rows.append(row)
            print(f"[{time.monotonic() - started:6.1f} s] scene {seed}: "
                  + ", ".join(f"{t} {row[t]['traversal']}/{row[t]['hsrn_pomdp']}" for t in TASKS),
                  file=sys.stderr, flush=True)
    finally:
        robot.close()
    summary = {}
    for task in TASKS:
        base = float(np.mean([r[task]["traversal"] for r in rows]))
        ours = float(np.mean([r[task]["hsrn_pomdp"] for r in rows]))
        summary[task] = {"traversal": round(base, 3), "hsrn_pomdp": round(ours, 3),
                         "saved_percent": percent_saved(ours, base)}
    mean_saved = round(float(np.mean([summary[t]["saved_percent"] for t in TASKS])), 2)
    print(f"| task | traversal | hsrn_pomdp | saved % |\n|---|---|---|---|")
    for task in TASKS:
        s = summary[task]
        print(f"| {task} | {s['traversal']:.2f} | {s['hsrn_pomdp']:.2f} | {s['saved_percent']:.1f} |")
    print(f"mean saved: {mean_saved} % over {len(rows)} scenes ({args.scene_set} set, seeds {args.seed}-"
          f"{args.seed + args.scenes - 1})")
    if args.out is not None:
        args.out.write_text(json.dumps({"scene_set": args.scene_set, "summary": summary, "mean_saved_percent": mean_saved,
                                        "scenes": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
