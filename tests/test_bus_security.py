"""Bus security: `executive keys`, TLS without plaintext listeners, and two hosts in network
namespaces where the generated config admits the executive and refuses intruders.

The two "hosts" are network namespaces this module creates (a veth pair, addresses only inside
them); nothing is sent to their addresses from the namespace the tests run in.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from executive.bus import Client, NodeServer, build_config, open_private_session
from executive.bus.session import BusConfigError
from executive.security import calls_between, parse_hosts
from tests.bus_doubles.netns import NetnsPair, NetnsUnavailable
from tests.bus_doubles.sockets import listeners, process_sockets
from tests.conftest import DOUBLES, REPO, executive_env

PROBE = str(REPO / "tests" / "bus_doubles" / "bus_probe.py")
EXECUTIVE = [sys.executable, "-u", "-m", "executive.cli"]
DOUBLE_PLUGINS = ["--robot", f"{DOUBLES}:TableRobot", "--perception", f"{DOUBLES}:GroundTruthPerception",
                  "--planner", f"{DOUBLES}:LeafFirstPlanner"]


def one_line_usage_error(result, text: str) -> None:
    assert result.returncode == 2, (result.returncode, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and text in lines[0], result.stderr
    assert "Traceback" not in result.stderr


def make_keys(run_cli, out: Path, *extra: str) -> Path:
    result = run_cli("keys", "--out", str(out), *extra)
    assert result.returncode == 0, result.stderr
    return out


# ------------------------------------------------------------------------------ executive keys


def test_keys_writes_a_config_pair_that_zenoh_opens(run_cli, tmp_path):
    from cryptography import x509

    out = tmp_path / "keys"
    result = run_cli("keys", "--out", str(out), "--hosts", "10.0.0.1,robot-host.lab", "--serve", "robot")
    assert result.returncode == 0, result.stderr
    assert f"executive run TREE --remote robot --zenoh-config {out}/executive/zenoh.json5" in result.stdout
    assert "oracle perception needs --privileged-perception" in result.stdout
    for label in ("executive", "plugins"):
        folder = out / label
        assert sorted(p.name for p in folder.iterdir()) == ["ca.pem", "cert.pem", "credentials.txt", "key.pem",
                                                            "zenoh.json5"]
        for secret in ("key.pem", "credentials.txt", "zenoh.json5"):
            assert (folder / secret).stat().st_mode & 0o077 == 0, secret
        config = build_config(config_file=str(folder / "zenoh.json5"))  # relative paths resolve to the folder
        assert json.loads(config.get_json("transport/link/tls/listen_certificate")) == str(folder / "cert.pem")
        assert json.loads(config.get_json("transport/link/protocols")) == ["tls"]
        cert = x509.load_pem_x509_certificate((folder / "cert.pem").read_bytes())
        ca = x509.load_pem_x509_certificate((folder / "ca.pem").read_bytes())
        cert.verify_directly_issued_by(ca)
        assert cert.subject.rfc4514_string() == f"CN={label}"
    plugins = build_config(config_file=str(out / "plugins" / "zenoh.json5"))
    executive = build_config(config_file=str(out / "executive" / "zenoh.json5"))
    assert json.loads(plugins.get_json("listen/endpoints")) == ["tls/robot-host.lab:7447"]
    assert json.loads(executive.get_json("listen/endpoints")) == []
    assert json.loads(executive.get_json("connect/endpoints")) == ["tls/robot-host.lab:7447"]
    # each host accepts exactly the other host's user
    assert (out / "plugins" / "credentials.txt").read_text().startswith("executive:")
    assert (out / "executive" / "credentials.txt").read_text().startswith("plugins:")
    # the generated config opens: a private session with it binds nothing and answers itself
    session = open_private_session(str(out / "executive" / "zenoh.json5"))
    try:
        node = NodeServer(session, "robot", "R", "keys")
        node.serve("observe", lambda request: {"seen": request})
        client = Client(session)
        assert client.call("tabletop/keys/robot/R/observe", 7, timeout_s=5, alive_key=None) == {"seen": 7}
        client.close()
        node.close()
    finally:
        session.close()


def test_the_acl_grants_each_role_only_its_verbs():
    executive, plugins = parse_hosts("10.0.0.1,10.0.0.2", ["robot"])
    assert calls_between(executive, plugins, privileged_perception=False) == [
        ("robot", "reset"), ("robot", "observe"), ("robot", "execute")]
    assert calls_between(executive, plugins, privileged_perception=True)[-1] == ("robot", "ground_truth")
    assert calls_between(plugins, executive, privileged_perception=True) == []  # a robot calls nothing
    # a served (privileged) perception may call the embedded robot's ground truth, nothing else
    executive, plugins = parse_hosts("10.0.0.1,10.0.0.2", ["perception", "planner"])
    assert calls_between(plugins, executive, privileged_perception=True) == [("robot", "ground_truth")]
    assert calls_between(plugins, executive, privileged_perception=False) == []
    assert calls_between(executive, plugins, privileged_perception=True) == [
        ("perception", "perceive"), ("planner", "plan"), ("planner", "begin_task")]


def test_keys_bad_input_is_one_line(run_cli, tmp_path):
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    taken = make_keys(run_cli, tmp_path / "taken")
    cases = [
        ([], "keys: --out DIR is required"),
        (["--out", "/proc/no_such_dir/keys"], "--out /proc/no_such_dir/keys: cannot create it: No such file or directory"),
        (["--out", str(a_file / "keys")], f"--out {a_file / 'keys'}: cannot create it: Not a directory"),
        (["--out", str(a_file)], f"--out {a_file}: not a directory"),
        (["--out", str(taken)], f"--out {taken}: already holds executive/, plugins/ (use --force"),
        (["--out", str(tmp_path / "k"), "--hosts", "10.0.0.1,bad host!"], "--hosts: 'bad host!' is not a host name or IP address"),
        (["--out", str(tmp_path / "k"), "--hosts", "10.0.0.1,-lab.example"], "--hosts: '-lab.example' is not a host name"),
        (["--out", str(tmp_path / "k"), "--hosts", "10.0.0.1,300.1.1.1"], "--hosts: '300.1.1.1' is not a host name"),
        (["--out", str(tmp_path / "k"), "--hosts", "10.0.0.1"], "--hosts: give two hosts, the executive's and the plugins' (got 1"),
        (["--out", str(tmp_path / "k"), "--hosts", "a,b,c"], "--hosts: give two hosts"),
        (["--out", str(tmp_path / "k"), "--serve", "arm"], "--serve: arm: give node kinds"),
        (["--out", str(tmp_path / "k"), "--port", "0"], "--port 0: not a TCP port"),
    ]
    for args, text in cases:
        one_line_usage_error(run_cli("keys", *args), text)
    assert not (tmp_path / "k").exists() or not any((tmp_path / "k").iterdir())
    assert run_cli("keys", "--out", str(taken), "--force").returncode == 0


def test_tls_configs_refuse_a_plaintext_listener(run_cli, tmp_path):
    out = make_keys(run_cli, tmp_path / "keys")
    config = str(out / "plugins" / "zenoh.json5")
    with pytest.raises(BusConfigError, match="listen endpoint tcp/127.0.0.1:0: a plaintext listener while TLS"):
        build_config(listen=["tcp/127.0.0.1:0"], config_file=config)
    bare = tmp_path / "tls_only.json5"
    bare.write_text(json.dumps({"transport": {"link": {"tls": {"root_ca_certificate": str(out / "plugins" / "ca.pem")}}}}))
    with pytest.raises(BusConfigError, match="TLS is configured but no endpoint is given"):
        build_config(config_file=str(bare))  # the loopback rendezvous would be plaintext
    one_line_usage_error(run_cli("serve", "planner.traversal", "--zenoh-config", config, "--listen", "tcp/127.0.0.1:0"),
                         "a plaintext listener while TLS is configured")


# ----------------------------------------------------------------- embedded and loopback runs


def watch_listeners(process: subprocess.Popen, started: str, head: list[str] | None = None) -> tuple[list, list]:
    """Wait for ``started`` on the process's stderr (the lines read go to ``head``), then sample
    its sockets until it exits; returns (every listener seen, every inet socket seen)."""
    assert process.stderr is not None
    for line in process.stderr:
        if head is not None:
            head.append(line)
        if started in line:
            break
    seen_listeners, seen_inet = set(), set()
    while process.poll() is None:
        try:
            sockets = process_sockets(process.pid)
            seen_listeners.update(listeners(process.pid))
        except (FileNotFoundError, ProcessLookupError):  # exited between poll and read
            break
        seen_inet.update(s for s in sockets if s.proto != "unix")
        time.sleep(0.05)
    return sorted(seen_listeners, key=str), sorted(seen_inet, key=str)


@pytest.mark.parametrize("with_config", [False, True], ids=["no_options", "generated_zenoh_config"])
def test_an_embedded_run_binds_no_socket_and_succeeds(run_cli, tmp_path, with_config):
    # with the generated config (TLS, passwords, a deny-by-default ACL) the embedded plugins
    # still work: they share the run's private session, which the config applies to unchanged
    extra = ["--zenoh-config", str(make_keys(run_cli, tmp_path / "keys") / "executive" / "zenoh.json5")] if with_config else []
    run = subprocess.Popen([*EXECUTIVE, "run", "trees/multiple_targets.xml", "--targets", "bowl,apple", *DOUBLE_PLUGINS,
                            "-o", "robot.execute_delay_s=0.3", *extra],
                           cwd=REPO, env=executive_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        seen, inet = watch_listeners(run, "running trees/multiple_targets.xml")
        out, err = run.communicate(timeout=120)
    finally:
        run.kill()
    assert run.returncode == 0, err
    assert json.loads(out.strip().splitlines()[-1])["grasps"] == 3
    assert seen == [] and inet == []


def probe(argv_prefix: list[str], *args: str, timeout: float = 120) -> dict:
    result = subprocess.run([*argv_prefix, sys.executable, PROBE, *args], cwd=REPO, env=executive_env(),
                            capture_output=True, text=True, timeout=timeout)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.strip().splitlines()[-1])


def refused(report: dict) -> bool:
    """Nothing answered: no node seen, and every call failed without reaching the robot."""
    return not report["alive"] and all(not c["ok"] and c["kind"] in ("no_server", "timeout") for c in report["calls"])


def test_with_a_remote_planner_the_embedded_robot_stays_private():
    """The run reaches the served planner through its endpoint; a stranger on that same endpoint
    finds neither the run's robot nor its perception, and the run has no listener of its own."""
    from executive.bus.session import free_loopback_endpoint

    endpoint = free_loopback_endpoint()
    server = subprocess.Popen([*EXECUTIVE, "serve", f"{DOUBLES}:LeafFirstPlanner", "--listen", endpoint,
                               "--namespace", "t"], cwd=REPO, env=executive_env(), stderr=subprocess.PIPE, text=True)
    run = None
    try:
        assert "serving planner plugin" in server.stderr.readline()
        run = subprocess.Popen([*EXECUTIVE, "run", "trees/multiple_targets.xml", "--targets", "bowl,apple",
                                *DOUBLE_PLUGINS, "-o", "robot.execute_delay_s=2", "--remote", "planner",
                                "--connect", endpoint, "--namespace", "t"],
                               cwd=REPO, env=executive_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for line in run.stderr:
            if "Plan SUCCESS" in line:  # the run is talking to the planner now, for 6 s of grasps
                break
        own = listeners(run.pid)
        stranger = probe([], "--connect", endpoint, "--namespace", "t", "--robot", "TableRobot", "--wait", "2",
                         "--calls", "ground_truth,reset,execute")
        assert run.poll() is None  # the stranger tried while the run's robot was up
        assert refused(stranger), stranger
        out, err = run.communicate(timeout=120)
        assert run.returncode == 0, err
        assert own == [] and json.loads(out.strip().splitlines()[-1])["grasps"] == 3
    finally:
        for process in (run, server):
            if process is not None:
                process.kill()
                process.wait(10)


# ------------------------------------------------------------------- two hosts in namespaces


@pytest.fixture(scope="module")
def hosts():
    """Namespace ``a`` is the plugins host, ``b`` the executive host."""
    try:
        pair = NetnsPair().create()
    except NetnsUnavailable as exc:
        pytest.skip(f"network namespaces cannot be created here: {exc}")
    yield pair
    pair.delete()


class Served:
    """An `executive serve` process inside a namespace; stopped on exit."""

    def __init__(self, hosts: NetnsPair, ns: str, *args: str) -> None:
        self.process = subprocess.Popen(hosts.command(ns, [*EXECUTIVE, "serve", *args]), cwd=REPO, env=executive_env(),
                                        stderr=subprocess.PIPE, text=True)
        line = self.process.stderr.readline()
        assert line.startswith("serving "), line + self.process.stderr.read()

    def __enter__(self) -> "Served":
        return self

    def __exit__(self, *exc: object) -> None:
        self.process.terminate()
        try:
            self.process.wait(10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait(10)


def edited_copy(folder: Path, to: Path, *edits: tuple[str, str]) -> Path:
    """A copy of a host folder whose zenoh.json5 has each ``(pattern, replacement)`` applied."""
    shutil.copytree(folder, to)
    config = to / "zenoh.json5"
    text = config.read_text()
    for pattern, replacement in edits:
        text, count = re.subn(pattern, replacement, text)
        assert count, pattern
    config.write_text(text)
    return config


def keys_command(out: Path, *args: str) -> Path:
    result = subprocess.run([*EXECUTIVE, "keys", "--out", str(out), *args], cwd=REPO, env=executive_env(),
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    return out


@pytest.fixture(scope="module")
def served_robot(hosts, tmp_path_factory):
    """The robot double served in namespace ``a`` with the generated plugins-host config;
    yields (the Served process, the keys folder)."""
    keys = keys_command(tmp_path_factory.mktemp("robot_keys"), "--hosts", f"{hosts.address_b},{hosts.address_a}",
                        "--serve", "robot", "--port", "7450")
    with Served(hosts, hosts.a, f"{DOUBLES}:TableRobot", "--zenoh-config", str(keys / "plugins" / "zenoh.json5"),
                "--namespace", "t") as served:
        yield served, keys


TLS_HANDSHAKE = """
import json, socket, ssl, sys
host, port, folder = sys.argv[1], int(sys.argv[2]), sys.argv[3]
context = ssl.create_default_context(cafile=folder + "/ca.pem")
context.load_cert_chain(folder + "/cert.pem", folder + "/key.pem")
with socket.create_connection((host, port), timeout=10) as raw, context.wrap_socket(raw, server_hostname=host) as tls:
    print(json.dumps({"version": tls.version(), "peer": dict(pair[0] for pair in tls.getpeercert()["subject"])}))
"""


def test_tls_leaves_no_plaintext_listener(hosts, served_robot):
    served, keys = served_robot
    # the served robot's one listener is the TLS endpoint of its config...
    own = listeners(served.process.pid)
    assert [(s.proto, s.local, s.state) for s in own] == [("tcp", f"{hosts.address_a}:7450", "LISTEN")]
    # ...and it speaks TLS: a handshake from the executive host, with that host's certificate
    for port in {s.port for s in own}:
        handshake = subprocess.run(hosts.command(hosts.b, [sys.executable, "-c", TLS_HANDSHAKE, hosts.address_a,
                                                           str(port), str(keys / "executive")]),
                                   capture_output=True, text=True, timeout=60)
        assert handshake.returncode == 0, handshake.stderr
        assert json.loads(handshake.stdout)["peer"] == {"commonName": "plugins"}


def test_the_generated_config_admits_the_executive_and_refuses_intruders(hosts, served_robot, tmp_path):
    served, keys = served_robot
    rogue = keys_command(tmp_path / "rogue", "--hosts", f"{hosts.address_b},{hosts.address_a}", "--serve", "robot",
                         "--port", "7450")  # the same layout, from another CA
    executive_config = str(keys / "executive" / "zenoh.json5")
    on_b = hosts.command(hosts.b, [])
    robot = ["--namespace", "t", "--robot", "TableRobot"]

    legit = probe(on_b, "--zenoh-config", executive_config, *robot, "--calls", "reset,observe,execute,observe,ground_truth")
    assert legit["alive"] and legit["listening"] == []
    assert [(c["verb"], c["ok"], c.get("value")) for c in legit["calls"][:4]] == [
        ("reset", True, None), ("observe", True, 0.0), ("execute", True, True), ("observe", True, 10.0)]
    # the executive's role does not include the privileged channel (no --privileged-perception)
    assert legit["calls"][4]["kind"] == "no_server"

    intruders = {
        "plain TCP, no credentials": ["--connect", f"tcp/{hosts.address_a}:7450"],
        "TLS without certificate or password": ["--connect", f"tls/{hosts.address_a}:7450"],
        "the executive's certificate, a wrong password": ["--zenoh-config", str(edited_copy(
            keys / "executive", tmp_path / "wrong_password", (r'(?<=password: ")[^"]*', "guessed-wrong")))],
        "the executive's certificate, no password": ["--zenoh-config", str(edited_copy(
            keys / "executive", tmp_path / "no_password", (r'\n\s*(user|password): "[^"]*",', "")))],
        "the executive's password, no certificate": ["--zenoh-config", str(edited_copy(
            keys / "executive", tmp_path / "no_certificate", (r'\n\s*connect_(certificate|private_key): "[^"]*",', "")))],
        "a certificate from another CA": ["--zenoh-config", str(rogue / "executive" / "zenoh.json5")],
    }
    running = {name: subprocess.Popen([*on_b, sys.executable, PROBE, *args, *robot, "--wait", "3", "--timeout", "3",
                                       "--calls", "ground_truth,reset,execute"],
                                      cwd=REPO, env=executive_env(), stdout=subprocess.PIPE, text=True)
               for name, args in intruders.items()}
    for name, process in running.items():
        out, _ = process.communicate(timeout=120)
        assert process.returncode == 0, name
        report = json.loads(out.strip().splitlines()[-1])
        assert refused(report), (name, report)
    # the legitimate side is unaffected: no reset (stamp 0) and no grasp (stamp 20) got through
    after = probe(on_b, "--zenoh-config", executive_config, *robot, "--calls", "observe")
    assert after["calls"] == [{"verb": "observe", "ok": True, "value": 10.0}]
    assert served.process.poll() is None


def run_on(hosts: NetnsPair, ns: str, *args: str) -> tuple[subprocess.CompletedProcess, list]:
    """`executive run ...` inside ``ns``; returns its result and the listeners it ever had."""
    run = subprocess.Popen(hosts.command(ns, [*EXECUTIVE, "run", *args]), cwd=REPO, env=executive_env(),
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    head: list[str] = []
    try:
        seen, _ = watch_listeners(run, "running ", head)
        out, err = run.communicate(timeout=120)
    finally:
        run.kill()
    return subprocess.CompletedProcess(run.args, run.returncode, out, "".join(head) + err), seen


def test_a_run_drives_a_remote_robot_with_the_generated_config(hosts, run_cli, tmp_path):
    # the embedded ground-truth perception reads the remote robot: allowed by --privileged-perception
    keys = make_keys(run_cli, tmp_path / "keys", "--hosts", f"{hosts.address_b},{hosts.address_a}", "--serve", "robot",
                     "--privileged-perception", "--port", "7451")
    with Served(hosts, hosts.a, f"{DOUBLES}:TableRobot", "--zenoh-config", str(keys / "plugins" / "zenoh.json5"),
                "--namespace", "t", "-o", "execute_delay_s=0.2"):
        result, seen = run_on(hosts, hosts.b, "trees/multiple_targets.xml", "--targets", "bowl", *DOUBLE_PLUGINS,
                              "--remote", "robot", "--zenoh-config", str(keys / "executive" / "zenoh.json5"),
                              "--namespace", "t")
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout.strip().splitlines()[-1])["grasps"] == 2
    assert seen == []  # it only connects


def test_a_remote_perception_reaches_the_embedded_robot_and_nothing_else(hosts, run_cli, tmp_path):
    # a remote perception that calls robot/ground_truth: the run serves its robot on the network
    # session (the planner stays private), and the ACL lets the perception call that one verb
    keys = make_keys(run_cli, tmp_path / "keys", "--hosts", f"{hosts.address_b},{hosts.address_a}", "--serve",
                     "perception", "--privileged-perception", "--port", "7452")
    with Served(hosts, hosts.a, f"{DOUBLES}:GroundTruthPerception", "--peer", "robot=TableRobot",
                "--zenoh-config", str(keys / "plugins" / "zenoh.json5"), "--namespace", "t"):
        result, seen = run_on(hosts, hosts.b, "trees/multiple_targets.xml", "--targets", "bowl", *DOUBLE_PLUGINS,
                              "-o", "robot.execute_delay_s=0.2", "--remote", "perception",
                              "--zenoh-config", str(keys / "executive" / "zenoh.json5"), "--namespace", "t")
    assert result.returncode == 0, result.stderr
    assert "(embedded: planner, robot; on the network: robot)" in result.stderr
    assert json.loads(result.stdout.strip().splitlines()[-1])["grasps"] == 2
    assert seen == []
