"""Grasp success against the grip force of the two light grasps (a measurement, not a test).

    .venv/bin/python benchmarks/grip_force_sweep.py --grasp saucer_chord --forces 25,30,45,60 --trials 20 [--first 12000]
    .venv/bin/python benchmarks/grip_force_sweep.py --grasp top_plate --forces 30,35,60 --trials 10 [--seed 0]

``saucer_chord``: isolated saucers (`executive calibrate grasps`' scenes; ``--first``: the first
trial seed, 12000 being the calibration's own), a success as the calibration counts it.
``top_plate``: the top plate of a plate stack grasped alone (the calibration's child-alone
setups, ``--seed`` as its seed), a success when it held and the plate under it stayed.
The force is set through the strategy's own constant, as the grasp reads it.
"""

from __future__ import annotations

import argparse
import json
import sys


def _saucers(force: float, trials: int, first: int) -> tuple[int, int]:
    from executive.messages import GraspAction, SceneSpec
    from plugins.robots.sapien_ur5e.grasp import chord
    from plugins.robots.sapien_ur5e.robot_plugin import SapienUR5eRobot

    chord.CHORD_GRIP_FORCE = force
    robot = SapienUR5eRobot(objects=1)
    held = 0
    try:
        for trial in range(trials):
            robot.reset(SceneSpec(seed=first + trial, options={"isolated": "saucer"}))
            robot.observe()
            [obj] = robot.ground_truth().objects
            held += robot.execute(GraspAction(object=obj.id, category="saucer", bbox=obj.bbox, destination="target")).success
    finally:
        robot.close()
    return held, trials


def _top_plates(force: float, trials: int, seed: int) -> tuple[int, int]:
    from experiments.grasp_calibration import measure_child_alone
    from plugins.robots.sapien_ur5e.grasp import rim

    rim.TOP_RIM_GRIP_FORCE = force
    entry = measure_child_alone([("plate", "plate")], trials, seed, progress=None)["plate"]["plate"]
    # held: the grasps that took the top plate without the plate under it
    return entry["grasps"] - entry["dragged"], entry["setups"]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--grasp", choices=("saucer_chord", "top_plate"), required=True)
    parser.add_argument("--forces", default="30,60", help="newtons per jaw, comma-separated")
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--first", type=int, default=12000, help="saucer_chord: the first trial seed")
    parser.add_argument("--seed", type=int, default=0, help="top_plate: the calibration seed of the setups")
    args = parser.parse_args()
    try:
        forces = [float(f) for f in args.forces.split(",")]
    except ValueError:
        print(f"error: --forces must be numbers separated by commas, got {args.forces!r}", file=sys.stderr)
        return 2
    rows = {}
    for force in forces:
        held, of = (_saucers(force, args.trials, args.first) if args.grasp == "saucer_chord"
                    else _top_plates(force, args.trials, args.seed))
        rows[force] = {"held": held, "of": of}
        print(f"{args.grasp} at {force:5.1f} N: {held}/{of}", flush=True)
    print(json.dumps({"grasp": args.grasp, "trials": args.trials, "results": rows}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
