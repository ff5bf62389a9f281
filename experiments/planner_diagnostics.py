"""Why does a planner miss the reference AOS under noise?  A classification of every miss.

    .venv/bin/python -m experiments.planner_diagnostics [--scenes 150] [--seed 0] [--level moderate]
                                                     [--planner hsrn_pomdp] [--x 0.1]

Same scenes, tasks and observations as ``executive eval planners`` (same seeds).  Every task
whose planned AOS differs from the reference AOS (AR_w miss) gets exactly one category, tested
in this order:

- ``d_missed_detection``: an object of the true U (targets and what lies above them) or a
  supporter of one was not detected.  The reference is computed on the true scene, which the
  planner cannot see: an inconsistency of the evaluation, not of the planner;
- ``a_deviation``: the planner, given the *true* scene (certain), also misses the reference,
  an ideal robot does not, and the noisy plan has the same AOS as the true-scene plan: the
  deliberate capability deviation (plate case, paper V-B), counted apart;
- ``b_confident_error``: replacing the pairs whose argmax is wrong *and* whose probability on the
  true class is below ``x`` by the truth makes the planner succeed: the observation was wrong
  with confidence, no planner could know;
- ``c_planner``: the rest.  The belief held enough (every wrong argmax still gave the truth at
  least ``x``, or it is a deviation the noise pushed the other way); a better decision rule could
  have got it.  Sub-counts: ``c_argmax_right`` (no relevant argmax error at all) and
  ``c_uncertain`` (argmax wrong but the truth had >= x).

Also printed: how confident the noise model is when its argmax is wrong (probability on the
truth), OR / OP / IA of the observations as docs/design.md 5.1 defines them (all unordered pairs,
``none`` included) and over related pairs only, and the closed-loop success (see
:func:`experiments.rollout.closed_loop`).
"""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np

from executive.messages import PairProbs, Relation, SceneGraph

from plugins.perception.noise import NOISE_LEVELS, NONE, observe, true_pair_classes
from plugins.planners.hsrn_greedy import HsrnGreedyPlanner
from plugins.planners.hsrn_pomdp import HsrnPomdpPlanner
from plugins.planners.principle import StackingRelationTree, action_object_set, chain_aos, relevant_set
from plugins.planners.traversal import TraversalPlanner
from plugins.robots.sapien_ur5e import CAPABILITIES_FILE as UR5E_CAPABILITIES

from .noise_calibration import perception_metrics as noise_metrics
from .planner_table import tasks_for_scene
from .rollout import closed_loop
from .scene_generator import generate_scenes

__all__ = ["classify_misses", "perception_metrics", "with_truth_on"]

_SWAP_INDEX = np.array([1, 0, 3, 2, 4])


def _planner(name: str):
    if name == "hsrn_pomdp":
        return HsrnPomdpPlanner(success_rates_file=str(UR5E_CAPABILITIES))
    return {"traversal": TraversalPlanner, "hsrn_greedy": HsrnGreedyPlanner}[name]()


def with_truth_on(truth: SceneGraph, observed: SceneGraph, pairs) -> SceneGraph:
    """``observed`` with the pair distributions of ``pairs`` (index pairs of ``observed``) set to
    the true class (one-hot, floored), relations re-read as the argmax."""
    classes = true_pair_classes(truth)
    index = {o.id: k for k, o in enumerate(truth.objects)}
    probs = np.array(observed.pair_probs.probs, dtype=np.float64)
    for a, b in pairs:
        t = int(classes[index[observed.objects[a].id], index[observed.objects[b].id]])
        row = np.full(5, 1e-6)
        row[t] = 1.0
        row /= row.sum()
        probs[a, b] = row
        probs[b, a] = row[_SWAP_INDEX]
    return _rebuild(observed, probs)


def _rebuild(observed: SceneGraph, probs: np.ndarray) -> SceneGraph:
    m = len(observed.objects)
    relations = []
    for a in range(m):
        for b in range(a + 1, m):
            best = int(np.argmax(probs[a, b]))
            ia, ib = observed.objects[a].id, observed.objects[b].id
            if best in (0, 2):
                relations.append(Relation(ia, ib, "stable" if best == 2 else "weak"))
            elif best in (1, 3):
                relations.append(Relation(ib, ia, "stable" if best == 3 else "weak"))
    probs.setflags(write=False)
    return SceneGraph(objects=observed.objects, relations=tuple(relations), pair_probs=PairProbs(probs=probs))


def _pair_errors(truth: SceneGraph, observed: SceneGraph):
    """[(a, b, p_truth)] for observed index pairs whose argmax is not the true class."""
    if observed.pair_probs is None:
        return []
    classes = true_pair_classes(truth)
    index = {o.id: k for k, o in enumerate(truth.objects)}
    probs = observed.pair_probs.probs
    out = []
    m = len(observed.objects)
    for a in range(m):
        for b in range(a + 1, m):
            t = int(classes[index[observed.objects[a].id], index[observed.objects[b].id]])
            if int(np.argmax(probs[a, b])) != t:
                out.append((a, b, float(probs[a, b, t])))
    return out


def sampled_aos(observed: SceneGraph, targets, samples: int = 100, seed: int = 0) -> Counter:
    """Belief mass of each AOS: SRTs sampled pair by pair from ``pair_probs`` (the factored
    belief), the principle's AOS of each.  The most frequent AOS is the AR_w-optimal choice
    of a planner that trusts the belief and ignores the robot's capabilities."""
    probs = observed.pair_probs.probs
    ids = observed.ids
    m = len(ids)
    rng = np.random.default_rng(seed)
    upper = [(a, b) for a in range(m) for b in range(a + 1, m)]
    out: Counter = Counter()
    if not upper:
        srt = StackingRelationTree(ids, {}, {})
        out[frozenset(action_object_set(srt, targets).items())] = samples
        return out
    cum = np.cumsum(np.array([probs[a, b] for a, b in upper]), axis=1)
    draws = rng.random((samples, len(upper)))
    for k in range(samples):
        cls = (draws[k][:, None] > cum).sum(axis=1)
        edges = {}
        for (a, b), c in zip(upper, cls):
            if c == 0 or c == 2:
                edges[(ids[a], ids[b])] = "stable" if c == 2 else "weak"
            elif c == 1 or c == 3:
                edges[(ids[b], ids[a])] = "stable" if c == 3 else "weak"
        srt = StackingRelationTree(ids, edges, {})
        out[frozenset(action_object_set(srt, targets).items())] += 1
    return out


def perception_metrics(pairs) -> dict:
    """OR / OP / IA (docs/design.md 5.1: all unordered pairs, none included; detections matched by
    category and IoU > 0.5, so a mislocalised box is unmatched; ``*_by_id``: matched by id) and the same recall/precision over related pairs only."""
    tp = gt = pred = 0
    rel_tp = rel_gt = rel_pred = 0
    images_right = 0
    for truth, observed in pairs:
        classes = true_pair_classes(truth)
        index = {o.id: k for k, o in enumerate(truth.objects)}
        seen = true_pair_classes(observed)
        n = len(truth.objects)
        gt += n * (n - 1) // 2
        rel_gt += len(truth.relations)
        m = len(observed.objects)
        right = 0
        for a in range(m):
            for b in range(a + 1, m):
                t = int(classes[index[observed.objects[a].id], index[observed.objects[b].id]])
                s = int(seen[a, b])
                pred += 1
                right += s == t
                if s != NONE:
                    rel_pred += 1
                    rel_tp += s == t
        tp += right
        images_right += m == n and right == n * (n - 1) // 2
    matched = noise_metrics(pairs)  # docs/design.md 5.1 with detection matching (category, IoU > 0.5)
    return {
        "OR": matched["OR"],
        "OP": matched["OP"],
        "IA": matched["IA"],
        "OR_by_id": tp / max(gt, 1),
        "IA_by_id": images_right / max(len(pairs), 1),
        "OR_related": rel_tp / max(rel_gt, 1),
        "OP_related": rel_tp / max(rel_pred, 1),
    }


def confidence_when_wrong(pairs) -> dict:
    """How much probability the observation leaves on the truth when its argmax is wrong."""
    values = [p for truth, observed in pairs for _, _, p in _pair_errors(truth, observed)]
    if not values:
        return {"errors": 0}
    v = np.array(values)
    return {"errors": len(v), "mean_p_truth": float(v.mean()), "median_p_truth": float(np.median(v)),
            "share_below_0.1": float(np.mean(v < 0.1)), "share_below_0.2": float(np.mean(v < 0.2))}


def classify_misses(scenes: int = 150, seed: int = 0, level: str = "moderate", planner_name: str = "hsrn_pomdp",
                    x: float = 0.1, closed: bool = False, samples: int = 100) -> dict:
    generated = generate_scenes(scenes, seed, 3, 12)
    lvl = NOISE_LEVELS[level]
    level_index = list(NOISE_LEVELS).index(level) if lvl.stream is None else lvl.stream  # the evaluation's stream
    planner = _planner(planner_name)
    ideal = HsrnPomdpPlanner(ideal_robot=True) if planner_name == "hsrn_pomdp" else planner
    counts = {k: Counter() for k in ("ST", "MT", "TC")}
    totals = Counter()
    rational = Counter()
    closed_counts = Counter()
    pairs = []
    examples: dict[str, list] = {}
    for k, truth in enumerate(generated):
        observed = observe(truth, lvl, np.random.default_rng([seed, k, 2, level_index]))
        pairs.append((truth, observed))
        srt = StackingRelationTree.from_scene(truth)
        detected = set(observed.ids)
        errors = _pair_errors(truth, observed)
        rng = np.random.default_rng([seed, k, 1])
        for task_index, task in enumerate(tasks_for_scene(truth, rng)):
            totals[task.kind] += 1
            reference = action_object_set(srt, task.targets)
            given = tuple(t for t in task.targets if t in detected)
            chain = planner.plan(observed, given).chain if given else ()
            true_plan = planner.plan(truth, task.targets).chain
            is_dev = chain_aos(true_plan) != reference and chain_aos(ideal.plan(truth, task.targets).chain) == reference
            totals[task.kind + "_dev"] += is_dev
            if closed:
                # as in the evaluation: a task begins, so a belief-tracking planner tracks its looks
                # (a planner of its own, so that the one-shot analysis below stays memoryless)
                looping = _planner(planner_name)
                looping.begin_task()
                first = looping.plan(observed, given).chain if given else None
                res = closed_loop(looping, truth, task.targets, lvl, np.random.default_rng([seed, k, task_index, 3]),
                                  first_observation=observed, first_chain=first)
                closed_counts[task.kind + "_aos"] += res.aos_ok
                closed_counts[task.kind + "_task"] += res.task_ok
            if observed.pair_probs is not None and given and samples:
                mass = sampled_aos(observed, given, samples)
                totals[task.kind + "_oracle"] += mass.most_common(1)[0][0] == frozenset(reference.items())
            if chain_aos(chain) == reference:
                rational[task.kind] += 1
                rational[task.kind + "_nondev"] += not is_dev
                continue
            u = relevant_set(srt, task.targets)
            touching = u | {p for c in u for p in srt.parents(c)}
            if touching - detected:
                cat = "d_missed_detection"
            elif is_dev and chain_aos(chain) == chain_aos(true_plan):
                cat = "a_deviation"
            else:
                confident = [(a, b) for a, b, p in errors if p < x]
                fixed = with_truth_on(truth, observed, confident) if confident else None
                if fixed is not None and chain_aos(planner.plan(fixed, given).chain) == reference:
                    cat = "b_confident_error"
                else:
                    mass = sampled_aos(observed, given, samples)
                    ref_mass = mass[frozenset(reference.items())] / samples
                    mode_mass = mass.most_common(1)[0][1] / samples
                    if ref_mass < x:
                        cat = "b_belief_against"  # the belief gives the reference AOS < x
                    else:
                        cat = "c_planner"
                        sub = "c_ref_is_belief_mode" if ref_mass >= mode_mass else "c_ref_plausible"
                        counts[task.kind][sub] += 1
                        examples.setdefault(sub, []).append((k, task_index, task.kind, round(ref_mass, 2)))
            counts[task.kind][cat] += 1
    return {"counts": counts, "totals": totals, "rational": rational, "closed": closed_counts,
            "perception": perception_metrics(pairs), "confidence": confidence_when_wrong(pairs),
            "examples": examples}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=150)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--level", default="moderate", choices=list(NOISE_LEVELS))
    parser.add_argument("--planner", default="hsrn_pomdp", choices=["traversal", "hsrn_greedy", "hsrn_pomdp"])
    parser.add_argument("--x", type=float, default=0.1, help="'confident' = probability on the truth below x")
    parser.add_argument("--closed-loop", action="store_true")
    parser.add_argument("--examples", action="store_true")
    args = parser.parse_args()
    r = classify_misses(args.scenes, args.seed, args.level, args.planner, args.x, args.closed_loop)
    print(f"{args.planner} at {args.level}, {args.scenes} scenes, seed {args.seed}, x = {args.x}")
    for kind in ("ST", "MT", "TC"):
        n = r["totals"][kind]
        dev = r["totals"][kind + "_dev"]
        line = (f"{kind}: tasks {n}, AR_w {100 * r['rational'][kind] / n:.2f}, "
                f"AR_w excl. deviation tasks {100 * r['rational'][kind + '_nondev'] / max(n - dev, 1):.2f} "
                f"({dev} deviation tasks); misses " + ", ".join(f"{c} {v}" for c, v in sorted(r["counts"][kind].items())))
        line += f"; belief-mode AOS oracle AR_w {100 * r['totals'][kind + '_oracle'] / n:.2f}"
        if args.closed_loop:
            line += f"; closed loop AOS {100 * r['closed'][kind + '_aos'] / n:.2f}, task {100 * r['closed'][kind + '_task'] / n:.2f}"
        print(line)
    print("perception:", ", ".join(f"{k} {100 * v:.2f}%" for k, v in r["perception"].items()))
    print("argmax wrong -> probability on the truth:", r["confidence"])
    if args.examples:
        for key, v in r["examples"].items():
            print(key, v[:30])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
