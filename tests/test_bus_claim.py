"""Integrity of a run: a robot obeys the zenoh session that reset it. Another session's (or an
anonymous caller's) reset, observe or execute is refused with a ForeignRun error and logged, the
owning run is unaffected, and the claim ends when the owner's session is gone."""

from __future__ import annotations

import json
import logging
import subprocess
import sys
import time

import pytest

from executive.bus import Client, open_embedded_session, open_session
from executive.bus.session import free_loopback_endpoint
from executive.hosting import PluginCallError, PluginCalls, PluginHost
from executive.messages import GraspAction, SceneSpec
from tests.conftest import DOUBLES, REPO, executive_env
from tests.doubles.table_robot import TableRobot

try:
    from bus_doubles.harness import unique_namespace
except ImportError:  # tests/ collected as a package
    from tests.bus_doubles.harness import unique_namespace

PROBE = str(REPO / "tests" / "bus_doubles" / "bus_probe.py")
GRASP_APPLE = GraspAction(object=3, category="apple", bbox=(70, 20, 90, 40), destination="target")


@pytest.fixture()
def robot_bus():
    """A TableRobot served on its own session; yields (robot, host, endpoint, namespace)."""
    server, endpoint = open_embedded_session()
    namespace = unique_namespace()
    robot = TableRobot()
    robot.NAME = "TableRobot"
    host = PluginHost(robot, server, namespace)
    yield robot, host, endpoint, namespace
    host.close()
    server.close()


def robot_calls(endpoint: str, namespace: str):
    session = open_session(connect=[endpoint], listen=[])
    calls = PluginCalls(Client(session), {"robot": "TableRobot"}, namespace)
    assert not calls.wait_for_nodes(["robot"], 20)
    return session, calls


def test_a_foreign_reset_and_grasp_are_refused_and_the_run_is_unaffected(robot_bus, caplog):
    robot, host, endpoint, namespace = robot_bus
    run_session, run = robot_calls(endpoint, namespace)
    other_session, other = robot_calls(endpoint, namespace)
    try:
        run.call("robot", "reset", SceneSpec(seed=0))
        assert host.claim.owner == run.client.caller
        with caplog.at_level(logging.WARNING, logger="executive.bus.claim"):
            for verb, args in (("reset", (SceneSpec(seed=1, options={"scene": {"version": 1, "objects": []}}),)),
                               ("execute", (GRASP_APPLE,)), ("observe", ())):
                with pytest.raises(PluginCallError, match=rf"remote_error: ForeignRun: robot TableRobot belongs to the "
                                                          rf"run of session {run.client.caller}, which reset it; "
                                                          rf"{verb} from session {other.client.caller} refused"):
                    other.call("robot", verb, *args)
        assert host.claim.refused == 3
        assert [r.getMessage().endswith("refused") for r in caplog.records].count(True) == 3
        assert len(robot.scene.objects) == 5 and robot.grasps == []  # nothing of the foreign calls happened
        # the privileged read channel stays open to other sessions (a served oracle perception)
        assert len(other.call("robot", "ground_truth").objects) == 5
        # the run goes on as if nothing happened
        assert run.call("robot", "execute", GRASP_APPLE).success
        assert run.call("robot", "observe").stamp == 10.0
    finally:
        for session in (other_session, run_session):
            session.close()


def test_the_claim_ends_when_the_owners_session_is_gone(robot_bus):
    robot, host, endpoint, namespace = robot_bus
    first_session, first = robot_calls(endpoint, namespace)
    first.call("robot", "reset", SceneSpec(seed=0))
    second_session, second = robot_calls(endpoint, namespace)
    try:
        with pytest.raises(PluginCallError, match="ForeignRun"):
            second.call("robot", "reset", SceneSpec(seed=0))
        first_session.close()  # the first run ends: its link drops
        deadline = time.monotonic() + 10
        while True:
            try:
                second.call("robot", "reset", SceneSpec(seed=0))
                break
            except PluginCallError:
                assert time.monotonic() < deadline, "the claim outlived its run's session"
                time.sleep(0.1)
        assert host.claim.owner == second.client.caller
        assert second.call("robot", "execute", GRASP_APPLE).success
    finally:
        second_session.close()


def test_an_anonymous_caller_is_served_only_while_no_run_owns_the_robot(robot_bus):
    _, host, endpoint, namespace = robot_bus
    from tests.test_bus_protocol_doc import call  # the plain client of docs/protocol.md, no attachment

    anonymous = open_session(connect=[endpoint], listen=[])
    run_session, run = robot_calls(endpoint, namespace)
    try:
        key = run.key("robot", "reset")
        spec = {"spec": {"type": "SceneSpec", "body": {"version": 1, "seed": 0, "options": {}}}}
        ok, reply = call(anonymous, key, spec)
        assert ok and host.claim.owner is None  # served, but an anonymous caller claims nothing
        run.call("robot", "reset", SceneSpec(seed=0))
        ok, reply = call(anonymous, key, spec)
        assert not ok and reply["error"]["type"] == "ForeignRun"
        assert "reset from an anonymous caller (no caller attachment) refused" in reply["error"]["message"]
    finally:
        for session in (run_session, anonymous):
            session.close()


def test_a_second_process_is_refused_mid_run_and_the_run_succeeds(tmp_path):
    """`executive run` drives a served robot; halfway through, another process resets it and
    grasps: refused, logged by the robot's host, and the run fetches all it should."""
    endpoint = free_loopback_endpoint()
    server = subprocess.Popen([sys.executable, "-u", "-m", "executive.cli", "serve", f"{DOUBLES}:TableRobot",
                               "--listen", endpoint, "--namespace", "t", "-o", "execute_delay_s=0.5"],
                              cwd=REPO, env=executive_env(), stderr=subprocess.PIPE, text=True)
    run = None
    try:
        assert "serving robot plugin" in server.stderr.readline()
        run = subprocess.Popen([sys.executable, "-u", "-m", "executive.cli", "run", "trees/multiple_targets.xml",
                                "--targets", "bowl,apple", "--robot", f"{DOUBLES}:TableRobot",
                                "--perception", f"{DOUBLES}:GroundTruthPerception", "--planner",
                                f"{DOUBLES}:LeafFirstPlanner", "--remote", "robot", "--connect", endpoint,
                                "--namespace", "t", "--out", str(tmp_path)],
                               cwd=REPO, env=executive_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for line in run.stderr:
            if "ExecuteGrasp SUCCESS" in line:  # mid-task: one grasp done, two to go
                break
        probe = subprocess.run([sys.executable, PROBE, "--connect", endpoint, "--namespace", "t", "--robot",
                                "TableRobot", "--calls", "reset,execute,observe"],
                               cwd=REPO, env=executive_env(), capture_output=True, text=True, timeout=120)
        assert run.poll() is None  # the foreign calls came while the run was in its task
        report = json.loads(probe.stdout.strip().splitlines()[-1])
        assert [(c["verb"], c["ok"], c.get("kind")) for c in report["calls"]] == [
            ("reset", False, "remote_error"), ("execute", False, "remote_error"), ("observe", False, "remote_error")]
        assert all("ForeignRun" in c["error"] for c in report["calls"])
        out, err = run.communicate(timeout=120)
        assert run.returncode == 0, err
        summary = json.loads(out.strip().splitlines()[-1])
        assert summary["status"] == "SUCCESS" and summary["grasps"] == 3 and summary["failures"] == []
    finally:
        for process in (run, server):
            if process is not None and process.poll() is None:
                process.terminate()
        server_log = server.communicate(timeout=20)[1]
    assert server_log.count("refused") == 3 and "reset from session" in server_log


def test_a_malformed_caller_attachment_is_a_bad_request(robot_bus):
    _, host, endpoint, namespace = robot_bus
    from tests.test_bus_protocol_doc import decode_frame, encode_frame

    session = open_session(connect=[endpoint], listen=[])
    try:
        key = f"tabletop/{namespace}/robot/TableRobot/observe"
        deadline = time.monotonic() + 20
        while True:
            replies = list(session.get(key, payload=encode_frame({}), attachment=b"not json", timeout=10.0))
            if replies or time.monotonic() > deadline:
                break
            time.sleep(0.1)  # the link is not up yet
        error = decode_frame(replies[0].err.payload.to_bytes())["error"]
        assert error["type"] == "BadRequest" and "attachment is not UTF-8 JSON" in error["message"]
        assert host.claim.owner is None
    finally:
        session.close()
