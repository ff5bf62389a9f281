"""``executive run``: validate a task tree, start the plugins it needs, tick it, write a report.

The plugins of a run are embedded by default: each is instantiated here and served on a zenoh
session private to the process (no endpoint, nothing else can reach it), and the tree's action
nodes reach them over zenoh exactly as they would reach a plugin on another machine.
``--remote KIND`` skips starting one locally and waits for its node on a network session opened
on the explicit ``--listen`` / ``--connect`` / ``--zenoh-config`` endpoints (docs/protocol.md,
Security).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any, Mapping

from py_trees.common import Status

from .nodes import EXECUTIVE_NODES
from .options import UserError, parse_option_values
from .report import build_report
from .plugins import KINDS, PluginError
from .tree import NodeRegistry, TreeValidationError, default_registry, load_tree, validate_tree

# Blackboard keys `executive run` supplies to every tree (validation counts them as written).
RUN_INPUTS = ("targets", "seed", "max_grasps")


class RunError(RuntimeError):
    """The run could not start or ended abnormally; the message says why."""


def executive_registry() -> NodeRegistry:
    """Built-in controls and decorators plus the executive's task nodes."""
    registry = default_registry()
    for node in EXECUTIVE_NODES:
        registry.register(node)
    return registry


def validate_tree_file(path: str | Path, registry: NodeRegistry | None = None, inputs=RUN_INPUTS) -> list:
    """Validation errors of a tree file as `executive run` would load it (empty: valid)."""
    return validate_tree(str(path), registry or executive_registry(), inputs=list(inputs))


def _blackboard_inputs(args: argparse.Namespace) -> dict[str, Any]:
    inputs: dict[str, Any] = {"seed": args.seed, "max_grasps": args.max_grasps}
    if args.targets is not None:
        inputs["targets"] = args.targets
    inputs.update(parse_option_values(args.set))
    inputs.setdefault("targets", None)  # trees such as clear_table.xml set their own
    if inputs["max_grasps"] is not None and inputs["max_grasps"] < 1:
        raise UserError("--max-grasps must be at least 1")
    return inputs


def _plugin_options(args: argparse.Namespace) -> dict[str, dict[str, Any]]:
    per_kind: dict[str, dict[str, Any]] = {k: {} for k in KINDS}
    for key, value in parse_option_values(args.option).items():
        kind, sep, name = key.partition(".")
        if not sep or kind not in KINDS or not name:
            raise UserError(f"plugin option {key!r} must be KIND.KEY=VALUE with KIND one of {', '.join(KINDS)}")
        per_kind[kind][name] = value
    return per_kind


# what a run and its plugins write under <out>/steps/ (the robot's pictures and grasp log too)
STEP_RECORDS = ("plan_*.json", "grasp_*.json", "current_*.json", "step_*.png", "*.jsonl")


class RunReport:
    """Writes what happened during a run: tick log (JSON lines), node failures, summary.

    Progress goes to stderr: one line whenever a plugin action finishes, so a long episode
    shows where it is.
    """

    PROGRESS_IDS = frozenset(node.node_id() for node in EXECUTIVE_NODES if node.category == "action")

    def __init__(self, out: Path | None, progress=sys.stderr):
        self.out = out
        self.progress = progress
        self.started = time.monotonic()
        self.events: list[dict] = []
        self.tree = None  # set once loaded: the report reads finished nodes' replies
        self.nodes = None  # the run's NodeMonitor, once the plugins are up: outages go to the log
        self.plans = 0
        self.grasps = 0
        self.grasp_seconds = 0.0  # simulated (or real) execution time the robot reported
        self._log = None
        self._reset_shown = False
        if out is not None:
            steps = out / "steps"
            try:
                steps.mkdir(parents=True, exist_ok=True)
                self._log = (out / "tree_log.jsonl").open("w")
            except OSError as exc:
                raise RunError(f"--out {out}: cannot write the report there: {exc.strerror}") from None
            # a report describes one run: the step records of an earlier run into this directory go
            for pattern in STEP_RECORDS:
                for old in steps.glob(pattern):
                    old.unlink()

    def record_outages(self) -> None:
        """Log the plugin nodes' comings and goings since the last call (the tick thread's job:
        the monitor only records them on zenoh's threads)."""
        if self.nodes is None:
            return
        for change in self.nodes.take_events():
            event = {"t": round(change["at"] - self.started, 4), "plugin_node": change["node"],
                     "kind": change["kind"], "event": change["event"]}
            if self.progress is not None:
                what = "went away" if change["event"] == "lost" else "is back"
                print(f"[{event['t']:8.2f} s] {change['kind']} node {change['node']} {what}", file=self.progress,
                      flush=True)
            if self._log is not None:
                self._log.write(json.dumps(event) + "\n")

    def outages(self) -> list[dict]:
        """The run's plugin node outages, in seconds since the run started."""
        if self.nodes is None:
            return []
        at = lambda t: None if t is None else round(t - self.started, 3)  # noqa: E731
        return [{"kind": o["kind"], "node": o["node"], "lost_s": at(o["lost_at"]), "back_s": at(o["back_at"])}
                for o in self.nodes.outages()]

    def status_change(self, node: str, node_id: str, previous: str, current: str) -> None:
        self.record_outages()
        event = {"t": round(time.monotonic() - self.started, 4), "node": node, "id": node_id,
                 "from": previous, "to": current}
        self.events.append(event)
        if self.progress is not None and node_id in self.PROGRESS_IDS and current in ("SUCCESS", "FAILURE"):
            print(f"[{event['t']:8.2f} s] {node} {current}", file=self.progress, flush=True)
        elif self.progress is not None and node_id == "ResetRobot" and current == "RUNNING" and not self._reset_shown:
            # the first reset starts the robot (a simulator: its libraries, scene and renderer): seconds
            self._reset_shown = True
            print(f"[{event['t']:8.2f} s] {node} RUNNING: starting the robot", file=self.progress, flush=True)
        if self._log is not None:
            self._log.write(json.dumps(event) + "\n")
            self._log.flush()  # a crash must not lose the log
        if current in ("SUCCESS", "FAILURE") and self.tree is not None and node_id in ("Plan", "ExecuteGrasp"):
            self._record_reply(self.tree.find(node), node_id, current)

    def _record_reply(self, node: Any, node_id: str, status: str) -> None:
        reply = getattr(node, "last_reply", None)
        if node_id == "ExecuteGrasp" and reply is not None:
            self.grasp_seconds += float(reply.duration_s)
            if self.out is not None:
                # each grasp with its result, beside the plan it executed (the report's steps)
                self.grasps += 1
                step = node.get_input("plan").first
                record = {"step": self.grasps, "plan": self.plans, "t": round(time.monotonic() - self.started, 3),
                          "object": step.object,
                          "destination": step.destination, "carries": list(step.carries), "result": reply.to_dict()}
                (self.out / "steps" / f"grasp_{self.grasps:03d}.json").write_text(json.dumps(record))
        if node_id == "Plan" and status == "SUCCESS" and reply is not None and self.out is not None:
            # The plan of each step with the scene it was made for (the paper's Fig. 7 data);
            # current_*.json are what a robot plugin's own step pictures draw beside its grasp.
            self.plans += 1
            scene = node.get_input("scene").to_dict()
            record = {"step": self.plans, "t": round(time.monotonic() - self.started, 3),
                      "scene": scene, "plan": reply.to_dict()}
            steps = self.out / "steps"
            (steps / f"plan_{self.plans:03d}.json").write_text(json.dumps(record))
            (steps / "current_scene.json").write_text(json.dumps(scene))
            (steps / "current_plan.json").write_text(json.dumps(reply.to_dict()))

    def finish(self, summary: Mapping[str, Any]) -> None:
        self.record_outages()
        if self._log is not None:
            self._log.close()
        if self.out is None:
            return
        (self.out / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
        rows = "\n".join(f"| {k} | {v} |" for k, v in summary.items() if not isinstance(v, (dict, list)))
        (self.out / "summary.md").write_text(f"# Run summary\n\n| field | value |\n|---|---|\n{rows}\n")
        build_report(self.out)


class _StopSignals:
    """While active, SIGINT (Ctrl-C) and SIGTERM ask the run to stop: the tick loop halts the tree
    and the run still writes its summary. ``received`` names the first signal that came."""

    def __init__(self) -> None:
        self.received: str | None = None
        self._previous: dict[int, Any] = {}

    def is_set(self) -> bool:
        return self.received is not None

    def _handle(self, signum: int, frame: Any) -> None:
        if self.received is None:
            self.received = signal.Signals(signum).name
            print(f"\n{self.received}: halting the tree (again to force)", file=sys.stderr, flush=True)
        else:  # a second signal: stop waiting for anything
            raise KeyboardInterrupt

    def __enter__(self) -> "_StopSignals":
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


def _start_monitors(tree: Any, args: argparse.Namespace) -> list[Any]:
    """The ``.btlog`` file logger and the Groot2 publisher a run asked for (each has ``close``)."""
    from .groot2 import Groot2Publisher, parse_endpoint
    from .tree.btlog import FileLogger2

    monitors: list[Any] = []
    btlog = getattr(args, "btlog", None) or (args.out / "tree.btlog" if args.out is not None else None)
    if btlog is not None:
        try:
            monitors.append(tree.add_logger(FileLogger2(tree, btlog)))
        except (OSError, ValueError) as exc:
            raise RunError(f"--btlog {btlog}: {getattr(exc, 'strerror', None) or exc}") from None
    if getattr(args, "groot", None):
        try:
            host, port = parse_endpoint(args.groot)
            monitors.append(Groot2Publisher(tree, port, host))
        except (OSError, ValueError) as exc:
            for monitor in monitors:
                monitor.close()
            raise RunError(f"--groot {args.groot}: {exc}") from None
        print(f"Groot2 publisher on {host}:{port} (btview --host {host} --port {port})", file=sys.stderr)
    return monitors


def run_tree(args: argparse.Namespace) -> int:
    from .hosting import PluginSet

    tree_path = Path(args.tree)
    registry = executive_registry()
    inputs = _blackboard_inputs(args)
    errors = validate_tree_file(tree_path, registry, inputs=list(inputs))
    if errors:
        raise RunError("tree is invalid:\n" + "\n".join(str(e) for e in errors))
    names = {"perception": args.perception, "planner": args.planner, "robot": args.robot}
    remote = set(args.remote or [])
    expose = set(getattr(args, "expose", None) or [])
    for flag, kinds in (("--remote", remote), ("--expose", expose)):
        for kind in sorted(kinds):
            if kind not in KINDS:
                raise RunError(f"{flag} {kind}: unknown plugin kind (kinds: {', '.join(KINDS)})")
    if remote & expose:
        raise RunError(f"--expose {', '.join(sorted(remote & expose))}: that kind is --remote, not embedded")
    report = RunReport(args.out)
    with PluginSet.start(names, remote=remote, options=_plugin_options(args), bus_args=args,
                         report_dir=args.out, expose=expose,
                         apart=not getattr(args, "one_process", False)) as plugins:
        tree = load_tree(str(tree_path), registry, context={"plugins": plugins}, inputs=inputs,
                         status_listener=report.status_change)
        report.tree = tree
        report.nodes = plugins.nodes
        monitors = _start_monitors(tree, args)
        privileged = plugins.privileged_kinds
        if privileged:
            print(f"note: privileged plugins (read the simulator's ground truth): {', '.join(privileged)}",
                  file=sys.stderr)
        shared = f"; on the network: {', '.join(plugins.public_kinds)}" if plugins.public_kinds else ""
        print(f"running {tree_path} with perception={names['perception']} planner={names['planner']} "
              f"robot={names['robot']} (embedded: {', '.join(k for k in KINDS if k not in remote) or 'none'}{shared})",
              file=sys.stderr)
        if not plugins.networked and (args.listen or args.connect):
            print("note: no plugin is remote or exposed, so the run opens no bus endpoint "
                  "(--listen / --connect unused)", file=sys.stderr)
        # BT.CPP's tickWhileRunning: ticks again at once on a node's wake-up, sleeps the period otherwise;
        # once --timeout has passed the tree is halted and the run ends RUNNING
        stop = _StopSignals()
        try:
            with stop:
                # a plugin's child process that exited (nobody restarts it) ends the run too
                status = tree.tick_while_running(args.tick_period, timeout_s=args.timeout,
                                                 should_stop=lambda: stop.is_set() or plugins.child_failure() is not None)
        finally:
            for monitor in monitors:
                monitor.close()
        crashed = None if stop.received else plugins.child_failure()
        if stop.received or crashed:
            plugins.close_timeout_s = 2.0  # do not wait for a motion the tree has halted
        summary = {
            "tree": str(tree_path),
            "status": f"INTERRUPTED ({stop.received})" if stop.received else "ERROR" if crashed else status.name,
            "ticks": tree.tick_count,
            "wall_s": round(time.monotonic() - report.started, 3),
            "grasps": tree.blackboard.get("grasps", None),
            "grasp_seconds": round(report.grasp_seconds, 3),
            "done": tree.blackboard.get("done", None),
            "privileged_plugins": privileged,
            "failures": [f"{node}: {reason}" for node, reason in tree.failures] + ([crashed] if crashed else []),
            "outages": report.outages(),  # plugin nodes that went away (and came back) during the run
            "plugins": dict(names),
        }
        report.finish(summary)
    print(json.dumps(summary, default=str))
    if stop.received:
        where = f"; report in {args.out}" if args.out is not None else ""
        print(f"error: interrupted by {stop.received}: the tree was halted{where}", file=sys.stderr)
        return 128 + int(getattr(signal, stop.received))
    if crashed:
        print(f"error: {crashed}", file=sys.stderr)
        return 1
    if status is not Status.SUCCESS:
        last = summary["failures"][-1] if summary["failures"] else f"the tree returned {status.name}"
        print(f"error: task failed: {last}", file=sys.stderr)
        return 1
    return 0
