"""BehaviorTree.CPP v4 pre- and post-condition attributes on any node.

Supported, with BT.CPP's semantics (``TreeNode::executeTick`` / ``checkPreConditions`` /
``checkPostConditions`` / ``haltNode``):

* ``_failureIf="expr"`` / ``_successIf="expr"``: evaluated, in that order, when the node is about
  to start (not while it is RUNNING); if true the node is not ticked and ends FAILURE / SUCCESS;
* ``_onSuccess`` / ``_onFailure``: a script run when the node completes with that status (also
  when a pre-condition decided it); ``_post``: run after either;
* ``_onHalted``: run when the node is halted while RUNNING.

Not supported: ``_skipIf`` and ``_while``.  Both produce BT.CPP's SKIPPED status, which py_trees'
composites do not know (a skipped child of a Fallback must not count as a success), so
validation reports them instead of approximating them.

Scripts are the language of :mod:`.script`; validation checks their syntax and the keys they
read (before anything writes them) and counts what post-conditions write as written after the
node.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from py_trees.behaviour import Behaviour
from py_trees.common import Status

from .errors import ScriptError
from .script import Script

PRE_CONDITIONS = ("_failureIf", "_successIf")  # BT.CPP's evaluation order
POST_CONDITIONS = ("_onSuccess", "_onFailure", "_post", "_onHalted")
UNSUPPORTED_CONDITIONS = ("_skipIf", "_while")
CONDITION_ATTRIBUTES = PRE_CONDITIONS + UNSUPPORTED_CONDITIONS + POST_CONDITIONS

__all__ = ["ConditionScripts", "PRE_CONDITIONS", "POST_CONDITIONS", "UNSUPPORTED_CONDITIONS",
           "CONDITION_ATTRIBUTES", "parse_conditions", "install_conditions"]


@dataclass(frozen=True)
class ConditionScripts:
    """The parsed condition attributes of one node (attribute name -> script)."""

    scripts: dict[str, Script]

    def __bool__(self) -> bool:
        return bool(self.scripts)

    def writes(self) -> tuple[str, ...]:
        out: set[str] = set()
        for script in self.scripts.values():
            out.update(script.writes)
        return tuple(sorted(out))


def parse_conditions(attributes: dict[str, str]) -> tuple[ConditionScripts, list[tuple[str, str]]]:
    """Parse the supported condition attributes of ``attributes``; returns the scripts and a list
    of ``(attribute, problem)`` for syntax errors and unsupported attributes."""
    scripts: dict[str, Script] = {}
    problems: list[tuple[str, str]] = []
    for name in CONDITION_ATTRIBUTES:
        if name not in attributes:
            continue
        if name in UNSUPPORTED_CONDITIONS:
            problems.append((name, f"attribute {name} (BT.CPP pre-condition) is not supported: it yields the "
                                   "SKIPPED status, which these controls do not have; use a Fallback with a "
                                   "ScriptCondition or _successIf instead"))
            continue
        try:
            scripts[name] = Script(attributes[name])
        except ScriptError as exc:
            problems.append((name, f"script error in {name}: {exc}"))
    return ConditionScripts(scripts), problems


def install_conditions(node: Behaviour, conditions: ConditionScripts, blackboard: Any) -> None:
    """Give ``node`` its pre/post-conditions by wrapping its ``tick`` and ``stop``.

    The parent's view is BT.CPP's: a pre-condition that decides ends the node without ticking
    it; post-condition scripts run before the parent sees the completed status.
    """
    if not conditions:
        return
    scripts = conditions.scripts
    pre = [(scripts[name], Status.FAILURE if name == "_failureIf" else Status.SUCCESS)
           for name in PRE_CONDITIONS if name in scripts]
    on_status = {Status.SUCCESS: scripts.get("_onSuccess"), Status.FAILURE: scripts.get("_onFailure")}
    always = scripts.get("_post")
    on_halted = scripts.get("_onHalted")
    original_tick = node.tick
    original_stop = node.stop

    def run_post(status: Status) -> None:
        script = on_status.get(status)
        if script is not None:
            script.execute(blackboard)
        if always is not None:
            always.execute(blackboard)

    def tick():
        if node.status is not Status.RUNNING:  # about to start: BT.CPP's IDLE
            for script, result in pre:
                if script.evaluate_bool(blackboard):
                    node.status = result
                    run_post(result)
                    yield node
                    return
        for visited in original_tick():
            # a node yields itself last, with its new status; the parent reads it right after
            if visited is node and node.status in (Status.SUCCESS, Status.FAILURE):
                run_post(node.status)
            yield visited

    def stop(new_status: Status = Status.INVALID) -> None:
        was_running = node.status is Status.RUNNING
        original_stop(new_status)
        if on_halted is not None and was_running and new_status is Status.INVALID:
            on_halted.execute(blackboard)

    node.tick = tick  # type: ignore[method-assign]
    node.stop = stop  # type: ignore[method-assign]
