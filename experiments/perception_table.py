"""``executive eval perception``: the paper's Table I for every learned head, per test split.

For each split (``--data``, repeatable: the dataset's own views and the robot's wrist views are
reported separately), the shared detector runs once per image; its raw detections (scores from
0.05) give mAP@0.5 and COCO mAP through pycocotools, and every relation head reads the same
features and the same kept detections (score >= 0.5).  Relations are scored as VMRN's code does
(:mod:`plugins.perception.learned.metrics`) in the 3-class reading for every head and in the
5-class reading for HSRN, overall and by object count.

Writes under ``--out``: ``table1.json``, ``table1.md``, ``table1.png`` and, from the first split,
``category_recall.json`` in the format the planners' observation model reads (``--recall``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from executive.plugins import Command

__all__ = ["EvalPerceptionCommand", "PAPER_TABLE_I"]

PAPER_TABLE_I = {  # Wu et al., Table I (REGRAD-v2, ResNet-101 Faster R-CNN, 3-class relations)
    "VMRN": {"mAP": 90.28, "OR": 66.78, "OP": 65.82, "IA": 21.40},
    "GVMRN-RF": {"mAP": 89.90, "OR": 68.59, "OP": 68.31, "IA": 24.06},
    "GGNN-VMRN": {"mAP": 90.54, "OR": 72.26, "OP": 71.95, "IA": 26.62},
    "HSRN": {"mAP": 90.69, "OR": 72.84, "OP": 73.53, "IA": 26.85},
}
ROW_NAMES = {"vmrn": "VMRN", "ggnn_vmrn": "GGNN-VMRN", "hsrn": "HSRN"}


def _fmt(v) -> str:
    return "—" if v is None else f"{v:.2f}"


def _markdown(result: dict) -> str:
    lines = ["# Table I: object detection and stacking-relation prediction", "",
             f"Weights: `{result['weights']}`; detections kept at score >= {result['score_threshold']}; "
             "relations scored as VMRN's reference code (same-category greedy IoU > 0.5 matching).", ""]
    for split in result["splits"]:
        lines += [f"## {split['name']} ({split['images']} images, camera: {split['camera']})", "",
                  "| head | mAP@0.5 | COCO mAP | OR | OP | IA | OR (5-class) | OP (5-class) | IA (5-class) |",
                  "|---|---|---|---|---|---|---|---|---|"]
        det = split["detection"]
        for name, row in split["heads"].items():
            three, five = row["three"], row.get("five")
            lines.append(f"| {ROW_NAMES[name]} | {_fmt(det['mAP50'])} | {_fmt(det['mAP'])} | {_fmt(three['OR'])} | "
                         f"{_fmt(three['OP'])} | {_fmt(three['IA'])} | {_fmt(five and five['OR'])} | "
                         f"{_fmt(five and five['OP'])} | {_fmt(five and five['IA'])} |")
        lines += ["", "The heads alone, on the true boxes (3-class reading; isolates relation reasoning from detection):", "",
                  "| head | OR | OP | IA |", "|---|---|---|---|"]
        for name, row in split["heads"].items():
            gt = row.get("true_boxes")
            if gt:
                lines.append(f"| {ROW_NAMES[name]} | {_fmt(gt['OR'])} | {_fmt(gt['OP'])} | {_fmt(gt['IA'])} |")
        lines += ["", "IA (3-class) by number of objects in the image:", "",
                  "| head | " + " | ".join(split["object_bins"]) + " |", "|---|" + "---|" * len(split["object_bins"])]
        for name, row in split["heads"].items():
            bins = row["three"]["by_objects"]
            lines.append(f"| {ROW_NAMES[name]} | " + " | ".join(
                f"{bins[b]['IA']:.1f} ({bins[b]['images']})" if b in bins else "—" for b in split["object_bins"]) + " |")
        lines += ["", "Per-category AP@0.5: " + ", ".join(
            f"{c} {_fmt(v)}" for c, v in det["per_category_AP50"].items()), ""]
    lines += ["## The paper's Table I (REGRAD-v2, for reference)", "", "| head | mAP | OR | OP | IA |", "|---|---|---|---|---|"]
    for name, row in PAPER_TABLE_I.items():
        lines.append(f"| {name} | {row['mAP']:.2f} | {row['OR']:.2f} | {row['OP']:.2f} | {row['IA']:.2f} |")
    lines += ["", "GVMRN-RF has no implementation here (see docs/results.md); its row is the paper's alone.", ""]
    return "\n".join(lines)


def _plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    splits = result["splits"]
    fig, axes = plt.subplots(1, len(splits), figsize=(5.5 * len(splits), 3.8), squeeze=False)
    metrics = ("OR", "OP", "IA")
    for ax, split in zip(axes[0], splits):
        heads = list(split["heads"])
        x = np.arange(len(metrics))
        width = 0.8 / max(1, len(heads))
        for k, name in enumerate(heads):
            values = [split["heads"][name]["three"][m] for m in metrics]
            ax.bar(x + k * width, values, width, label=ROW_NAMES[name])
        ax.set_xticks(x + width * (len(heads) - 1) / 2, metrics)
        ax.set_ylim(0, 100)
        ax.set_title(f"{split['name']} (mAP@0.5 {split['detection']['mAP50']:.1f})", fontsize=9)
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Stacking-relation prediction, 3-class reading (%)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _prediction(graph):
    """A SceneGraph as the metrics read it: boxes, categories, scores, each pair's most likely class."""
    from plugins.perception.learned.metrics import ImagePrediction
    import numpy as np

    m = len(graph.objects)
    probs = graph.pair_probs.probs if m else np.zeros((0, 0, 5))
    return ImagePrediction(boxes=np.array([o.bbox for o in graph.objects], dtype=float).reshape(m, 4),
                           categories=[o.category for o in graph.objects],
                           scores=np.array([o.score for o in graph.objects]),
                           pair_labels=probs.argmax(axis=2) if m else np.zeros((0, 0), int))


def _numbered_as_truth(graph, prediction, truth, true_graph: dict):
    """``graph`` with each object's id replaced by the id of the true object it matches (VMRN's
    matching), and ids from 1000 for detections that match nothing."""
    from executive.messages import Relation, SceneGraph, SceneObject
    from plugins.perception.learned.metrics import match_detections

    true_ids = [o["id"] for o in true_graph["objects"]]
    match = match_detections(prediction, truth)
    ids = [true_ids[m] if m >= 0 else 1000 + k for k, m in enumerate(match)]
    new = dict(zip((o.id for o in graph.objects), ids))
    objects = tuple(SceneObject(id=new[o.id], category=o.category, score=o.score, bbox=o.bbox) for o in graph.objects)
    relations = tuple(Relation(parent=new[r.parent], child=new[r.child], kind=r.kind) for r in graph.relations)
    return SceneGraph(objects=objects, relations=relations, pair_probs=graph.pair_probs)


def _sweep_markdown(swept: dict) -> str:
    lines = ["# Relations by detection threshold (3-class reading)", "",
             f"Weights: `{swept['weights']}`. Choose the threshold on a validation split.", ""]
    for split in swept["splits"]:
        lines += [f"## {split['name']} ({split['images']} images)", "",
                  "| head | threshold | OR | OP | IA |", "|---|---|---|---|---|"]
        for head, rows in split["heads"].items():
            for t, row in rows.items():
                lines.append(f"| {ROW_NAMES[head]} | {t} | {row['OR']:.2f} | {row['OP']:.2f} | {row['IA']:.2f} |")
        lines.append("")
    return "\n".join(lines)


class EvalPerceptionCommand(Command):
    help = "Table I: detection mAP and relation OR / OP / IA of every learned head on test splits"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--data", type=Path, action="append", required=True,
                            help="test split directory (repeat: e.g. the dataset's views and the wrist views)")
        parser.add_argument("--out", type=Path, required=True)
        parser.add_argument("--weights", type=Path, default=None, help="weights directory (default: the shipped weights)")
        parser.add_argument("--heads", default="vmrn,ggnn_vmrn,hsrn", help="comma-separated heads (default all three)")
        parser.add_argument("--score-threshold", type=float, default=None,
                            help="keep detections from this score (default: the plugins' own)")
        parser.add_argument("--sweep", default=None, metavar="T1,T2,...",
                            help="also score the relations at these detection thresholds (choose one on a "
                                 "validation split, not the test split): threshold_sweep.json / .md")
        parser.add_argument("--limit", type=int, default=None, help="only the first N images of each split")
        parser.add_argument("--pairs", action="store_true",
                            help="also write pairs_<split>_<head>.json: per image the true SceneGraph and the "
                                 "head's, its objects numbered as the true ones they match (phantoms from 1000), "
                                 "for `executive eval planners --pairs`")
        parser.add_argument("--no-progress", action="store_true")

    def run(self, args: argparse.Namespace) -> int:
        import numpy as np
        import torch
        from tqdm import tqdm

        from executive.plugins import PluginError
        from plugins.perception.learned.metrics import (ImageTruth, OBJECT_BINS, category_confusion, category_recall, coco_map,
                                                       score_relations)
        from plugins.perception.learned.plugin import LEARNED_PLUGINS
        from plugins.perception.learned.weights import WEIGHTS_DIR

        heads = [h.strip() for h in args.heads.split(",") if h.strip()]
        unknown = [h for h in heads if h not in LEARNED_PLUGINS]
        if unknown or not heads:
            print(f"error: unknown heads {', '.join(unknown) or '(none)'} (known: {', '.join(LEARNED_PLUGINS)})", file=sys.stderr)
            return 2
        for d in args.data:
            if not (d / "annotations.json").is_file():
                print(f"error: {d} is not a generated split (no annotations.json)", file=sys.stderr)
                return 2
        try:
            args.out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            print(f"error: cannot create {args.out}: {exc.strerror}", file=sys.stderr)
            return 2
        weights = args.weights or WEIGHTS_DIR
        try:
            options = {} if args.score_threshold is None else {"score_threshold": args.score_threshold}
            plugins = {h: LEARNED_PLUGINS[h](weights_dir=str(weights), **options) for h in heads}
            sweep = sorted({float(t) for t in args.sweep.split(",") if t.strip()}) if args.sweep else []
        except PluginError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        except ValueError:
            print(f"error: --sweep {args.sweep}: not a comma-separated list of thresholds", file=sys.stderr)
            return 2
        if any(not 0.0 < t < 1.0 for t in sweep):
            print(f"error: --sweep {args.sweep}: thresholds must lie in (0, 1)", file=sys.stderr)
            return 2
        first = plugins[heads[0]]
        import cv2

        started = time.perf_counter()
        threshold = first.score_threshold
        result = {"weights": str(weights), "score_threshold": threshold, "splits": []}
        swept: dict = {"weights": str(weights), "thresholds": sweep, "splits": []}
        recall_out = None
        for split_dir in args.data:
            coco = json.loads((split_dir / "annotations.json").read_text())
            names = {c["id"]: c["name"] for c in coco["categories"]}
            ids = {v: k for k, v in names.items()}
            anns = {a["id"]: a for a in coco["annotations"]}
            images = coco["images"][: args.limit] if args.limit else coco["images"]
            truths, preds, detections = [], {h: [] for h in heads}, []
            sweep_preds = {(h, t): [] for h in heads for t in sweep}
            gt_preds = {h: [] for h in heads}  # the heads alone: relations on the true boxes
            pair_records = {h: [] for h in heads}
            label_of = {name: k for k, name in enumerate(first.categories)}
            for info in tqdm(images, desc=f"perceive {split_dir.name}", unit="image", disable=args.no_progress, file=sys.stderr):
                bgr = cv2.imread(str(split_dir / info["file_name"]), cv2.IMREAD_COLOR)
                if bgr is None:
                    print(f"error: cannot read {split_dir / info['file_name']}", file=sys.stderr)
                    return 1
                objs = [anns[a] for a in info["annotation_ids"]]
                n = len(objs)
                truths.append(ImageTruth(
                    boxes=np.array([[a["bbox"][0], a["bbox"][1], a["bbox"][0] + a["bbox"][2], a["bbox"][1] + a["bbox"][3]]
                                    for a in objs], dtype=float).reshape(n, 4),
                    categories=[names[a["category_id"]] for a in objs],
                    pair_matrix=np.array(info["pair_matrix"], dtype=int).reshape(n, n)))
                features, size, scale, found = first.detect(np.ascontiguousarray(bgr[..., ::-1]))
                for box, label, score in zip(found["boxes"].tolist(), found["labels"].tolist(), found["scores"].tolist()):
                    name = first.categories[label]
                    detections.append({"image_id": info["id"], "category_id": ids[name], "score": score,
                                       "bbox": [box[0], box[1], box[2] - box[0], box[3] - box[1]]})
                true_boxes = {"boxes": torch.as_tensor(truths[-1].boxes, dtype=torch.float32).reshape(n, 4),
                              "labels": torch.as_tensor([label_of[c] for c in truths[-1].categories], dtype=torch.int64),
                              "scores": torch.ones(n)}
                for h, plugin in plugins.items():
                    graph = plugin.relations(features, size, scale, found)
                    preds[h].append(_prediction(graph))
                    if args.pairs:
                        pair_records[h].append({"image": info["file_name"], "scene": info.get("scene_index"),
                                                "view": info.get("view"), "true": info["scene_graph"],
                                                "observed": _numbered_as_truth(graph, preds[h][-1], truths[-1],
                                                                               info["scene_graph"]).to_dict()})
                    gt_preds[h].append(_prediction(plugin.relations(features, size, scale, true_boxes)))
                    for t in sweep:
                        sweep_preds[(h, t)].append(_prediction(plugin.relations(features, size, scale, found, t)))
            if args.limit:
                subset = dict(coco, images=images, annotations=[a for i in images for a in (anns[k] for k in i["annotation_ids"])])
                ann_file = args.out / f".{split_dir.name}_subset.json"
                ann_file.write_text(json.dumps(subset))
            else:
                ann_file = split_dir / "annotations.json"
            detection = coco_map(str(ann_file), detections)
            cameras = sorted({i.get("camera", "dataset") for i in images})
            split = {"name": split_dir.name, "path": str(split_dir), "images": len(images), "camera": ",".join(cameras),
                     "detection": detection, "heads": {},
                     "object_bins": [f"{lo}-{hi}" if hi < 99 else f"{lo}+" for lo, hi in OBJECT_BINS]}
            for h in heads:
                row = {"three": score_relations(preds[h], truths, "three").to_dict(),
                       "true_boxes": score_relations(gt_preds[h], truths, "three").to_dict()}
                if plugins[h].READS_STABILITY:
                    row["five"] = score_relations(preds[h], truths, "five").to_dict()
                split["heads"][h] = row
            for h in heads if args.pairs else ():
                (args.out / f"pairs_{split_dir.name}_{h}.json").write_text(json.dumps(pair_records[h]))
            if sweep:
                swept["splits"].append({"name": split_dir.name, "images": len(images), "heads": {
                    h: {f"{t:g}": score_relations(sweep_preds[(h, t)], truths, "three").to_dict() for t in sweep}
                    for h in heads}})
            if recall_out is None:
                categories = [names[k] for k in sorted(names)]
                recall, totals = category_recall(preds[heads[-1]], truths, categories)
                recall_out = {"measured": True, "source": f"executive eval perception --data {split_dir}",
                              "head": heads[-1], "score_threshold": threshold,
                              "default": round(max(0.01, float(np.mean([v for v in recall.values() if v is not None] or [1.0]))), 4),
                              # the planner reads probabilities in (0, 1]: a category never found counts as 1 %
                              "categories": {c: round(max(v, 0.01), 4) for c, v in recall.items() if v is not None},
                              # true category -> the other names the detector gave its objects, and how often
                              "confusion": {c: {o: round(v, 4) for o, v in row.items()} for c, row in
                                            category_confusion(preds[heads[-1]], truths, categories).items()},
                              "objects": totals}
            result["splits"].append(split)
        result["seconds"] = round(time.perf_counter() - started, 1)
        (args.out / "table1.json").write_text(json.dumps(result, indent=1))
        (args.out / "table1.md").write_text(_markdown(result))
        _plot(result, args.out / "table1.png")
        if recall_out is not None:
            (args.out / "category_recall.json").write_text(json.dumps(recall_out, indent=1))
        if sweep:
            (args.out / "threshold_sweep.json").write_text(json.dumps(swept, indent=1))
            (args.out / "threshold_sweep.md").write_text(_sweep_markdown(swept))
            print((args.out / "threshold_sweep.md").read_text())
        print((args.out / "table1.md").read_text())
        return 0
