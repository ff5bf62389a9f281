"""``executive eval systems``: Table II on learned perception, the paper's comparison of whole systems.

The paper's Table II pairs each planner with the perception it was made for: VMRN with the
traversal planner, HSRN with hsrn_greedy and with hsrn_pomdp. Here each planner plans from the real
predictions of a learned head on a test split (the (true, observed) pairs that
``executive eval perception --pairs`` writes) and is judged against the true scene by the reference
principle (:mod:`experiments.planner_table`). Two protocols: one observation per task (the chain
planned from the image is executed as planned), and the paper's closed loop, where the planner looks
again after every grasp: the scene's next view, without the objects already removed (when the views
number the true objects alike; otherwise the first view again). The oracle rows (the planner given
the true scene) stay for comparison.

Writes under ``--out``: ``systems.json``, ``systems.md`` and ``systems.png``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from executive.plugins import Command

__all__ = ["EvalSystemsCommand", "SYSTEMS"]

# (row name, perception head, planner)
SYSTEMS = (
    ("VMRN + traversal", "vmrn", "traversal"),
    ("GGNN-VMRN + traversal", "ggnn_vmrn", "traversal"),
    ("HSRN + hsrn_greedy", "hsrn", "hsrn_greedy"),
    ("HSRN + hsrn_pomdp", "hsrn", "hsrn_pomdp"),
    ("oracle + traversal", "oracle", "traversal"),
    ("oracle + hsrn_pomdp", "oracle", "hsrn_pomdp"),
)
KINDS = ("ST", "MT", "TC")
PHANTOM_IDS = 1000  # eval perception --pairs numbers unmatched detections from here


def _table(rows: dict) -> list[str]:
    lines = ["| system | ST AR_f | ST AR_w | MT AR_f | MT AR_w | TC AR_f | TC AR_w | TC task success |",
             "|---|---|---|---|---|---|---|---|"]
    for name, row in rows.items():
        cells = " | ".join(f"{row[k]['AR_f']:.2f} | {row[k]['AR_w']:.2f}" for k in KINDS)
        lines.append(f"| {name} | {cells} | {row['TC']['task_success']:.2f} |")
    return lines + [""]


def _markdown(result: dict) -> str:
    lines = ["# Table II on learned perception: rationality (%) of whole systems", "",
             "Each planner plans from a learned head's predictions on the split's images and is judged on the "
             "true scene; the oracle rows plan on the true scene.", ""]
    for split, rows in result["splits"].items():
        lines += [f"## {split}, one observation per task ({result['images'][split]} images)", ""] + _table(rows)
    for split, rows in result.get("closed_loop", {}).items():
        lines += [f"## {split}, closed loop ({result['scenes'][split]} scenes): a fresh look after every grasp", "",
                  "The planner re-decides after each grasp from the scene's next view, without the objects removed.",
                  ""] + _table(rows)
    lines += ["Paper Table II (REGRAD-v2): VMRN 96.54 / 47.36 / 24.88, HSRN greedy 87.55 / 58.59 / 90.81, "
              "HSRN-POMDP 97.37 / 95.63 / 86.52 (AR_w, ST / MT / TC).", ""]
    return "\n".join(lines)


def _plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    splits = list(result["splits"])
    fig, axes = plt.subplots(1, len(splits), figsize=(6 * len(splits), 3.8), squeeze=False)
    for ax, split in zip(axes[0], splits):
        rows = result["splits"][split]
        x = np.arange(len(KINDS))
        width = 0.8 / max(1, len(rows))
        for k, (name, row) in enumerate(rows.items()):
            ax.bar(x + k * width, [row[kind]["AR_w"] for kind in KINDS], width, label=name)
        ax.set_xticks(x + width * (len(rows) - 1) / 2, KINDS)
        ax.set_ylim(0, 100)
        ax.set_title(f"{split}: AR_w (%)", fontsize=9)
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def restrict_observation(observed, keep: set[int]):
    """``observed`` with only the objects in ``keep`` (and phantoms, ids from 1000), their
    relations and their rows and columns of ``pair_probs``."""
    import numpy as np

    from executive.messages import PairProbs, SceneGraph

    index = [k for k, o in enumerate(observed.objects) if o.id in keep or o.id >= PHANTOM_IDS]
    ids = {observed.objects[k].id for k in index}
    probs = None
    if observed.pair_probs is not None:
        probs = PairProbs(probs=observed.pair_probs.probs[np.ix_(index, index)])
    return SceneGraph(objects=tuple(observed.objects[k] for k in index),
                      relations=tuple(r for r in observed.relations if r.parent in ids and r.child in ids),
                      pair_probs=probs)


def scene_loops(records: list[dict]) -> list[tuple]:
    """Per scene: (truth, first view's observation, make_observer). Later looks go round the scene's
    other views, each without the objects already removed, when the views number the objects alike
    (the same true objects in the same order); otherwise the first view serves every look."""
    from executive.messages import SceneGraph

    by_scene: dict = {}
    for record in records:
        by_scene.setdefault(record.get("scene", record.get("image")), []).append(record)
    loops = []
    for _, views in sorted(by_scene.items(), key=lambda item: str(item[0])):
        views.sort(key=lambda r: r.get("view") or 0)
        truth = SceneGraph.from_dict(views[0]["true"])
        alike = all([o["category"] for o in v["true"]["objects"]] == [o["category"] for o in views[0]["true"]["objects"]]
                    for v in views)
        looks = [SceneGraph.from_dict(v["observed"]) for v in (views if alike else views[:1])]

        def make_observer(looks=looks):
            turn = iter(range(1, 10 ** 6))
            return lambda scene, rng: restrict_observation(looks[next(turn) % len(looks)], set(scene.ids))

        loops.append((truth, looks[0], make_observer))
    return loops


class EvalSystemsCommand(Command):
    help = "Table II on learned perception: each planner on a learned head's predictions of a test split"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--pairs", type=Path, required=True,
                            help="the --out directory of `executive eval perception --pairs`")
        parser.add_argument("--out", type=Path, required=True)
        parser.add_argument("--seed", type=int, default=0, help="seed of the tasks drawn per image (default 0)")
        parser.add_argument("--recall", type=Path, default=None,
                            help="category_recall.json for hsrn_pomdp (default: the one beside the pairs)")
        parser.add_argument("--success-rates", type=Path, default=None, help="capability file for hsrn_pomdp (default: the simulated UR5e's)")

    def run(self, args: argparse.Namespace) -> int:
        from executive.messages import MessageError
        from experiments.planner_table import evaluate, load_pairs

        files = sorted(args.pairs.glob("pairs_*_*.json")) if args.pairs.is_dir() else []
        if not files:
            print(f"error: {args.pairs} holds no pairs_<split>_<head>.json (run `executive eval perception --pairs`)",
                  file=sys.stderr)
            return 2
        recall = args.recall or (args.pairs / "category_recall.json")
        recall = str(recall) if recall.is_file() else None
        heads = ("vmrn", "ggnn_vmrn", "hsrn")
        splits: dict[str, dict[str, Path]] = {}
        for f in files:
            stem = f.stem[len("pairs_"):]
            for head in heads:
                if stem.endswith(f"_{head}") and not (head == "vmrn" and stem.endswith("_ggnn_vmrn")):
                    splits.setdefault(stem[: -len(head) - 1], {})[head] = f
        result = {"pairs": str(args.pairs), "recall": recall, "seed": args.seed, "splits": {}, "images": {},
                  "closed_loop": {}, "scenes": {}}
        rates = str(args.success_rates) if args.success_rates else None
        try:
            for split, by_head in splits.items():
                sources = {head: load_pairs(path) for head, path in by_head.items()}
                any_head = next(iter(sources.values()))
                sources["oracle"] = [(truth, truth) for truth, _ in any_head]
                levels = evaluate(sources, args.seed, rates, recall)
                result["images"][split] = len(any_head)
                result["splits"][split] = {name: levels[head]["table"][planner]
                                           for name, head, planner in SYSTEMS if head in levels}
                # the paper's protocol: after each grasp the planner looks again (the scene's next view)
                loops = {head: scene_loops(json.loads(path.read_text())) for head, path in by_head.items()}
                any_loops = next(iter(loops.values()))
                loops["oracle"] = [(truth, truth, lambda: (lambda scene, rng: scene)) for truth, _, _ in any_loops]
                levels = evaluate(loops, args.seed, rates, recall)
                result["scenes"][split] = len(any_loops)
                result["closed_loop"][split] = {name: levels[head]["table"][planner]
                                                for name, head, planner in SYSTEMS if head in levels}
        except MessageError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "systems.json").write_text(json.dumps(result, indent=1))
        (args.out / "systems.md").write_text(_markdown(result))
        _plot(result, args.out / "systems.png")
        print(_markdown(result))
        return 0
