"""Embedded plugins that start in a process of their own (``Plugin.START_APART``), as `executive run`
starts the learned perception: served by a child process over an owner-only Unix socket, waited
for by the first call, stopped with the run, and a child that exits ends the run with its words."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest
from py_trees.common import Status

from executive.hosting import PluginCallError, PluginSet
from executive.plugin_process import CallOnceUp
from executive.messages import SceneGraph, SceneSpec
from executive.plugins import PluginError
from executive.runner import executive_registry
from executive.tree import load_tree
from tests.conftest import DOUBLES, REPO, executive_env
from tests.doubles.table_robot import LeafFirstPlanner, TableRobot

APART = f"{DOUBLES}:ApartGroundTruthPerception"


@pytest.fixture
def child_env(monkeypatch):
    """A child process started by PluginSet imports the test doubles as this process does."""
    monkeypatch.setenv("PYTHONPATH", executive_env()["PYTHONPATH"])
    monkeypatch.chdir(REPO)


def start(apart: bool = True, **options) -> PluginSet:
    names = {"robot": "TableRobot", "perception": APART, "planner": "LeafFirstPlanner"}
    return PluginSet.start(names, instances={"robot": TableRobot(), "planner": LeafFirstPlanner()}, apart=apart,
                           options={"perception": options})


def test_a_plugin_that_starts_apart_runs_in_a_child_process_on_an_owner_only_socket(child_env):
    with start() as plugins:
        [child] = plugins.apart
        assert child.kind == "perception" and child.process.pid != os.getpid() and child.process.poll() is None
        directory = Path(plugins._socket_dir)
        assert stat.S_IMODE(directory.stat().st_mode) == 0o700  # no other user may reach the socket
        assert (directory / "bus.sock").is_socket()
        plugins.call("robot", "reset", SceneSpec(seed=0))
        # the child's perceive asks the robot, embedded in this process, across the socket
        scene = plugins.call("perception", "perceive", plugins.call("robot", "observe"), timeout_s=60)
        assert isinstance(scene, SceneGraph)
        assert scene.to_dict() == plugins.call("robot", "ground_truth").to_dict()
        tree = load_tree(str(REPO / "trees/clear_table.xml"), executive_registry(), context={"plugins": plugins},
                         inputs={"seed": 0, "max_grasps": 20, "targets": None})
        assert tree.tick_until_done(period_s=0.002, timeout_s=60) is Status.SUCCESS
    assert child.process.poll() is not None  # stopped with the run
    assert not directory.exists()


def test_the_first_call_waits_for_a_child_still_starting(child_env):
    with start() as plugins:
        plugins.call("robot", "reset", SceneSpec(seed=0))
        observation = plugins.call("robot", "observe")
        pending = plugins.call_async("perception", "perceive", observation, timeout_s=60)
        # the child is still importing (a second or more); the double's reset and observe take milliseconds
        assert isinstance(pending, CallOnceUp) and pending.poll() is None
        outcome = pending.wait(60)
        assert outcome is not None and outcome.ok, outcome
        assert plugins.nodes.take_events() == []  # coming up is no outage and no comeback
        assert plugins.nodes.epoch("perception") == 0


def test_one_process_builds_every_plugin_here(child_env):
    with start(apart=False) as plugins:
        assert plugins.apart == []
        plugins.call("robot", "reset", SceneSpec(seed=0))
        assert isinstance(plugins.call("perception", "perceive", plugins.call("robot", "observe")), SceneGraph)


def test_a_child_that_dies_fails_its_calls_with_why_and_the_run_sees_it(child_env):
    with start() as plugins:
        plugins.call("robot", "reset", SceneSpec(seed=0))
        observation = plugins.call("robot", "observe")
        assert plugins.call_async("perception", "perceive", observation, timeout_s=60).wait(60).ok
        [child] = plugins.apart
        child.process.kill()
        child.process.wait(10)
        why = plugins.child_failure()
        assert why is not None and why.startswith("perception plugin") and "exited with code -9" in why


def test_a_run_whose_child_cannot_start_ends_with_the_childs_error(run_cli, tmp_path):
    result = run_cli("run", "trees/clear_table.xml", "--robot", f"{DOUBLES}:TableRobot", "--perception", APART,
                     "--planner", f"{DOUBLES}:LeafFirstPlanner", "--option", "perception.no_such_option=1",
                     "--out", str(tmp_path))
    assert result.returncode in (1, 2), result.stderr  # at start (2), or once the tree waited for it (1)
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("error: ") and "no_such_option" in last and "exited with code" in last
    assert "Traceback" not in result.stderr
    # the child's own output outlives the run, in the run's output directory
    assert "no_such_option" in (tmp_path / "perception.log").read_text()
    if result.returncode == 1:  # the tree had started: the report says what ended it
        summary = json.loads((tmp_path / "summary.json").read_text())
        assert summary["status"] == "ERROR" and "no_such_option" in summary["failures"][-1]


def test_a_bad_option_of_a_child_fails_the_start_or_the_first_call_with_the_childs_words(child_env):
    with pytest.raises((PluginError, PluginCallError), match="no_such_option.*|.*no_such_option"):
        with start(no_such_option=1) as plugins:
            plugins.call("robot", "reset", SceneSpec(seed=0))
            plugins.call("perception", "perceive", plugins.call("robot", "observe"), timeout_s=60)


def test_serve_until_stdin_closes_ends_when_its_parent_does():
    serve = subprocess.Popen([sys.executable, "-m", "executive.cli", "serve", "planner.traversal", "--connect",
                              "unixsock-stream//nonexistent/bus.sock", "--until-stdin-closes"],
                             cwd=REPO, env=executive_env(), stdin=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        line = serve.stderr.readline()
        assert line.startswith("serving planner plugin"), line
        assert serve.poll() is None and time.monotonic() < deadline
        serve.stdin.close()
        assert serve.wait(30) == 0
    finally:
        if serve.poll() is None:
            serve.kill()


def test_a_run_reads_its_perceptions_measured_recall_for_the_planner_and_the_tracking():
    from executive.plugins import with_perception_recall
    from tests.doubles.table_robot import MeasuredGroundTruthPerception

    names = {"robot": "TableRobot", "perception": f"{DOUBLES}:MeasuredGroundTruthPerception",
             "planner": "hsrn_pomdp"}
    options = with_perception_recall(names, {})
    assert options["planner"]["recall_file"] == str(MeasuredGroundTruthPerception.RECALL_FILE)
    # the user's own choice stands; a planner that models no perception gets none
    assert with_perception_recall(names, {"planner": {"recall_file": "mine.json"}})["planner"] == \
        {"recall_file": "mine.json"}
    assert with_perception_recall({**names, "planner": "traversal"}, {}).get("planner", {}) == {}
    with PluginSet.start(names, instances={"robot": TableRobot(), "planner": LeafFirstPlanner()}) as plugins:
        assert plugins.perception_recall == json.loads(MeasuredGroundTruthPerception.RECALL_FILE.read_text())
    names["perception"] = f"{DOUBLES}:GroundTruthPerception"
    with PluginSet.start(names, instances={"robot": TableRobot(), "planner": LeafFirstPlanner()}) as plugins:
        assert plugins.perception_recall is None
