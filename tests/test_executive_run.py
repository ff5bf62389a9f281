"""`executive run`: the shipped task trees against plugin doubles, embedded and across processes."""

from __future__ import annotations

import argparse
import json
import os
import select
import signal
import subprocess
import sys
import time

import pytest
from py_trees.common import Status

from executive.bus.session import free_loopback_endpoint
from executive.hosting import PluginSet
from executive.runner import executive_registry
from executive.tree import load_tree
from tests.conftest import DOUBLES, REPO, executive_env
from tests.doubles.table_robot import GroundTruthPerception, LeafFirstPlanner, SlowPlanner, TableRobot

DOUBLE_PLUGINS = ["--robot", f"{DOUBLES}:TableRobot", "--perception", f"{DOUBLES}:GroundTruthPerception",
                  "--planner", f"{DOUBLES}:LeafFirstPlanner"]


def summary_of(result) -> dict:
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_multiple_targets_tree_runs_embedded_and_writes_a_report(run_cli, tmp_path):
    result = run_cli("run", "trees/multiple_targets.xml", "--targets", "bowl,apple", *DOUBLE_PLUGINS, "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    summary = summary_of(result)
    # spoon off the bowl, the bowl, the apple; the plate and knife stay
    assert summary["status"] == "SUCCESS" and summary["grasps"] == 3 and summary["done"] is True
    assert json.loads((tmp_path / "summary.json").read_text())["grasps"] == 3
    log = [json.loads(line) for line in (tmp_path / "tree_log.jsonl").read_text().splitlines()]
    executed = [e for e in log if e["id"] == "ExecuteGrasp" and e["to"] == "SUCCESS"]
    assert len(executed) == 3
    assert summary["grasp_seconds"] == 30.0  # the double reports 10 s per successful grasp
    assert summary["privileged_plugins"] == []
    # one record per plan: the scene it was made for and the chain, the last one empty (done)
    records = [json.loads(p.read_text()) for p in sorted((tmp_path / "steps").glob("plan_*.json"))]
    assert len(records) == 4
    assert records[0]["plan"]["first"] == {"object": 2, "destination": "non_target", "carries": []}
    assert records[-1]["plan"]["chain"] == []
    assert len(records[0]["scene"]["objects"]) == 5 and len(records[-1]["scene"]["objects"]) == 2


def test_a_run_into_an_earlier_runs_directory_keeps_only_its_own_step_records(run_cli, tmp_path):
    steps = tmp_path / "steps"
    steps.mkdir()
    for name in ("plan_009.json", "step_009.png", "robot_steps.jsonl"):
        (steps / name).write_text("from an earlier, longer run")
    (tmp_path / "notes.txt").write_text("the user's own")
    result = run_cli("run", "trees/multiple_targets.xml", "--targets", "bowl,apple", *DOUBLE_PLUGINS, "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in steps.glob("plan_*.json")) == [f"plan_00{i}.json" for i in range(1, 5)]
    assert not (steps / "step_009.png").exists() and not (steps / "robot_steps.jsonl").exists()
    assert (tmp_path / "notes.txt").read_text() == "the user's own"


def test_oracle_runs_are_marked_privileged(run_cli):
    result = run_cli("run", "trees/clear_table.xml", *DOUBLE_PLUGINS, "--perception", "oracle")
    assert result.returncode == 0, result.stderr
    assert summary_of(result)["privileged_plugins"] == ["perception"]
    assert "privileged plugins (read the simulator's ground truth): perception" in result.stderr
    # the start shows progress: the first reset says it starts the robot, once
    assert result.stderr.count("ResetRobot RUNNING: starting the robot") == 1


def test_failed_grasp_is_retried(run_cli):
    result = run_cli("run", "trees/single_target.xml", "--targets", "3", *DOUBLE_PLUGINS, "-o", "robot.fail_grasps=1")
    assert result.returncode == 0, result.stderr
    summary = summary_of(result)
    assert summary["grasps"] == 2  # one failed attempt, one retry
    assert any("gripper closed on nothing" in f for f in summary["failures"])


def test_grasp_guard_stops_the_loop(run_cli):
    result = run_cli("run", "trees/clear_table.xml", *DOUBLE_PLUGINS, "--max-grasps", "2")
    assert result.returncode == 1
    assert summary_of(result)["grasps"] == 2
    assert result.stderr.strip().splitlines()[-1] == (
        "error: task failed: GraspBudgetLeft: grasp guard: 2 of at most 2 grasps used and the task is not done")


def test_single_target_tree_rejects_two_targets(run_cli):
    result = run_cli("run", "trees/single_target.xml", "--targets", "bowl,apple", *DOUBLE_PLUGINS)
    assert result.returncode == 1
    assert "takes 1..1 targets, got 2" in result.stderr


def test_unknown_plugin_is_one_clear_line(run_cli):
    result = run_cli("run", "trees/clear_table.xml", *DOUBLE_PLUGINS, "--robot", "no_such_robot")
    assert result.returncode == 2  # a usage error, not a failed run
    assert result.stderr.strip().startswith("error: unknown robot plugin 'no_such_robot'")
    assert "Traceback" not in result.stderr


def embedded_doubles(robot=None, planner=None) -> PluginSet:
    """The three plugin doubles embedded on the bus, each named after its class."""
    instances = {"robot": robot or TableRobot(), "perception": GroundTruthPerception(),
                 "planner": planner or LeafFirstPlanner()}
    return PluginSet.start({kind: type(p).__name__ for kind, p in instances.items()}, instances=instances)


def clear_table_in_process(robot=None, planner=None) -> None:
    """Run trees/clear_table.xml on the embedded doubles until it succeeds."""
    with embedded_doubles(robot=robot, planner=planner) as plugins:
        tree = load_tree(str(REPO / "trees/clear_table.xml"), executive_registry(), context={"plugins": plugins},
                         inputs={"seed": 0, "max_grasps": 20, "targets": None})
        assert tree.tick_until_done(period_s=0.002, timeout_s=60) is Status.SUCCESS


def test_clear_table_in_process_empties_the_table():
    robot = TableRobot()
    clear_table_in_process(robot=robot)
    assert robot.scene.objects == ()
    assert len(robot.grasps) == 5


class TaskCountingPlanner(LeafFirstPlanner):
    """Records the order of begin_task and plan calls."""

    def __init__(self):
        super().__init__()
        self.calls: list[str] = []

    def begin_task(self) -> None:
        self.calls.append("begin_task")

    def plan(self, scene, targets):
        self.calls.append("plan")
        return super().plan(scene, targets)


def test_task_trees_tell_the_planner_once_that_a_task_begins():
    planner = TaskCountingPlanner()
    clear_table_in_process(planner=planner)
    assert planner.calls[0] == "begin_task"
    assert planner.calls.count("begin_task") == 1 and planner.calls.count("plan") >= 5


def _bus_args(endpoint: str) -> argparse.Namespace:
    return argparse.Namespace(listen=None, connect=[endpoint], zenoh_config=None, namespace="t", prefix="tabletop")


def _serve(spec: str, endpoint: str, *options: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "executive.cli", "serve", spec, "--listen", endpoint, "--connect", endpoint,
         "--namespace", "t", *options],
        cwd=REPO, env=executive_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_tree_runs_against_a_planner_served_by_another_process():
    endpoint = free_loopback_endpoint()
    server = _serve(f"{DOUBLES}:LeafFirstPlanner", endpoint)
    try:
        robot = TableRobot()
        names = {"robot": "TableRobot", "perception": "GroundTruthPerception", "planner": f"{DOUBLES}:LeafFirstPlanner"}
        with PluginSet.start(names, remote={"planner"}, bus_args=_bus_args(endpoint), node_wait_s=60,
                             instances={"robot": robot, "perception": GroundTruthPerception()}) as plugins:
            tree = load_tree(str(REPO / "trees/multiple_targets.xml"), executive_registry(),
                             context={"plugins": plugins}, inputs={"seed": 0, "max_grasps": 10, "targets": "bowl"})
            assert tree.tick_until_done(period_s=0.002, timeout_s=60) is Status.SUCCESS
        assert [g.object for g in robot.grasps] == [2, 1]  # the spoon first, then the bowl
    finally:
        server.terminate()
        server.wait(timeout=10)


def test_a_remote_perception_gets_the_embedded_robot_on_the_network_and_nothing_else():
    # the served perception calls robot/ground_truth (PEER_KINDS), so the run serves its robot on
    # the network session; its planner stays on the private session, out of reach
    from executive.bus import Client, open_session
    from executive.hosting import PluginCalls

    endpoint = free_loopback_endpoint()
    server = _serve(f"{DOUBLES}:GroundTruthPerception", endpoint, "--peer", "robot=TableRobot")
    stranger = None
    try:
        robot = TableRobot()
        names = {"robot": "TableRobot", "perception": f"{DOUBLES}:GroundTruthPerception", "planner": "LeafFirstPlanner"}
        with PluginSet.start(names, remote={"perception"}, bus_args=_bus_args(endpoint), node_wait_s=60,
                             instances={"robot": robot, "planner": LeafFirstPlanner()}) as plugins:
            assert plugins.public_kinds == ["robot"] and plugins.networked
            assert plugins.calls.client_for("planner") is not plugins.calls.client_for("robot")
            tree = load_tree(str(REPO / "trees/multiple_targets.xml"), executive_registry(),
                             context={"plugins": plugins}, inputs={"seed": 0, "max_grasps": 10, "targets": "bowl"})
            assert tree.tick_until_done(period_s=0.002, timeout_s=60) is Status.SUCCESS
            # a stranger on the served perception's endpoint: peers do not relay, and the run
            # listens nowhere, so it reaches neither the robot nor the planner
            stranger = open_session(connect=[endpoint], listen=[])
            seen = PluginCalls(Client(stranger), {"robot": "TableRobot", "planner": "LeafFirstPlanner"}, "t")
            assert seen.wait_for_nodes(["robot", "planner"], 3) == ["robot", "planner"]
            seen.client.close()
        assert [g.object for g in robot.grasps] == [2, 1]
    finally:
        if stranger is not None:
            stranger.close()
        server.terminate()
        server.wait(timeout=10)


GRASP_ONLY = """<root BTCPP_format="4" main_tree_to_execute="Main"><BehaviorTree ID="Main"><Sequence>
  <Observe observation="{observation}"/>
  <Perceive observation="{observation}" scene="{scene}"/>
  <UpdateTargets scene="{scene}" targets="{targets}" target_ids="{ids}"/>
  <Plan scene="{scene}" targets="{ids}" plan="{plan}"/>
  <ExecuteGrasp plan="{plan}" scene="{scene}" result="{result}" timeout_ms="60000"/>
</Sequence></BehaviorTree></root>"""


def test_robot_killed_mid_grasp_fails_the_action_quickly():
    endpoint = free_loopback_endpoint()
    server = _serve(f"{DOUBLES}:TableRobot", endpoint, "-o", "execute_delay_s=30")
    try:
        names = {"robot": f"{DOUBLES}:TableRobot", "perception": "GroundTruthPerception", "planner": "LeafFirstPlanner"}
        with PluginSet.start(names, remote={"robot"}, bus_args=_bus_args(endpoint), node_wait_s=60,
                             instances={"perception": GroundTruthPerception(), "planner": LeafFirstPlanner()}) as plugins:
            tree = load_tree(GRASP_ONLY, executive_registry(), context={"plugins": plugins}, inputs={"targets": "3"})
            deadline = time.monotonic() + 30
            while tree.find("ExecuteGrasp").status is not Status.RUNNING and time.monotonic() < deadline:
                tree.tick()
                time.sleep(0.005)
            assert tree.find("ExecuteGrasp").status is Status.RUNNING
            os.kill(server.pid, signal.SIGKILL)
            killed = time.monotonic()
            status = tree.tick_until_done(period_s=0.005, timeout_s=20)
            elapsed = time.monotonic() - killed
        assert status is Status.FAILURE
        assert "node_lost" in tree.get("error")
        assert elapsed < 5.0, f"lost node noticed after {elapsed:.1f} s"
    finally:
        server.kill()
        server.wait(timeout=10)


def test_halt_cancels_a_running_plugin_call():
    xml = """<root BTCPP_format="4" main_tree_to_execute="Main"><BehaviorTree ID="Main"><Sequence>
      <Observe observation="{observation}"/>
      <Perceive observation="{observation}" scene="{scene}"/>
      <Fallback>
        <Timeout msec="100"><Plan scene="{scene}" targets="1" plan="{plan}"/></Timeout>
        <Script code="halted := true"/>
      </Fallback>
    </Sequence></BehaviorTree></root>"""
    with embedded_doubles(planner=SlowPlanner(delay_s=3.0)) as plugins:
        tree = load_tree(xml, executive_registry(), context={"plugins": plugins})
        started = time.monotonic()
        assert tree.tick_until_done(period_s=0.005, timeout_s=10) is Status.SUCCESS
        assert time.monotonic() - started < 2.0
        assert tree.get("halted") is True
        assert tree.get("plan", None) is None


def test_plugin_timeout_fails_the_node_with_the_reason_on_the_blackboard():
    xml = """<root BTCPP_format="4" main_tree_to_execute="Main"><BehaviorTree ID="Main"><Sequence>
      <Observe observation="{observation}"/>
      <Perceive observation="{observation}" scene="{scene}"/>
      <Plan scene="{scene}" targets="1" plan="{plan}" timeout_ms="200" error="{why}"/>
    </Sequence></BehaviorTree></root>"""
    with embedded_doubles(planner=SlowPlanner(delay_s=2.0)) as plugins:
        tree = load_tree(xml, executive_registry(), context={"plugins": plugins})
        started = time.monotonic()
        assert tree.tick_until_done(period_s=0.005, timeout_s=10) is Status.FAILURE
        assert time.monotonic() - started < 1.5
        assert tree.get("why").startswith("planner/plan: timeout")


def test_cli_run_with_a_planner_served_by_executive_serve(run_cli):
    endpoint = free_loopback_endpoint()
    server = _serve(f"{DOUBLES}:LeafFirstPlanner", endpoint)
    try:
        result = run_cli("run", "trees/multiple_targets.xml", "--targets", "bowl", *DOUBLE_PLUGINS,
                         "--remote", "planner", "--connect", endpoint, "--namespace", "t")
        assert result.returncode == 0, result.stderr
        assert "embedded: perception, robot" in result.stderr
        assert summary_of(result)["grasps"] == 2
    finally:
        server.terminate()
        server.wait(timeout=10)


@pytest.mark.parametrize("planner, grasps", [("traversal", 5), ("hsrn_pomdp", 3)])
def test_clear_table_with_the_shipped_planners(run_cli, planner, grasps, tmp_path):
    # traversal removes one object per grasp; hsrn_pomdp lifts stably stacked objects together
    # when the robot carries well (the packaged file holds the simulated UR5e's measured rates,
    # whose plate drops what it carries, and the POMDP rightly lifts the bowl off it first there)
    rates = tmp_path / "rates.json"
    rates.write_text(json.dumps({"default": {"grasp": 0.9, "carry": 0.97}, "categories": {}}))
    options = ["-o", f"planner.success_rates_file={rates}"] if planner.startswith("hsrn") else []
    result = run_cli("run", "trees/clear_table.xml", *DOUBLE_PLUGINS, "--planner", planner, *options)
    assert result.returncode == 0, result.stderr
    assert summary_of(result)["grasps"] == grasps


def test_loop_ends_when_the_last_target_left_the_table(run_cli, tmp_path):
    # a robot that cannot take the spoon out of the bowl but carries the two well
    rates = tmp_path / "rates.json"
    rates.write_text(json.dumps({"default": {"grasp": 0.9, "carry": 0.9}, "categories": {
        "bowl": {"grasp": 1.0, "carry": 0.95, "child_alone": {"spoon": {"grasp": 0.05, "drag": 0.0}}}}}))
    result = run_cli("run", "trees/single_target.xml", "--targets", "bowl", *DOUBLE_PLUGINS, "--planner", "hsrn_pomdp",
                     "-o", f"planner.success_rates_file={rates}")
    assert result.returncode == 0, result.stderr
    summary = summary_of(result)
    # one grasp: the bowl with the spoon in it (hsrn_pomdp brings the two together), and the
    # loop ends with the bowl gone
    assert summary["done"] is True and summary["grasps"] == 1


def test_an_embedded_run_never_reaches_plugins_of_another_setup_on_the_machine(run_cli):
    # a robot served on the default rendezvous and namespace, with the same node name, failing
    # every grasp: an embedded run must keep talking to its own plugins only
    stranger = subprocess.Popen(
        [sys.executable, "-u", "-m", "executive.cli", "serve", f"{DOUBLES}:TableRobot", "-o", "fail_grasps=1000"],
        cwd=REPO, env=executive_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        ready, _, _ = select.select([stranger.stdout], [], [], 60)
        assert ready and "serving robot plugin" in stranger.stdout.readline()
        result = run_cli("run", "trees/multiple_targets.xml", "--targets", "bowl", *DOUBLE_PLUGINS)
        assert result.returncode == 0, result.stderr
        assert summary_of(result)["grasps"] == 2 and "failed" not in result.stderr
    finally:
        stranger.terminate()
        stranger.wait(timeout=10)


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_halts_the_run_and_keeps_its_report(tmp_path, sig, code):
    run = subprocess.Popen([sys.executable, "-m", "executive.cli", "run", "trees/multiple_targets.xml",
                            "--targets", "bowl,apple", *DOUBLE_PLUGINS, "-o", "robot.execute_delay_s=5",
                            "--out", str(tmp_path)],
                           cwd=REPO, env=executive_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for line in run.stderr:  # wait for the first grasp to be under way
            if "Plan SUCCESS" in line:
                break
        time.sleep(0.5)
        sent = time.monotonic()
        run.send_signal(sig)
        out, err = run.communicate(timeout=30)
        took = time.monotonic() - sent
    finally:
        run.kill()
    assert run.returncode == code, err
    assert took < 5.0  # not the 5 s the grasp would have taken, nor the rest of the episode
    assert f"interrupted by {signal.Signals(sig).name}: the tree was halted; report in {tmp_path}" in err
    summary = json.loads((tmp_path / "summary.json").read_text())
    # the grasp counter counts the grasp that was under way
    assert summary["status"] == f"INTERRUPTED ({signal.Signals(sig).name})" and summary["grasps"] == 1
    log = [json.loads(line) for line in (tmp_path / "tree_log.jsonl").read_text().splitlines()]
    assert any(e["id"] == "ExecuteGrasp" and e["from"] == "RUNNING" and e["to"] == "IDLE" for e in log)  # halted


def test_a_failed_grasp_that_moved_something_is_not_retried_from_the_old_frame(run_cli, tmp_path):
    # the spoon's first grasp fails but drags the knife off the table: the scene changed, so the
    # next grasp comes from a fresh look and a new plan, not the retry of the old one
    result = run_cli("run", "trees/clear_table.xml", *DOUBLE_PLUGINS, "-o", "robot.drags=spoon", "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    grasps = [json.loads(p.read_text()) for p in sorted((tmp_path / "steps").glob("grasp_*.json"))]
    [failed] = [k for k, g in enumerate(grasps) if not g["result"]["success"]]
    assert grasps[failed]["result"]["moved"]  # it moved the knife
    assert grasps[failed + 1]["plan"] != grasps[failed]["plan"]  # replanned from a fresh look
    assert summary_of(result)["grasps"] == len(grasps)


def test_the_robot_giving_up_on_an_object_leaves_it_be_and_the_task_ends_with_its_reason(run_cli, tmp_path):
    # the apple is out of reach: the robot says it gives up; the plans leave the apple be, the
    # rest of the table is cleared, and then the task ends with the robot's reason instead of
    # spending the 20-grasp budget on the apple
    result = run_cli("run", "trees/clear_table.xml", *DOUBLE_PLUGINS, "-o", "robot.unreachable=apple", "--out", str(tmp_path))
    assert result.returncode == 1
    summary = summary_of(result)
    grasps = [json.loads(p.read_text()) for p in sorted((tmp_path / "steps").glob("grasp_*.json"))]
    apple_grasps = [g for g in grasps if not g["result"]["success"]]
    assert len(apple_grasps) == 1 and apple_grasps[0]["result"]["gave_up"]  # asked once, never again
    assert sum(g["result"]["success"] for g in grasps) == len(grasps) - 1 >= 3  # everything else was fetched
    assert summary["status"] == "FAILURE" and summary["grasps"] == len(grasps) < 20
    assert summary["failures"][-1].startswith("Plan: the robot gave up on every remaining target: apple (object ")
    assert summary["failures"][-1].endswith("out of reach: the apple is too far")
    assert "error: task failed: Plan: the robot gave up on every remaining target: apple" in result.stderr
