"""The learned perception's model: the shared detector and one relation head, image -> SceneGraph.

:class:`LearnedModel` is what the ``vmrn``, ``ggnn_vmrn`` and ``hsrn`` plugins
(:mod:`.plugin`) run: the detector's pass, then the head on every ordered pair of the kept
detections.  It holds everything that needs torch, so that importing the plugins does not.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torchvision.ops import nms

from executive.messages import PairProbs, SceneGraph, SceneObject
from executive.plugins import PluginError

from .detector import detect_with_features, load_detector
from .heads import RelationHead, symmetric_probs
from .readout import most_likely_relations, on_the_robot, to_five_classes
from .weights import WEIGHTS_DIR, load_weights


class LearnedModel:
    """The detector and the ``head`` relation head from ``weights_dir`` (default: the shipped weights)."""

    def __init__(self, head: str, weights_dir: Path | None = None, threads: int = 2):
        folder = weights_dir or WEIGHTS_DIR
        self.threads = int(threads)
        try:
            self.detector, self.detector_meta = load_detector(folder / "detector.pt")
            head_meta, state = load_weights(folder / f"{head}.pt")
        except (FileNotFoundError, ValueError) as exc:
            raise PluginError(f"{head}: {exc} (train it with `executive train perception`)") from None
        if head_meta.get("head") != head:
            raise PluginError(f"{folder / f'{head}.pt'} holds the {head_meta.get('head')!r} head, not {head!r}")
        self.head = RelationHead(head, channels=head_meta["channels"], num_classes=head_meta["num_classes"])
        self.head.load_state_dict(state)
        self.head.eval()
        self.classes = tuple(head_meta["classes"])
        # the head trained with class weights w (rare relations up-weighted); subtracting log w
        # from its logits gives back probabilities calibrated to how often each relation occurs
        self.log_class_weights = torch.log(torch.tensor(head_meta.get("class_weights", [1.0] * len(self.classes))))
        self.categories = list(self.detector_meta["categories"])

    @torch.no_grad()
    def detect(self, rgb: np.ndarray):
        """The detector's pass on a checked uint8 RGB image: ``(features, resized size, scale, raw
        detections)`` (scores from 0.05)."""
        torch.set_num_threads(self.threads)
        # a frame decoded from the bus is a read-only view of the received bytes: torch wants its own
        pixels = np.ascontiguousarray(rgb) if rgb.flags.writeable else np.array(rgb)
        image = torch.from_numpy(pixels).permute(2, 0, 1).float() / 255.0
        features, sizes, scales, found = detect_with_features(self.detector, [image])
        return features, tuple(sizes[0]), scales[0], found[0]

    @torch.no_grad()
    def relations(self, features: dict, size: tuple[int, int], scale: tuple[float, float], found: dict,
                  score_threshold: float, robot_mask: np.ndarray | None = None) -> SceneGraph:
        """The SceneGraph of one detector pass: detections from ``score_threshold`` (none mostly on
        the robot's own pixels, ``robot_mask``), the head's pair probabilities, the SRT."""
        keep = found["scores"] >= score_threshold
        boxes, labels, scores = found["boxes"][keep], found["labels"][keep], found["scores"][keep]
        # one object, one label: torchvision keeps per-class boxes, a second class on the same box is dropped
        keep = nms(boxes, scores, 0.7)
        keep = keep[torch.argsort(keep)]
        if robot_mask is not None:
            keep = keep[[not on_the_robot(boxes[k].tolist(), robot_mask) for k in keep.tolist()]]
        boxes, labels, scores = boxes[keep], labels[keep], scores[keep]
        n = len(boxes)
        sx, sy = scale
        resized = boxes / boxes.new_tensor([sx, sy, sx, sy])
        logits, pairs = self.head(features, resized, labels, size)
        logits = logits - self.log_class_weights
        probs = to_five_classes(symmetric_probs(logits, pairs, n).numpy().astype(np.float64), self.classes)
        probs = probs / probs.sum(axis=2, keepdims=True)
        ids = list(range(n))
        objects = tuple(
            SceneObject(id=k, category=self.categories[int(labels[k])], score=round(float(scores[k]), 4),
                        bbox=tuple(round(float(v), 1) for v in boxes[k]))
            for k in ids
        )
        return SceneGraph(objects=objects, relations=tuple(most_likely_relations(probs, ids)),
                          pair_probs=PairProbs(probs=probs))
