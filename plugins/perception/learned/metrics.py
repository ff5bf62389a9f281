"""Relation metrics as VMRN's reference code defines them (OR, OP, IA), and mAP through pycocotools.

Matching: detections, best score first, are matched one-to-one to the not yet matched ground
truth of the **same category** with the highest IoU, if it exceeds 0.5.  Each unordered pair of
detections is one relation prediction; it is a true positive when both detections are matched
and the predicted relation equals the ground truth between their matches ("none" included),
otherwise a false positive.

* OR (object-pair recall) = sum TP / sum over images of N_gt (N_gt - 1) / 2
* OP (object-pair precision) = sum TP / (sum TP + sum FP)
* IA (image accuracy) = share of images where every object is found, no detection is
  unmatched, and every relation is right (TP = N_gt (N_gt - 1) / 2, no FP)

Relations are compared in a reading: ``five`` (op, oc, np, nc, none) or ``three``
(op, np -> parent; oc, nc -> child; none).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["ImageTruth", "ImagePrediction", "match_detections", "relation_counts", "RelationScore", "score_relations",
           "coco_map", "THREE_OF_FIVE", "category_confusion", "category_recall"]

THREE_OF_FIVE = np.array([0, 1, 0, 1, 2])  # PAIR_CLASSES index -> parent / child / none


@dataclass
class ImageTruth:
    boxes: np.ndarray  # (N, 4) x1 y1 x2 y2
    categories: list[str]
    pair_matrix: np.ndarray  # (N, N) PAIR_CLASSES index: "i is <c> of j"


@dataclass
class ImagePrediction:
    boxes: np.ndarray  # (M, 4)
    categories: list[str]
    scores: np.ndarray  # (M,)
    pair_labels: np.ndarray  # (M, M) PAIR_CLASSES index of the most likely relation "i is <c> of j"


def _iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    if len(a) == 0 or len(b) == 0:
        return np.zeros((len(a), len(b)))
    lt = np.maximum(a[:, None, :2], b[None, :, :2])
    rb = np.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = np.clip(rb - lt, 0, None).prod(axis=2)
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    return inter / np.maximum(area_a[:, None] + area_b[None, :] - inter, 1e-9)


def match_detections(pred: ImagePrediction, truth: ImageTruth, threshold: float = 0.5) -> np.ndarray:
    """For each detection the index of its ground truth, or -1 (greedy by score, same category, IoU > threshold)."""
    iou = _iou(np.asarray(pred.boxes, dtype=float).reshape(-1, 4), np.asarray(truth.boxes, dtype=float).reshape(-1, 4))
    match = np.full(len(pred.categories), -1, dtype=int)
    taken = np.zeros(len(truth.categories), dtype=bool)
    for d in np.argsort(-np.asarray(pred.scores, dtype=float), kind="stable"):
        best, best_iou = -1, threshold
        for g in range(len(truth.categories)):
            if taken[g] or truth.categories[g] != pred.categories[d]:
                continue
            if iou[d, g] > best_iou:
                best, best_iou = g, iou[d, g]
        if best >= 0:
            match[d] = best
            taken[best] = True
    return match


def _read(labels: np.ndarray, reading: str) -> np.ndarray:
    return THREE_OF_FIVE[labels] if reading == "three" else labels


def relation_counts(pred: ImagePrediction, truth: ImageTruth, reading: str = "five") -> dict:
    """TP, FP, ground-truth pairs and whether the image is all right, for one image."""
    if reading not in ("five", "three"):
        raise ValueError(f"unknown reading {reading!r}")
    match = match_detections(pred, truth)
    m, n = len(pred.categories), len(truth.categories)
    tp = fp = 0
    pl = _read(np.asarray(pred.pair_labels, dtype=int).reshape(m, m), reading) if m else np.zeros((0, 0), int)
    gl = _read(np.asarray(truth.pair_matrix, dtype=int).reshape(n, n), reading) if n else np.zeros((0, 0), int)
    for a in range(m):
        for b in range(a + 1, m):
            ga, gb = match[a], match[b]
            if ga >= 0 and gb >= 0 and pl[a, b] == gl[ga, gb]:
                tp += 1
            else:
                fp += 1
    gt_pairs = n * (n - 1) // 2
    all_found = bool(np.all(np.isin(np.arange(n), match))) and bool(np.all(match >= 0))
    return {"tp": tp, "fp": fp, "gt_pairs": gt_pairs, "objects": n,
            "image_right": all_found and fp == 0 and tp == gt_pairs}


@dataclass
class RelationScore:
    OR: float
    OP: float
    IA: float
    images: int
    tp: int
    fp: int
    gt_pairs: int
    by_objects: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"OR": self.OR, "OP": self.OP, "IA": self.IA, "images": self.images, "tp": self.tp, "fp": self.fp,
                "gt_pairs": self.gt_pairs, "by_objects": self.by_objects}


OBJECT_BINS = ((1, 4), (5, 7), (8, 10), (11, 99))


def score_relations(preds: list[ImagePrediction], truths: list[ImageTruth], reading: str = "five") -> RelationScore:
    """OR, OP, IA (percent) over images, and IA / OR / OP per bin of ground-truth object count."""
    counts = [relation_counts(p, t, reading) for p, t in zip(preds, truths)]

    def summary(rows: list[dict]) -> tuple[float, float, float, int, int, int]:
        tp = sum(r["tp"] for r in rows)
        fp = sum(r["fp"] for r in rows)
        gt = sum(r["gt_pairs"] for r in rows)
        ia = 100.0 * sum(r["image_right"] for r in rows) / len(rows) if rows else 0.0
        return 100.0 * tp / max(gt, 1), 100.0 * tp / max(tp + fp, 1), ia, tp, fp, gt

    OR, OP, IA, tp, fp, gt = summary(counts)
    bins = {}
    for low, high in OBJECT_BINS:
        rows = [r for r in counts if low <= r["objects"] <= high]
        if rows:
            b = summary(rows)
            bins[f"{low}-{high}" if high < 99 else f"{low}+"] = {"images": len(rows), "OR": b[0], "OP": b[1], "IA": b[2]}
    return RelationScore(OR, OP, IA, len(counts), tp, fp, gt, bins)


def category_recall(preds: list[ImagePrediction], truths: list[ImageTruth], categories: list[str]) -> dict:
    """Per category: the share of ground-truth objects a detection matched (the planner's observation model)."""
    found = {c: 0 for c in categories}
    total = {c: 0 for c in categories}
    for p, t in zip(preds, truths):
        match = match_detections(p, t)
        hit = set(int(g) for g in match if g >= 0)
        for g, c in enumerate(t.categories):
            total[c] += 1
            found[c] += g in hit
    return {c: (found[c] / total[c] if total[c] else None) for c in categories}, total


def category_confusion(preds: list[ImagePrediction], truths: list[ImageTruth], categories: list[str],
                       threshold: float = 0.5) -> dict[str, dict[str, float]]:
    """Per true category: the share of its objects that no detection of their own category matched
    but one of another category boxed (IoU > ``threshold``, the best such detection not matched
    itself), by that category; only the confusions that occurred.  A mug the detector calls a cup
    is this, not a miss: the target tracking may follow it under the other name."""
    counts: dict[str, dict[str, int]] = {}
    total = {c: 0 for c in categories}
    for p, t in zip(preds, truths):
        match = match_detections(p, t, threshold)
        hit = {int(g) for g in match if g >= 0}
        free = [d for d in range(len(p.categories)) if match[d] < 0]
        iou = _iou(np.asarray(t.boxes, dtype=float).reshape(-1, 4), np.asarray(p.boxes, dtype=float).reshape(-1, 4))
        for g, c in enumerate(t.categories):
            total[c] += 1
            if g in hit:
                continue
            others = [d for d in free if p.categories[d] != c and iou[g, d] > threshold]
            if others:
                d = max(others, key=lambda k: iou[g, k])
                free.remove(d)
                counts.setdefault(c, {}).setdefault(p.categories[d], 0)
                counts[c][p.categories[d]] += 1
    return {c: {other: n / total[c] for other, n in sorted(row.items())} for c, row in counts.items() if total[c]}


def coco_map(annotation_file: str, detections: list[dict]) -> dict:
    """mAP at IoU 0.5 and COCO mAP (0.5:0.95), percent, through pycocotools; per-category AP50 too.

    ``detections``: COCO result dicts (image_id, category_id, bbox x y w h, score).
    """
    import contextlib
    import io

    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    with contextlib.redirect_stdout(io.StringIO()):
        gt = COCO(annotation_file)
        if not detections:
            return {"mAP50": 0.0, "mAP": 0.0, "per_category_AP50": {}}
        dt = gt.loadRes(detections)
        ev = COCOeval(gt, dt, "bbox")
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    precision = ev.eval["precision"]  # (iou, recall, category, area, max dets)
    per_category = {}
    for k, cat_id in enumerate(ev.params.catIds):
        p = precision[0, :, k, 0, -1]
        p = p[p > -1]
        per_category[gt.cats[cat_id]["name"]] = float(100.0 * p.mean()) if len(p) else None
    return {"mAP50": float(100.0 * ev.stats[1]), "mAP": float(100.0 * ev.stats[0]), "per_category_AP50": per_category}
