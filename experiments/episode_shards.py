"""Table III split across processes or machines: ``--shard K/N`` picks a run's scenes, ``--merge`` joins runs.

Every episode depends on its own scene seed only (the robot's reset starts each from its seed),
so the scenes of one run can be run anywhere, in any grouping: shard K of N takes every N-th
scene seed from the K-th on, and merging the shards' outputs gives the unsplit run's episodes, in
its order, and so its table.  A merge also joins runs of other seed ranges with the same settings
(``--seed 0 --scenes 6`` and ``--seed 6 --scenes 6`` make ``--seed 0 --scenes 12``), and
takes a run's first scenes alone (the 12-scene table of a 48-scene run is the table a
``--scenes 12`` run writes).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

__all__ = ["SETTINGS", "merge_runs", "parse_shard", "shard_seeds"]

# what the runs being merged must agree on (their table3.json fields)
SETTINGS = ("systems", "tasks", "noise", "objects", "scene_set", "success_rates", "max_grasps", "image_size")


def parse_shard(text: str) -> tuple[int, int]:
    """``"2/4"`` -> ``(2, 4)``: shard 2 of 4, counted from 1."""
    k_text, sep, n_text = str(text).partition("/")
    try:
        k, n = int(k_text), int(n_text)
    except ValueError:
        k = n = 0
    if not sep or not 1 <= k <= n:
        raise ValueError(f"--shard must be K/N with 1 <= K <= N (e.g. 2/4), got {text!r}")
    return k, n


def shard_seeds(first_seed: int, count: int, shard: tuple[int, int] | None = None) -> list[int]:
    """The scene seeds of a run of ``count`` scenes from ``first_seed`` that shard ``(K, N)`` takes.

    Round robin (every N-th from the K-th): the shards get scenes from the whole range, so that no
    shard is left with all the slow ones.
    """
    seeds = list(range(first_seed, first_seed + count))
    if shard is None:
        return seeds
    k, n = shard
    return seeds[k - 1::n]


def _read_run(folder: Path) -> tuple[dict, list[dict]]:
    table, episodes = folder / "table3.json", folder / "episodes.json"
    if not table.is_file() or not episodes.is_file():
        raise ValueError(f"{folder} has no table3.json and episodes.json: not a finished `eval episodes` run")
    result = json.loads(table.read_text())
    missing = [key for key in ("scene_seeds", *SETTINGS) if key not in result]
    if missing:
        raise ValueError(f"{folder}/table3.json lacks {', '.join(missing)}: written by an older version, run it again")
    return result, json.loads(episodes.read_text())


def merge_runs(folders: list[Path], out: Path, only_seeds: list[int] | None = None) -> tuple[dict, list[dict]]:
    """The merged settings and episodes of the runs in ``folders``, in an unsplit run's order.

    Refuses runs whose settings differ or whose scene seeds overlap (a scene run twice would count
    twice).  With ``only_seeds``, keeps those scenes alone (each must be in one of the runs) and
    the runs' wall time in proportion.  Copies the kept episodes' reports (``episodes/``) under ``out``.
    """
    if not folders:
        raise ValueError("--merge needs at least one run folder")
    runs = [(folder, *_read_run(Path(folder))) for folder in folders]
    first_folder, settings, _ = runs[0]
    seen: dict[int, Path] = {}
    episodes: list[dict] = []
    for folder, result, run_episodes in runs:
        for key in SETTINGS:
            if result[key] != settings[key]:
                raise ValueError(f"{folder} was run with {key} {result[key]!r}, {first_folder} with {settings[key]!r}")
        for seed in result["scene_seeds"]:
            if seed in seen:
                raise ValueError(f"scene {seed} is in both {seen[seed]} and {folder}")
            seen[seed] = folder
        episodes += run_episodes
    tasks, planners = settings["tasks"], list(settings["systems"])
    run_episodes_count, run_scenes = len(episodes), len(seen)
    if only_seeds is not None:
        absent = [seed for seed in only_seeds if seed not in seen]
        if absent:
            raise ValueError(f"scene {absent[0]} is in none of the runs (they hold scenes {_ranges(sorted(seen))})")
        seen = {seed: seen[seed] for seed in only_seeds}
        episodes = [e for e in episodes if e["seed"] in seen]
    episodes.sort(key=lambda e: (e["seed"], tasks.index(e["task"]), planners.index(e["planner"])))
    seeds = sorted(seen)
    merged = {key: settings[key] for key in SETTINGS}
    merged.update(scene_seeds=seeds, scenes=len(seeds), first_seed=seeds[0] if seeds else 0,
                  privileged=sorted({p for _, r, _ in runs for p in r.get("privileged", [])}),
                  wall_s=round(sum(r["wall_s"] for _, r, _ in runs) * len(episodes) / max(run_episodes_count, 1), 1),
                  peak_rss_mb=max(r["peak_rss_mb"] for _, r, _ in runs), merged_from=[str(f) for f, _, _ in runs])
    if only_seeds is not None:
        merged["selected_from"] = run_scenes
    for folder, _, _ in runs:
        reports = Path(folder) / "episodes"
        if reports.is_dir() and reports.resolve() != (out / "episodes").resolve():
            kept = {f"scene{seed:02d}_" for seed in seen}
            shutil.copytree(reports, out / "episodes", dirs_exist_ok=True,
                            ignore=lambda d, names: [n for n in names if Path(d) == reports
                                                     and not any(n.startswith(k) for k in kept)])
    return merged, episodes


def _ranges(seeds: list[int]) -> str:
    """``[0, 1, 2, 5]`` -> ``"0-2, 5"``."""
    runs: list[list[int]] = []
    for seed in seeds:
        if runs and seed == runs[-1][1] + 1:
            runs[-1][1] = seed
        else:
            runs.append([seed, seed])
    return ", ".join(str(a) if a == b else f"{a}-{b}" for a, b in runs)
