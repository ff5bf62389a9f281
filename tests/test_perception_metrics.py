"""VMRN's relation metrics on hand-made predictions with known OR / OP / IA, and mAP through pycocotools."""

import json

import numpy as np
import pytest

from plugins.perception.learned.metrics import (ImagePrediction, ImageTruth, category_confusion, category_recall, coco_map,
                                                match_detections, relation_counts, score_relations)

OP, OC, NP, NC, NONE = range(5)

# a plate (0) holding a bowl (1) stably, a spoon (2) leaning in the bowl (ordinary support)
TRUTH = ImageTruth(
    boxes=np.array([[0, 0, 100, 100], [20, 20, 80, 80], [40, 30, 60, 90]], dtype=float),
    categories=["plate", "bowl", "spoon"],
    pair_matrix=np.array([[NONE, NP, NONE], [NC, NONE, OP], [NONE, OC, NONE]]),
)


def prediction(boxes, categories, scores, labels):
    return ImagePrediction(np.asarray(boxes, dtype=float), categories, np.asarray(scores, dtype=float), np.asarray(labels))


def perfect():
    return prediction(TRUTH.boxes, TRUTH.categories, [0.9, 0.8, 0.7], TRUTH.pair_matrix)


def test_a_perfect_prediction_scores_everything():
    score = score_relations([perfect()], [TRUTH])
    assert (score.OR, score.OP, score.IA) == (100.0, 100.0, 100.0)
    assert (score.tp, score.fp, score.gt_pairs) == (3, 0, 3)


def test_a_wrong_kind_counts_in_five_classes_not_in_three():
    labels = TRUTH.pair_matrix.copy()
    labels[0, 1], labels[1, 0] = OP, OC  # plate-bowl read as ordinary instead of natural support
    pred = prediction(TRUTH.boxes, TRUTH.categories, [0.9, 0.8, 0.7], labels)
    five = relation_counts(pred, TRUTH, "five")
    three = relation_counts(pred, TRUTH, "three")
    assert (five["tp"], five["fp"], five["image_right"]) == (2, 1, False)
    assert (three["tp"], three["fp"], three["image_right"]) == (3, 0, True)


def test_an_unmatched_detection_makes_every_pair_with_it_false():
    boxes = np.vstack([TRUTH.boxes, [[200, 200, 240, 240]]])
    labels = np.full((4, 4), NONE)
    labels[:3, :3] = TRUTH.pair_matrix
    pred = prediction(boxes, TRUTH.categories + ["apple"], [0.9, 0.8, 0.7, 0.6], labels)
    c = relation_counts(pred, TRUTH)
    assert (c["tp"], c["fp"], c["image_right"]) == (3, 3, False)  # the phantom apple's 3 pairs, even "none"
    score = score_relations([pred], [TRUTH])
    assert score.OR == 100.0 and score.OP == 50.0 and score.IA == 0.0


def test_a_wrong_category_is_no_match():
    pred = prediction(TRUTH.boxes, ["plate", "mug", "spoon"], [0.9, 0.8, 0.7], TRUTH.pair_matrix)
    assert match_detections(pred, TRUTH).tolist() == [0, -1, 2]
    c = relation_counts(pred, TRUTH)
    assert (c["tp"], c["fp"]) == (1, 2)  # only plate-spoon ("none") survives


def test_a_duplicate_detection_matches_once_and_the_best_score_wins():
    boxes = np.vstack([TRUTH.boxes, [[21, 21, 79, 79]]])  # a second bowl on the bowl, scored higher
    labels = np.full((4, 4), NONE)
    labels[:3, :3] = TRUTH.pair_matrix
    pred = prediction(boxes, TRUTH.categories + ["bowl"], [0.9, 0.5, 0.7, 0.95], labels)
    match = match_detections(pred, TRUTH)
    assert match.tolist() == [0, -1, 2, 1]
    c = relation_counts(pred, TRUTH)
    # pairs with the unmatched first bowl are false; the duplicate says "none" with plate and spoon: wrong
    assert (c["tp"], c["fp"], c["image_right"]) == (1, 5, False)


def test_a_missed_object_loses_its_pairs_from_recall():
    pred = prediction(TRUTH.boxes[:2], TRUTH.categories[:2], [0.9, 0.8], TRUTH.pair_matrix[:2, :2])
    score = score_relations([pred], [TRUTH])
    assert score.OR == pytest.approx(100.0 / 3) and score.OP == 100.0 and score.IA == 0.0


def test_scores_add_up_over_images_and_by_object_count():
    single = ImageTruth(np.array([[0, 0, 10, 10]], dtype=float), ["apple"], np.array([[NONE]]))
    preds = [perfect(), prediction(np.zeros((0, 4)), [], [], np.zeros((0, 0), int))]
    score = score_relations(preds, [TRUTH, single])
    # the second image has no pairs but misses its apple: not right
    assert score.IA == 50.0 and score.OR == 100.0
    assert score.by_objects["1-4"]["images"] == 2


def test_category_recall_counts_found_objects():
    pred = prediction(TRUTH.boxes[:2], TRUTH.categories[:2], [0.9, 0.8], TRUTH.pair_matrix[:2, :2])
    recall, totals = category_recall([pred], [TRUTH], ["plate", "bowl", "spoon", "fork"])
    assert recall == {"plate": 1.0, "bowl": 1.0, "spoon": 0.0, "fork": None}
    assert totals["spoon"] == 1


def test_category_confusion_counts_objects_found_under_another_name():
    # the spoon is boxed as a fork, the bowl under its own name; a fork box far from any object
    # is a phantom, no confusion
    boxes = [TRUTH.boxes[0], TRUTH.boxes[1], TRUTH.boxes[2] + 1, [200, 200, 220, 220]]
    pred = prediction(boxes, ["plate", "bowl", "fork", "fork"], [0.9, 0.8, 0.7, 0.6], np.full((4, 4), NONE))
    recall, _ = category_recall([pred], [TRUTH], ["plate", "bowl", "spoon", "fork"])
    assert recall["spoon"] == 0.0
    assert category_confusion([pred, perfect()], [TRUTH, TRUTH], ["plate", "bowl", "spoon", "fork"]) == {
        "spoon": {"fork": 0.5}}


def test_coco_map_of_exact_and_of_missing_detections(tmp_path):
    coco = {
        "images": [{"id": 1, "width": 100, "height": 100, "file_name": "a.png"}],
        "categories": [{"id": 1, "name": "plate"}, {"id": 2, "name": "bowl"}],
        "annotations": [
            {"id": 1, "image_id": 1, "category_id": 1, "bbox": [0, 0, 50, 50], "area": 2500, "iscrowd": 0},
            {"id": 2, "image_id": 1, "category_id": 2, "bbox": [50, 50, 40, 40], "area": 1600, "iscrowd": 0},
        ],
    }
    path = tmp_path / "a.json"
    path.write_text(json.dumps(coco))
    exact = [{"image_id": 1, "category_id": 1, "bbox": [0, 0, 50, 50], "score": 0.9},
             {"image_id": 1, "category_id": 2, "bbox": [50, 50, 40, 40], "score": 0.8}]
    assert coco_map(str(path), exact)["mAP50"] == pytest.approx(100.0)
    half = coco_map(str(path), exact[:1])
    assert half["mAP50"] == pytest.approx(50.0)
    assert half["per_category_AP50"]["bowl"] == pytest.approx(0.0)
