"""executive.tree against BehaviorTree.CPP v4 itself: the same trees with the same scripted leaves
run in both engines (``behaviortreepy``), traces compared tick by tick (see ``btcpp_reference``).

A hand-written corpus covers each built-in node and node attribute this project has; a hypothesis
strategy then generates random well-formed trees from the same parts, and the tick API
(``tick_once``, ``tick_while_running``) is traced against BT.CPP's. The differences that are
deliberate are asserted as differences at the end: this project refuses at load what BT.CPP only
fails on while ticking (a required port missing, a key read before anything writes it, a literal
that does not convert, a wrong child count), keeps BT.CPP 3's SequenceStar, and has '%'.
"""

from __future__ import annotations

import functools
import itertools
import re
from dataclasses import dataclass, field
from xml.sax.saxutils import quoteattr

import pytest
from btcpp_reference import EMPTY, LEAF_IDS, BtcppRefused, TickRecord, run_btcpp, run_executive, wrap_xml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from executive.tree import TreeValidationError, default_registry

pytest.importorskip("behaviortreepy", reason="behaviortreepy (BehaviorTree.CPP) is a test dependency: "
                                             "pip install -e .[test]")

TICKS = 8


def act(name: str, **attrs: str) -> str:
    return _leaf("ScriptedAction", name, attrs)


def sync(name: str, **attrs: str) -> str:
    return _leaf("ScriptedSync", name, attrs)


def cond(name: str, **attrs: str) -> str:
    return _leaf("ScriptedCondition", name, attrs)


def _leaf(node_id: str, name: str, attrs: dict[str, str]) -> str:
    rendered = "".join(f" {key}={quoteattr(value)}" for key, value in attrs.items())
    return f'<{node_id} name="{name}"{rendered}/>'


def script(code: str, **attrs: str) -> str:
    rendered = "".join(f" {key}={quoteattr(value)}" for key, value in attrs.items())
    return f"<Script code={quoteattr(code)}{rendered}/>"


@dataclass(frozen=True)
class Case:
    id: str
    main: str
    plans: dict[str, str] = field(default_factory=dict)
    subtrees: dict[str, str] = field(default_factory=dict)
    ticks: int = TICKS
    pause: float = 0.0  # seconds to wait after the first tick, for the timed nodes

    @property
    def xml(self) -> str:
        return wrap_xml(self.main, self.subtrees)


def assert_same_trace(xml: str, plans: dict[str, str], ticks: int = TICKS, pause: float = 0.0) -> None:
    """Both engines trace ``xml`` alike; or BT.CPP refuses to create it and executive.tree refuses
    to load it."""
    try:
        reference = run_btcpp(xml, plans, ticks, pause)
    except BtcppRefused as refused:
        with pytest.raises(TreeValidationError):
            run_executive(xml, plans, ticks, pause)
            pytest.fail(f"BehaviorTree.CPP refuses this tree ({refused}), executive.tree loads it:\n{xml}")
        return
    ours = run_executive(xml, plans, ticks, pause)
    assert ours == reference, (f"traces differ for\n{xml}\nplans {plans}\n--- BehaviorTree.CPP\n{reference.render()}"
                               f"\n--- executive.tree\n{ours.render()}")


SEQUENCES = [
    Case("sequence", f"<Sequence>{sync('a')}{act('b')}{sync('c')}</Sequence>", {"b": "RRS"}),
    Case("sequence-failure-rewinds", f"<Sequence>{sync('a')}{act('b')}{sync('c')}</Sequence>", {"b": "RF", "c": "FS"}),
    Case("reactive-sequence-halts", f"<ReactiveSequence>{cond('ok')}{act('b')}</ReactiveSequence>",
         {"ok": "SSF", "b": "R"}),
    Case("reactive-sequence-earlier-running", f"<ReactiveSequence>{act('a')}{act('b')}</ReactiveSequence>",
         {"a": "SSRRS", "b": "RRRS"}),
    Case("sequence-with-memory-hand-back",
         f"<ReactiveSequence>{cond('ok')}<SequenceWithMemory>{sync('a')}{act('b')}</SequenceWithMemory>"
         "</ReactiveSequence>", {"ok": "SF"}),
    Case("sequence-with-memory-resumes-at-failed",
         f"<SequenceWithMemory>{sync('a')}{act('b')}{sync('c')}</SequenceWithMemory>", {"b": "RFS", "c": "SF"}),
    Case("sequence-with-memory-three-sync",
         f"<SequenceWithMemory>{sync('a')}{sync('b')}{sync('c')}</SequenceWithMemory>", {"b": "FS"}),
    Case("async-sequence", f"<AsyncSequence>{sync('a')}{act('b')}{sync('c')}</AsyncSequence>", {"b": "RS"}),
    Case("async-sequence-interrupted",
         f"<ReactiveFallback>{cond('stop')}<AsyncSequence>{sync('a')}{sync('b')}</AsyncSequence></ReactiveFallback>",
         {"stop": "FS"}),
]

FALLBACKS = [
    Case("fallback", f"<Fallback>{cond('c')}{act('a')}{sync('b')}</Fallback>", {"c": "F", "a": "RF", "b": "FS"}),
    Case("fallback-resumes-running", f"<Fallback>{cond('c')}{act('a')}</Fallback>", {"c": "FS", "a": "RRS"}),
    Case("reactive-fallback-halts", f"<ReactiveFallback>{cond('done')}{act('work')}</ReactiveFallback>",
         {"done": "FFS", "work": "R"}),
    Case("reactive-fallback-two-async", f"<ReactiveFallback>{act('a')}{act('b')}</ReactiveFallback>",
         {"a": "FFRS", "b": "RRF"}),
]

PARALLELS = [
    Case("parallel-all", f"<Parallel>{act('a')}{act('b')}</Parallel>", {"a": "RS", "b": "RRS"}),
    Case("parallel-one-failure-halts",
         f'<Parallel success_count="-1" failure_count="1">{act("a")}{act("b")}</Parallel>', {"a": "RF", "b": "R"}),
    Case("parallel-thresholds",
         f'<Parallel success_count="2" failure_count="2">{act("a")}{act("b")}{act("c")}</Parallel>',
         {"a": "RF", "b": "RRS", "c": "RRRS"}),
    Case("parallel-success-impossible",
         f'<Parallel success_count="2" failure_count="3">{sync("a")}{sync("b")}{act("c")}</Parallel>',
         {"a": "F", "b": "F", "c": "R"}),
    Case("parallel-minus-two", f'<Parallel success_count="-2">{sync("a")}{act("b")}{act("c")}</Parallel>',
         {"b": "RS", "c": "R"}),
]

DECORATORS = [
    Case("inverter", f"<Sequence><Inverter>{cond('c')}</Inverter><Inverter>{act('a')}</Inverter></Sequence>",
         {"c": "FS", "a": "RF"}),
    Case("force-success", f"<Sequence><ForceSuccess>{act('a')}</ForceSuccess>{sync('b')}</Sequence>", {"a": "RF"}),
    Case("force-failure", f"<Fallback><ForceFailure>{act('a')}</ForceFailure>{sync('b')}</Fallback>", {"a": "RS"}),
    Case("repeat-sync", f'<Repeat num_cycles="3">{sync("a")}</Repeat>'),
    Case("repeat-async", f'<Repeat num_cycles="2">{act("a")}</Repeat>', {"a": "RS"}),
    Case("repeat-failure", f'<Repeat num_cycles="4">{sync("a")}</Repeat>', {"a": "SF"}),
    Case("repeat-zero", f'<Sequence><Repeat num_cycles="0">{sync("a")}</Repeat>{sync("b")}</Sequence>'),
    Case("repeat-forever-interrupted",
         f'<ReactiveSequence>{cond("ok")}<Repeat num_cycles="-1">{sync("a")}</Repeat></ReactiveSequence>',
         {"ok": "SSSF"}),
    Case("retry", f'<RetryUntilSuccessful num_attempts="3">{sync("a")}</RetryUntilSuccessful>', {"a": "FFS"}),
    Case("retry-exhausted", f'<RetryUntilSuccessful num_attempts="2">{act("a")}</RetryUntilSuccessful>',
         {"a": "RF"}),
    Case("keep-running-until-failure", f"<KeepRunningUntilFailure>{act('a')}</KeepRunningUntilFailure>",
         {"a": "SRSF"}),
    Case("decorator-halts-child", f"<ReactiveSequence>{cond('ok')}<Inverter>{act('a')}</Inverter></ReactiveSequence>",
         {"ok": "SF", "a": "R"}),
    Case("always", "<Sequence><Inverter><AlwaysFailure/></Inverter><AlwaysSuccess/></Sequence>"),
]

SUBTREES = [
    Case("subtree-remap", f'<Sequence>{script("a := 1")}<SubTree ID="Sub" x="{{a}}"/>'
         f'{script("b := a")}</Sequence>',
         subtrees={"Sub": f"<Sequence>{script('x := x + 1; y := 5')}{act('inner')}</Sequence>"},
         plans={"inner": "RS"}),
    Case("subtree-autoremap", f'<Sequence>{script("a := 1")}<SubTree ID="Sub" _autoremap="true"/></Sequence>',
         subtrees={"Sub": script("a += 1; c := a * 2; _private := 3")}),
    Case("subtree-literal", '<SubTree ID="Sub" x="5" name="s"/>',
         subtrees={"Sub": f"<Sequence>{script('y := x == 5')}<ScriptCondition code=\"x &lt; 7\"/></Sequence>"}),
    Case("subtree-isolated", f'<Sequence>{script("a := 1")}<SubTree ID="Sub"/>{script("a += 1")}</Sequence>',
         subtrees={"Sub": script("a := 10; @root_key := a")}),
    Case("subtree-twice-halted",
         f'<ReactiveSequence>{cond("ok")}<Sequence><SubTree ID="Sub"/><SubTree ID="Sub"/></Sequence>'
         "</ReactiveSequence>", {"ok": "SSSF", "inner": "RS"}, subtrees={"Sub": act("inner")}),
]

SCRIPTS = [
    Case("script-create-and-update", script("a := 1; a += 2; b := a * 2; s := 'n=' .. a; f := 1.5; f -= 0.25")),
    Case("script-assign-missing-fails", f"<Sequence>{sync('a')}{script('y = 1')}</Sequence>"),
    Case("script-assign-existing", script("y := 1; y = 2; z := 0.5; z = 3")),
    Case("script-entry-keeps-type-int", script("x := 1; x := 'text'")),
    Case("script-entry-keeps-type-double", script("x := 1; x = 2.5")),
    Case("script-entry-keeps-type-string", script("x := 'a'; x = 2")),
    Case("script-string-into-number", script("x := 3; x = '7'; x += 1")),
    Case("script-int-stays-int", script("x := 5; x -= 1; x *= 2; x = 3.0")),
    Case("script-int-fraction-fails", script("x := 5; x /= 2")),
    Case("script-double-arithmetic", script("x := 1 + 2; y := 7 / 2; z := -3; w := 2 * 3 + 1")),
    Case("script-booleans", script("t := true; f := false; c := 1 < 2; n := !t; t = 5")),
    Case("script-concat", script("a := 2; b := 2.5; s := a .. '/' .. b; u := 'x' + 'y'")),
    Case("script-logic-left-to-right", script("a := 1 || 0 && 0; b := 1 == 1 && 0 == 1 || 1 == 1")),
    Case("script-logic-evaluates-both", script("b := 'x'; a := 1 > 0 || b")),
    Case("script-chained-comparison", script("a := 3 > 2 > 1; b := 1 < 2 < 3; c := 1 == 1 == 1")),
    Case("script-string-comparison", script("a := 'abc' < 'abd'; b := '3' < 4; c := 'x' == 'x'")),
    Case("script-string-arithmetic-fails", script("a := '1' + 1")),
    Case("script-ternary", script("a := 2; b := a > 1 ? 'big' : 'small'; c := a == 2 ? 10 : 20")),
    Case("script-condition-int-cast", "<Sequence><Script code=\"a := 2\"/><ScriptCondition code=\"a\"/></Sequence>"),
    Case("script-condition-double", "<Sequence><Script code=\"a := 0.5\"/><ScriptCondition code=\"a\"/></Sequence>"),
    Case("script-condition-string-fails",
         "<Sequence><Script code=\"a := 'true'\"/><ScriptCondition code=\"a\"/></Sequence>"),
    Case("script-failed-rhs-leaves-empty-entry", script("a := 'x' < 1")),
    Case("script-port-declares-entry",
         f'<Sequence>{script("n = 2")}<Repeat num_cycles="{{n}}">{sync("a")}</Repeat></Sequence>'),
    Case("script-port-entry-converts-string",
         f'<Sequence>{script("n = {q}3{q}".format(q=chr(39)))}<Repeat num_cycles="{{n}}">{sync("a")}</Repeat>'
         "</Sequence>"),
    Case("script-hex-and-exponent", script("a := 0x1F; b := 1e2; c := 2.5e-1")),
    Case("script-port-declared-through-subtree",
         f'<Sequence>{script("k = 2")}<SubTree ID="Sub" n="{{k}}"/></Sequence>',
         subtrees={"Sub": f'<Repeat num_cycles="{{n}}">{sync("a")}</Repeat>'}),
    Case("set-blackboard", f'<Sequence><SetBlackboard output_key="k" value="5"/>{script("j := k == 5")}</Sequence>'),
    # trees BT.CPP refuses to create, which executive.tree must refuse to load
    Case("refused-trailing-separator", script("a := 1;")),
    Case("refused-empty-statement", script("a := 1;; b := 2")),
    Case("refused-concat-mixed-with-sum", script("a := 'x' .. 1 + 2")),
    Case("refused-two-async-children", "<ReactiveSequence><AsyncSequence><AlwaysSuccess/></AsyncSequence>"
         "<AsyncSequence><AlwaysSuccess/></AsyncSequence></ReactiveSequence>"),
]

CONDITIONS = [
    Case("success-if", f"<Sequence>{script('a := 0')}{act('x', _successIf='a == 0')}{act('y', _successIf='a == 1')}"
         "</Sequence>", {"y": "RS"}),
    Case("failure-if-before-success-if", f"<Fallback>{sync('x', _failureIf='true', _successIf='true')}{sync('y')}"
         "</Fallback>"),
    Case("on-success-and-post", f"<Sequence>{script('a := 0; b := 0')}"
         f"{act('x', _onSuccess='a += 1', _post='b += 10')}{sync('y', _onFailure='a := 100', _post='b += 1')}"
         "</Sequence>", {"x": "RS", "y": "F"}),
    Case("post-on-precondition", f"<Sequence>{script('a := 0')}{sync('x', _successIf='true', _post='a := 7')}"
         "</Sequence>"),
    Case("conditions-not-checked-while-running",
         f"<Sequence>{script('a := 0')}{act('x', _failureIf='a == 1', _onSuccess='a := 2')}</Sequence>",
         {"x": "RRS"}),
    Case("on-halted", f"<ReactiveSequence>{cond('ok')}{act('x', _onHalted='h := 1')}</ReactiveSequence>",
         {"ok": "SF", "x": "R"}),
    Case("precondition-on-control", f"<Sequence>{script('a := 1')}<Sequence _successIf='a == 1'>{sync('x')}"
         "</Sequence></Sequence>"),
]

Q = "'"


def skipped(name: str, **attrs: str) -> str:
    """A synchronous leaf that is always skipped (its tick would show in the trace)."""
    return sync(name, _skipIf="true", **attrs)


SKIPPING = [
    Case("skip-if-in-sequence", f"<Sequence>{sync('a')}{skipped('s')}{act('b')}</Sequence>", {"b": "RS"}),
    Case("skip-root-sequence-all-skipped", f"<Sequence>{skipped('s1')}{skipped('s2')}</Sequence>", ticks=3),
    Case("skip-root-leaf", skipped("s"), ticks=2),
    Case("skip-all-children-leaves-control-running",
         f"<Sequence>{script('h := 0; g := 0')}<Sequence _onHalted='h += 1'>{skipped('s1')}{skipped('s2')}</Sequence>"
         f"{act('c', _onHalted='g += 1')}</Sequence>", {"c": "RRRS"}, ticks=2),
    Case("skip-inverter-stays-running",
         f"<Sequence>{script('h := 0')}<Inverter _onHalted='h += 1'>{skipped('s')}</Inverter>{act('c')}</Sequence>",
         {"c": "RS"}, ticks=3),
    Case("skip-in-fallback", f"<Fallback>{skipped('s')}{sync('a')}{sync('b')}</Fallback>", {"a": "F", "b": "FS"}),
    Case("skip-fallback-all-skipped", f"<Fallback>{skipped('s1')}{skipped('s2')}</Fallback>", ticks=2),
    Case("skip-in-reactive-sequence",
         f"<ReactiveSequence>{skipped('s', _onHalted='h := 1')}{act('b')}</ReactiveSequence>", {"b": "RRS"}),
    Case("skip-reactive-sequence-all-skipped", f"<ReactiveSequence>{skipped('s1')}{skipped('s2')}</ReactiveSequence>",
         ticks=2),
    Case("skip-in-reactive-fallback", f"<ReactiveFallback>{skipped('s')}{cond('c')}{act('b')}</ReactiveFallback>",
         {"c": "FFS", "b": "R"}),
    Case("skip-reactive-fallback-all-skipped", f"<ReactiveFallback>{skipped('s1')}{skipped('s2')}</ReactiveFallback>",
         ticks=2),
    Case("skip-in-parallel-counts-as-success", f"<Parallel>{skipped('s')}{act('b')}</Parallel>", {"b": "RS"}),
    Case("skip-in-parallel-positive-threshold", f'<Parallel success_count="1">{skipped("s")}{act("b")}</Parallel>',
         {"b": "RS"}),
    Case("skip-parallel-all-skipped", f'<Parallel success_count="1">{skipped("s1")}{skipped("s2")}</Parallel>',
         ticks=2),
    Case("skip-parallel-all-skipped-default-threshold", f"<Parallel>{skipped('s1')}{skipped('s2')}</Parallel>",
         ticks=2),
    Case("skip-parallel-all", f"<ParallelAll>{skipped('s')}{act('b')}{sync('c')}</ParallelAll>", {"b": "RF", "c": "F"}),
    Case("skip-parallel-all-all-skipped", f"<ParallelAll>{skipped('s1')}{skipped('s2')}</ParallelAll>", ticks=2),
    Case("skip-sequence-in-parallel", f'<Parallel success_count="1"><Sequence>{skipped("s1")}{skipped("s2")}'
         f'</Sequence>{act("b")}</Parallel>', {"b": "RRS"}),
    Case("skip-sequence-with-memory-in-parallel", f'<Parallel success_count="1"><SequenceWithMemory>{skipped("s1")}'
         f'{skipped("s2")}</SequenceWithMemory>{act("b")}</Parallel>', {"b": "RRS"}),
    Case("skip-fallback-in-parallel", f'<Parallel success_count="1"><Fallback>{skipped("s1")}{skipped("s2")}'
         f'</Fallback>{act("b")}</Parallel>', {"b": "RRS"}),
    Case("skip-through-decorators-and-subtree",
         f"<Sequence><ForceSuccess>{skipped('s1')}</ForceSuccess><ForceFailure>{skipped('s2')}</ForceFailure>"
         f"<SubTree ID='Sub'/><RetryUntilSuccessful num_attempts='2'>{skipped('s4')}</RetryUntilSuccessful>"
         f"{sync('a')}</Sequence>", subtrees={"Sub": skipped("s3")}),
    Case("skip-keep-running-until-failure", f"<Sequence><KeepRunningUntilFailure>{skipped('s')}"
         f"</KeepRunningUntilFailure>{sync('a')}</Sequence>", ticks=3),
    Case("skip-repeat-keeps-its-count",
         f"<Sequence>{script('n := 0')}<Parallel success_count='2'><Repeat num_cycles='3'>"
         f"{sync('a', _skipIf='n == 1', _onSuccess='n += 1')}</Repeat>{act('b', _onSuccess='n := 7')}</Parallel>"
         "</Sequence>", {"b": "RRS"}),
    Case("while-false-skips-at-start",
         f"<Sequence>{script('w := 0')}{act('x', _while='w == 1')}{sync('a')}</Sequence>"),
    Case("while-halts-running-node", f"<Sequence>{script('w := 1')}<Parallel>{act('c', _onSuccess='w := 0')}"
         f"{act('x', _while='w == 1', _onHalted='h := 5')}</Parallel></Sequence>", {"x": "RRRS", "c": "RS"}),
    Case("while-true-keeps-running", f"<Sequence>{script('w := 1')}{act('x', _while='w == 1')}</Sequence>",
         {"x": "RRRS"}),
    Case("while-in-reactive-sequence",
         f"<Sequence>{script('w := 1')}<ReactiveSequence>{cond('c', _onFailure='w := 0')}"
         f"{act('x', _while='w == 1', _onHalted='h := 5')}{sync('y')}</ReactiveSequence></Sequence>",
         {"x": "RRRS", "c": "SSFS"}),
    Case("pre-conditions-order", f"<Sequence>{sync('a', _skipIf='true', _successIf='true', _onSuccess='k := 1')}"
         f"{sync('b', _failureIf='false', _skipIf='true')}{sync('c', _while='true', _skipIf='false')}</Sequence>"),
    Case("on-halted-on-every-node-at-tree-halt",
         f"<Sequence>{script('h := 0')}<Sequence _onHalted='h += 1'>{sync('a', _onHalted='h += 10')}"
         f"{act('b', _onHalted='h += 100')}</Sequence></Sequence>", {"b": "R"}, ticks=2),
]

BRANCHES = [
    Case("if-then-else-then", f"<IfThenElse>{cond('c')}{act('t')}{act('e')}</IfThenElse>", {"c": "S", "t": "RS"}),
    Case("if-then-else-else", f"<IfThenElse>{cond('c')}{act('t')}{act('e')}</IfThenElse>", {"c": "FS", "e": "RF"}),
    Case("if-then-without-else", f"<IfThenElse>{cond('c')}{sync('t')}</IfThenElse>", {"c": "FS"}),
    Case("if-then-else-async-condition", f"<IfThenElse>{act('c')}{sync('t')}{sync('e')}</IfThenElse>", {"c": "RRF"}),
    Case("if-then-else-decides-once",
         f"<ReactiveSequence>{cond('ok')}<IfThenElse>{cond('c')}{act('t')}{act('e')}</IfThenElse></ReactiveSequence>",
         {"ok": "SSSF", "c": "SF", "t": "R"}),
    Case("if-then-else-skipped-condition", f"<IfThenElse>{skipped('c')}{sync('t')}</IfThenElse>", ticks=2),
    Case("if-then-else-skipped-branch", f"<Sequence><IfThenElse>{cond('c')}{skipped('t')}</IfThenElse>{sync('a')}"
         "</Sequence>"),
    Case("while-do-else-switches-branch", f"<WhileDoElse>{cond('c')}{act('d')}{act('e')}</WhileDoElse>",
         {"c": "SSFFS", "d": "R", "e": "R"}),
    Case("while-do-else-two-children", f"<WhileDoElse>{cond('c')}{act('d')}</WhileDoElse>", {"c": "SSF", "d": "RRS"}),
    Case("while-do-else-skipped-condition", f"<WhileDoElse>{skipped('c')}{sync('d')}</WhileDoElse>", ticks=2),
    Case("while-do-else-skipped-branch", f"<Sequence><WhileDoElse>{cond('c')}{skipped('d')}</WhileDoElse>{sync('a')}"
         "</Sequence>"),
    Case("switch2-string", f'<Sequence>{script(f"v := {Q}b{Q}")}<Switch2 variable="{{v}}" case_1="a" case_2="b">'
         f'{sync("x")}{sync("y")}{sync("z")}</Switch2></Sequence>'),
    Case("switch3-default", f'<Switch3 variable="q" case_1="a" case_2="b" case_3="c">{sync("w")}{sync("x")}{sync("y")}'
         f'{sync("z")}</Switch3>'),
    Case("switch3-number-prefix", f'<Sequence>{script("x := 2.5")}<Switch3 variable="{{x}}" case_1="2" case_2="2.5" '
         f'case_3="x">{sync("a")}{sync("b")}{sync("c")}{sync("d")}</Switch3></Sequence>'),
    Case("switch4-stoi-then-stod", f'<Switch4 variable=" +1" case_1="x" case_2="0x1" case_3="1.0" case_4="1">'
         f'{sync("a")}{sync("b")}{sync("c")}{sync("d")}{sync("e")}</Switch4>'),
    Case("switch5-integer-entry", f'<Sequence>{script("k := 3")}<Switch5 variable="{{k}}" case_1="1" case_2="2" '
         f'case_3="3.0" case_4="3" case_5="x">{sync("a")}{sync("b")}{sync("c")}{sync("d")}{sync("e")}{sync("f")}'
         "</Switch5></Sequence>"),
    Case("switch6-unset-case", f'<Switch6 variable="6" case_1="1" case_2="2" case_3="3" case_4="4" case_6="6">'
         f'{sync("a")}{sync("b")}{sync("c")}{sync("d")}{sync("e")}{sync("f")}{sync("g")}</Switch6>'),
    Case("switch-change-halts-running-child",
         f'<Sequence>{script("v := 1")}<Parallel success_count="2">{act("w", _onSuccess="v := 2")}'
         f'<Switch2 variable="{{v}}" case_1="1" case_2="2">{act("x")}{act("y")}{act("z")}</Switch2></Parallel>'
         "</Sequence>", {"w": "RS", "x": "R", "y": "RRS"}),
    Case("switch-skipped-child", f'<Sequence><Switch2 variable="1" case_1="1" case_2="2">{skipped("x")}{sync("y")}'
         f'{sync("z")}</Switch2>{sync("a")}</Sequence>'),
]

NEW_CONTROLS = [
    Case("async-fallback", f"<AsyncFallback>{sync('a')}{act('b')}{sync('c')}</AsyncFallback>",
         {"a": "F", "b": "RF", "c": "FS"}),
    Case("async-fallback-interrupted",
         f"<ReactiveSequence>{cond('ok')}<AsyncFallback>{sync('a')}{sync('b')}</AsyncFallback></ReactiveSequence>",
         {"ok": "SF", "a": "F", "b": "F"}),
    Case("parallel-all-success", f"<ParallelAll>{act('a')}{act('b')}</ParallelAll>", {"a": "RS", "b": "RRS"}),
    Case("parallel-all-one-failure", f"<ParallelAll>{act('a')}{act('b')}</ParallelAll>", {"a": "F", "b": "RRS"}),
    Case("parallel-all-max-failures", f'<ParallelAll max_failures="2">{sync("a")}{act("b")}{sync("c")}</ParallelAll>',
         {"a": "F", "b": "RF", "c": "S"}),
    Case("parallel-all-minus-one", f'<ParallelAll max_failures="-1">{sync("a")}{sync("b")}</ParallelAll>',
         {"a": "F", "b": "SF"}),
    Case("parallel-all-halted", f"<ReactiveSequence>{cond('ok')}<ParallelAll>{act('a')}{act('b')}</ParallelAll>"
         "</ReactiveSequence>", {"ok": "SF", "a": "R", "b": "R"}),
]

NEW_DECORATORS = [
    Case("run-once-then-skip", f"<Sequence><RunOnce>{act('a')}</RunOnce>{sync('b')}</Sequence>", {"a": "RS"}, ticks=4),
    Case("run-once-same-status", f'<Sequence><RunOnce then_skip="false">{sync("a")}</RunOnce>{sync("b")}</Sequence>',
         {"a": "F"}, ticks=3),
    Case("run-once-root", f"<RunOnce>{sync('a')}</RunOnce>", ticks=3),
    Case("precondition-true", f'<Sequence>{script("p := 1")}<Precondition if="p == 1">{act("a")}</Precondition>'
         "</Sequence>", {"a": "RS"}),
    Case("precondition-else-success", f'<Sequence>{script("p := 0")}<Precondition if="p == 1" else="SUCCESS">'
         f'{act("a")}</Precondition>{sync("b")}</Sequence>'),
    Case("precondition-else-skipped", f'<Sequence>{script("p := 0")}<Precondition if="p == 1" else="SKIPPED">'
         f'{act("a")}</Precondition>{sync("b")}</Sequence>'),
    Case("precondition-else-running", f'<Precondition if="false" else="RUNNING">{act("a")}</Precondition>', ticks=2),
    Case("precondition-else-idle-fails", f'<Precondition if="false" else="IDLE">{act("a")}</Precondition>', ticks=2),
    Case("precondition-not-checked-while-child-runs",
         f'<Sequence>{script("p := 1")}<Parallel>{act("c", _onSuccess="p := 0")}<Precondition if="p == 1">'
         f'{act("x")}</Precondition></Parallel></Sequence>', {"x": "RRRS", "c": "RS"}),
    Case("precondition-remembers-running-child-after-halt",
         f'<Sequence><RunOnce>{script("p := 1")}</RunOnce><ReactiveSequence>{cond("ok", _onFailure="p := 0")}'
         f'<Precondition if="p == 1">{act("a")}</Precondition></ReactiveSequence></Sequence>',
         {"ok": "SFS", "a": "R"}),
    Case("loop-int-literal-queue", f'<LoopInt queue="1;2;3" value="{{v}}">{sync("a", _onSuccess="s := v")}</LoopInt>',
         ticks=6),
    Case("loop-int-blackboard-queue", f'<Sequence><SetBlackboard output_key="q" value="4;5"/>'
         f'<LoopInt queue="{{q}}" value="{{v}}">{act("a")}</LoopInt></Sequence>', {"a": "RS"}),
    Case("loop-int-script-queue", f'<Sequence>{script(f"q := {Q}7;8{Q}")}<LoopInt queue="{{q}}" value="{{v}}">'
         f'{sync("a")}</LoopInt></Sequence>', ticks=4),
    Case("loop-int-queue-emptied-in-place", f'<Sequence><SetBlackboard output_key="q" value="1;2"/>'
         f'<Repeat num_cycles="2"><LoopInt queue="{{q}}" value="{{v}}">{sync("a")}</LoopInt></Repeat></Sequence>'),
    Case("loop-int-child-fails", f'<LoopInt queue="1;2;3" value="{{v}}">{sync("a")}</LoopInt>', {"a": "SF"}),
    Case("loop-int-not-a-queue", f'<Sequence>{script("q := 5")}<LoopInt queue="{{q}}" value="{{v}}">{sync("a")}'
         "</LoopInt></Sequence>", ticks=2),
    Case("loop-double", f'<LoopDouble queue="1.5;2" value="{{v}}">{sync("a", _onSuccess="t := v * 2")}</LoopDouble>',
         ticks=4),
    Case("loop-string", f'<LoopString queue="x;y" value="{{v}}">{sync("a", _onSuccess="t := v .. v")}</LoopString>',
         ticks=4),
    Case("loop-bool", f'<LoopBool queue="true;0" value="{{v}}">{sync("a")}</LoopBool>', ticks=4),
    Case("loop-if-empty-skipped", f'<Sequence><LoopInt queue="" value="{{v}}" if_empty="SKIPPED">{sync("a")}</LoopInt>'
         f'{sync("b")}</Sequence>'),
    Case("loop-if-empty-failure", f'<LoopInt queue="1" value="{{v}}" if_empty="FAILURE">{sync("a")}</LoopInt>',
         ticks=4),
    # timed: the deadlines leave half a second for what must happen before them (a niced process
    # on a busy machine can wait that long for a CPU); the pause after the first tick passes them
    Case("delay", f'<Sequence><Delay delay_msec="500">{act("a")}</Delay>{sync("b")}</Sequence>', {"a": "RS"},
         ticks=4, pause=0.7),
    Case("delay-halted-starts-again",  # tick 4 starts the delay again
         f'<ReactiveSequence>{cond("ok")}<Delay delay_msec="500">{act("a")}</Delay></ReactiveSequence>',
         {"ok": "SSFS", "a": "R"}, ticks=4, pause=0.7),
    # BT.CPP halts the child from its timer thread: a Python leaf there could deadlock on the GIL
    # with a tick, so the child is the native Sleep, its halt shown by its _onHalted
    Case("timeout-halts-child", f'<Sequence><RunOnce>{script("h := 0")}</RunOnce><Timeout msec="500">'
         '<Sleep msec="5000" _onHalted="h += 1"/></Timeout></Sequence>', ticks=3, pause=0.7),
    Case("timeout-not-reached", f'<Timeout msec="5000">{act("a")}</Timeout>', {"a": "RS"}, ticks=3),
    Case("sleep", f'<Sequence><Sleep msec="500"/>{act("a")}</Sequence>', {"a": "RS"}, ticks=3, pause=0.7),
]

BLACKBOARD_NODES = [
    Case("unset-blackboard", f'<Sequence>{script("y := 1; z := 2")}<UnsetBlackboard key="y"/></Sequence>', ticks=1),
    Case("unset-then-assign-fails", f'<Sequence>{script("y := 1")}<UnsetBlackboard key="y"/>{script("y = 3")}'
         "</Sequence>", ticks=1),
    Case("unset-then-create", f'<Sequence>{script("y := 1")}<UnsetBlackboard key="y"/>{script(f"y := {Q}t{Q}")}'
         "</Sequence>", ticks=1),
    Case("unset-at-key-is-left-alone", f'<Sequence>{script("a := 1")}<UnsetBlackboard key="@a"/>{script("b := a")}'
         "</Sequence>", ticks=1),
    Case("unset-remapped-key-is-left-alone", f'<Sequence>{script("a := 1")}<SubTree ID="Sub" x="{{a}}"/>'
         f'{script("b := a")}</Sequence>', subtrees={"Sub": f'<Sequence><UnsetBlackboard key="x"/>{script("x += 1")}'
                                                              "</Sequence>"}, ticks=1),
    Case("unset-autoremapped-key-is-left-alone", f'<Sequence>{script("a := 1")}<SubTree ID="Sub" _autoremap="true"/>'
         f'{script("b := a")}</Sequence>', subtrees={"Sub": f'<Sequence><UnsetBlackboard key="a"/>{script("y := a")}'
                                                              "</Sequence>"}, ticks=1),
    Case("was-entry-updated",
         f'<Sequence>{script("x := 1")}<KeepRunningUntilFailure><Sequence><Fallback><WasEntryUpdated entry="x"/>'
         f'{sync("stale")}</Fallback><Fallback><WasEntryUpdated entry="{{x}}"/>{sync("stale2")}</Fallback>'
         f'<ForceSuccess>{sync("w", _onSuccess="x = 1")}</ForceSuccess></Sequence></KeepRunningUntilFailure>'
         "</Sequence>", {"w": "FSFFSF"}),
    Case("was-entry-updated-missing-and-empty",
         f'<Sequence><Fallback><WasEntryUpdated entry="nokey"/>{sync("missing")}</Fallback>'
         f'<Fallback><WasEntryUpdated entry="{{late}}"/>{sync("empty")}</Fallback><Script code="late = 2"/>'
         f'<Fallback><WasEntryUpdated entry="{{late}}" name="again"/>{sync("not_again")}</Fallback></Sequence>',
         ticks=1),
    Case("was-entry-updated-subtree-literal", '<SubTree ID="Sub" x="5"/>',
         subtrees={"Sub": f'<Fallback><Sequence><WasEntryUpdated entry="x"/>{sync("yes")}</Sequence>{sync("no")}'
                          "</Fallback>"}, ticks=2),
    Case("skip-unless-updated",
         f'<Sequence>{script("x := 1")}<KeepRunningUntilFailure><Sequence><SkipUnlessUpdated entry="x">{act("a")}'
         f'</SkipUnlessUpdated><ForceSuccess>{sync("w", _onSuccess="x = 2")}</ForceSuccess></Sequence>'
         "</KeepRunningUntilFailure></Sequence>", {"a": "RS", "w": "FFSF"}),
    Case("wait-value-update",
         f'<Sequence>{script("x := 1")}<Parallel success_count="2"><WaitValueUpdate entry="x">{sync("a")}'
         f'</WaitValueUpdate>{act("w", _onSuccess="x = 2")}</Parallel></Sequence>', {"w": "RS"}),
    Case("first-port-gives-the-entry-type-string",
         f'<Sequence>{script("a := 0")}<Switch2 variable="{{a}}" case_1="1" case_2="2"><WaitValueUpdate entry="{{a}}">'
         f'{sync("x")}</WaitValueUpdate>{sync("y")}{sync("z")}</Switch2>{script(f"a = {Q}7{Q}")}</Sequence>'),
    Case("first-port-gives-the-entry-type-any",
         f'<Sequence>{script("a := 0")}<WaitValueUpdate entry="{{a}}"><Switch2 variable="{{a}}" case_1="1" '
         f'case_2="2">{sync("x")}{sync("y")}{sync("z")}</Switch2></WaitValueUpdate>{script(f"a = {Q}7{Q}")}'
         "</Sequence>"),
    Case("wait-value-update-halt-leaves-child-running",
         f'<Sequence>{script("x := 1")}<ReactiveSequence>{cond("c")}<WaitValueUpdate entry="x">{act("w")}'
         "</WaitValueUpdate></ReactiveSequence></Sequence>", {"c": "SSFS", "w": "R"}, ticks=5),
]

CORPUS = (SEQUENCES + FALLBACKS + PARALLELS + DECORATORS + SUBTREES + SCRIPTS + CONDITIONS + SKIPPING + BRANCHES
          + NEW_CONTROLS + NEW_DECORATORS + BLACKBOARD_NODES)


@pytest.mark.parametrize("case", CORPUS, ids=[case.id for case in CORPUS])
def test_corpus_matches_btcpp(case: Case) -> None:
    assert_same_trace(case.xml, case.plans, case.ticks, case.pause)


def test_corpus_covers_every_node_and_attribute_it_claims() -> None:
    text = "".join(case.xml for case in CORPUS)
    builtins = [manifest.id for manifest in default_registry() if manifest.builtin and manifest.id != "SequenceStar"]
    assert len(builtins) == 41  # every BT.CPP 4.8 built-in (test_tree_builtins.py checks them against the engine)
    for node_id in builtins:
        assert re.search(f"<{node_id}[ />]", text), node_id
    for needle in ("_autoremap", "_successIf", "_failureIf", "_skipIf", "_while", "_onSuccess", "_onFailure", "_post",
                   "_onHalted", *LEAF_IDS):
        assert needle in text, needle


# --- the tick API: tick_once and tick_while_running, as BT.CPP's tickOnce / tickWhileRunning -------

TICK_API = [
    Case("wake-up-sequence-with-memory", f"<SequenceWithMemory>{sync('a')}{sync('b')}{sync('c')}</SequenceWithMemory>",
         ticks=2),
    Case("wake-up-repeat", f'<Repeat num_cycles="3">{sync("a")}</Repeat>', ticks=2),
    Case("wake-up-async-fallback", f"<AsyncFallback>{sync('a')}{sync('b')}{sync('c')}</AsyncFallback>",
         {"a": "F", "b": "F"}, ticks=2),
    Case("no-wake-up-for-running", f"<Sequence>{act('a')}{sync('b')}</Sequence>", {"a": "RRS"}, ticks=3),
    Case("wake-up-interruptible", f"<ReactiveSequence>{cond('ok')}<SequenceWithMemory>{sync('a')}{sync('b')}"
         f"{act('c')}</SequenceWithMemory></ReactiveSequence>", {"ok": "SSSF", "c": "RS"}, ticks=3),
    Case("skipped-root", f"<Fallback>{sync('a', _skipIf='true')}</Fallback>", ticks=2),
    Case("delay-wakes-the-tree", f'<Delay delay_msec="30">{act("a")}</Delay>', {"a": "RS"}, ticks=1),
    Case("sleep-wakes-the-tree", f'<Sequence><Sleep msec="30"/>{act("a")}</Sequence>', {"a": "RRS"}, ticks=1),
]


@pytest.mark.parametrize("call", ["tick_once", "tick_while_running"])
@pytest.mark.parametrize("case", TICK_API, ids=[case.id for case in TICK_API])
def test_tick_api_matches_btcpp(case: Case, call: str) -> None:
    if call == "tick_once" and "delay_msec" in case.main + "".join(case.subtrees.values()):
        call = "tick_while_running"  # tick_once would race BT.CPP's timer thread
    reference = run_btcpp(case.xml, case.plans, case.ticks, call=call)
    ours = run_executive(case.xml, case.plans, case.ticks, call=call)
    assert ours == reference, (f"{call}:\n--- BehaviorTree.CPP\n{reference.render()}\n"
                               f"--- executive.tree\n{ours.render()}")


def test_tick_once_runs_the_hand_backs_of_one_tick_together() -> None:
    """tick_once ticks again for every wake-up (three root ticks here); tick_exactly_once does not."""
    xml = wrap_xml(f"<SequenceWithMemory>{sync('a')}{sync('b')}{sync('c')}</SequenceWithMemory>")
    once = run_executive(xml, {}, 1, call="tick_once")
    exactly = run_executive(xml, {}, 1)
    assert once.ticks[0].events == ("a:tick=S", "b:tick=S", "c:tick=S") and once.ticks[0].status == "SUCCESS"
    assert exactly.ticks[0].events == ("a:tick=S",) and exactly.ticks[0] == TickRecord(("a:tick=S",), "RUNNING", True)


# --- generated trees ------------------------------------------------------------------------------

CONTROLS = ("Sequence", "ReactiveSequence", "SequenceWithMemory", "AsyncSequence", "Fallback", "ReactiveFallback",
            "AsyncFallback", "Parallel", "ParallelAll", "IfThenElse", "WhileDoElse", "Switch2", "Switch3")
SIMPLE_DECORATORS = ("Inverter", "ForceSuccess", "ForceFailure", "KeepRunningUntilFailure")
DECORATOR_TAGS = (*SIMPLE_DECORATORS, "Repeat", "RetryUntilSuccessful", "RunOnce", "Precondition", "SkipUnlessUpdated",
                  "WaitValueUpdate", "LoopInt")
ATTRIBUTES = ("_failureIf", "_successIf", "_skipIf", "_while", "_onSuccess", "_onFailure", "_post", "_onHalted")
PRE_CONDITIONS = ATTRIBUTES[:4]
ACTION_PLANS = st.sampled_from(["".join(p) for n in range(1, 6) for p in itertools.product("SFR", repeat=n)])
SYNC_PLANS = st.sampled_from(["".join(p) for n in range(1, 6) for p in itertools.product("SF", repeat=n)])
INIT = "a := 0; b := 1; f := 0.5; s := 'txt'"
PARENT_KEYS = ("a", "b", "f")  # the numbers INIT creates; s is only ever written


@functools.cache
def _statements(keys: tuple[str, ...]) -> st.SearchStrategy[str]:
    """Script statements that read only ``keys`` (all hold a number when the script runs); some of
    them fail in BT.CPP, on purpose (a type change, '=' on a new key), and must fail here the
    same way."""
    writes_only = st.sampled_from(["new := 1", "new := 2.5", "z = 1", "s := 'other'", "s = 3", "w := 'a'; w += 'b'"])
    if not keys:
        return writes_only
    key = st.sampled_from(keys)
    literal = st.sampled_from(["0", "1", "2", "2.5", "-1", "true", "false"])
    return st.one_of(
        st.builds(lambda k, v: f"{k} := {v}", key, literal),
        st.builds(lambda k, v: f"{k} += {v}", key, st.sampled_from(["1", "2", "0.5"])),
        st.builds(lambda k, j: f"{k} := {j} + 1", key, key),
        st.builds(lambda k, j: f"{k} = {j} * 2", key, key),
        st.builds(lambda k, j: f"n := {k} > {j}", key, key),
        st.builds(lambda k: f"t := 'v' .. {k}", key),
        st.builds(lambda k: f"{k} = '7'", key),
        writes_only,
    )


@functools.cache
def _expressions(keys: tuple[str, ...]) -> st.SearchStrategy[str]:
    constants = st.sampled_from(["true", "false", "1 < 2", "'a' == 'b'"])
    if not keys:
        return constants
    key = st.sampled_from(keys)
    return st.one_of(
        st.builds(lambda k, v: f"{k} > {v}", key, st.sampled_from(["0", "1", "1.5"])),
        st.builds(lambda k, j: f"{k} == {j}", key, key),
        st.builds(lambda k, j: f"{k} >= 1 && {j} < 2", key, key),
        st.builds(lambda k: f"!({k} < 1)", key),
        st.builds(lambda k: k, key),
        constants,
    )


@dataclass
class _Gen:
    """Draws one tree; names leaves uniquely and collects their plans and the subtrees used."""

    draw: st.DrawFn
    plans: dict[str, str] = field(default_factory=dict)
    subtrees: dict[str, str] = field(default_factory=dict)
    count: int = 0

    def name(self) -> str:
        self.count += 1
        return f"n{self.count}"

    def attributes(self, keys: tuple[str, ...]) -> str:
        """Mostly none; one condition attribute on two nodes in five, two on one in ten (few draws:
        drawing is what takes the time here)."""
        pick = self.draw(st.integers(0, 19))
        chosen = [ATTRIBUTES[pick]] if pick < len(ATTRIBUTES) else []
        if pick < 2:
            chosen.append(ATTRIBUTES[pick + 4])
        attrs = {}
        for attr in chosen:
            if attr == "_onHalted":  # a failing _onHalted makes BT.CPP abort (its Tree destructor halts the tree)
                attrs[attr] = self.draw(st.sampled_from(["h := 1", "h := 2"]))
            else:
                attrs[attr] = self.draw(_expressions(keys) if attr in PRE_CONDITIONS else _statements(keys))
        return "".join(f" {k}={quoteattr(v)}" for k, v in attrs.items())

    def entry(self, keys: tuple[str, ...]) -> str:
        """An entry for the nodes that watch one: a key, as {key} or plain, or one never written."""
        return self.draw(st.sampled_from([*(f"{{{k}}}" for k in keys), *keys, "nokey", "new"]))

    def leaf(self, keys: tuple[str, ...]) -> str:
        kind = self.draw(st.sampled_from(["action", "action", "sync", "cond", "script", "scond", "always", "updated",
                                          "unset"]))
        attrs = self.attributes(keys)
        if kind == "updated":
            return f"<WasEntryUpdated entry={quoteattr(self.entry(keys))}{attrs}/>"
        if kind == "unset":  # the keys only ever written, or one of the numbers (a later read then fails alike)
            return f"<UnsetBlackboard key={quoteattr(self.draw(st.sampled_from(['new', 't', 'n', *keys])))}{attrs}/>"
        if kind == "script":
            return f"<Script code={quoteattr(self.draw(_statements(keys)))}{attrs}/>"
        if kind == "scond":
            return f"<ScriptCondition code={quoteattr(self.draw(_expressions(keys)))}{attrs}/>"
        if kind == "always":
            return f"<{self.draw(st.sampled_from(['AlwaysSuccess', 'AlwaysFailure']))}{attrs}/>"
        name = self.name()
        self.plans[name] = self.draw(ACTION_PLANS if kind == "action" else SYNC_PLANS)
        node_id = {"action": "ScriptedAction", "sync": "ScriptedSync", "cond": "ScriptedCondition"}[kind]
        return f'<{node_id} name="{name}"{attrs}/>'

    def node(self, depth: int, keys: tuple[str, ...]) -> str:
        if depth <= 0:
            return self.leaf(keys)
        # controls first: hypothesis leans towards the first choice, and a tree of one leaf tests little
        kind = self.draw(st.sampled_from(["control", "control", "control", "control", "decorator", "decorator",
                                          "leaf", "leaf", "subtree"]))
        if kind == "leaf":
            return self.leaf(keys)
        attrs = self.attributes(keys)
        if kind == "control":
            tag = self.draw(st.sampled_from(CONTROLS))
            children = [self.node(depth - 1, keys) for _ in range(self.draw(st.integers(2, 4)))]
            if tag in ("IfThenElse", "WhileDoElse"):
                children = children[:self.draw(st.integers(2, 3))]
            elif tag.startswith("Switch"):
                cases = int(tag[-1])
                children = [*children, *(self.node(depth - 1, keys) for _ in range(cases + 1 - len(children)))]
                children = children[:cases + 1]
                values = st.sampled_from(["0", "1", "2.5", "txt", "0.5"])
                variable = self.draw(st.sampled_from([f"{{{key}}}" for key in keys] or ["1"]) | values)
                attrs += f" variable={quoteattr(variable)}"
                attrs += "".join(f' case_{n}="{self.draw(values)}"' for n in range(1, cases + 1))
            count = len(children)
            if tag == "Parallel":
                success = self.draw(st.sampled_from([-1, *range(1, count + 1)]))
                failure = self.draw(st.sampled_from([-1, *range(1, count + 1)]))
                attrs += f' success_count="{success}" failure_count="{failure}"'
            elif tag == "ParallelAll":
                attrs += f' max_failures="{self.draw(st.sampled_from([-1, *range(1, count + 1)]))}"'
            return f"<{tag}{attrs}>{''.join(children)}</{tag}>"
        if kind == "decorator":
            tag = self.draw(st.sampled_from(DECORATOR_TAGS))
            if tag == "Repeat":
                attrs += f' num_cycles="{self.draw(st.sampled_from([-1, 0, 1, 2, 3]))}"'
            elif tag == "RetryUntilSuccessful":
                attrs += f' num_attempts="{self.draw(st.sampled_from([-1, 1, 2, 3]))}"'
            elif tag == "RunOnce":
                attrs += f' then_skip="{self.draw(st.sampled_from(["true", "false"]))}"'
            elif tag == "Precondition":
                attrs += (f" if={quoteattr(self.draw(_expressions(keys)))}"
                          f' else="{self.draw(st.sampled_from(["FAILURE", "SUCCESS", "SKIPPED", "RUNNING"]))}"')
            elif tag in ("SkipUnlessUpdated", "WaitValueUpdate"):
                attrs += f" entry={quoteattr(self.entry(keys))}"
            elif tag == "LoopInt":
                attrs += (f' queue="{self.draw(st.sampled_from(["1;2", "3", "", "1;2;3"]))}" value="{{lv}}"'
                          f' if_empty="{self.draw(st.sampled_from(["SUCCESS", "FAILURE", "SKIPPED"]))}"')
            return f"<{tag}{attrs}>{self.node(depth - 1, keys)}</{tag}>"
        return self.subtree(depth, keys, attrs)

    def subtree(self, depth: int, keys: tuple[str, ...], attrs: str) -> str:
        tree_id = f"Sub{len(self.subtrees) + 1}"
        remap = self.draw(st.sampled_from(["key", "literal", "none"]))
        autoremap = self.draw(st.booleans())
        inner_keys: tuple[str, ...] = keys if autoremap else ()
        if remap == "key":
            attrs += f' x="{{{self.draw(st.sampled_from(keys or ("new",)))}}}"'
            inner_keys = (*inner_keys, "x") if keys else inner_keys
        elif remap == "literal":
            attrs += ' x="5"'
            inner_keys = (*inner_keys, "x")
        if autoremap:
            attrs += ' _autoremap="true"'
        self.subtrees[tree_id] = ""  # reserve the ID before drawing the body (nested subtrees)
        self.subtrees[tree_id] = self.node(depth - 1, inner_keys)
        return f'<SubTree ID="{tree_id}"{attrs}/>'


@st.composite
def generated_trees(draw: st.DrawFn) -> tuple[str, dict[str, str]]:
    gen = _Gen(draw)
    body = gen.node(draw(st.integers(2, 4)), PARENT_KEYS)
    return wrap_xml(f"<Sequence><Script code={quoteattr(INIT)}/>{body}</Sequence>", gen.subtrees), gen.plans


@settings(max_examples=500, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(generated_trees())
def test_generated_trees_match_btcpp(tree: tuple[str, dict[str, str]]) -> None:
    xml, plans = tree
    assert_same_trace(xml, plans)


# --- deliberate differences -----------------------------------------------------------------------

def _btcpp_ticks_once(xml: str) -> str:
    """Create ``xml`` in BT.CPP (which must succeed) and tick it once: the status name or ERROR."""
    trace = run_btcpp(xml, {}, 1)
    return trace.ticks[0].status


def test_difference_missing_required_port_is_refused_at_load() -> None:
    """BT.CPP builds a Repeat without num_cycles and throws on its first tick; executive.tree
    refuses the tree when it loads it, naming the node and the port."""
    xml = wrap_xml(f"<Repeat>{sync('a')}</Repeat>")
    assert _btcpp_ticks_once(xml) == "ERROR"
    with pytest.raises(TreeValidationError) as raised:
        run_executive(xml, {}, 1)
    assert [error.kind for error in raised.value.errors] == ["missing-port"]
    assert "num_cycles" in raised.value.errors[0].message


def test_difference_key_read_before_written_is_refused_at_load() -> None:
    """BT.CPP builds a tree whose ScriptCondition reads a key nothing wrote and throws ("Variable
    not found") when it ticks it; executive.tree refuses it at load."""
    xml = wrap_xml(f"<Sequence>{sync('a')}<ScriptCondition code=\"k &gt; 1\"/></Sequence>")
    assert _btcpp_ticks_once(xml) == "ERROR"
    with pytest.raises(TreeValidationError) as raised:
        run_executive(xml, {}, 1)
    assert [error.kind for error in raised.value.errors] == ["unset-key"]
    assert "'k'" in raised.value.errors[0].message


def test_difference_sequence_star_is_accepted() -> None:
    """BT.CPP 4.8 (built without USE_BTCPP3_OLD_NAMES) does not know BT.CPP 3's SequenceStar;
    executive.tree keeps it as SequenceWithMemory, so that older trees load."""
    body = f"<SequenceStar>{sync('a')}{act('b')}{sync('c')}</SequenceStar>"
    with pytest.raises(BtcppRefused, match="SequenceStar"):
        run_btcpp(wrap_xml(body), {}, 1)
    plans = {"b": "RFS", "c": "SF"}
    assert run_executive(wrap_xml(body), plans, TICKS) == run_btcpp(
        wrap_xml(body.replace("SequenceStar", "SequenceWithMemory")), plans, TICKS)


@pytest.mark.parametrize("body", [f"<IfThenElse>{sync('a')}</IfThenElse>",
                                  f"<WhileDoElse>{sync('a')}{sync('b')}{sync('c')}{sync('d')}</WhileDoElse>",
                                  f'<Switch2 variable="1" case_1="1" case_2="2">{sync("a")}{sync("b")}</Switch2>'])
def test_difference_wrong_child_count_is_refused_at_load(body: str) -> None:
    """BT.CPP builds an IfThenElse, WhileDoElse or SwitchN with the wrong number of children and
    throws on its first tick; executive.tree refuses the tree when it loads it."""
    xml = wrap_xml(body)
    assert _btcpp_ticks_once(xml) == "ERROR"
    with pytest.raises(TreeValidationError) as raised:
        run_executive(xml, {}, 1)
    assert [error.kind for error in raised.value.errors] == ["child-count"]


def test_difference_literal_that_does_not_convert_is_refused_at_load() -> None:
    """BT.CPP builds a Precondition whose else="bogus" is no status and throws when it ticks it;
    executive.tree refuses the tree when it loads it (as for every port literal)."""
    xml = wrap_xml(f'<Precondition if="false" else="bogus">{sync("a")}</Precondition>')
    assert _btcpp_ticks_once(xml) == "ERROR"
    with pytest.raises(TreeValidationError) as raised:
        run_executive(xml, {}, 1)
    assert [error.kind for error in raised.value.errors] == ["port-type"]


def test_difference_modulo_is_an_extension() -> None:
    """BT.CPP's script language has no '%' and refuses the tree; executive.tree accepts it."""
    xml = wrap_xml(script("a := 7 % 4"))
    with pytest.raises(BtcppRefused):
        run_btcpp(xml, {}, 1)
    assert run_executive(xml, {}, 1).blackboard == (("a", "3"),)


def test_difference_set_blackboard_into_a_script_entry_keeps_the_value() -> None:
    """BT.CPP 4.8's SetBlackboard writing a literal into an entry a Script created leaves that entry
    without a value (the next read fails: "not initialized"); executive.tree stores the string."""
    xml = wrap_xml('<Sequence><Script code="x := 1"/><SetBlackboard output_key="x" value="abc"/>'
                   '<Script code="y := x"/></Sequence>')
    reference = run_btcpp(xml, {}, 1)
    assert reference.ticks[0].status == "ERROR" and dict(reference.blackboard)["x"] == EMPTY
    ours = run_executive(xml, {}, 1)
    assert ours.ticks[0].status == "SUCCESS" and dict(ours.blackboard) == {"x": "abc", "y": "abc"}
