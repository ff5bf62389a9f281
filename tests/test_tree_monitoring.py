"""Monitoring a running tree as BehaviorTree.CPP tools do: the Groot2 publisher protocol and
``.btlog`` files, each compared with what BehaviorTree.CPP itself (``behaviortreepy``) produces for
the same tree and the same scripted leaves, and read by ``btview``, an independent Groot2 client."""

from __future__ import annotations

import json
import socket
import struct
import subprocess
import sys
import threading
import time
import xml.etree.ElementTree as ET

import pytest
import zmq

from executive.groot2 import Groot2Publisher, parse_endpoint
from executive.tree import TreeValidationError, default_registry, load_tree
from executive.tree.btlog import MAGIC, FileLogger2, read_btlog
from executive.tree.tree_xml import tree_to_xml
from btcpp_reference import RUNTIME_ERRORS, BtcppRefused, LeafPlan, _btcpp_factory, executive_registry, run_btcpp, run_executive
from tests.conftest import DOUBLES, REPO, executive_env
from test_tree_differential import CORPUS

import behaviortreepy as bt  # noqa: E402  (a test dependency: BehaviorTree.CPP itself)

SUBTREES_XML = """<root BTCPP_format="4" main_tree_to_execute="Main">
<BehaviorTree ID="Main"><Sequence name="seq"><Script code="x := 1"/><Parallel><AlwaysSuccess/></Parallel>
<Repeat num_cycles="2"><AlwaysSuccess _skipIf="false" _onSuccess="z := 2"/></Repeat>
<SubTree ID="Sub" name="named" y="{x}"/><SubTree ID="Sub" _autoremap="true"/>
<Fallback><AlwaysFailure/><Sleep msec="1"/></Fallback></Sequence></BehaviorTree>
<BehaviorTree ID="Sub"><SubTree ID="Leaf"/></BehaviorTree>
<BehaviorTree ID="Leaf"><Inverter><AlwaysFailure name="af"/></Inverter></BehaviorTree>
</root>"""


def free_port_pair() -> int:
    """A loopback port whose successor is free too (the publisher binds both)."""
    for _ in range(50):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        try:
            with socket.socket() as s:
                s.bind(("127.0.0.1", port + 1))
            return port
        except OSError:
            continue
    raise RuntimeError("no free pair of loopback ports")


def request(port: int, kind: str, *extra: bytes, context=zmq.Context.instance()) -> list[bytes]:
    sock = context.socket(zmq.REQ)
    sock.setsockopt(zmq.RCVTIMEO, 3000)
    sock.setsockopt(zmq.LINGER, 0)
    sock.connect(f"tcp://127.0.0.1:{port}")
    try:
        sock.send_multipart([struct.pack("<BBI", 2, ord(kind), 4242), *extra])
        return sock.recv_multipart()
    finally:
        sock.close()


def btcpp_tree_xml(tree, path) -> str:
    """The XML BT.CPP writes for ``tree``: the head of its own FileLogger2 file."""
    logger = bt.FileLogger(tree, str(path))
    logger.flush()
    del logger
    data = path.read_bytes()
    (size,) = struct.unpack_from("<i", data, len(MAGIC) + 1)
    return data[len(MAGIC) + 5: len(MAGIC) + 5 + size].decode()


def _shape(element: ET.Element):
    return element.tag, dict(element.attrib), [_shape(child) for child in element]


def _trees_and_models(xml: str):
    root = ET.fromstring(xml)
    trees = [_shape(e) for e in root if e.tag == "BehaviorTree"]
    models = {e.get("ID"): (e.tag, sorted((p.tag, p.get("name"), p.get("default")) for p in e))
              for e in root.find("TreeNodesModel")}
    return trees, models


# --- the tree XML: uids, instance paths, ports, models -----------------------------------------------

# every fourth corpus tree; not those with _onHalted: BT.CPP halts a tree as it destroys it, and an
# _onHalted script that reads an entry nothing wrote (the tree is never ticked here) aborts it
XML_CASES = [case for case in CORPUS[::4] if "_onHalted" not in case.xml]


@pytest.mark.parametrize("xml", [SUBTREES_XML] + [case.xml for case in XML_CASES],
                         ids=["subtrees"] + [case.id for case in XML_CASES])
def test_tree_xml_is_the_one_btcpp_writes(xml, tmp_path):
    leaves = LeafPlan()
    factory = _btcpp_factory(leaves)
    try:
        reference_tree = factory.create_tree_from_text(xml)
    except RuntimeError:  # BT.CPP refuses this tree: so does executive.tree, and there is no XML to compare
        with pytest.raises(TreeValidationError):
            load_tree(xml, executive_registry(), context={"leaves": leaves})
        return
    reference = btcpp_tree_xml(reference_tree, tmp_path / "ref.btlog")
    del reference_tree  # before its factory: BT.CPP's timer nodes abort otherwise
    ours = tree_to_xml(load_tree(xml, executive_registry(), context={"leaves": leaves}))
    ref_trees, ref_models = _trees_and_models(reference)
    our_trees, our_models = _trees_and_models(ours)
    assert our_trees == ref_trees
    # the built-in models: same IDs, kinds, ports and defaults (SequenceStar is this project's alias)
    assert set(our_models) - set(ref_models) == {"SequenceStar"}
    assert {k: our_models[k] for k in ref_models} == ref_models


# --- .btlog: the layout and every status change --------------------------------------------------------

def test_btlog_layout_matches_btcpp_file(tmp_path):
    run_btcpp(SUBTREES_XML, {}, 2, btlog=str(tmp_path / "ref.btlog"))
    run_executive(SUBTREES_XML, {}, 2, btlog=str(tmp_path / "ours.btlog"))
    ref, ours = (tmp_path / "ref.btlog").read_bytes(), (tmp_path / "ours.btlog").read_bytes()
    assert ours[:19] == ref[:19] == MAGIC + b"\x01"
    ref_log, our_log = read_btlog(tmp_path / "ref.btlog"), read_btlog(tmp_path / "ours.btlog")
    assert _trees_and_models(our_log.xml)[0] == _trees_and_models(ref_log.xml)[0]
    assert abs(our_log.start_us - time.time() * 1e6) < 60e6  # microseconds since the epoch
    assert len(ours) - len(ref) == len(our_log.xml.encode()) - len(ref_log.xml.encode())  # 9 bytes per record alike
    assert [t[1:] for t in our_log.transitions] == [t[1:] for t in ref_log.transitions]
    offsets = [t[0] for t in our_log.transitions]
    assert offsets == sorted(offsets) and offsets[-1] < 60e6


def test_btlog_transitions_match_btcpp_over_the_corpus(tmp_path):
    """Every status change (node uid, new status) of every corpus tree, in order, as BT.CPP logs it."""
    compared = 0
    for k, case in enumerate(CORPUS):
        ref_path, our_path = tmp_path / f"ref{k}.btlog", tmp_path / f"ours{k}.btlog"
        try:
            run_btcpp(case.xml, case.plans, case.ticks, case.pause, btlog=str(ref_path))
        except BtcppRefused:
            continue
        run_executive(case.xml, case.plans, case.ticks, case.pause, btlog=str(our_path))
        ref = [t[1:] for t in read_btlog(ref_path).transitions]
        ours = [t[1:] for t in read_btlog(our_path).transitions]
        assert ours == ref, f"{case.id}: (uid, status) changes differ\nBT.CPP {ref}\nours   {ours}"
        compared += 1
    assert compared >= 150


def test_btlog_refuses_other_suffixes_and_reads_only_btlog_files(tmp_path):
    tree = load_tree(SUBTREES_XML, default_registry())
    with pytest.raises(ValueError, match=r"\.btlog"):
        FileLogger2(tree, tmp_path / "run.log")
    (tmp_path / "x.btlog").write_bytes(b"not a log")
    with pytest.raises(ValueError, match="not a BT.CPP FileLogger2 file"):
        read_btlog(tmp_path / "x.btlog")


def test_a_btlog_cut_mid_record_keeps_its_whole_records(tmp_path):
    path = tmp_path / "run.btlog"
    run_executive(SUBTREES_XML, {}, 1, btlog=str(path))
    whole = read_btlog(path).transitions
    path.write_bytes(path.read_bytes()[:-4])  # a crash in the middle of a write
    assert read_btlog(path).transitions == whole[:-1]


# --- Groot2 publisher: framing and status snapshots -----------------------------------------------------

def test_status_snapshots_match_btcpp_publisher_tick_by_tick():
    compared = 0
    for case in CORPUS:
        if case.pause:
            continue
        leaves = LeafPlan(dict(case.plans))
        factory = _btcpp_factory(leaves)
        try:
            reference = factory.create_tree_from_text(case.xml)
        except RuntimeError:
            continue
        ref_port, our_port = free_port_pair(), free_port_pair()
        ref_pub = bt.Groot2Publisher(reference, ref_port)
        ours = load_tree(case.xml, executive_registry(), context={"leaves": LeafPlan(dict(case.plans))})
        with Groot2Publisher(ours, our_port) as our_pub:
            assert request(our_port, "S")[1] == request(ref_port, "S")[1]  # before the first tick
            ref_tree_reply, our_tree_reply = request(ref_port, "T"), request(our_port, "T")
            assert our_tree_reply[0][:6] == ref_tree_reply[0][:6] and len(our_tree_reply[0]) == 22
            for _ in range(case.ticks):
                try:
                    reference.tick_exactly_once()
                except RuntimeError:
                    break
                try:
                    ours.tick_exactly_once()
                except RUNTIME_ERRORS:
                    break
                assert request(our_port, "S")[1] == request(ref_port, "S")[1], case.id
            assert our_pub.status_buffer() == request(our_port, "S")[1]
        del ref_pub, reference, factory
        compared += 1
    assert compared >= 100


def test_publisher_answers_bad_requests_with_an_error_frame():
    tree = load_tree(SUBTREES_XML, default_registry())
    port = free_port_pair()
    with Groot2Publisher(tree, port) as pub:
        assert request(port, "Z") == [b"error", b"request 'Z' is not supported by this publisher"]
        assert request(port, "B")[1] == b"\xc0"
        assert pub.answer([b"\x02T"])[0] == b"error"
        assert pub.answer([struct.pack("<BBI", 3, ord("T"), 1)])[0] == b"error"
        assert request(port, "T")[1].decode() == tree_to_xml(tree)  # still serving


def test_endpoint_parsing_and_busy_ports():
    assert parse_endpoint("1667") == ("127.0.0.1", 1667)
    assert parse_endpoint("0.0.0.0:1700") == ("0.0.0.0", 1700)
    for bad in ("abc", "host:", "65535", "0"):
        with pytest.raises(ValueError):
            parse_endpoint(bad)
    tree = load_tree(SUBTREES_XML, default_registry())
    port = free_port_pair()
    with Groot2Publisher(tree, port):
        with pytest.raises(OSError, match="cannot bind"):
            Groot2Publisher(tree, port)


# --- btview, an independent client -----------------------------------------------------------------------

TIMED_XML = """<root BTCPP_format="4"><BehaviorTree ID="Main"><Sequence name="steps">
<Sleep name="first" msec="400"/><Sleep name="second" msec="400"/><AlwaysSuccess name="last"/>
</Sequence></BehaviorTree></root>"""


def btview(*args: str, timeout: float = 30.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "btview", *args], capture_output=True, text=True, timeout=timeout)


def test_btview_draws_the_tree_and_its_statuses():
    from btview.client import Groot2Client

    tree = load_tree(SUBTREES_XML, default_registry())
    port = free_port_pair()
    with Groot2Publisher(tree, port):
        assert tree.tick_once().name == "RUNNING"  # through Repeat's hand-backs, up to the Sleep
        client = Groot2Client("127.0.0.1", port)
        model = client.fetch_tree()
        assert model.size >= len(list(tree.nodes()))
        statuses = {uid: state.raw for uid, state in client.poll().statuses.items()}
        assert statuses[tree.uid(tree.find("seq"))] == 1  # the Sequence is running
        assert statuses[tree.uid(tree.find("af"))] == 13  # idle again after a FAILURE
        client.close()
        shown = btview("snapshot", "--port", str(port), "--no-color", "--ascii", "--uid")
    assert shown.returncode == 0, shown.stderr
    assert "seq [Sequence] #1" in shown.stdout and "af [AlwaysFailure]" in shown.stdout
    assert "RUNNING" in shown.stdout and "was FAILURE" in shown.stdout


class WatchedPublisher(Groot2Publisher):
    """Tells when a client first asked for something."""

    def __init__(self, *args, **kwargs):
        self.asked = threading.Event()
        super().__init__(*args, **kwargs)

    def answer(self, frames):
        self.asked.set()
        return super().answer(frames)


def test_btview_follows_a_running_tree():
    tree = load_tree(TIMED_XML, default_registry())
    port = free_port_pair()
    with WatchedPublisher(tree, port) as publisher:
        echo = subprocess.Popen([sys.executable, "-m", "btview", "echo", "--json", "--duration", "3", "--poll-hz", "20",
                                 "--port", str(port)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert publisher.asked.wait(30), "btview never connected"
        assert tree.tick_while_running(0.01, timeout_s=10).name == "SUCCESS"
        out, err = echo.communicate(timeout=30)
    assert echo.returncode == 0, err
    # btview names a node "name [ID]"
    seen = [(e["node"].split(" [")[0], e["to"]) for e in map(json.loads, out.splitlines())]
    assert seen.index(("first", "SUCCESS")) < seen.index(("second", "RUNNING"))
    assert ("steps", "IDLE") in seen  # the whole tree ran and was reset


def test_executive_run_publishes_a_live_episode_to_btview(tmp_path):
    port = free_port_pair()
    run = subprocess.Popen(
        [sys.executable, "-m", "executive.cli", "run", "trees/multiple_targets.xml", "--targets", "bowl,apple",
         "--robot", f"{DOUBLES}:TableRobot", "--perception", f"{DOUBLES}:GroundTruthPerception",
         "--planner", f"{DOUBLES}:LeafFirstPlanner", "-o", "robot.execute_delay_s=1.0",
         "--groot", str(port), "--out", str(tmp_path)],
        cwd=REPO, env=executive_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for line in run.stderr:  # wait until the publisher is up
            if "Groot2 publisher on" in line:
                break
        echo = btview("echo", "--json", "--duration", "4", "--poll-hz", "20", "--port", str(port))
        out, _ = run.communicate(timeout=60)
    finally:
        run.kill()
    assert run.returncode == 0
    assert echo.returncode == 0, echo.stderr
    events = [json.loads(line) for line in echo.stdout.splitlines()]
    grasps = [e for e in events if e["node"] and "rasp" in e["node"] and e["to"] in ("RUNNING", "SUCCESS")]
    assert grasps, f"btview saw no grasp: {events[:20]}"
    # the same episode, replayable: OUT/tree.btlog holds the tree and every change
    log = read_btlog(tmp_path / "tree.btlog")
    assert "ExecuteGrasp" in log.xml and '_uid="1"' in log.xml
    assert log.transitions[-1][2] == 0 and log.transitions[-2][1:] == (1, 2)  # the root: SUCCESS, then idle
    assert json.loads(out.strip().splitlines()[-1])["status"] == "SUCCESS"


def test_executive_run_rejects_a_bad_groot_endpoint(run_cli):
    result = run_cli("run", "trees/multiple_targets.xml", "--targets", "bowl",
                     "--robot", f"{DOUBLES}:TableRobot", "--perception", f"{DOUBLES}:GroundTruthPerception",
                     "--planner", f"{DOUBLES}:LeafFirstPlanner", "--groot", "nonsense")
    assert result.returncode != 0
    assert "--groot nonsense: 'nonsense' is not PORT or HOST:PORT" in result.stderr
    assert "Traceback" not in result.stderr
