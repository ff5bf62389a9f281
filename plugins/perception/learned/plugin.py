"""The learned perception plugins ``vmrn``, ``ggnn_vmrn`` and ``hsrn``: RGB image -> SceneGraph v1.

Each runs the shared detector, keeps detections above ``score_threshold`` (one per object:
class-agnostic NMS at IoU 0.7 removes a second label on the same box), classifies every ordered
pair with its relation head and averages P(i, j) with the class-swapped P(j, i).  The
SceneGraph's ``pair_probs`` is dense over the kept objects in the 5 classes of SceneGraph v1:

* ``hsrn`` predicts the five classes (op, oc, np, nc, none) itself;
* ``vmrn`` and ``ggnn_vmrn`` predict parent / child / none and know nothing of stability: their
  parent goes to ``op`` and child to ``oc`` (every support they see is ordinary, i.e. weak), and
  ``none`` to ``none``.  ``READS_STABILITY`` says which kind a plugin is.

The heads train with class weights (rare relations up-weighted); at inference the log weights are
subtracted from the logits, so ``pair_probs`` are calibrated to how often each relation occurs (the
planner reads them as probabilities).  ``relations`` is the most likely SRT: each pair's most likely class, added from the most to the
least confident and skipping any edge that would close a support cycle.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from executive.messages import Observation, SceneGraph
from executive.plugins import PerceptionPlugin, PluginError

from .readout import most_likely_relations, on_the_robot, to_five_classes

__all__ = ["LearnedPerception", "VmrnPerception", "GgnnVmrnPerception", "HsrnPerception", "LEARNED_PLUGINS",
           "to_five_classes", "most_likely_relations", "on_the_robot"]

def _check_image(rgb: Any) -> np.ndarray:
    if not isinstance(rgb, np.ndarray):
        raise PluginError(f"the image must be a numpy array, got {type(rgb).__name__}")
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise PluginError(f"the image must be H x W x 3 (RGB), got shape {list(rgb.shape)}")
    if rgb.shape[0] < 16 or rgb.shape[1] < 16:
        raise PluginError(f"the image is too small ({rgb.shape[1]}x{rgb.shape[0]}; at least 16x16)")
    if rgb.dtype == np.uint8:
        return rgb
    if not np.issubdtype(rgb.dtype, np.floating):
        raise PluginError(f"the image must be uint8 or float in [0, 1], got dtype {rgb.dtype}")
    if not np.all(np.isfinite(rgb)):
        raise PluginError("the image contains non-finite values")
    if rgb.min() < 0.0 or rgb.max() > 1.0:
        raise PluginError(f"a float image must lie in [0, 1], got [{rgb.min():.3g}, {rgb.max():.3g}]")
    return np.round(rgb * 255.0).astype(np.uint8)


class LearnedPerception(PerceptionPlugin):
    """Detector + relation head from weight files; options ``weights_dir``, ``score_threshold``, ``threads``.

    The model itself (:class:`.model.LearnedModel`, torch) loads when the plugin is built, not
    when this module is imported: a run reads the class (``START_APART``) without paying for it.
    """

    HEAD: ClassVar[str] = ""
    READS_STABILITY: ClassVar[bool] = False
    # loading torchvision and the weights takes seconds and needs nothing of the robot's start
    START_APART = True
    # the shared detector's per-category recall on the robot's wrist views (every head keeps the
    # same detections), measured by `executive eval perception` on the wrist test split
    RECALL_FILE = Path(__file__).resolve().parent / "weights" / "category_recall.json"

    def __init__(self, weights_dir: str | None = None, score_threshold: float = 0.5, threads: int = 2):
        if not 0.0 < float(score_threshold) < 1.0:
            raise PluginError(f"score_threshold must lie in (0, 1), got {score_threshold}")
        self.score_threshold = float(score_threshold)
        self.threads = int(threads)
        from .model import LearnedModel

        self.model = LearnedModel(self.HEAD, Path(weights_dir) if weights_dir else None, self.threads)
        self.categories = self.model.categories
        self.detector_meta = self.model.detector_meta

    def perceive(self, observation: Observation) -> SceneGraph:
        return self.relations(*self.detect(observation.rgb), robot_mask=observation.robot_mask)

    def warm_up(self) -> None:
        """One pass on a blank 640 x 480 frame (the detector resizes every frame to the same input
        size): torch's first pass sets up its kernels."""
        self.perceive_image(np.zeros((480, 640, 3), dtype=np.uint8))

    def perceive_image(self, rgb: np.ndarray) -> SceneGraph:
        """Objects and relations in one RGB image (H, W, 3), uint8 or float in [0, 1]."""
        return self.relations(*self.detect(rgb))

    def detect(self, rgb: np.ndarray):
        """The detector's pass: ``(features, resized size, scale, raw detections)`` (scores from 0.05)."""
        return self.model.detect(_check_image(rgb))

    def relations(self, features: dict, size: tuple[int, int], scale: tuple[float, float], found: dict,
                  score_threshold: float | None = None, robot_mask: np.ndarray | None = None) -> SceneGraph:
        """The SceneGraph of one detector pass: kept detections (from ``score_threshold``, default the
        plugin's; none mostly on the robot's own pixels, ``robot_mask``), the head's pair
        probabilities, the SRT."""
        threshold = self.score_threshold if score_threshold is None else score_threshold
        return self.model.relations(features, size, scale, found, threshold, robot_mask)


class VmrnPerception(LearnedPerception):
    """VMRN (baseline): OP2L-style pair features, an MLP per pair, parent / child / none."""

    HEAD = "vmrn"


class GgnnVmrnPerception(LearnedPerception):
    """GGNN-VMRN: pair nodes with gated graph message passing, parent / child / none."""

    HEAD = "ggnn_vmrn"


class HsrnPerception(LearnedPerception):
    """HSRN (the paper's): GGNN pair nodes, five classes telling stable from weak support."""

    HEAD = "hsrn"
    READS_STABILITY = True


LEARNED_PLUGINS = {"vmrn": VmrnPerception, "ggnn_vmrn": GgnnVmrnPerception, "hsrn": HsrnPerception}
