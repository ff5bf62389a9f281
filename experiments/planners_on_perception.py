"""``executive eval systems``: Table II on learned perception, the paper's comparison of whole systems.

The paper's Table II pairs each planner with the perception it was made for: VMRN with the
traversal planner, HSRN with hsrn_greedy and with hsrn_pomdp. Here each planner plans from the real
predictions of a learned head on a test split (the (true, observed) pairs that
``executive eval perception --pairs`` writes) and is judged against the true scene by the reference
principle (:mod:`plugins.planners.evaluation`, one observation per task). The oracle rows (the
planner given the true scene) stay for comparison.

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


def _markdown(result: dict) -> str:
    lines = ["# Table II on learned perception: rationality (%) of whole systems", "",
             "Each planner plans from a learned head's predictions on the split's images (one observation per "
             "task) and is judged on the true scene; the oracle rows plan on the true scene.", ""]
    for split, rows in result["splits"].items():
        lines += [f"## {split} ({result['images'][split]} images)", "",
                  "| system | ST AR_f | ST AR_w | MT AR_f | MT AR_w | TC AR_f | TC AR_w | TC task success |",
                  "|---|---|---|---|---|---|---|---|"]
        for name, row in rows.items():
            cells = " | ".join(f"{row[k]['AR_f']:.2f} | {row[k]['AR_w']:.2f}" for k in KINDS)
            lines.append(f"| {name} | {cells} | {row['TC']['task_success']:.2f} |")
        lines.append("")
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


class EvalSystemsCommand(Command):
    help = "Table II on learned perception: each planner on a learned head's predictions of a test split"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--pairs", type=Path, required=True,
                            help="the --out directory of `executive eval perception --pairs`")
        parser.add_argument("--out", type=Path, required=True)
        parser.add_argument("--seed", type=int, default=0, help="seed of the tasks drawn per image (default 0)")
        parser.add_argument("--recall", type=Path, default=None,
                            help="category_recall.json for hsrn_pomdp (default: the one beside the pairs)")
        parser.add_argument("--success-rates", type=Path, default=None, help="grasp_success_rates.json for hsrn_pomdp")

    def run(self, args: argparse.Namespace) -> int:
        from executive.messages import MessageError
        from plugins.planners.evaluation import evaluate, load_pairs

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
        result = {"pairs": str(args.pairs), "recall": recall, "seed": args.seed, "splits": {}, "images": {}}
        try:
            for split, by_head in splits.items():
                sources = {head: load_pairs(path) for head, path in by_head.items()}
                any_head = next(iter(sources.values()))
                sources["oracle"] = [(truth, truth) for truth, _ in any_head]
                levels = evaluate(sources, args.seed, str(args.success_rates) if args.success_rates else None, recall)
                result["images"][split] = len(any_head)
                result["splits"][split] = {name: levels[head]["table"][planner]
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
