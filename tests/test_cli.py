"""The `executive` command line: validate, nodes --groot, plan, serve; errors are one line."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

from tests.conftest import DOUBLES
from tests.doubles.table_robot import DEFAULT_SCENE


def test_validate_accepts_the_shipped_trees(run_cli):
    result = run_cli("validate", "trees/single_target.xml", "trees/multiple_targets.xml", "trees/clear_table.xml")
    assert result.returncode == 0, result.stderr
    assert result.stdout.count(": ok") == 3


def test_validate_rejects_a_broken_tree_with_file_and_line(run_cli, tmp_path):
    tree = tmp_path / "broken.xml"
    tree.write_text('<root BTCPP_format="4" main_tree_to_execute="M">\n<BehaviorTree ID="M">\n<Sequence>\n'
                    '  <Observe observation="{obs}"/>\n  <Plan scene="{scene}" targets="{t}"/>\n'
                    '  <Grab object="1"/>\n</Sequence>\n</BehaviorTree>\n</root>\n')
    result = run_cli("validate", str(tree))
    assert result.returncode == 1
    assert f"{tree}:6: node 'Grab': unknown node ID 'Grab'" in result.stderr
    assert f"{tree}:5: node 'Plan': input port 'scene' reads blackboard key 'scene' before anything writes it" in result.stderr
    assert "Traceback" not in result.stderr


def test_validate_malformed_xml_and_missing_file(run_cli, tmp_path):
    tree = tmp_path / "bad.xml"
    tree.write_text('<root BTCPP_format="4">\n<BehaviorTree ID="M">\n<Sequence>\n</BehaviorTree>\n')
    result = run_cli("validate", str(tree), str(tmp_path / "missing.xml"))
    assert result.returncode == 1
    assert f"{tree}:4" in result.stderr
    assert "missing.xml" in result.stderr
    assert "Traceback" not in result.stderr


def test_nodes_groot_palette_lists_the_plugin_actions(run_cli):
    result = run_cli("nodes", "--groot")
    assert result.returncode == 0, result.stderr
    root = ET.fromstring(result.stdout)
    model = root.find("TreeNodesModel")
    grasp = model.find("Action[@ID='ExecuteGrasp']")
    ports = {p.get("name"): p.tag for p in grasp}
    assert ports["plan"] == "input_port" and ports["result"] == "output_port"
    assert model.find("Condition[@ID='PlanIsDone']") is not None


def test_plan_prints_plan_json(run_cli, tmp_path):
    scene = tmp_path / "scene.json"
    scene.write_text(json.dumps(DEFAULT_SCENE))
    result = run_cli("plan", "--scene", str(scene), "--targets", "1", "--planner", f"{DOUBLES}:LeafFirstPlanner")
    assert result.returncode == 0, result.stderr
    plan = json.loads(result.stdout)
    assert plan["version"] == 1 and plan["targets"] == [1]
    assert plan["chain"][0] == {"object": 2, "destination": "non_target", "carries": []}
    assert plan["first"] == plan["chain"][0]


def test_plan_errors_are_one_line(run_cli, tmp_path):
    scene = tmp_path / "scene.json"
    scene.write_text(json.dumps(DEFAULT_SCENE))
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**DEFAULT_SCENE, "relations": [{"parent": 0, "child": 7, "kind": "weak"}]}))
    planner = f"{DOUBLES}:LeafFirstPlanner"
    cases = [
        (["--scene", str(scene), "--targets", "9", "--planner", planner], "unknown target id 9"),
        (["--scene", str(scene), "--targets", ",", "--planner", planner], "no targets given"),
        (["--scene", str(bad), "--targets", "1", "--planner", planner], "relations[0].child: unknown object id 7"),
        (["--scene", str(scene), "--targets", "1", "--planner", "nonexistent"], "unknown planner plugin 'nonexistent'"),
        (["--scene", str(tmp_path / "nope.json"), "--targets", "1", "--planner", planner], "cannot read"),
    ]
    for args, text in cases:
        result = run_cli("plan", *args)
        assert result.returncode != 0, args
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ") and text in lines[0], (args, result.stderr)


def test_serve_unknown_plugin_fails_cleanly(run_cli):
    result = run_cli("serve", "planner.nonexistent")
    assert result.returncode == 2
    assert result.stderr.strip().startswith("error: unknown planner plugin 'nonexistent'")


def _one_line_usage_error(result, text: str) -> None:
    assert result.returncode == 2, (result.returncode, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and text in lines[0], result.stderr
    assert "Traceback" not in result.stderr


RUN_DOUBLES = ["trees/multiple_targets.xml", "--targets", "bowl", "--robot", f"{DOUBLES}:TableRobot",
               "--perception", f"{DOUBLES}:GroundTruthPerception", "--planner", f"{DOUBLES}:LeafFirstPlanner"]


def test_run_environment_errors_are_one_line_usage_errors(run_cli, tmp_path):
    bad_config = tmp_path / "bad.json5"
    bad_config.write_text("{bad")
    cases = [
        (["--out", "/proc/no_such_dir/out"], "--out /proc/no_such_dir/out: cannot write the report there: No such file or directory"),
        (["--remote", "planner", "--connect", "notanendpoint"], "bus configuration: Endpoints must be of the form"),
        (["--zenoh-config", str(tmp_path / "missing.json5")], f"--zenoh-config {tmp_path / 'missing.json5'}: no such file"),
        (["--zenoh-config", str(bad_config)], f"--zenoh-config {bad_config}: line 1:1: expected"),
        (["--robot", "no_such_robot"], "unknown robot plugin 'no_such_robot'"),
    ]
    for extra, text in cases:
        _one_line_usage_error(run_cli("run", *RUN_DOUBLES, *extra), text)


def test_serve_on_a_bad_or_busy_port_is_one_line(run_cli):
    import socket

    _one_line_usage_error(run_cli("serve", "planner.traversal", "--listen", "tcp/127.0.0.1:99999"),
                          "bus configuration: invalid port value")
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        result = run_cli("serve", "planner.traversal", "--listen", f"tcp/127.0.0.1:{port}", timeout=60)
    _one_line_usage_error(result, "bus configuration:")


def test_node_wait_bounds_how_long_a_run_waits_for_a_missing_node(run_cli):
    import time

    from executive.bus.session import free_loopback_endpoint

    started = time.monotonic()
    # a remote plugin is reached on explicit endpoints only; nothing listens on this one
    result = run_cli("run", *RUN_DOUBLES, "--remote", "planner", "--connect", free_loopback_endpoint(),
                     "--namespace", "nobody_serves_this", "--node-wait", "1", "--lease", "2")
    took = time.monotonic() - started
    _one_line_usage_error(result, "no bus node for planner 'LeafFirstPlanner' after 1 s")
    assert took < 20  # the default wait alone is 30 s


def test_lease_and_node_wait_must_be_positive(run_cli):
    for flag in ("--lease", "--node-wait"):
        result = run_cli("run", *RUN_DOUBLES, flag, "0")
        assert result.returncode == 2 and "must be more than 0 seconds" in result.stderr


def test_a_remote_plugin_needs_explicit_endpoints(run_cli, tmp_path):
    # an embedded run binds nothing; `--remote` alone does not fall back to a loopback rendezvous
    _one_line_usage_error(run_cli("run", *RUN_DOUBLES, "--remote", "planner"),
                          "--remote planner needs an explicit bus endpoint (a run opens none by default)")
    no_endpoints = tmp_path / "auth.json5"
    no_endpoints.write_text('{ transport: { auth: { usrpwd: { user: "a", password: "b" } } } }')
    _one_line_usage_error(run_cli("run", *RUN_DOUBLES, "--remote", "robot", "--zenoh-config", str(no_endpoints)),
                          "--remote robot needs an explicit bus endpoint")
    _one_line_usage_error(run_cli("run", *RUN_DOUBLES, "--expose", "arm"), "--expose arm: unknown plugin kind")
