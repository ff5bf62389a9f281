"""How the perception noise levels were calibrated: Table I metrics and the HSRN TC number.

Calibration (fixed from perception alone, never from hsrn_pomdp's results), on the calibration
set (400 generated scenes of 8-12 objects, the paper's REGRAD-v2 range, seed 123):

- OR, OP and IA (:func:`measured_metrics`, as docs/design.md 5.1 defines them: every unordered
  detected pair one prediction, ``none`` included; detections matched by category and
  IoU > 0.5, which here fails only for mislocalised boxes) each within 1.5 points of the paper's
  Table I row;
- for ``moderate`` also the one number of the paper's Table II that measures the same perception
  and no planner of ours: the HSRN row on table clearing, AR_w 90.81 (:func:`greedy_tc_rationality`,
  hsrn_greedy in the closed loop of :mod:`.rollout`).  With every object a target the greedy
  rule *is* the principle on a certain SRT (100 % at ``none``), so that number is the share of
  scenes whose support structure the paper's HSRN perceived well enough, every re-observation
  included.  Table I alone cannot say which pairs are wrong: OR and IA count a mislocalised box
  (IoU < 0.5) as wrong on every pair of that object, and spreading the same OR/IA loss over the
  relations instead (``moderate_table1``, the earlier calibration: mislocalised objects get
  noisy relations too) leaves hsrn_greedy at 41.5 % on table clearing, far from the paper's 90.81.
  So in ``moderate`` most of the Table I loss is detection (mislocalised boxes, whose relations the
  network still reads as on a clean box: ``mislocalised_scale`` 1) and the relation noise is what
  the TC number allows.

``moderate`` = HSRN (72.84 / 73.53 / 26.85, TC 90.81), ``heavy`` = VMRN on Table I only
(66.78 / 65.82 / 21.40; the paper has no perception-only decision number for VMRN, so heavy keeps
the relation-spread form of ``moderate_table1``; our detections are the true objects minus missed
or mislocalised ones, never extra ones, so OP >= OR here while VMRN's OP is 1 point below its OR).
``light`` is clearly better than the paper.  ``missed_detection`` sets the OP - OR gap (missed
objects drop predictions and ground-truth pairs alike only in OR).  ``python -m
experiments.noise_calibration`` prints each level's figures; docs/results.md ("Perception noise
levels") holds the table.
"""

from __future__ import annotations

import numpy as np

from executive.messages import SceneGraph
from plugins.perception.noise import FLIP, NOISE_LEVELS, NONE, SWAP, NoiseLevel, observe, true_pair_classes
from plugins.planners.hsrn_greedy import HsrnGreedyPlanner

from .rollout import closed_loop
from .scene_generator import generate_scenes

__all__ = ["PAPER_TABLE_I", "PAPER_HSRN_TC_AR_W", "corruption_rates", "match_detections", "perception_metrics",
           "measured_metrics", "greedy_tc_rationality"]

# Paper Table I, percent (REGRAD-v2, 8-12 objects per image): the calibration targets.
PAPER_TABLE_I = {
    "VMRN": {"OR": 66.78, "OP": 65.82, "IA": 21.40},
    "HSRN": {"OR": 72.84, "OP": 73.53, "IA": 26.85},
}

# Paper Table II, HSRN row, table clearing, AR_w (%): the perception-only decision number.
PAPER_HSRN_TC_AR_W = 90.81


def _iou(a, b) -> float:
    if a is None or b is None:
        return 1.0  # without boxes, a detection of the right category matches
    w = min(a[2], b[2]) - max(a[0], b[0])
    h = min(a[3], b[3]) - max(a[1], b[1])
    if w <= 0 or h <= 0:
        return 0.0
    inter = w * h
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union


def match_detections(truth: SceneGraph, observed: SceneGraph) -> list[int | None]:
    """docs/design.md 5.1: detections (by descending score) matched greedily, one-to-one, to ground truth
    of the same category with IoU > 0.5; the matched truth index of each detection, or None."""
    order = sorted(range(len(observed.objects)), key=lambda a: -observed.objects[a].score)
    taken: set[int] = set()
    out: list[int | None] = [None] * len(observed.objects)
    for a in order:
        d = observed.objects[a]
        best, best_iou = None, 0.5
        for k, g in enumerate(truth.objects):
            if k in taken or g.category != d.category:
                continue
            iou = _iou(d.bbox, g.bbox)
            if iou > best_iou:
                best, best_iou = k, iou
        if best is not None:
            taken.add(best)
            out[a] = best
    return out


def perception_metrics(pairs) -> dict:
    """OR / OP / IA of (true, observed) SceneGraphs as docs/design.md 5.1 (VMRN's reference code)
    defines them: every unordered detected pair is one prediction, ``none`` included; a true
    positive when both detections matched and the predicted class (the argmax) is the true class
    of the matched pair.  OR = TP / sum N_gt (N_gt - 1) / 2, OP = TP / predictions, IA = share of
    images with no false positive and every ground-truth pair recalled."""
    tp = gt = pred = images_right = 0
    for truth, observed in pairs:
        classes = true_pair_classes(truth)
        seen = true_pair_classes(observed)
        match = match_detections(truth, observed)
        n, m = len(truth.objects), len(observed.objects)
        right = 0
        for a in range(m):
            for b in range(a + 1, m):
                if match[a] is not None and match[b] is not None:
                    right += int(seen[a, b]) == int(classes[match[a], match[b]])
        tp += right
        gt += n * (n - 1) // 2
        pred += m * (m - 1) // 2
        images_right += right == n * (n - 1) // 2 and right == m * (m - 1) // 2
    return {"OR": tp / max(gt, 1), "OP": tp / max(pred, 1), "IA": images_right / max(len(pairs), 1)}


def measured_metrics(level: NoiseLevel, scenes: int = 400, seed: int = 123) -> dict:
    """OR / OP / IA of ``level`` on the calibration set: ``scenes`` generated scenes of 8-12
    objects (REGRAD-v2's range), observation k drawn from stream ``[seed, k, 7]``."""
    truth = generate_scenes(scenes, seed=seed, min_objects=8, max_objects=12)
    return perception_metrics([(s, observe(s, level, np.random.default_rng([seed, k, 7]))) for k, s in enumerate(truth)])


def greedy_tc_rationality(level: NoiseLevel, scenes: int = 400, seed: int = 123) -> float:
    """AR_w (%) of hsrn_greedy on table clearing in the closed loop, on the calibration set; the
    paper's HSRN row reports 90.81 for its perception."""
    planner = HsrnGreedyPlanner()
    truth = generate_scenes(scenes, seed=seed, min_objects=8, max_objects=12)
    ok = sum(closed_loop(planner, s, tuple(s.ids), level, np.random.default_rng([seed, k, 11])).aos_ok
             for k, s in enumerate(truth))
    return 100.0 * ok / max(len(truth), 1)


def corruption_rates(scenes, level: NoiseLevel, seed: int = 0) -> dict:
    """Measured argmax error rates of ``level`` on ``scenes`` (what the docs promise)."""
    counts = {"related": 0, "flipped": 0, "missed": 0, "reversed": 0, "unrelated": 0, "phantom": 0,
              "objects": 0, "missed_detections": 0, "images": 0, "image_all_right": 0}
    for k, scene in enumerate(scenes):
        rng = np.random.default_rng([seed, k, 7])
        obs = observe(scene, level, rng)
        truth = true_pair_classes(scene)
        index = {o.id: i for i, o in enumerate(scene.objects)}
        seen = true_pair_classes(obs)
        ids = [o.id for o in obs.objects]
        counts["objects"] += len(scene.objects)
        counts["missed_detections"] += len(scene.objects) - len(ids)
        wrong = len(ids) != len(scene.objects)
        for a in range(len(ids)):
            for b in range(a + 1, len(ids)):
                t, s = int(truth[index[ids[a]], index[ids[b]]]), int(seen[a, b])
                if t == NONE:
                    counts["unrelated"] += 1
                    counts["phantom"] += s != NONE
                else:
                    counts["related"] += 1
                    counts["flipped"] += s == FLIP[t]
                    counts["missed"] += s == NONE
                    counts["reversed"] += s in (SWAP[t], FLIP[SWAP[t]])
                wrong |= s != t
        counts["images"] += 1
        counts["image_all_right"] += not wrong
    related = max(counts["related"], 1)
    return {
        "flipped_stable_weak": counts["flipped"] / related,
        "missed_relation": counts["missed"] / related,
        "reversed_relation": counts["reversed"] / related,
        "phantom_relation": counts["phantom"] / max(counts["unrelated"], 1),
        "missed_detection": counts["missed_detections"] / max(counts["objects"], 1),
        "image_accuracy": counts["image_all_right"] / max(counts["images"], 1),
    }


if __name__ == "__main__":  # print the measured rates, Table I metrics and the TC number of every level
    scenes = generate_scenes(400, seed=123, min_objects=8, max_objects=12)
    print("paper: " + "; ".join(f"{k} OR {v['OR']:.2f} OP {v['OP']:.2f} IA {v['IA']:.2f}" for k, v in PAPER_TABLE_I.items())
          + f"; HSRN TC AR_w {PAPER_HSRN_TC_AR_W:.2f}")
    for name, lvl in NOISE_LEVELS.items():
        if lvl.certain:
            continue
        metrics = measured_metrics(lvl)
        rates = corruption_rates(scenes, lvl)
        print(f"{name:21s} OR {100 * metrics['OR']:6.2f}  OP {100 * metrics['OP']:6.2f}  IA {100 * metrics['IA']:6.2f}  "
              f"TC {greedy_tc_rationality(lvl):6.2f}  "
              + "  ".join(f"{k} {100 * v:.1f}%" for k, v in rates.items()), flush=True)
