"""Perception noise: what a relation network would report for a true scene.

A *calibrated* network: for each unordered pair {i, j} with true class t (seen from i: op,
oc, np, nc or none) the network receives noisy evidence ``z = mu[t] + N(0, I)`` in a small
feature space whose axes separate direction (parent / child), relatedness (support or none)
and kind (stable / weak), and reports the Bayes posterior over the five classes::

    mu[op] = (+d, r, -k)   mu[np] = (+d, r, +k)   mu[none] = (0, 0, 0)
    mu[oc] = (-d, r, -k)   mu[nc] = (-d, r, +k)       d = sep_direction / 2, r = sep_relation,
                                                      k = sep_kind / 2
    P(c | z) ~ prior_c * exp(-|z - mu[c]|^2 / 2) ** (1 / temperature)

so the argmax is sometimes wrong -- flipped stable/weak (small ``sep_kind``), missed and
phantom relations (small ``sep_relation``), reversed parent/child (small ``sep_direction``) --
and then, as far as the evidence allows, the probabilities say so.  The prior is the class
frequency of near pairs (overlapping boxes) or far pairs in generated scenes; temperature 1 is
a calibrated network, below 1 an over-confident one.  Each object is missed by the detector
with probability ``missed_detection`` (it disappears with its relations); detection scores are
Beta-distributed around ``score_mean``.  ``relations`` of the observation is the most likely
SRT, the per-pair argmax; ``P[j, i]`` is the class-swapped ``P[i, j]``.

Two models share that evidence/posterior step:

- ``independent`` (the earlier model): every pair of every image draws its evidence with the
  same separations; errors are independent per pair.  Calibrated on IA only, so its OR / OP
  (all pairs) are far above the paper's.  Kept as ``independent_light`` / ``independent_moderate``
  / ``independent_heavy`` (same parameters and random streams as the former light / moderate /
  heavy, so earlier numbers stay reproducible).
- ``hierarchical`` (the default levels): errors are concentrated, as a real network's are.
  Each image is *clean* with probability ``clean_images`` (separations as given) or *hard*: its
  separations are multiplied by ``hard_scale * exp(hard_spread * N(0, 1))`` (a per-image
  latent: clutter, lighting, occlusion), and each of its detections is *mislocalised* with
  probability ``mislocalised`` (box grown so that IoU < 0.5 with the object: an unmatched
  detection under docs/design.md 5.1; every pair with such an object gets a further
  ``mislocalised_scale``: its RoI features are off, so all its relations are noisy together --
  correlated pair errors through a per-object latent).  Pairs with overlapping boxes
  (touching / stacked, geometrically ambiguous) get ``near_scale``; far pairs keep the far prior
  and are hardly ever wrong.  The posterior uses the pair's scaled class means: the network
  sees how ambiguous its input is, so the probabilities stay calibrated (a wrong argmax leaves
  the truth the mass the evidence warrants).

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
plugins.planners.noise`` prints (400 scenes, 8-12 objects, seed 123; TC: hsrn_greedy AR_w on
table clearing, closed loop):

=====================  ======  ======  ======  ======  =======  ======  ========  =======
level                  OR      OP      IA      TC      flipped  missed  reversed  phantom
=====================  ======  ======  ======  ======  =======  ======  ========  =======
light                  88.44   89.36   62.25   97.00     0.1 %   0.0 %    0.4 %    0.0 %
moderate               72.56   73.32   27.75   91.50     0.4 %   0.3 %    0.8 %    0.0 %
heavy                  65.50   66.08   21.50   38.50     7.5 %  12.4 %    6.2 %    1.4 %
moderate_table1        73.23   74.00   26.75   41.50     6.7 %   8.1 %    3.1 %    0.9 %
light_table1           94.38   94.83   51.75   66.50     5.0 %   2.7 %    0.6 %    0.4 %
independent_moderate   93.20   97.83   33.25   50.00    10.2 %   4.3 %    0.8 %    0.7 %
independent_light      97.27   99.30   65.75   74.00     5.1 %   1.3 %    0.1 %    0.2 %
independent_heavy      86.58   95.95   11.25   32.75    12.6 %   9.3 %    2.3 %    1.3 %
paper HSRN             72.84   73.53   26.85   90.81
paper VMRN             66.78   65.82   21.40
=====================  ======  ======  ======  ======  =======  ======  ========  =======

(flipped / missed / reversed: argmax errors as a share of true relations; phantom: share of
unrelated pairs, from :func:`corruption_rates`, seed 0; they ignore mislocalised boxes.)  The
calibration holds for the paper's 8-12-object range; on the evaluation's 3-12-object scenes the
same levels give other values (``python -m plugins.planners.diagnostics`` prints them).  ``none``
is the true scene, certain (``pair_probs`` null).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from executive.messages import PairProbs, Relation, SceneGraph, SceneObject

__all__ = ["NoiseLevel", "NOISE_LEVELS", "PAPER_TABLE_I", "PAPER_HSRN_TC_AR_W", "observe", "true_pair_classes",
           "corruption_rates", "match_detections", "perception_metrics", "measured_metrics", "greedy_tc_rationality"]

OP, OC, NP, NC, NONE = range(5)
_FLIP = {OP: NP, NP: OP, OC: NC, NC: OC}
_SWAP = {OP: OC, OC: OP, NP: NC, NC: NP, NONE: NONE}
_SWAP_INDEX = np.array([OC, OP, NC, NP, NONE])


@dataclass(frozen=True)
class NoiseLevel:
    name: str
    sep_direction: float = 8.0
    sep_relation: float = 8.0
    sep_kind: float = 8.0
    temperature: float = 1.0
    missed_detection: float = 0.0
    score_mean: float = 0.97
    certain: bool = False  # the truth itself, without pair_probs
    # -- the hierarchical model (``model="hierarchical"``); ignored by "independent"
    model: str = "independent"
    clean_images: float = 1.0  # share of images without extra difficulty
    hard_scale: float = 1.0  # median separation multiplier of a hard image
    hard_spread: float = 0.0  # log-normal sigma of that multiplier across hard images
    near_scale: float = 1.0  # separation multiplier of pairs whose boxes overlap (ambiguous geometry)
    mislocalised: float = 0.0  # per object of a hard image: box off (IoU < 0.5), an unmatched detection
    mislocalised_scale: float = 1.0  # separation multiplier of every pair with a mislocalised object
    stream: int | None = None  # random stream index in the evaluation (keeps old numbers reproducible)

    def to_dict(self) -> dict:
        return asdict(self)


NOISE_LEVELS: dict[str, NoiseLevel] = {
    "none": NoiseLevel("none", certain=True, score_mean=1.0, stream=0),
    "light": NoiseLevel("light", model="hierarchical", sep_direction=7.0, sep_relation=9.0, sep_kind=9.0,
                        missed_detection=0.005, clean_images=0.40, hard_scale=0.9, hard_spread=0.2,
                        near_scale=0.85, mislocalised=0.10, mislocalised_scale=1.0, stream=6),
    "moderate": NoiseLevel("moderate", model="hierarchical", sep_direction=7.0, sep_relation=8.0, sep_kind=8.0,
                           missed_detection=0.005, clean_images=0.15, hard_scale=0.85, hard_spread=0.2,
                           near_scale=0.85, mislocalised=0.175, mislocalised_scale=1.0, stream=5),
    "heavy": NoiseLevel("heavy", model="hierarchical", sep_direction=7.0, sep_relation=3.6, sep_kind=3.6,
                        missed_detection=0.004, clean_images=0.28, hard_scale=0.6, hard_spread=0.2,
                        near_scale=0.85, mislocalised=0.29, mislocalised_scale=0.45, score_mean=0.93, stream=3),
    # The earlier calibration of moderate, on Table I only (relation noise spread over mislocalised
    # objects' pairs); same parameters and random stream as before, so its numbers stay reproducible.
    "moderate_table1": NoiseLevel("moderate_table1", model="hierarchical", sep_direction=7.0, sep_relation=3.6,
                                  sep_kind=3.6, missed_detection=0.005, clean_images=0.33, hard_scale=0.7,
                                  hard_spread=0.2, near_scale=0.85, mislocalised=0.23, mislocalised_scale=0.5,
                                  stream=2),
    "light_table1": NoiseLevel("light_table1", model="hierarchical", sep_direction=7.0, sep_relation=3.6, sep_kind=3.6,
                               missed_detection=0.002, clean_images=0.55, hard_scale=0.8, hard_spread=0.15,
                               near_scale=0.85, mislocalised=0.06, mislocalised_scale=0.6, stream=1),
    # The earlier model: independent errors per pair, every image alike (IA-calibrated only).
    "independent_moderate": NoiseLevel("independent_moderate", sep_direction=4.6, sep_relation=2.2, sep_kind=2.0,
                                       missed_detection=0.02, stream=2),
    "independent_light": NoiseLevel("independent_light", sep_direction=6.0, sep_relation=3.0, sep_kind=3.0,
                                    missed_detection=0.01, stream=1),
    "independent_heavy": NoiseLevel("independent_heavy", sep_direction=3.6, sep_relation=1.6, sep_kind=1.3,
                                    missed_detection=0.05, score_mean=0.93, stream=3),
}

# Paper Table I, percent (REGRAD-v2, 8-12 objects per image): the calibration targets.
PAPER_TABLE_I = {
    "VMRN": {"OR": 66.78, "OP": 65.82, "IA": 21.40},
    "HSRN": {"OR": 72.84, "OP": 73.53, "IA": 26.85},
}

# Paper Table II, HSRN row, table clearing, AR_w (%): the perception-only decision number.
PAPER_HSRN_TC_AR_W = 90.81

# Class frequencies (op, oc, np, nc, none) of ordered pairs in generated scenes, measured on
# 400 scenes: pairs whose boxes overlap, and pairs whose boxes do not (never related there;
# the small mass keeps a far relation possible).
PRIOR_NEAR = np.array([0.050, 0.050, 0.293, 0.293, 0.314])
PRIOR_FAR = np.array([0.0005, 0.0005, 0.0005, 0.0005, 0.998])
_AXES = np.array([[+1.0, 1.0, -1.0], [-1.0, 1.0, -1.0], [+1.0, 1.0, +1.0], [-1.0, 1.0, +1.0], [0.0, 0.0, 0.0]])


def _class_means(level: NoiseLevel) -> np.ndarray:
    return _AXES * np.array([level.sep_direction / 2.0, level.sep_relation, level.sep_kind / 2.0])


def true_pair_classes(scene: SceneGraph) -> np.ndarray:
    """``C[i, j]``: class of object i relative to j in ``scene`` (indices in objects order)."""
    n = len(scene.objects)
    index = {o.id: k for k, o in enumerate(scene.objects)}
    classes = np.full((n, n), NONE, dtype=np.int64)
    for r in scene.relations:
        p, c = index[r.parent], index[r.child]
        classes[p, c] = NP if r.kind == "stable" else OP
        classes[c, p] = NC if r.kind == "stable" else OC
    return classes


def _overlap(a, b) -> bool:
    if a is None or b is None:
        return True  # without boxes every pair counts as near
    return min(a[2], b[2]) > max(a[0], b[0]) and min(a[3], b[3]) > max(a[1], b[1])


def _posterior(t: int, prior: np.ndarray, means: np.ndarray, level: NoiseLevel, rng: np.random.Generator) -> np.ndarray:
    """Evidence ``z = means[t] + N(0, I)`` and the (tempered) Bayes posterior over the classes."""
    z = means[t] + rng.standard_normal(3)
    logits = (np.log(prior) - 0.5 * np.sum((z[None, :] - means) ** 2, axis=1)) / level.temperature
    row = np.exp(logits - logits.max())
    return row / row.sum()


def _mislocalise(bbox):
    """A box that no longer matches its object (IoU 1 / 4.84 < 0.5): grown around its centre."""
    if bbox is None:
        return None
    cx, cy = (bbox[0] + bbox[2]) / 2.0, (bbox[1] + bbox[3]) / 2.0
    hw, hh = 1.1 * (bbox[2] - bbox[0]), 1.1 * (bbox[3] - bbox[1])
    return (round(cx - hw, 1), round(cy - hh, 1), round(cx + hw, 1), round(cy + hh, 1))


def observe(scene: SceneGraph, level: NoiseLevel, rng: np.random.Generator) -> SceneGraph:
    """The observed SceneGraph for true ``scene``; detected objects keep their true ids."""
    if level.certain:
        return scene
    classes = true_pair_classes(scene)
    n = len(scene.objects)
    keep = [k for k in range(n) if rng.random() >= level.missed_detection]
    m = len(keep)
    probs = np.zeros((m, m, 5))
    means = _class_means(level)
    if level.model == "independent":
        off = [False] * m
        for a in range(m):
            for b in range(a + 1, m):
                i, j = keep[a], keep[b]
                prior = PRIOR_NEAR if _overlap(scene.objects[i].bbox, scene.objects[j].bbox) else PRIOR_FAR
                row = _posterior(int(classes[i, j]), prior, means, level, rng)
                probs[a, b] = row
                probs[b, a] = row[_SWAP_INDEX]
    elif level.model == "hierarchical":
        hard = rng.random() >= level.clean_images
        image = level.hard_scale * float(np.exp(level.hard_spread * rng.standard_normal())) if hard else 1.0
        off = [bool(hard and rng.random() < level.mislocalised) for _ in range(m)]
        for a in range(m):
            for b in range(a + 1, m):
                i, j = keep[a], keep[b]
                near = _overlap(scene.objects[i].bbox, scene.objects[j].bbox)
                scale = image * (level.near_scale if near else 1.0)
                if off[a] or off[b]:
                    scale *= level.mislocalised_scale
                # the network sees how ambiguous the pair is: its posterior uses the scaled means
                row = _posterior(int(classes[i, j]), PRIOR_NEAR if near else PRIOR_FAR, means * scale, level, rng)
                probs[a, b] = row
                probs[b, a] = row[_SWAP_INDEX]
    else:
        raise ValueError(f"unknown noise model {level.model!r}")
    # floor at 1e-12 and renormalise so that every row is a valid distribution on the wire
    probs = np.clip(probs, 1e-12, None)
    probs /= probs.sum(axis=2, keepdims=True)
    for a in range(m):
        probs[a, a] = np.array([0.0, 0.0, 0.0, 0.0, 1.0])
    objects = []
    for a, k in enumerate(keep):
        o = scene.objects[k]
        score = float(np.clip(rng.beta(40.0 * level.score_mean, 40.0 * (1.0 - level.score_mean)), 0.05, 1.0))
        bbox = _mislocalise(o.bbox) if off[a] else o.bbox
        objects.append(SceneObject(id=o.id, category=o.category, score=round(score, 4), bbox=bbox))
    relations = []
    for a in range(m):
        for b in range(a + 1, m):
            best = int(np.argmax(probs[a, b]))
            ia, ib = objects[a].id, objects[b].id
            if best in (OP, NP):
                relations.append(Relation(ia, ib, "stable" if best == NP else "weak"))
            elif best in (OC, NC):
                relations.append(Relation(ib, ia, "stable" if best == NC else "weak"))
    probs.setflags(write=False)
    return SceneGraph(objects=tuple(objects), relations=tuple(relations), pair_probs=PairProbs(probs=probs))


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
    from .scene_generator import generate_scenes

    truth = generate_scenes(scenes, seed=seed, min_objects=8, max_objects=12)
    return perception_metrics([(s, observe(s, level, np.random.default_rng([seed, k, 7]))) for k, s in enumerate(truth)])


def greedy_tc_rationality(level: NoiseLevel, scenes: int = 400, seed: int = 123) -> float:
    """AR_w (%) of hsrn_greedy on table clearing in the closed loop, on the calibration set; the
    paper's HSRN row reports 90.81 for its perception."""
    from .hsrn_greedy import HsrnGreedyPlanner
    from .rollout import closed_loop
    from .scene_generator import generate_scenes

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
                    counts["flipped"] += s == _FLIP[t]
                    counts["missed"] += s == NONE
                    counts["reversed"] += s in (_SWAP[t], _FLIP[_SWAP[t]])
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
    from .scene_generator import generate_scenes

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
