"""Dataset generation throughput: scenes per minute, per-stage time, memory peak.

    python benchmarks/dataset_throughput.py --scenes 20 --workers 2      # generate into a temp dir
    python benchmarks/dataset_throughput.py --from data/regrad_like/train  # summarise an existing split

Per-stage times come from the per-scene records (settle = reset, sampling,
building and settling including re-sampled attempts; label = removal and
lift tests; render = all views with masks; write = PNGs).  Scenes per minute
is wall clock over the whole run, worker start-up (imports, shader
compilation, ~15 s) included, so short runs understate the steady rate.
Writes ``dataset_throughput.json`` and ``dataset_throughput.md`` to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
STAGES = ("settle_s", "label_s", "render_s", "write_s", "total_s")


def summarise(split: Path) -> dict:
    records = [json.loads(p.read_text()) for p in sorted((split / "scenes").glob("s*.json"))]
    if not records:
        raise SystemExit(f"no scene records under {split}/scenes")
    stages = {s: statistics.mean(r["timings"].get(s, 0.0) for r in records) for s in STAGES}
    attempts = statistics.mean(r.get("attempt", 0) + 1 for r in records)
    out = {
        "scenes": len(records),
        "views_per_scene": statistics.mean(len(r["views"]) for r in records),
        "objects_per_scene": statistics.mean(len(r["objects"]) for r in records),
        "mean_stage_seconds_per_scene": stages,
        "mean_settle_attempts": attempts,
        "peak_worker_rss_mb": max(r["timings"].get("peak_rss_mb", 0.0) for r in records),
        "worker_seconds_per_scene": stages["total_s"],
    }
    stats_file = split / "generation_stats.json"
    if stats_file.exists():
        run = json.loads(stats_file.read_text())
        out["last_run_scenes_per_minute"] = run.get("scenes_per_minute")
        out["last_run_seconds"] = run.get("seconds_this_run")
    return out


def markdown(result: dict) -> str:
    lines = ["| stage | mean seconds per scene |", "| --- | --- |"]
    for stage, value in result["mean_stage_seconds_per_scene"].items():
        lines.append(f"| {stage.removesuffix('_s')} | {value:.3f} |")
    lines.append("")
    for key in ("scenes", "objects_per_scene", "views_per_scene", "mean_settle_attempts", "peak_worker_rss_mb",
                "scenes_per_minute", "last_run_scenes_per_minute"):
        if key in result and result[key] is not None:
            value = result[key]
            lines.append(f"- {key}: {value:.2f}" if isinstance(value, float) else f"- {key}: {value}")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=20)
    parser.add_argument("--objects", default="8-12")
    parser.add_argument("--views", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    parser.add_argument("--seed", type=int, default=99)
    parser.add_argument("--from", dest="source", type=Path, help="summarise this split instead of generating")
    parser.add_argument("--out", type=Path, default=REPO / "out" / "benchmarks")
    args = parser.parse_args(argv)
    if args.source:
        result = summarise(args.source)
    else:
        with tempfile.TemporaryDirectory() as tmp:
            split = Path(tmp) / "split"
            started = time.perf_counter()
            cmd = [sys.executable, "-m", "plugins.robots.sapien_ur5e.dataset.commands", "make", "--scenes", str(args.scenes),
                   "--objects", args.objects, "--views", str(args.views), "--seed", str(args.seed), "--out", str(split),
                   "--width", str(args.width), "--height", str(args.height), "--workers", str(args.workers), "--no-progress"]
            subprocess.run(cmd, cwd=REPO, check=True, stdout=subprocess.DEVNULL)
            wall = time.perf_counter() - started
            result = summarise(split)
            result["wall_seconds"] = wall
            result["workers"] = args.workers
            result["scenes_per_minute"] = args.scenes / wall * 60
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "dataset_throughput.json").write_text(json.dumps(result, indent=2))
    (args.out / "dataset_throughput.md").write_text(markdown(result))
    print(markdown(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
