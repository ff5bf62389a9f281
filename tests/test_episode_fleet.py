"""Table III on a fleet of workers (``eval episodes --workers N``): the same episodes as one process,
and a worker killed mid-episode loses only that episode, which another worker runs again."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from experiments.episode_table import EvalEpisodes

from tests.conftest import executive_env, run_command
from tests.test_independent_episodes import RESULT_KEYS

REPO = Path(__file__).resolve().parents[1]
COMMON = ["--scenes", "2", "--tasks", "ST", "--planners", "traversal"]


def _wait_for_line(path: Path, text: str, timeout_s: float) -> str:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if path.exists():
            for line in path.read_text().splitlines():
                if text in line:
                    return line
        time.sleep(0.1)
    raise AssertionError(f"no {text!r} in {path} within {timeout_s} s")


def test_a_fleet_gives_the_single_process_episodes_even_when_a_worker_is_killed_mid_episode(tmp_path):
    assert run_command(EvalEpisodes, COMMON + ["--out", str(tmp_path / "alone")]) == 0
    out = tmp_path / "fleet"
    evaluator = subprocess.Popen([sys.executable, "-m", "executive.cli", "eval", "episodes", *COMMON, "--workers", "2",
                                  "--out", str(out)], cwd=REPO, env=executive_env(), stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True)
    try:
        log = out / "workers" / "worker1.log"
        pid = int(_wait_for_line(log, "worker ready", 120).rsplit("pid ", 1)[1].rstrip(")"))
        _wait_for_line(log, "running scene", 120)
        time.sleep(1.0)  # inside the episode: its reset and first look take longer than this
        os.kill(pid, signal.SIGKILL)
        _, stderr = evaluator.communicate(timeout=300)
    finally:
        evaluator.kill()
    assert evaluator.returncode == 0, stderr
    assert "worker local1 lost" in stderr and "the episode goes to the next free worker" in stderr, stderr
    table = json.loads((out / "table3.json").read_text())
    assert table["fleet"]["episodes_run_again"] >= 1 and table["fleet"]["workers"] == ["local1", "local2"]
    alone = json.loads((tmp_path / "alone" / "episodes.json").read_text())
    fleet = json.loads((out / "episodes.json").read_text())
    assert [(e["seed"], e["task"]) for e in fleet] == [(e["seed"], e["task"]) for e in alone] == [(0, "ST"), (1, "ST")]
    for ours, theirs in zip(fleet, alone):
        assert {k: ours[k] for k in RESULT_KEYS} == {k: theirs[k] for k in RESULT_KEYS}


def test_a_fleet_with_no_worker_ends_in_one_line_after_the_node_wait(tmp_path, run_cli):
    from executive.bus.session import free_loopback_endpoint

    started = time.monotonic()
    result = run_cli("eval", "episodes", *COMMON, "--fleet", "--listen", free_loopback_endpoint(), "--node-wait", "1",
                     "--out", str(tmp_path / "none"))
    assert result.returncode == 1, result.stderr
    assert result.stderr.strip().splitlines()[-1].startswith("error: no worker on the bus could take an episode for 1 s; 2 episodes not run")
    assert time.monotonic() - started < 30


def test_usage_errors_of_the_fleet_are_one_line(tmp_path, run_cli):
    worker = run_cli("eval", "worker")
    assert worker.returncode == 2 and worker.stderr.count("\n") == 1 and "needs an explicit bus endpoint" in worker.stderr
    fleet = run_cli("eval", "episodes", *COMMON, "--fleet", "--out", str(tmp_path / "x"))
    assert fleet.returncode == 2 and fleet.stderr.count("\n") == 1 and "needs an explicit bus endpoint" in fleet.stderr
    none = run_cli("eval", "episodes", *COMMON, "--workers", "0", "--out", str(tmp_path / "y"))
    assert none.returncode == 2 and none.stderr.strip() == "error: --workers must be at least 1"
    configured = run_cli("eval", "episodes", *COMMON, "--workers", "2", "--zenoh-config", "keys.json5",
                         "--out", str(tmp_path / "z"))
    assert configured.returncode == 2 and configured.stderr.count("\n") == 1
    assert "--workers starts local workers on a private socket and takes no --zenoh-config" in configured.stderr


def test_a_worker_on_another_host_serves_the_evaluator_through_the_keys_tls_and_acl(tmp_path, run_cli):
    """`executive keys --serve worker` on loopback: the worker listens on TLS only, the evaluator
    connects with its own certificate and password, and the ACL lets it call worker/*/run."""
    keys = tmp_path / "keys"
    assert run_cli("keys", "--out", str(keys), "--serve", "worker", "--port", "17491").returncode == 0
    worker = subprocess.Popen([sys.executable, "-m", "executive.cli", "eval", "worker", "--zenoh-config",
                               str(keys / "plugins" / "zenoh.json5"), "--name", "remote1"], cwd=REPO, env=executive_env(),
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        assert "worker ready" in worker.stderr.readline()
        result = run_cli("eval", "episodes", "--scenes", "1", "--tasks", "ST", "--planners", "traversal", "--fleet",
                         "--zenoh-config", str(keys / "executive" / "zenoh.json5"), "--node-wait", "30",
                         "--out", str(tmp_path / "out"), timeout=300)
    finally:
        worker.send_signal(signal.SIGTERM)
        worker.wait(20)
    assert result.returncode == 0, result.stderr
    assert "(remote1)" in result.stderr
    table = json.loads((tmp_path / "out" / "table3.json").read_text())
    assert table["fleet"]["workers"] == ["remote1"] and table["episodes"] == 1


def _fake_fleet(handlers: dict, jobs: int, node_wait_s: float = 5.0):
    """A Fleet over one private session with in-process fake workers: ``{name: handler(job)}``."""
    from executive.bus import NodeServer, open_private_session
    from experiments.episode_fleet import Fleet

    session = open_private_session()
    nodes = []
    for name, handler in handlers.items():
        node = NodeServer(session, "worker", name, "test")
        node.serve("run", handler, workers=1)
        node.announce()
        nodes.append(node)
    fleet = Fleet(session, "test", "tabletop", node_wait_s=node_wait_s, log=lambda line: None)
    results: dict = {}
    error = None
    try:
        fleet.run([{"index": i, "seed": i, "task": "ST", "system": "s"} for i in range(jobs)],
                  lambda job, reply, worker: results.__setitem__(job["index"], (reply, worker)))
    except RuntimeError as exc:
        error = str(exc)
    finally:
        fleet.close()
        for node in nodes:
            node.close()
        session.close()
    return results, error


def test_an_episode_that_raises_on_one_worker_is_run_by_another():
    def flaky(job):
        if job["index"] == 0:
            raise ValueError("no weights here")
        time.sleep(0.05)
        return {"done": job["index"]}

    def steady(job):
        time.sleep(0.05)
        return {"done": job["index"]}

    results, error = _fake_fleet({"flaky": flaky, "steady": steady}, jobs=6)
    assert error is None
    assert sorted(results) == list(range(6)) and all(reply == {"done": i} for i, (reply, _) in results.items())
    assert results[0][1] == "steady"


def test_an_episode_no_worker_can_run_ends_the_run_with_the_reason():
    def broken(job):
        raise ValueError("no weights here")

    started = time.monotonic()
    results, error = _fake_fleet({"broken": broken}, jobs=2, node_wait_s=1.0)
    assert results == {} and time.monotonic() - started < 15
    assert error.startswith("no worker on the bus could take an episode for 1 s; 2 episodes not run")
    assert "no weights here" in error
    # on two workers the same episode raising twice ends the run at once, naming it
    results, error = _fake_fleet({"a": broken, "b": broken}, jobs=1)
    assert error.startswith("scene 0 ST s failed on 2 workers") and "no weights here" in error
