"""The run's web page: ``OUT/index.html`` from ``executive run --out``, ``executive report OUT``,
and the page as a real browser (headless Chromium) shows it."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from executive.report import build_report, srt_svg, timeline_svg

from tests.test_executive_run import DOUBLE_PLUGINS

REPO = Path(__file__).resolve().parent.parent
PICTURE = REPO / "tests" / "data" / "perception" / "test_wrist_s000003_v0.png"
SCENE = {"version": 1, "objects": [{"id": 0, "category": "plate", "bbox": [0, 0, 9, 9]},
                                   {"id": 1, "category": "bowl", "bbox": [1, 1, 8, 8]},
                                   {"id": 2, "category": "spoon", "bbox": [2, 2, 5, 5]}],
         "relations": [{"parent": 0, "child": 1, "kind": "stable"}, {"parent": 1, "child": 2, "kind": "weak"}],
         "pair_probs": None}


def _run_dir(tmp_path: Path) -> Path:
    """An output directory as a run writes it: two plans, the first grasp retried from the first plan."""
    out = tmp_path / "out"
    steps = out / "steps"
    steps.mkdir(parents=True)
    (out / "summary.json").write_text(json.dumps({"tree": "trees/single_target.xml", "status": "SUCCESS", "grasps": 3,
                                                  "failures": ["ExecuteGrasp: grasp of object 2 failed: slipped"]}))
    events = [{"t": 0.1, "node": "Observe", "id": "Observe", "from": "IDLE", "to": "RUNNING"},
              {"t": 1.0, "node": "Observe", "id": "Observe", "from": "RUNNING", "to": "SUCCESS"},
              {"t": 1.0, "node": "Sequence", "id": "Sequence", "from": "IDLE", "to": "RUNNING"},
              {"t": 1.5, "node": "ExecuteGrasp", "id": "ExecuteGrasp", "from": "RUNNING", "to": "FAILURE"}]
    (out / "tree_log.jsonl").write_text("".join(json.dumps(e) + "\n" for e in events))
    for k, chain in ((1, [{"object": 2, "destination": "non_target", "carries": []},
                          {"object": 0, "destination": "target", "carries": [1]}]),
                     (2, [{"object": 0, "destination": "target", "carries": [1]}])):
        plan = {"version": 1, "planner": "hsrn_pomdp", "targets": [0], "chain": chain, "first": chain[0]}
        (steps / f"plan_{k:03d}.json").write_text(json.dumps({"step": k, "scene": SCENE, "plan": plan}))
    for n, (plan, obj, ok) in enumerate(((1, 2, False), (1, 2, True), (2, 0, True)), start=1):
        result = {"version": 1, "success": ok, "duration_s": 5.0, "moved": [] if not ok else [f"obj{obj}"],
                  "failure_reason": None if ok else "slipped"}
        (steps / f"grasp_{n:03d}.json").write_text(json.dumps({"step": n, "plan": plan, "object": obj,
                                                               "destination": "target", "result": result}))
        shutil.copy(PICTURE, steps / f"step_{n:03d}.png")
    return out


def test_the_srt_is_drawn_as_a_graph():
    svg = srt_svg(SCENE, targets={0}, grasped=2)
    assert svg.count("<rect") == 3 and svg.count("<line") == 2  # a node per object, an arrow per relation
    assert svg.count('stroke-dasharray') == 1  # the weak relation, dashed
    assert svg.count('stroke="#e65100"') == 1  # the target, ringed
    assert "0: plate" in svg and "2: spoon" in svg
    # with pair probabilities an arrow says how sure perception is of it
    probs = np.zeros((3, 3, 5))
    probs[:, :, 4] = 1.0
    probs[0, 1] = [0.0, 0.0, 0.8, 0.0, 0.2]
    probs[1, 2] = [0.6, 0.0, 0.0, 0.0, 0.4]
    assert "stable 0.80" in srt_svg({**SCENE, "pair_probs": {"probs": probs.tolist()}})
    assert "weak 0.60" in srt_svg({**SCENE, "pair_probs": {"probs": probs.tolist()}})
    assert "no object" in srt_svg({"objects": [], "relations": []})


def test_the_timeline_shows_the_leaves():
    events = [{"t": 0.0, "node": "Seq", "id": "Sequence", "from": "IDLE", "to": "RUNNING"},
              {"t": 0.5, "node": "Observe", "id": "Observe", "from": "IDLE", "to": "RUNNING"},
              {"t": 2.0, "node": "Observe", "id": "Observe", "from": "RUNNING", "to": "SUCCESS"}]
    svg = timeline_svg(events)
    assert "Observe" in svg and ">Seq<" not in svg and "Observe SUCCESS at 2.00 s" in svg


def test_the_page_pairs_each_plan_with_its_grasps_and_pictures(tmp_path):
    page = build_report(_run_dir(tmp_path)).read_text()
    assert page.count("<h3>step") == 2
    steps = page.split("<h3>step ")[1:]
    # the first plan's grasp was retried: two results and two pictures under it, one under the second
    assert steps[0].count('<img src="data:image/png;base64,') == 2 and steps[1].count("<img") == 1
    assert "failed: slipped" in steps[0] and "success" in steps[1]
    assert "ExecuteGrasp: grasp of object 2 failed: slipped" in page
    assert "http://" not in page.replace('xmlns="http://www.w3.org/2000/svg"', "")  # nothing to fetch


def test_report_command_rebuilds_the_page_and_refuses_a_wrong_directory(run_cli, tmp_path):
    out = _run_dir(tmp_path)
    result = run_cli("report", str(out))
    assert result.returncode == 0 and result.stdout.strip() == str(out / "index.html")
    assert (out / "index.html").stat().st_size > 1000
    bad = run_cli("report", str(tmp_path / "nothing_here"))
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "not a run's output directory" in bad.stderr


def test_a_run_writes_its_page(run_cli, tmp_path):
    out = tmp_path / "run"
    result = run_cli("run", "trees/single_target.xml", "--targets", "bowl", *DOUBLE_PLUGINS, "--out", str(out))
    assert result.returncode == 0, result.stderr
    page = (out / "index.html").read_text()
    grasps = json.loads((out / "summary.json").read_text())["grasps"]
    assert len(list((out / "steps").glob("grasp_*.json"))) == grasps >= 1
    assert page.count("<h3>step") == len(list((out / "steps").glob("plan_*.json")))


def _chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return shutil.which(name)
    pytest.skip("no headless Chromium on this machine (Debian: apt-get install chromium; setup.sh installs it as root)")


def _browse(page: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([_chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                           "--virtual-time-budget=5000", *args, page.as_uri()],
                          capture_output=True, text=True, timeout=120)


def test_the_page_of_a_simulated_episode_opens_in_a_browser_with_every_image(run_cli, tmp_path):
    _chromium()
    out = tmp_path / "episode"
    result = run_cli("run", "trees/single_target.xml", "--targets", "pear", "--perception", "oracle", "-o", "robot.objects=3",
                     "-o", "robot.image_width=320", "-o", "robot.image_height=240", "--seed", "1",
                     "--out", str(out), timeout=300)
    assert (out / "index.html").is_file(), result.stderr
    pictures = len(list((out / "steps").glob("step_*.png")))
    assert pictures >= 1
    dom = _browse(out / "index.html", "--dump-dom")
    title = re.search(r"<head>.*?<title>([^<]*)</title>", dom.stdout, re.S)
    assert title and title.group(1) == f"images {pictures}/{pictures} loaded", dom.stdout[:300]
    shot = tmp_path / "shot.png"
    _browse(out / "index.html", f"--screenshot={shot}", "--window-size=1280,2000")
    from PIL import Image

    pixels = np.asarray(Image.open(shot).convert("L"), dtype=float)
    assert pixels.std() > 10  # not a blank page: text, graphs and the camera pictures
