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

The levels' calibration against the paper's Table I and its HSRN table-clearing number is
:mod:`experiments.noise_calibration` (``python -m experiments.noise_calibration`` prints it);
docs/results.md holds its table.  ``none`` is the true scene, certain (``pair_probs`` null).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from executive.messages import PairProbs, Relation, SceneGraph, SceneObject

__all__ = ["NoiseLevel", "NOISE_LEVELS", "NONE", "observe", "true_pair_classes", "FLIP", "SWAP"]

OP, OC, NP, NC, NONE = range(5)
FLIP = {OP: NP, NP: OP, OC: NC, NC: OC}
SWAP = {OP: OC, OC: OP, NP: NC, NC: NP, NONE: NONE}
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
