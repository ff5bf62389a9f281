"""Faults of a served plugin during `executive run`: killed and restarted, frozen, cut off.

* kill -9 of a served planner mid-plan, then a restart: the Plan fails at once (node_lost), the
  tree's RetryAfterReconnect waits for the node, BeginTask is sent again to the new process (the
  TaskPlanner double refuses to plan without it) and the run succeeds; its log records the outage.
* SIGSTOP of a served robot mid-grasp: nothing closes the link, so only the lease can tell; the
  grasp fails within 2x the lease, and the run ends within 1 s after that. A frozen planner's Plan
  fails as fast; the run then waits --node-wait for it to come back, and ends.
* a cut veth link between two network namespaces mid-plan: the Plan fails within 2x the lease;
  once the link is back, zenoh reconnects, the planner is told the task again and the run succeeds.

The figures these runs gave are in docs/results.md ("Bus: concurrency and faults").
"""

from __future__ import annotations

import json
import queue
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from executive.bus.session import free_loopback_endpoint
from tests.bus_doubles.netns import NetnsPair, NetnsUnavailable
from tests.conftest import DOUBLES, REPO, executive_env

EXECUTIVE = [sys.executable, "-u", "-m", "executive.cli"]
LEASE_S = 1.0
EMBEDDED = ["--robot", f"{DOUBLES}:TableRobot", "--perception", f"{DOUBLES}:GroundTruthPerception"]
TASK_PLANNER = f"{DOUBLES}:TaskPlanner"


class Lines:
    """A child process whose stderr lines are read on a thread, each with the time it arrived."""

    def __init__(self, argv: list[str]) -> None:
        self.process = subprocess.Popen(argv, cwd=REPO, env=executive_env(), stdout=subprocess.PIPE,
                                        stderr=subprocess.PIPE, text=True)
        self.seen: list[str] = []
        self._lines: queue.Queue = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.process.stderr is not None
        try:
            for line in self.process.stderr:
                self._lines.put((time.monotonic(), line))
        except ValueError:  # finish() closed the pipe: communicate() read the rest
            pass
        self._lines.put((time.monotonic(), None))

    def wait_for(self, text: str, timeout_s: float = 60.0) -> float:
        """The time the first line holding ``text`` arrived (lines before it are kept in ``seen``)."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                at, line = self._lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                raise AssertionError(f"no line with {text!r} within {timeout_s} s; got:\n{''.join(self.seen)}") from None
            if line is None:
                raise AssertionError(f"exited ({self.process.wait()}) before {text!r}:\n{''.join(self.seen)}")
            self.seen.append(line)
            if text in line:
                return at

    def finish(self, timeout_s: float = 60.0) -> tuple[int, str]:
        """Wait for the exit; (exit code, stdout)."""
        out, _ = self.process.communicate(timeout=timeout_s)
        return self.process.returncode, out

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
        self.process.wait(10)


def serve(spec: str, listen: str, *extra: str, prefix: list[str] | None = None) -> Lines:
    served = Lines([*(prefix or []), *EXECUTIVE, "serve", spec, "--listen", listen, "--namespace", "t",
                    "--lease", str(LEASE_S), *extra])
    served.wait_for("serving ")
    return served


def tree_log(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "tree_log.jsonl").read_text().splitlines()]


def check_recovered_run(code: int, stdout: str, out: Path, run: Lines) -> dict:
    """The run succeeded after one planner outage, telling the planner the task twice."""
    assert code == 0, "".join(run.seen)
    summary = json.loads(stdout.strip().splitlines()[-1])
    assert summary["status"] == "SUCCESS" and summary["grasps"] == 3
    [outage] = summary["outages"]
    assert outage["kind"] == "planner" and outage["back_s"] > outage["lost_s"]
    assert any(f.startswith("Plan: planner/plan: node_lost") for f in summary["failures"]), summary["failures"]
    log = tree_log(out)
    assert [e["event"] for e in log if "plugin_node" in e] == ["lost", "back"]
    told = [e["t"] for e in log if e.get("id") == "BeginTask" and e["to"] == "SUCCESS"]
    back = next(e["t"] for e in log if e.get("event") == "back")
    plans = [e["t"] for e in log if e.get("id") == "Plan" and e["to"] == "SUCCESS"]
    assert len(told) == 2 and told[1] > back  # told again once the node was back, before it planned
    assert any(t > told[1] for t in plans)
    return summary


def test_a_planner_killed_mid_plan_and_restarted_is_told_the_task_again_and_the_run_succeeds(tmp_path):
    endpoint = free_loopback_endpoint()
    planner = serve(TASK_PLANNER, endpoint, "-o", "delay_s=1.0")
    run = restarted = None
    try:
        run = Lines([*EXECUTIVE, "run", "trees/multiple_targets.xml", "--targets", "bowl,apple", *EMBEDDED,
                     "--planner", TASK_PLANNER, "--remote", "planner", "--connect", endpoint, "--namespace", "t",
                     "--lease", str(LEASE_S), "--out", str(tmp_path)])
        run.wait_for("Perceive SUCCESS")
        time.sleep(0.4)  # the first Plan is under way (it takes 1 s)
        planner.process.send_signal(signal.SIGKILL)
        killed = time.monotonic()
        failed = run.wait_for("Plan FAILURE", timeout_s=10)
        planner.stop()
        time.sleep(0.5)  # the run waits, RUNNING, for the planner to come back
        restarted = serve(TASK_PLANNER, endpoint, "-o", "delay_s=0.2")
        up = time.monotonic()
        back = run.wait_for("planner node", timeout_s=30)  # "... went away" came first
        if "is back" not in run.seen[-1]:
            back = run.wait_for("is back", timeout_s=30)
        planned = run.wait_for("Plan SUCCESS", timeout_s=30)
        code, stdout = run.finish()
        print(f"Plan failed {(failed - killed) * 1000:.0f} ms after kill -9; node back {back - up:.2f} s after the "
              f"restarted planner was up; planned {planned - back:.2f} s after that")
        assert failed - killed < 2.0
        check_recovered_run(code, stdout, tmp_path, run)
    finally:
        for process in (run, planner, restarted):
            if process is not None:
                process.stop()


def test_a_frozen_robot_fails_the_grasp_within_twice_the_lease_and_the_run_ends_promptly():
    endpoint = free_loopback_endpoint()
    robot = serve(f"{DOUBLES}:TableRobot", endpoint, "-o", "execute_delay_s=5")
    run = None
    try:
        run = Lines([*EXECUTIVE, "run", "trees/multiple_targets.xml", "--targets", "bowl,apple",
                     "--robot", f"{DOUBLES}:TableRobot", "--perception", f"{DOUBLES}:GroundTruthPerception",
                     "--planner", f"{DOUBLES}:LeafFirstPlanner", "--remote", "robot", "--connect", endpoint,
                     "--namespace", "t", "--lease", str(LEASE_S)])
        run.wait_for("Plan SUCCESS")
        time.sleep(0.5)  # the first grasp is under way (it takes 5 s)
        robot.process.send_signal(signal.SIGSTOP)
        frozen = time.monotonic()
        failed = run.wait_for("ExecuteGrasp FAILURE", timeout_s=4 * LEASE_S)
        code, stdout = run.finish(timeout_s=30)
        ended = time.monotonic()
        print(f"grasp failed {failed - frozen:.2f} s after SIGSTOP (lease {LEASE_S} s); run ended "
              f"{ended - failed:.2f} s after that")
        assert failed - frozen < 2 * LEASE_S
        assert ended - failed < 1.0
        assert code == 1
        summary = json.loads(stdout.strip().splitlines()[-1])
        assert summary["status"] == "FAILURE" and summary["outages"][0]["kind"] == "robot"
        assert any("node_lost" in f for f in summary["failures"])
    finally:
        if run is not None:
            run.stop()
        robot.process.send_signal(signal.SIGCONT)
        robot.stop()


def test_a_frozen_planner_fails_the_plan_within_twice_the_lease_and_the_run_ends_after_the_node_wait():
    endpoint = free_loopback_endpoint()
    planner = serve(TASK_PLANNER, endpoint, "-o", "delay_s=1.0")
    node_wait_s = 3.0
    run = None
    try:
        run = Lines([*EXECUTIVE, "run", "trees/multiple_targets.xml", "--targets", "bowl,apple", *EMBEDDED,
                     "--planner", TASK_PLANNER, "--remote", "planner", "--connect", endpoint, "--namespace", "t",
                     "--lease", str(LEASE_S), "--node-wait", str(node_wait_s)])
        run.wait_for("Perceive SUCCESS")
        time.sleep(0.3)  # the first Plan is under way
        planner.process.send_signal(signal.SIGSTOP)
        frozen = time.monotonic()
        failed = run.wait_for("Plan FAILURE", timeout_s=4 * LEASE_S)
        code, stdout = run.finish(timeout_s=30)
        ended = time.monotonic()
        print(f"Plan failed {failed - frozen:.2f} s after SIGSTOP; the run waited for the planner and ended "
              f"{ended - failed:.2f} s after that (--node-wait {node_wait_s:g})")
        assert failed - frozen < 2 * LEASE_S
        assert node_wait_s <= ended - failed < node_wait_s + 1.5
        summary = json.loads(stdout.strip().splitlines()[-1])
        assert code == 1 and summary["outages"][0]["back_s"] is None
        assert summary["failures"][-1] == "RetryAfterReconnect: the planner node did not come back within 3 s"
    finally:
        if run is not None:
            run.stop()
        planner.process.send_signal(signal.SIGCONT)
        planner.stop()


@pytest.fixture()
def hosts():
    try:
        pair = NetnsPair(subnet="10.78.0").create()
    except NetnsUnavailable as exc:
        pytest.skip(f"network namespaces cannot be created here: {exc}")
    yield pair
    pair.delete()


def test_a_cut_link_fails_the_plan_within_twice_the_lease_and_the_run_recovers_when_it_heals(hosts, tmp_path):
    endpoint = f"tcp/{hosts.address_a}:7460"
    planner = serve(TASK_PLANNER, endpoint, "-o", "delay_s=1.0", prefix=hosts.command(hosts.a, []))
    run = None
    try:
        run = Lines(hosts.command(hosts.b, [*EXECUTIVE, "run", "trees/multiple_targets.xml", "--targets",
                                            "bowl,apple", *EMBEDDED, "--planner", TASK_PLANNER, "--remote", "planner",
                                            "--connect", endpoint, "--namespace", "t", "--lease", str(LEASE_S),
                                            "--out", str(tmp_path)]))
        run.wait_for("Perceive SUCCESS")
        time.sleep(0.3)  # the first Plan is under way
        hosts.set_link(False)
        cut = time.monotonic()
        failed = run.wait_for("Plan FAILURE", timeout_s=4 * LEASE_S)
        time.sleep(1.0)
        hosts.set_link(True)
        healed = time.monotonic()
        planned = run.wait_for("Plan SUCCESS", timeout_s=30)
        code, stdout = run.finish()
        print(f"Plan failed {failed - cut:.2f} s after the cut (lease {LEASE_S} s); planned again "
              f"{planned - healed:.2f} s after the link came back")
        assert failed - cut < 2 * LEASE_S
        check_recovered_run(code, stdout, tmp_path, run)
    finally:
        hosts.set_link(True)
        if run is not None:
            run.stop()
        planner.stop()
