"""Time to the first plan of `executive run`, and where the start-up goes.

Runs the main job (``trees/clear_table.xml``) as a user would, in a subprocess, and reads the
run's tree log: the wall time from the process start to the first Plan's success, the first
ResetRobot and Observe, and each later step's wall time (one Observe -> Plan -> ExecuteGrasp
cycle).  Prints the figures; the target is the first plan within 5 s on an idle 2-core machine.

    .venv/bin/python benchmarks/time_to_first_plan.py --seed 0 [--perception oracle] [--one-process]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def _first(events: list[dict], node_id: str, status: str = "SUCCESS") -> float | None:
    return next((e["t"] for e in events if e["id"] == node_id and e["to"] == status), None)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--perception", default=None, help="default: the main job's (executive run's default)")
    parser.add_argument("--tree", default="trees/clear_table.xml")
    parser.add_argument("--one-process", action="store_true",
                        help="every plugin in the run's process (the baseline of the perception's own process)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        started = time.monotonic()
        chosen = ([] if args.perception is None else ["--perception", args.perception]) + \
            (["--one-process"] if args.one_process else [])
        run = subprocess.run([sys.executable, "-m", "executive.cli", "run", args.tree, "--seed", str(args.seed),
                              *chosen, "--out", str(out)],
                             cwd=REPO, capture_output=True, text=True, timeout=900)
        total = time.monotonic() - started
        if not (out / "tree_log.jsonl").is_file():
            print(f"error: the run wrote no tree log: {run.stderr.strip().splitlines()[-1:]}", file=sys.stderr)
            return 1
        events = [json.loads(line) for line in (out / "tree_log.jsonl").read_text().splitlines() if line.strip()]
        summary = json.loads((out / "summary.json").read_text())
    # the log's clock starts when the run starts its tree: what came before is imports and plugin start-up
    offset = total - summary["wall_s"]
    first_plan = _first(events, "Plan")
    plans = [e["t"] for e in events if e["id"] == "Plan" and e["to"] == "SUCCESS"]
    steps = [round(b - a, 2) for a, b in zip(plans, plans[1:])]
    where = "every plugin in one process" if args.one_process else "default processes"
    print(f"{args.tree} seed {args.seed}, perception {summary['plugins']['perception']} ({where}): "
          f"{summary['status']}, {summary['grasps']} grasps")
    print(f"  process start -> tree start (imports, plugins)   {offset:6.2f} s")
    for node in ("ResetRobot", "Observe", "Perceive"):
        t = _first(events, node)
        print(f"  -> first {node:<10} done                      {offset + t:6.2f} s" if t is not None else f"  {node}: never")
    if first_plan is None:
        print("  no plan was made")
        return 1
    print(f"  -> first Plan done (time to first plan)          {offset + first_plan:6.2f} s   (target 5 s)")
    print(f"  wall time per later step (plan to plan): {steps}")
    print(f"  whole run {total:.2f} s wall")
    return 0


if __name__ == "__main__":
    sys.exit(main())
