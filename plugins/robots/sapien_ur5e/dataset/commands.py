"""``executive dataset make | show | stats | check``: generate and inspect dining-table splits.

Each class is an :class:`executive.plugins.Command` (registered as entry points
``dataset.make`` and so on); ``python -m plugins.robots.sapien_ur5e.dataset.commands
make ...`` runs them without the entry points.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import queue
import resource
import sys
import time
from collections import Counter
from pathlib import Path

from tqdm import tqdm

from executive.messages import MessageError, SceneGraph
from executive.plugins import Command

from ..world.wrist_view import CAMERA_HEIGHT, CAMERA_WIDTH

__all__ = ["DatasetMakeCommand", "DatasetShowCommand", "DatasetStatsCommand", "DatasetCheckCommand", "main"]


def parse_range(text: str, minimum: int = 1) -> tuple[int, int]:
    """``"8-12"`` -> ``(8, 12)``, ``"4"`` -> ``(4, 4)``: an argparse type for N or N-M, N >= ``minimum``."""
    lo, _, hi = text.partition("-")
    try:
        lo_i, hi_i = int(lo), int(hi or lo)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected N or N-M, got {text!r}") from None
    if lo_i < minimum or hi_i < lo_i:
        raise argparse.ArgumentTypeError(f"bad range {text!r}")
    return lo_i, hi_i


# --------------------------------------------------------------------------- make


def _generation_worker(config_dict: dict, out: str, tasks, results) -> None:
    """One process, one env: take scene indices until the sentinel, write each scene, report."""
    from .writer import GenerationConfig, SceneGenerator  # SAPIEN: loaded by the work, not at every CLI start

    generator = SceneGenerator(GenerationConfig.from_dict(config_dict))
    try:
        while True:
            index = tasks.get()
            if index is None:
                break
            try:
                record = generator.write(Path(out), index)
                results.put(("ok", index, record["timings"], len(record["objects"]), len(record["views"])))
            except Exception as exc:  # a failed scene is retried by the next run, the others go on
                results.put(("error", index, f"{type(exc).__name__}: {exc}", 0, 0))
    finally:
        generator.close()


class DatasetMakeCommand(Command):
    help = "generate a split of dining-table scenes with physics labels (resumable)"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--scenes", type=int, required=True, help="number of scenes in the split")
        parser.add_argument("--objects", type=parse_range, default=(8, 12), help="objects per scene, N or N-M (default 8-12)")
        parser.add_argument("--views", type=int, default=3, help="camera views per scene (default 3)")
        parser.add_argument("--seed", type=int, default=0, help="base seed; scene i uses a seed derived from it and i")
        parser.add_argument("--out", type=Path, required=True, help="split directory")
        parser.add_argument("--width", type=int, default=None, help="image width (default 320; 640 with --camera wrist)")
        parser.add_argument("--height", type=int, default=None, help="image height (default 240; 480 with --camera wrist)")
        parser.add_argument("--camera", choices=("dataset", "wrist"), default="dataset",
                            help="dataset: views around the observation pose (default); wrist: the robot's wrist camera "
                                 "at its observation pose and wide look, its intrinsics and resolution")
        parser.add_argument("--clutter", type=float, default=0.15, help="share of cluttered (no order) scenes")
        parser.add_argument("--workers", type=int, default=2, help="worker processes (default 2, one per core)")
        parser.add_argument("--no-progress", action="store_true", help="no progress bar (logs)")

    def run(self, args: argparse.Namespace) -> int:
        # the writer loads SAPIEN: imported when the command runs, not at every CLI start
        from .writer import GenerationConfig, assemble_coco, finished_scenes, write_json_atomic

        out: Path = args.out
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            print(f"error: cannot create {out}: {exc.strerror}", file=sys.stderr)
            return 2
        if args.camera == "wrist":
            if (args.width or CAMERA_WIDTH, args.height or CAMERA_HEIGHT) != (CAMERA_WIDTH, CAMERA_HEIGHT):
                print(f"error: --camera wrist renders at the wrist camera's {CAMERA_WIDTH}x{CAMERA_HEIGHT}", file=sys.stderr)
                return 2
            width, height = CAMERA_WIDTH, CAMERA_HEIGHT
        else:
            width, height = args.width or 320, args.height or 240
        config = GenerationConfig(
            objects=tuple(args.objects), views=args.views, width=width, height=height, seed=args.seed,
            clutter_probability=args.clutter, camera=args.camera,
        )
        config_path = out / "generation_config.json"
        if config_path.exists():
            previous = json.loads(config_path.read_text())
            if previous != config.to_dict():
                print(f"error: {out} was generated with other settings ({config_path}); use the same options to resume or another --out", file=sys.stderr)
                return 2
        else:
            write_json_atomic(config_path, config.to_dict())
        done = finished_scenes(out)
        todo = [i for i in range(args.scenes) if i not in done]
        started = time.perf_counter()
        stats = {"scenes": [], "errors": []}
        if todo:
            ctx = mp.get_context("spawn")  # SAPIEN's render and physics state must not be forked
            tasks, results = ctx.Queue(), ctx.Queue()
            for i in todo:
                tasks.put(i)
            workers = [ctx.Process(target=_generation_worker, args=(config.to_dict(), str(out), tasks, results), daemon=True)
                       for _ in range(max(1, min(args.workers, len(todo))))]
            for _ in workers:
                tasks.put(None)
            for w in workers:
                w.start()
            bar = tqdm(total=args.scenes, initial=args.scenes - len(todo), unit="scene", disable=args.no_progress, file=sys.stderr)
            remaining = len(todo)
            try:
                while remaining:
                    try:
                        status, index, payload, n_obj, n_views = results.get(timeout=5.0)
                    except queue.Empty:
                        if not any(w.is_alive() for w in workers):
                            print("error: all workers stopped before the split was finished", file=sys.stderr)
                            break
                        continue
                    remaining -= 1
                    bar.update(1)
                    if status == "ok":
                        stats["scenes"].append({"index": index, "objects": n_obj, "views": n_views, **payload})
                    else:
                        stats["errors"].append({"index": index, "error": payload})
                        bar.write(f"scene {index} failed: {payload}")
                    if args.no_progress and (len(stats["scenes"]) % 50 == 0):
                        elapsed = time.perf_counter() - started
                        print(f"{len(finished_scenes(out))}/{args.scenes} scenes, {len(stats['scenes']) / elapsed * 60:.1f} scenes/min", flush=True)
            except KeyboardInterrupt:
                print("interrupted: finished scenes are kept; run the same command again to resume", file=sys.stderr)
                for w in workers:
                    w.terminate()
                return 130
            finally:
                bar.close()
            for w in workers:
                w.join(timeout=30)
        elapsed = time.perf_counter() - started
        coco = assemble_coco(out)
        summary = _summarise(stats, elapsed, len(coco["images"]), len(finished_scenes(out)), args.scenes)
        write_json_atomic(out / "generation_stats.json", summary)
        print(json.dumps({k: v for k, v in summary.items() if k != "errors"}, indent=2))
        return 0 if not stats["errors"] and len(finished_scenes(out)) >= args.scenes else 1


def _summarise(stats: dict, elapsed: float, images: int, finished: int, wanted: int) -> dict:
    scenes = stats["scenes"]
    stages = ("settle_s", "label_s", "render_s", "write_s", "total_s")
    mean = {s: (sum(r.get(s, 0.0) for r in scenes) / len(scenes) if scenes else 0.0) for s in stages}
    return {
        "scenes_this_run": len(scenes),
        "seconds_this_run": elapsed,
        "scenes_per_minute": len(scenes) / elapsed * 60 if scenes and elapsed > 0 else 0.0,
        "mean_stage_seconds_per_scene": mean,
        "peak_worker_rss_mb": max((r.get("peak_rss_mb", 0.0) for r in scenes), default=0.0),
        "peak_children_rss_mb": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0,
        "finished_scenes": finished,
        "wanted_scenes": wanted,
        "images_in_annotations": images,
        "errors": stats["errors"],
    }


# --------------------------------------------------------------------------- show


def _srt_layout(ids: list[int], relations: list[dict]) -> dict[int, tuple[float, float]]:
    """Supporters above what they support (the SRT drawn top-down, as the paper's Fig. 4)."""
    parents = {i: [r["parent"] for r in relations if r["child"] == i] for i in ids}
    depth: dict[int, int] = {}

    def level(i, seen=()):
        if i in depth:
            return depth[i]
        if i in seen:
            return 0
        d = 0 if not parents[i] else 1 + max(level(p, seen + (i,)) for p in parents[i])
        depth[i] = d
        return d

    for i in ids:
        level(i)
    rows: dict[int, list[int]] = {}
    for i in ids:
        rows.setdefault(depth[i], []).append(i)
    pos = {}
    height = 1.0 / (max(rows) + 1)
    for d, members in rows.items():
        # a crowded row zig-zags so that labels do not overlap
        stagger = 0.18 * height if len(members) > 4 else 0.0
        for k, i in enumerate(sorted(members)):
            pos[i] = ((k + 1) / (len(members) + 1), 1.0 - (d + 0.5) * height + (stagger if k % 2 else -stagger))
    return pos


class DatasetShowCommand(Command):
    help = "draw one image of a split with its boxes and its stacking relation tree"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("dir", type=Path, help="split directory")
        parser.add_argument("--index", type=int, default=0, help="image index in annotations.json (0-based)")
        parser.add_argument("--out", type=Path, required=True, help="PNG to write")

    def run(self, args: argparse.Namespace) -> int:
        # OpenCV and matplotlib load when a split is drawn, not at every CLI start
        import cv2
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        data = json.loads((args.dir / "annotations.json").read_text())
        if not 0 <= args.index < len(data["images"]):
            print(f"error: index {args.index} outside 0..{len(data['images']) - 1}", file=sys.stderr)
            return 2
        info = data["images"][args.index]
        anns = {a["id"]: a for a in data["annotations"] if a["image_id"] == info["id"]}
        rgb = cv2.imread(str(args.dir / info["file_name"]))[..., ::-1]
        graph = info["scene_graph"]
        fig, (ax_img, ax_srt) = plt.subplots(1, 2, figsize=(13, 4.8), gridspec_kw={"width_ratios": [1.2, 1]})
        ax_img.imshow(rgb)
        cmap = plt.get_cmap("tab20")
        for k, aid in enumerate(info["annotation_ids"]):
            a = anns[aid]
            x, y, w, h = a["bbox"]
            color = cmap(k % 20)
            ax_img.add_patch(plt.Rectangle((x, y), w, h, fill=False, edgecolor=color, linewidth=1.5))
            name = data["categories"][a["category_id"] - 1]["name"]
            ax_img.text(x, y - 1, f"{a['object_index']}:{name}", color="white", fontsize=7, va="bottom",
                        bbox={"facecolor": color, "alpha": 0.8, "pad": 1, "edgecolor": "none"})
        ax_img.set_title(f"{info['file_name']}  (scene {info['scene_index']}, view {info['view']}, {info['scene_mode']})", fontsize=9)
        ax_img.axis("off")
        ids = [o["id"] for o in graph["objects"]]
        cats = {o["id"]: o["category"] for o in graph["objects"]}
        pos = _srt_layout(ids, graph["relations"])
        for r in graph["relations"]:
            (x0, y0), (x1, y1) = pos[r["parent"]], pos[r["child"]]
            stable = r["kind"] == "stable"
            ax_srt.annotate("", xy=(x1, y1), xytext=(x0, y0),
                            arrowprops={"arrowstyle": "-|>", "color": "green" if stable else "black", "lw": 2.2 if stable else 1.4,
                                        "shrinkA": 14, "shrinkB": 14})
        for k, i in enumerate(ids):
            x, y = pos[i]
            ax_srt.text(x, y, f"{i}:{cats[i]}", ha="center", va="center", fontsize=8,
                        bbox={"boxstyle": "round", "facecolor": cmap(k % 20), "alpha": 0.85, "edgecolor": "gray"})
        ax_srt.set_xlim(0, 1)
        ax_srt.set_ylim(0, 1)
        ax_srt.axis("off")
        ax_srt.set_title("SRT: supporter above, green = stable, black = weak", fontsize=9)
        fig.tight_layout()
        args.out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.out, dpi=100)
        plt.close(fig)
        print(args.out)
        return 0


# --------------------------------------------------------------------------- stats


def split_statistics(split_dir: Path) -> dict:
    """Category counts, relation-class counts and objects per scene of a split."""
    data = json.loads((Path(split_dir) / "annotations.json").read_text())
    names = {c["id"]: c["name"] for c in data["categories"]}
    classes = data.get("pair_classes", ["op", "oc", "np", "nc", "none"])
    categories = Counter(names[a["category_id"]] for a in data["annotations"])
    ordered = Counter()
    unordered = Counter()
    objects_per_image = Counter()
    for info in data["images"]:
        m = info["pair_matrix"]
        objects_per_image[len(m)] += 1
        for a in range(len(m)):
            for b in range(len(m)):
                if a != b:
                    ordered[classes[m[a][b]]] += 1
        for r in info["scene_graph"]["relations"]:
            unordered[r["kind"]] += 1
        n = len(m)
        unordered["none"] += n * (n - 1) // 2 - len(info["scene_graph"]["relations"])
    scenes_dir = Path(split_dir) / "scenes"
    per_scene = Counter()
    modes = Counter()
    for p in scenes_dir.glob("s*.json"):
        rec = json.loads(p.read_text())
        per_scene[len(rec["objects"])] += 1
        modes[rec["mode"]] += 1
    return {
        "images": len(data["images"]),
        "scenes": sum(per_scene.values()),
        "annotations": len(data["annotations"]),
        "categories": dict(sorted(categories.items(), key=lambda kv: -kv[1])),
        "pair_classes_ordered": {c: ordered[c] for c in classes},
        "pairs_unordered": {k: unordered[k] for k in ("stable", "weak", "none")},
        "objects_per_scene": dict(sorted(per_scene.items())),
        "objects_per_image": dict(sorted(objects_per_image.items())),
        "scene_modes": dict(modes),
    }


class DatasetStatsCommand(Command):
    help = "print category counts, relation-class counts and objects per scene of a split"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("dir", type=Path, help="split directory")
        parser.add_argument("--json", action="store_true", help="print JSON instead of tables")

    def run(self, args: argparse.Namespace) -> int:
        if not (args.dir / "annotations.json").exists():
            print(f"error: {args.dir}/annotations.json not found (run dataset make first)", file=sys.stderr)
            return 2
        s = split_statistics(args.dir)
        if args.json:
            print(json.dumps(s, indent=2))
            return 0
        print(f"{s['scenes']} scenes, {s['images']} images, {s['annotations']} object annotations")
        print("\ncategory        count")
        for name, count in s["categories"].items():
            print(f"  {name:<13} {count}")
        total = sum(s["pair_classes_ordered"].values()) or 1
        print("\nordered pairs (i is ... of j)")
        for name, count in s["pair_classes_ordered"].items():
            print(f"  {name:<13} {count:>8}  {100 * count / total:5.1f}%")
        print("\nunordered pairs: " + ", ".join(f"{k} {v}" for k, v in s["pairs_unordered"].items()))
        print("objects per scene: " + ", ".join(f"{k}: {v}" for k, v in s["objects_per_scene"].items()))
        print("objects per image: " + ", ".join(f"{k}: {v}" for k, v in s["objects_per_image"].items()))
        print("scene modes: " + ", ".join(f"{k} {v}" for k, v in s["scene_modes"].items()))
        return 0


# --------------------------------------------------------------------------- check


def check_split(split_dir: Path, scenes: int | None = None, lift_height: float = 0.045) -> dict:
    """Label-quality checks: boxes inside images, acyclic SRTs, nothing below the table,
    and (re-simulating up to ``scenes`` scenes from their seeds) every stable relation
    re-tested from another lift height."""
    # SAPIEN (the writer, the lift test): imported when a split is checked, not at every CLI start
    from ..world.physics_labels import retest_stable
    from .writer import GenerationConfig, SceneGenerator, labels_of_record

    split_dir = Path(split_dir)
    data = json.loads((split_dir / "annotations.json").read_text())
    problems: list[str] = []
    for info in data["images"]:
        try:
            SceneGraph.from_dict(info["scene_graph"])
        except MessageError as exc:
            problems.append(f"image {info['id']}: {exc}")
    for a in data["annotations"]:
        img = data["images"][a["image_id"] - 1]
        x, y, w, h = a["bbox"]
        if x < 0 or y < 0 or x + w > img["width"] or y + h > img["height"] or w <= 0 or h <= 0:
            problems.append(f"annotation {a['id']}: box {a['bbox']} outside the {img['width']}x{img['height']} image")
    records = sorted((split_dir / "scenes").glob("s*.json"))
    for p in records:
        rec = json.loads(p.read_text())
        if rec["checks"].get("below_table"):
            problems.append(f"scene {rec['scene_index']}: an object below the table")
        if rec["checks"].get("interpenetrating"):
            problems.append(f"scene {rec['scene_index']}: interpenetration {rec['checks']['max_penetration_m']:.4f} m")
    retested = stable_edges = 0
    failures = []
    if scenes:
        config = GenerationConfig.from_dict(json.loads((split_dir / "generation_config.json").read_text()))
        generator = SceneGenerator(config)
        try:
            for p in records[:scenes]:
                rec = json.loads(p.read_text())
                generator.world.reset(seed=rec["seed"], options={"reconfigure": True, "clutter": rec["mode"] == "clutter"})
                labels = labels_of_record(rec)
                if sorted(generator.world.present) != sorted(labels.indices):
                    problems.append(f"scene {rec['scene_index']}: re-simulation kept other objects")
                    continue
                stable_edges += int((labels.support & labels.stable).sum())
                for parent, child in retest_stable(generator.world, labels, lift_height, config.label):
                    failures.append((rec["scene_index"], parent, child))
                retested += 1
        finally:
            generator.close()
    for scene, parent, child in failures:
        problems.append(f"scene {scene}: stable {parent} -> {child} fails the lift test from {lift_height} m")
    return {"images": len(data["images"]), "scenes_retested": retested, "stable_edges_retested": stable_edges,
            "retest_failures": len(failures), "problems": problems}


class DatasetCheckCommand(Command):
    help = "check label quality of a split (boxes, acyclic SRT, table, stable re-test)"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("dir", type=Path, help="split directory")
        parser.add_argument("--scenes", type=int, default=20, help="scenes to re-simulate for the stable re-test (0: none)")
        parser.add_argument("--lift-height", type=float, default=0.045, help="metres; the labels used 0.03 and 0.06")

    def run(self, args: argparse.Namespace) -> int:
        result = check_split(args.dir, args.scenes, args.lift_height)
        for line in result["problems"][:50]:
            print(line)
        print(json.dumps({k: v for k, v in result.items() if k != "problems"} | {"problems": len(result["problems"])}))
        return 0 if not result["problems"] else 1


COMMANDS = {"make": DatasetMakeCommand, "show": DatasetShowCommand, "stats": DatasetStatsCommand, "check": DatasetCheckCommand}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="dataset", description="dining-table dataset commands")
    sub = parser.add_subparsers(dest="command", required=True)
    instances = {}
    for name, cls in COMMANDS.items():
        instances[name] = cls()
        instances[name].add_arguments(sub.add_parser(name, help=cls.help))
    args = parser.parse_args(argv)
    return instances[args.command].run(args)


if __name__ == "__main__":
    sys.exit(main())
