"""Tree runtime: tick counting, the tick API (tick_once, tick_exactly_once, tick_while_running,
tick_until_done), halting, blackboard access, loggers."""

from __future__ import annotations

import io
import json
import time

import pytest
from test_tree_support import F, R, S, Harness

from executive.tree import JsonLinesLogger, RecordingLogger, Status, StdoutLogger


@pytest.fixture
def h() -> Harness:
    return Harness()


def test_tick_counts_and_status(h):
    tree = h.load('<Scripted name="a"/>')
    h.plan["a"] = [R, R, S]
    assert tree.tick_count == 0
    assert tree.tick_until_done(period_s=0) is S
    assert tree.tick_count == 3 and tree.status is S


def test_tick_until_done_stops_at_max_ticks_and_calls_on_tick(h):
    tree = h.load('<Scripted name="a" result="RUNNING"/>')
    seen = []
    assert tree.tick_until_done(period_s=0, max_ticks=4, on_tick=lambda t, s: seen.append(s)) is R
    assert seen == [R] * 4
    assert tree.status is R  # left running


def test_tick_until_done_timeout_halts(h):
    tree = h.load('<Scripted name="a" result="RUNNING"/>')
    assert tree.tick_until_done(period_s=0.001, timeout_s=0.01) is R
    assert ("a", "halted") in h.events


def test_blackboard_get_set(h):
    tree = h.load('<Echo value="{x}" out="{y}"/>', inputs={"x": 1})
    tree.set("x", {"deep": [1]})
    tree.tick()
    assert tree.get("y") == {"deep": [1]}
    assert tree.get("missing", None) is None
    with pytest.raises(KeyError):
        tree.get("missing")


def test_recording_logger_sees_every_transition_including_halts(h):
    tree = h.load('<Sequence name="seq"><Counter name="c"/><Scripted name="a" result="RUNNING"/></Sequence>')
    log = tree.add_logger(RecordingLogger())
    tree.tick()
    tree.halt()
    # in BT.CPP's order (its StdCoutLogger on the same tree): a control resets its children, then itself
    assert [(c.tick, c.node, c.previous, c.current) for c in log.changes] == [
        (1, "seq", "IDLE", "RUNNING"), (1, "c", "IDLE", "SUCCESS"), (1, "a", "IDLE", "RUNNING"),
        (1, "c", "SUCCESS", "IDLE"), (1, "a", "RUNNING", "IDLE"), (1, "seq", "RUNNING", "IDLE"),
    ]
    assert log.changes[0].node_id == "Sequence"


def test_status_listener_and_stdout_logger(h):
    calls = []
    tree = h.load('<Inverter name="not"><Counter name="c"/></Inverter>',
                  status_listener=lambda *args: calls.append(args))
    stream = io.StringIO()
    tree.add_logger(StdoutLogger(stream))
    assert tree.tick() is F
    # every change as it happens, in BT.CPP's order: the decorator resets its completed child, the
    # tree resets its completed root
    assert calls == [("not", "Inverter", "IDLE", "RUNNING"), ("c", "Counter", "IDLE", "SUCCESS"),
                     ("c", "Counter", "SUCCESS", "IDLE"), ("not", "Inverter", "RUNNING", "FAILURE"),
                     ("not", "Inverter", "FAILURE", "IDLE")]
    assert stream.getvalue().splitlines()[0] == "[tick 1] not (Inverter): IDLE -> RUNNING"


def test_json_lines_logger(h, tmp_path):
    tree = h.load('<Counter name="c"/>')
    with JsonLinesLogger(tmp_path / "log.jsonl") as logger:
        tree.add_logger(logger)
        tree.tick()
    line, reset = (tmp_path / "log.jsonl").read_text().splitlines()
    assert {k: v for k, v in json.loads(line).items() if k != "timestamp"} == {
        "tick": 1, "node": "c", "node_id": "Counter", "previous": "IDLE", "current": "SUCCESS", "uid": 1}
    assert (json.loads(reset)["previous"], json.loads(reset)["current"]) == ("SUCCESS", "IDLE")  # the root reset


def test_find_and_nodes_in_document_order(h):
    tree = h.load('<Sequence name="s"><Counter name="a"/><Inverter><Counter name="b"/></Inverter></Sequence>')
    assert [n.name for n in tree.nodes()] == ["s", "a", "Inverter", "b"]
    assert tree.find("b").name == "b"
    with pytest.raises(KeyError):
        tree.find("zzz")


def test_returning_a_non_status_is_a_clear_error(h):
    from executive.tree import SyncAction

    class Sloppy(SyncAction):
        def on_tick(self):
            return None

    h.registry.register(Sloppy)
    tree = h.load("<Sloppy/>")
    with pytest.raises(TypeError, match=r"Sloppy.on_tick\(\) of node 'Sloppy' must return a py_trees Status"):
        tree.tick()


def test_tick_while_running_timeout_halts_and_returns_running(h):
    tree = h.load('<Scripted name="a" result="RUNNING"/>')
    assert tree.tick_while_running(0.001, timeout_s=0.02) is R
    assert ("a", "halted") in h.events and tree.status is Status.INVALID


def test_tick_while_running_wakes_up_when_a_timer_fires_instead_of_sleeping_its_period(h):
    tree = h.load('<Sequence><Sleep msec="30"/><Counter name="c"/></Sequence>')
    started = time.monotonic()
    assert tree.tick_while_running(sleep=5.0) is S
    assert time.monotonic() - started < 2.0 and h.ticks == {"c": 1}
    assert tree.tick_count == 2  # the start, and the tick at the Sleep's deadline


def test_tick_once_ticks_again_on_a_wake_up_and_tick_exactly_once_does_not(h):
    body = '<SequenceWithMemory><Counter name="a"/><Counter name="b"/></SequenceWithMemory>'
    tree = h.load(body)
    assert tree.tick_exactly_once() is R and tree.wake_up_requested and h.ticks == {"a": 1}
    assert tree.sleep(0) is True and tree.sleep(0) is False  # sleep takes the signal
    h.ticks.clear()
    again = h.load(body)
    assert again.tick_once() is S and h.ticks == {"a": 1, "b": 1} and again.tick_count == 2
