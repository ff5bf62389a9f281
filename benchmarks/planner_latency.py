"""Decision latency of the planners against scene size (a benchmark, not a test).

    .venv/bin/python benchmarks/planner_latency.py [--repeats 40] [--seed 0] [--sizes 3,6,12,20,30]

(``--sizes 12,30,100,200 --repeats 5`` shows that memory grows as N^2: the belief's noisy-OR
over support paths is computed a block of rows at a time.)

For 3, 6, 12, 20 and 30 objects: moderate-noise observations of generated dining tables,
table-clearing targets (the largest action space) and a 3-target task; prints p50 / p95 of
``plan`` in milliseconds and the peak memory one ``plan`` call allocates (tracemalloc).  Each
timed call is the second look of a task (``begin_task``, one earlier look), so hsrn_pomdp's time
includes fusing the look into the tracked belief.
Goal (planner issue): hsrn_pomdp p50 <= 10 ms at 12 objects and <= 100 ms at 30 objects.
``pomdp+64smp`` is hsrn_pomdp with the sampled-SRT choice (``samples=64``, off by default).
"""

from __future__ import annotations

import argparse
import time
import tracemalloc

import numpy as np

from plugins.planners.hsrn_greedy import HsrnGreedyPlanner
from plugins.planners.hsrn_pomdp import HsrnPomdpPlanner
from plugins.perception.noise import NOISE_LEVELS, observe
from experiments.scene_generator import generate_scene
from plugins.planners.traversal import TraversalPlanner
from plugins.robots.sapien_ur5e import CAPABILITIES_FILE as UR5E_CAPABILITIES

SIZES = (3, 6, 12, 20, 30)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=40, help="scenes per size (default 40)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--sizes", default=",".join(map(str, SIZES)), help="object counts (default 3,6,12,20,30)")
    args = parser.parse_args()
    sizes = [int(n) for n in args.sizes.split(",") if n.strip()]
    sampled = HsrnPomdpPlanner(samples=64, success_rates_file=str(UR5E_CAPABILITIES))
    sampled.NAME = "pomdp+64smp"  # the sampled-SRT choice (off by default), for its latency
    planners = [TraversalPlanner(), HsrnGreedyPlanner(), HsrnPomdpPlanner(success_rates_file=str(UR5E_CAPABILITIES)), sampled]
    print(f"{'objects':>7} {'planner':>12} {'task':>4} {'p50 ms':>8} {'p95 ms':>8} {'peak KiB':>9}")
    for n in sizes:
        cases = []
        for k in range(args.repeats):
            rng = np.random.default_rng([args.seed, n, k])
            truth = generate_scene(rng, n_objects=n)
            earlier = observe(truth, NOISE_LEVELS["moderate"], rng)
            observed = observe(truth, NOISE_LEVELS["moderate"], rng)
            ids = [i for i in observed.ids if i in set(earlier.ids)]
            if ids:  # targets are designated among the detections of both looks
                cases.append((observed, {"TC": ids, "MT": ids[: min(3, len(ids))]}, earlier))
        for planner in planners:
            for task in ("MT", "TC"):
                times, peak = [], 0
                for observed, targets, earlier in cases:
                    # within a task, as the closed loop calls it: hsrn_pomdp fuses this look with
                    # the earlier one (paper eq. 5), which the timing includes
                    planner.begin_task()
                    planner.plan(earlier, targets[task])
                    start = time.perf_counter()
                    planner.plan(observed, targets[task])
                    times.append(time.perf_counter() - start)
                tracemalloc.start()
                planner.plan(cases[0][0], cases[0][1][task])
                peak = tracemalloc.get_traced_memory()[1]
                tracemalloc.stop()
                p50, p95 = 1e3 * np.median(times), 1e3 * np.percentile(times, 95)
                print(f"{n:>7} {planner.NAME:>12} {task:>4} {p50:>8.2f} {p95:>8.2f} {peak / 1024:>9.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
