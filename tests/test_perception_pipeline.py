"""The perception pipeline on a tiny generated split: training (the loss falls, a stopped run resumes exactly), perceive, eval perception."""

import json

import pytest
import torch

from plugins.perception.learned.commands import TrainPerceptionCommand
from plugins.perception.learned.training import TrainConfig, batch_indices, learning_rate
from plugins.robots.sapien_ur5e.dataset.commands import DatasetMakeCommand

from tests.conftest import run_command as _run


@pytest.fixture(scope="module")
def split(tmp_path_factory):
    out = tmp_path_factory.mktemp("perception_split")
    argv = ["--scenes", "2", "--objects", "4-5", "--views", "2", "--seed", "7", "--out", str(out),
            "--width", "160", "--height", "120", "--workers", "1", "--no-progress"]
    assert _run(DatasetMakeCommand, argv) == 0
    return out


@pytest.fixture(scope="module")
def detector(split, tmp_path_factory):
    out = tmp_path_factory.mktemp("detector")
    argv = ["--stage", "detector", "--data", str(split), "--out", str(out), "--steps", "8", "--batch", "2",
            "--lr", "0.01", "--no-progress"]
    assert _run(TrainPerceptionCommand, argv) == 0
    return out


def test_a_few_detector_steps_lower_the_loss(detector):
    history = json.loads((detector / "losses.json").read_text())["history"]
    assert len(history) == 8
    first = sum(h["loss"] for h in history[:2]) / 2
    last = sum(h["loss"] for h in history[-2:]) / 2
    assert last < 0.8 * first
    assert (detector / "detector.pt").is_file() and (detector / "losses.svg").read_text().startswith("<?xml")


class _StopAfter:
    """A StopRequest whose stop is asked for after ``steps`` steps, as SIGTERM would ask."""

    def __init__(self, steps):
        self.steps = steps

    def __call__(self):
        limit = self.steps

        class Stop:
            checks = 0

            def __enter__(self):
                return self

            def __exit__(self, *exc):
                pass

            @property
            def requested(self):
                self.checks += 1
                return self.checks >= limit

        return Stop()


def test_relation_head_loss_falls_and_a_stopped_run_resumes_exactly(split, detector, tmp_path, monkeypatch):
    from plugins.perception.learned import training
    from plugins.perception.learned.checkpoint import load_checkpoint

    weights = str(detector / "detector.pt")
    base = ["--stage", "relations", "--model", "hsrn", "--data", str(split), "--detector", weights, "--steps", "12",
            "--batch", "4", "--lr", "0.001", "--seed", "3", "--no-progress", "--checkpoint-every", "4"]
    straight = tmp_path / "straight"
    assert _run(TrainPerceptionCommand, base + ["--out", str(straight)]) == 0
    history = json.loads((straight / "losses.json").read_text())["history"]
    assert sum(h["loss"] for h in history[-3:]) < sum(h["loss"] for h in history[:3])
    final = load_checkpoint(straight / "checkpoint.pt")

    pieces = tmp_path / "pieces"
    monkeypatch.setattr(training, "StopRequest", _StopAfter(5))
    assert _run(TrainPerceptionCommand, base + ["--out", str(pieces)]) == 130  # stopped: no weights yet
    stopped = load_checkpoint(pieces / "checkpoint.pt")
    assert stopped["stopped"] and stopped["step"] == 5
    assert not (pieces / "hsrn.pt").exists()
    monkeypatch.undo()
    assert _run(TrainPerceptionCommand, base + ["--out", str(pieces), "--resume"]) == 0
    resumed = load_checkpoint(pieces / "checkpoint.pt")
    assert resumed["step"] == 12 and (pieces / "hsrn.pt").is_file()
    assert [h["loss"] for h in resumed["history"]] == pytest.approx([h["loss"] for h in history], rel=1e-4)
    for key, value in final["model"].items():
        assert torch.allclose(value, resumed["model"][key], atol=1e-5), key


def test_an_existing_run_is_not_overwritten_without_resume(split, detector, tmp_path, capsys):
    argv = ["--stage", "detector", "--data", str(split), "--out", str(detector), "--steps", "8", "--batch", "2", "--no-progress"]
    assert _run(TrainPerceptionCommand, argv) == 2
    assert "pass --resume" in capsys.readouterr().err


def test_training_input_is_checked(tmp_path, capsys):
    assert _run(TrainPerceptionCommand, ["--stage", "detector", "--data", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "not a generated split" in capsys.readouterr().err
    assert _run(TrainPerceptionCommand, ["--stage", "relations", "--data", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "needs --model" in capsys.readouterr().err


def test_schedule_and_data_order_depend_on_the_step_alone():
    config = TrainConfig(steps=1000, lr=0.01, warmup=100)
    assert learning_rate(config, 0) == pytest.approx(0.001)
    assert learning_rate(config, 100) == pytest.approx(0.01)
    assert learning_rate(config, 1000) == pytest.approx(0.0001)
    # every index once per epoch, the same for the same seed, another order for another seed
    first_epoch = [i for step in range(5) for i in batch_indices(0, step, 4, 20)]
    assert sorted(first_epoch) == list(range(20))
    assert batch_indices(0, 3, 4, 20) == batch_indices(0, 3, 4, 20)
    assert batch_indices(1, 0, 4, 20) != batch_indices(0, 0, 4, 20)


@pytest.fixture(scope="module")
def weights(split, detector, tmp_path_factory):
    """A weights directory with the tiny detector and all three heads (a few steps each)."""
    import shutil

    folder = tmp_path_factory.mktemp("weights")
    shutil.copy(detector / "detector.pt", folder / "detector.pt")
    for head in ("vmrn", "ggnn_vmrn", "hsrn"):
        out = tmp_path_factory.mktemp(head)
        argv = ["--stage", "relations", "--model", head, "--data", str(split), "--detector", str(detector / "detector.pt"),
                "--out", str(out), "--steps", "2", "--batch", "2", "--no-progress"]
        assert _run(TrainPerceptionCommand, argv) == 0
        shutil.copy(out / f"{head}.pt", folder / f"{head}.pt")
    return folder


def test_perceive_writes_a_scene_graph_per_image(split, weights, tmp_path):
    from executive.messages import SceneGraph
    from plugins.perception.learned.commands import PerceiveCommand

    out = tmp_path / "graphs"
    argv = ["--perception", "hsrn", "--data", str(split), "--out", str(out), "--weights", str(weights), "--no-progress"]
    assert _run(PerceiveCommand, argv) == 0
    images = json.loads((split / "annotations.json").read_text())["images"]
    files = sorted(out.glob("*.json"))
    assert len(files) == len(images)
    for f in files:
        graph = SceneGraph.from_dict(json.loads(f.read_text()))  # the contract's own checks
        n = len(graph.objects)
        assert graph.pair_probs is not None and graph.pair_probs.probs.shape == (n, n, 5)


def test_eval_perception_writes_table_one_and_a_recall_file_the_planner_reads(split, weights, tmp_path):
    from experiments.perception_table import EvalPerceptionCommand
    from plugins.planners.capabilities import Capabilities

    out = tmp_path / "table1"
    argv = ["--data", str(split), "--out", str(out), "--weights", str(weights), "--score-threshold", "0.05", "--no-progress"]
    assert _run(EvalPerceptionCommand, argv) == 0
    result = json.loads((out / "table1.json").read_text())
    split_result = result["splits"][0]
    assert split_result["images"] == 4 and set(split_result["heads"]) == {"vmrn", "ggnn_vmrn", "hsrn"}
    for name, row in split_result["heads"].items():
        for metric in ("OR", "OP", "IA"):
            assert 0.0 <= row["three"][metric] <= 100.0
        assert ("five" in row) == (name == "hsrn")
    assert 0.0 <= split_result["detection"]["mAP50"] <= 100.0
    assert "| HSRN |" in (out / "table1.md").read_text()
    assert (out / "table1.png").read_bytes()[:4] == b"\x89PNG"
    capabilities = Capabilities.load(recall_file=out / "category_recall.json")
    assert 0.0 < capabilities.recall("plate") <= 1.0


def test_bad_weights_and_bad_images_are_one_clear_error(weights, tmp_path):
    import numpy as np

    from executive.plugins import PluginError
    from plugins.perception.learned.plugin import HsrnPerception

    with pytest.raises(PluginError, match="no weights file"):
        HsrnPerception(weights_dir=str(tmp_path))
    (tmp_path / "detector.pt").write_bytes(b"not a weights file")
    with pytest.raises(PluginError):
        HsrnPerception(weights_dir=str(tmp_path))
    plugin = HsrnPerception(weights_dir=str(weights))
    with pytest.raises(PluginError, match="H x W x 3"):
        plugin.perceive_image(np.zeros((48, 64), np.uint8))
    with pytest.raises(PluginError, match="too small"):
        plugin.perceive_image(np.zeros((0, 0, 3), np.uint8))
    with pytest.raises(PluginError, match="non-finite"):
        plugin.perceive_image(np.full((48, 64, 3), np.nan, np.float32))
    with pytest.raises(PluginError, match="numpy array"):
        plugin.perceive_image("image.png")
    graph = plugin.perceive_image(np.zeros((48, 64, 3), np.uint8))  # an empty table is no error
    assert graph.pair_probs is not None


def test_eval_perception_pairs_sweep_and_true_boxes_feed_the_systems_table(split, tmp_path):
    """With the shipped weights: --pairs and --sweep outputs, the heads on the true boxes, and
    `eval systems` reading the pairs in both protocols."""
    from experiments.perception_table import EvalPerceptionCommand
    from experiments.planners_on_perception import SYSTEMS, EvalSystemsCommand

    out = tmp_path / "table1"
    argv = ["--data", str(split), "--out", str(out), "--heads", "vmrn,hsrn", "--pairs", "--sweep", "0.3,0.6",
            "--no-progress"]
    assert _run(EvalPerceptionCommand, argv) == 0
    row = json.loads((out / "table1.json").read_text())["splits"][0]["heads"]["hsrn"]
    assert 0.0 <= row["true_boxes"]["OR"] <= 100.0
    sweep = json.loads((out / "threshold_sweep.json").read_text())
    assert sweep["thresholds"] == [0.3, 0.6] and set(sweep["splits"][0]["heads"]["hsrn"]) == {"0.3", "0.6"}
    pairs = json.loads((out / f"pairs_{split.name}_hsrn.json").read_text())
    assert len(pairs) == 4 and {p["view"] for p in pairs} == {0, 1} and len({p["scene"] for p in pairs}) == 2
    true_ids = {o["id"] for p in pairs for o in p["true"]["objects"]}
    assert all(o["id"] in true_ids or o["id"] >= 1000 for p in pairs for o in p["observed"]["objects"])

    systems = tmp_path / "systems"
    assert _run(EvalSystemsCommand, ["--pairs", str(out), "--out", str(systems)]) == 0
    result = json.loads((systems / "systems.json").read_text())
    rows = [name for name, head, _ in SYSTEMS if head in ("vmrn", "hsrn", "oracle")]
    for table in (result["splits"][split.name], result["closed_loop"][split.name]):
        assert list(table) == rows
        assert all(0.0 <= table[name][kind]["AR_w"] <= 100.0 for name in rows for kind in ("ST", "MT", "TC"))
    assert result["scenes"][split.name] == 2 and result["images"][split.name] == 4
    assert "closed loop (2 scenes)" in (systems / "systems.md").read_text()
