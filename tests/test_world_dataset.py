"""Dataset generation end to end: make (resumable), COCO via pycocotools, torch Dataset, show, stats, check."""

import json

import numpy as np
import pytest

from plugins.robots.sapien_ur5e.dataset.commands import (
    DatasetCheckCommand,
    DatasetMakeCommand,
    DatasetShowCommand,
    DatasetStatsCommand,
    split_statistics,
)
from plugins.robots.sapien_ur5e.dataset.writer import finished_scenes, scene_record_path

from tests.conftest import run_command as _run


@pytest.fixture(scope="module")
def split(tmp_path_factory):
    out = tmp_path_factory.mktemp("split")
    argv = ["--scenes", "3", "--objects", "4-5", "--views", "2", "--seed", "3", "--out", str(out),
            "--width", "160", "--height", "120", "--workers", "1", "--no-progress"]
    assert _run(DatasetMakeCommand, argv) == 0
    return out, argv


def test_split_layout_and_coco(split):
    out, _ = split
    from pycocotools.coco import COCO

    coco = COCO(str(out / "annotations.json"))
    assert len(coco.getImgIds()) == 6
    assert len(coco.getCatIds()) == 15
    for image_id in coco.getImgIds():
        info = coco.loadImgs(image_id)[0]
        for name in ("file_name", "depth_file", "segmentation_file"):
            assert (out / info[name]).exists()
        anns = coco.loadAnns(coco.getAnnIds(imgIds=image_id))
        assert [a["id"] for a in anns] == info["annotation_ids"]
        n = len(anns)
        assert np.asarray(info["pair_matrix"]).shape == (n, n)
        assert [o["id"] for o in info["scene_graph"]["objects"]] == [a["object_index"] for a in anns]
        for a in anns:
            mask = coco.annToMask(a)
            assert mask.sum() == a["area"]
            ys, xs = np.nonzero(mask)
            assert [xs.min(), ys.min(), xs.max() + 1 - xs.min(), ys.max() + 1 - ys.min()] == a["bbox"]
            assert 0 < a["visible_fraction"] <= 1 and len(a["pose_world"]) == 7
        assert np.asarray(info["intrinsics"]).shape == (3, 3) and np.asarray(info["extrinsics"]).shape == (4, 4)


def test_depth_is_16_bit_millimetres(split):
    import cv2

    out, _ = split
    info = json.loads((out / "annotations.json").read_text())["images"][0]
    depth = cv2.imread(str(out / info["depth_file"]), cv2.IMREAD_UNCHANGED)
    assert depth.dtype == np.uint16 and 300 < np.median(depth) < 2000


def test_make_resumes_after_interruption(split):
    out, argv = split
    record = scene_record_path(out, 1)
    before = json.loads(record.read_text())
    record.unlink()  # as if the run had stopped before scene 1 was finished
    assert finished_scenes(out) == {0, 2}
    assert _run(DatasetMakeCommand, argv) == 0
    assert finished_scenes(out) == {0, 1, 2}
    again = json.loads(record.read_text())
    assert again["seed"] == before["seed"] and again["labels"]["relations"] == before["labels"]["relations"]
    stats = json.loads((out / "generation_stats.json").read_text())
    assert stats["scenes_this_run"] == 1


def test_make_refuses_other_settings_in_the_same_dir(split):
    out, argv = split
    changed = list(argv)
    changed[changed.index("--views") + 1] = "3"
    assert _run(DatasetMakeCommand, changed) == 2


def test_torch_dataset_reads_the_split(split):
    from plugins.perception.learned.dataset import DiningTableDataset

    out, _ = split
    ds = DiningTableDataset(out, with_masks=True, with_depth=True)
    assert len(ds) == 6
    image, target = ds[0]
    assert image.shape == (3, 120, 160) and float(image.max()) <= 1.0
    n = len(target["labels"])
    assert target["boxes"].shape == (n, 4) and target["pair_matrix"].shape == (n, n)
    assert target["masks"].shape == (n, 120, 160) and target["depth"].shape == (120, 160)
    assert (target["boxes"][:, 2:] > target["boxes"][:, :2]).all()


def test_show_stats_and_check(split, tmp_path, capsys):
    out, _ = split
    png = tmp_path / "show.png"
    assert _run(DatasetShowCommand, [str(out), "--index", "1", "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert _run(DatasetStatsCommand, [str(out)]) == 0
    text = capsys.readouterr().out
    assert "ordered pairs" in text and "objects per scene" in text
    stats = split_statistics(out)
    assert stats["scenes"] == 3 and stats["images"] == 6
    assert sum(stats["pair_classes_ordered"].values()) == sum(n * (n - 1) * c for n, c in stats["objects_per_image"].items())
    assert _run(DatasetCheckCommand, [str(out), "--scenes", "3"]) == 0
