"""From the model's raw outputs to a SceneGraph's parts, in numpy: the 3-class heads' classes
mapped onto SceneGraph v1's five, the most likely SRT read from the pair probabilities, and the
filter that drops detections of the robot's own fingers."""

from __future__ import annotations

import numpy as np

from executive.messages import PAIR_CLASSES, Relation

# a detection with this share of its box on the robot's own pixels is the robot, not an object (the
# wrist camera's view of the gripper's fingers reads as a cup to a detector never shown them)
ROBOT_SHARE = 0.3
# where each 3-class output goes among PAIR_CLASSES ("op", "oc", "np", "nc", "none")
THREE_TO_FIVE = {"parent": "op", "child": "oc", "none": "none"}


def to_five_classes(probs: np.ndarray, classes: tuple[str, ...]) -> np.ndarray:
    """(n, n, k) probabilities over ``classes`` -> (n, n, 5) over PAIR_CLASSES."""
    if tuple(classes) == PAIR_CLASSES:
        return probs
    out = np.zeros(probs.shape[:2] + (len(PAIR_CLASSES),), dtype=np.float64)
    for k, name in enumerate(classes):
        out[..., PAIR_CLASSES.index(THREE_TO_FIVE[name])] += probs[..., k]
    return out


def most_likely_relations(probs: np.ndarray, ids: list[int]) -> list[Relation]:
    """The SRT read from (n, n, 5) probabilities: confident edges first, no support cycles."""
    n = len(ids)
    candidates = []
    for i in range(n):
        for j in range(i + 1, n):
            c = int(np.argmax(probs[i, j]))
            name = PAIR_CLASSES[c]
            if name == "none":
                continue
            parent, child = (i, j) if name in ("op", "np") else (j, i)
            candidates.append((float(probs[i, j, c]), parent, child, "stable" if name in ("np", "nc") else "weak"))
    below = {k: set() for k in range(n)}  # below[k]: everything under k (its supporters, transitively)
    relations = []
    for _, parent, child, kind in sorted(candidates, key=lambda c: -c[0]):
        if child == parent or child in below[parent]:
            continue  # the child already supports the parent: this edge would close a cycle
        relations.append(Relation(parent=ids[parent], child=ids[child], kind=kind))
        lifted = {child} | {k for k in range(n) if child in below[k]}
        for k in lifted:
            below[k] |= below[parent] | {parent}
    return relations


def on_the_robot(box: list[float], robot_mask: np.ndarray, share: float = ROBOT_SHARE) -> bool:
    """Whether at least ``share`` of the pixels in ``box`` (x1, y1, x2, y2) show the robot itself."""
    h, w = robot_mask.shape
    x1, y1 = max(int(box[0]), 0), max(int(box[1]), 0)
    x2, y2 = min(int(np.ceil(box[2])), w), min(int(np.ceil(box[3])), h)
    if x2 <= x1 or y2 <= y1:
        return False
    return float(robot_mask[y1:y2, x1:x2].mean()) >= share
