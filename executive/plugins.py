"""The plugin contract: base classes, bus verbs and discovery by entry point.

A plugin is a perception model, a planner or a robot.  It implements one of
the base classes below and is registered as a Python entry point in the group
``executive.plugins`` under the name ``<kind>.<name>``, e.g.::

    [project.entry-points."executive.plugins"]
    "planner.traversal" = "plugins.planners.traversal:TraversalPlanner"

The executive never imports a plugin module directly: it looks the name up
here.  Each plugin method is one bus *verb*; :data:`VERBS` says how its
arguments and result travel on the wire, so the serving side
(:mod:`executive.hosting`) and the calling side (:mod:`executive.nodes`) share
one definition.

Commands of the ``executive`` CLI that belong to a plugin family (dataset
generation, evaluations, calibration) are entry points in the group
``executive.commands`` named by their words joined with dots (``eval.planners``
is ``executive eval planners``); each is a :class:`Command`.
"""

from __future__ import annotations

import argparse
import json
from abc import ABC, abstractmethod
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any, Callable, ClassVar, Mapping, Sequence

from .vocabulary import PLUGIN_KINDS
from .messages import (
    GraspAction,
    GraspResult,
    MessageError,
    Observation,
    Plan,
    SceneGraph,
    SceneSpec,
    message_from_wire,
    message_to_wire,
)

PLUGIN_GROUP = "executive.plugins"
COMMAND_GROUP = "executive.commands"
KINDS = PLUGIN_KINDS
# the plugins `executive run` uses unless told otherwise: learned perception (the oracle is privileged)
DEFAULT_PLUGINS = {"perception": "hsrn", "planner": "hsrn_pomdp", "robot": "sapien_ur5e"}


class PluginError(RuntimeError):
    """A plugin could not be found, loaded or configured."""


class Plugin(ABC):
    """Common base: a named, configurable component behind one bus node.

    Options come from the CLI (``--option key=value``) or the embedding code
    as keyword arguments; a plugin rejects unknown ones with a clear error.
    """

    KIND: ClassVar[str]
    NAME: ClassVar[str] = ""
    # True for plugins that read the simulator's ground truth (oracle perception); every
    # report of a run that uses one says so.
    PRIVILEGED: ClassVar[bool] = False
    # The plugin kinds whose verbs this plugin calls through bind_peers (the oracle perception
    # calls the robot's ground_truth). A run with this plugin remote serves the embedded plugins
    # of these kinds on the network session, where it can reach them; all others stay private.
    PEER_KINDS: ClassVar[tuple[str, ...]] = ()
    # Whether the plugin's methods may run concurrently (calls of several callers at once). False:
    # its host serialises every call of every verb (simulators and models are not thread-safe);
    # pure planners say True. docs/design.md 4.4.
    REENTRANT: ClassVar[bool] = False
    # The verb whose caller's run becomes the plugin's owner, and the verbs only that run may
    # call (docs/protocol.md, Runs); None: anyone may call anything.
    CLAIM_VERB: ClassVar[str | None] = None
    CLAIMED_VERBS: ClassVar[tuple[str, ...]] = ()
    # True for a plugin whose start is long and shares nothing with the other plugins' (loading
    # a model): `executive run` starts it in a process of its own, so that it loads on another
    # core while the others start (docs/design.md 4.4).
    START_APART: ClassVar[bool] = False

    def __init__(self, **options: Any):
        if options:
            raise PluginError(f"{type(self).__name__} takes no options, got {', '.join(sorted(options))}")

    def bind_peers(self, peers: "PeerCalls") -> None:
        """Called once before serving: lets a plugin call other plugins' verbs over the bus.

        The oracle perception, for instance, asks the robot's ground-truth channel.  Most
        plugins need no peers and ignore this.
        """

    def warm_up(self) -> None:
        """Called once by a process that serves this plugin, before it announces itself: do
        here what would otherwise slow the first call (a model's first pass).  Default: nothing."""

    def set_report_dir(self, path: Path) -> None:
        """Where the run's report goes (``executive run --out``); a plugin may add its own
        per-step records under it.  Default: nothing to write."""

    def close(self) -> None:
        """Release resources (simulators, model weights); called once at shutdown."""


class PeerCalls(ABC):
    """Blocking calls from inside a plugin to the other plugins of the same run."""

    @abstractmethod
    def call(self, kind: str, verb: str, *args: Any, timeout_s: float = 30.0) -> Any:
        """Call ``verb`` of the run's plugin of ``kind``; returns the decoded result."""


class PerceptionPlugin(Plugin):
    KIND = "perception"
    # The perception's measured per-category recall (``executive eval perception`` writes it:
    # ``{"default": r, "categories": {name: r}}``), which planners that model perception and the
    # tree's target tracking read.  None: unmeasured.
    RECALL_FILE: ClassVar[Path | None] = None

    @abstractmethod
    def perceive(self, observation: Observation) -> SceneGraph:
        """Detect objects and their stacking relations in one observation."""


class PlannerPlugin(Plugin):
    KIND = "planner"
    # The option through which this planner reads a robot's capability file (None: it models no
    # robot).  `executive run` sets it to the robot's CAPABILITIES_FILE unless the user set it.
    CAPABILITIES_OPTION: ClassVar[str | None] = None
    # The option through which it reads a perception's recall file (None: it models no
    # perception); `executive run` sets it to the perception's RECALL_FILE unless the user did.
    RECALL_OPTION: ClassVar[str | None] = None

    @abstractmethod
    def plan(self, scene: SceneGraph, targets: Sequence[int]) -> Plan:
        """The decision chain that fetches ``targets`` (object ids of ``scene``)."""

    def begin_task(self) -> None:
        """A new task starts: forget whatever was learnt from earlier observations.

        Planners that keep no state between calls need not override it; a planner that tracks
        its belief across the looks of a task (hsrn_pomdp, paper eq. 5) resets it here.
        """


class RobotPlugin(Plugin):
    KIND = "robot"
    # A robot obeys the run that reset it; the others' reset, observe and execute are refused
    # (ground_truth stays open: a privileged perception calls it from its own session).
    CLAIM_VERB = "reset"
    CLAIMED_VERBS = ("reset", "observe", "execute")
    # The robot's measured capability file (per-category grasp, carry and drag rates), which
    # planners that model the robot read; written by the robot's calibration.  None: unmeasured.
    CAPABILITIES_FILE: ClassVar[Path | None] = None

    @abstractmethod
    def reset(self, spec: SceneSpec) -> None:
        """Build a new scene (simulators) or home the arm (real robots)."""

    @abstractmethod
    def observe(self) -> Observation:
        """One RGB-D frame from the camera at the observation pose."""

    @abstractmethod
    def execute(self, action: GraspAction) -> GraspResult:
        """Grasp, lift, carry and place; never raises for a failed grasp."""

    def ground_truth(self) -> SceneGraph:
        """Privileged scene state, for oracle perception and evaluation only."""
        raise PluginError(f"robot {self.NAME or type(self).__name__} has no ground-truth channel")


# --------------------------------------------------------------------------- verbs


@dataclass(frozen=True)
class Argument:
    name: str
    message: type | None  # a message class, or None for a plain JSON value

    def encode(self, value: Any) -> Any:
        return message_to_wire(value) if self.message is not None else value

    def decode(self, raw: Any) -> Any:
        return message_from_wire(raw, self.message) if self.message is not None else raw


@dataclass(frozen=True)
class Verb:
    """One plugin method as it travels on the bus."""

    kind: str
    name: str
    arguments: tuple[Argument, ...]
    reply: type | None  # message class of the result, None for no result

    def encode_request(self, *args: Any) -> dict:
        if len(args) != len(self.arguments):
            raise TypeError(f"{self.kind}/{self.name} takes {len(self.arguments)} arguments, got {len(args)}")
        return {a.name: a.encode(v) for a, v in zip(self.arguments, args)}

    def decode_request(self, request: Any) -> list:
        if not isinstance(request, Mapping):
            raise MessageError("", f"{self.kind}/{self.name} request must be an object")
        missing = [a.name for a in self.arguments if a.name not in request]
        if missing:
            raise MessageError(missing[0], "missing from request")
        return [a.decode(request[a.name]) for a in self.arguments]

    def encode_reply(self, result: Any) -> Any:
        return {} if self.reply is None else message_to_wire(result)

    def decode_reply(self, reply: Any) -> Any:
        return None if self.reply is None else message_from_wire(reply, self.reply)


def _targets(raw: Any) -> list[int]:
    if not isinstance(raw, list) or any(isinstance(t, bool) or not isinstance(t, int) for t in raw):
        raise MessageError("targets", f"expected a list of object ids, got {raw!r}")
    return raw


class _Targets(Argument):
    def decode(self, raw: Any) -> Any:
        return _targets(raw)

    def encode(self, value: Any) -> Any:
        return [int(v) for v in value]


VERBS: Mapping[str, Mapping[str, Verb]] = {
    "perception": {
        "perceive": Verb("perception", "perceive", (Argument("observation", Observation),), SceneGraph),
    },
    "planner": {
        "plan": Verb("planner", "plan", (Argument("scene", SceneGraph), _Targets("targets", None)), Plan),
        "begin_task": Verb("planner", "begin_task", (), None),
    },
    "robot": {
        "reset": Verb("robot", "reset", (Argument("spec", SceneSpec),), None),
        "observe": Verb("robot", "observe", (), Observation),
        "execute": Verb("robot", "execute", (Argument("action", GraspAction),), GraspResult),
        "ground_truth": Verb("robot", "ground_truth", (), SceneGraph),
    },
}


# --------------------------------------------------------------------------- discovery


def _entry_points(group: str) -> dict[str, metadata.EntryPoint]:
    return {ep.name: ep for ep in metadata.entry_points(group=group)}


def available_plugins(kind: str | None = None) -> dict[str, list[str]]:
    """Registered plugin names by kind, e.g. ``{"planner": ["hsrn_pomdp", ...]}``."""
    found: dict[str, list[str]] = {k: [] for k in KINDS}
    for name in _entry_points(PLUGIN_GROUP):
        plugin_kind, _, plugin_name = name.partition(".")
        if plugin_kind in found and plugin_name:
            found[plugin_kind].append(plugin_name)
    for names in found.values():
        names.sort()
    return found if kind is None else {kind: found.get(kind, [])}


def plugin_class(kind: str, name: str) -> type[Plugin]:
    """The class registered as ``<kind>.<name>``.

    ``name`` may also be an import path ``package.module:ClassName``, so that a plugin under
    development runs without being packaged.
    """
    if kind not in KINDS:
        raise PluginError(f"unknown plugin kind {kind!r} (kinds: {', '.join(KINDS)})")
    if ":" in name:
        entry = metadata.EntryPoint(name=name, value=name, group=PLUGIN_GROUP)
    else:
        entry = _entry_points(PLUGIN_GROUP).get(f"{kind}.{name}")
    if entry is None:
        known = ", ".join(available_plugins(kind)[kind]) or "none installed"
        raise PluginError(f"unknown {kind} plugin {name!r} (available: {known})")
    try:
        cls = entry.load()
    except Exception as exc:  # an import error inside a plugin must not look like ours
        raise PluginError(f"{kind} plugin {name!r} failed to import: {type(exc).__name__}: {exc}") from exc
    base = BASES[kind]
    if not (isinstance(cls, type) and issubclass(cls, base)):
        raise PluginError(f"{kind} plugin {name!r} ({entry.value}) is not a {base.__name__}")
    return cls


def plugin_node_name(name: str) -> str:
    """The bus name of a plugin: its registered name, or the class name of an import path."""
    return name.rpartition(":")[2].rpartition(".")[2] if ":" in name else name


def load_plugin(kind: str, name: str, **options: Any) -> Plugin:
    """Instantiate a registered plugin with keyword options."""
    cls = plugin_class(kind, name)
    try:
        plugin = cls(**options)
    except PluginError:
        raise
    except TypeError as exc:
        raise PluginError(f"bad options for {kind} plugin {name!r}: {exc}") from exc
    plugin.NAME = plugin.NAME or plugin_node_name(name)
    return plugin


def with_robot_capabilities(names: Mapping[str, str], options: Mapping[str, Mapping[str, Any]],
                            skip: Sequence[str] = ()) -> dict[str, dict[str, Any]]:
    """``options`` with the planner's capability option set to the robot's capability file.

    Only where the planner takes one (:attr:`PlannerPlugin.CAPABILITIES_OPTION`), the user set
    none, and the robot's class, importable here, declares one; ``skip``: kinds not built here.
    """
    out = {kind: dict(values) for kind, values in options.items()}
    if "planner" in skip or "planner" not in names or "robot" not in names:
        return out
    planner = plugin_class("planner", names["planner"])
    option = getattr(planner, "CAPABILITIES_OPTION", None)
    if option is None or option in out.get("planner", {}):
        return out
    try:
        robot = plugin_class("robot", names["robot"])
    except PluginError:  # a remote robot need not be installed here
        return out
    if getattr(robot, "CAPABILITIES_FILE", None) is not None:
        out.setdefault("planner", {})[option] = str(robot.CAPABILITIES_FILE)
    return out


def perception_recall_file(names: Mapping[str, str]) -> Path | None:
    """The measured recall file of the run's perception (:attr:`PerceptionPlugin.RECALL_FILE`),
    if its class is importable here and declares one."""
    if "perception" not in names:
        return None
    try:
        perception = plugin_class("perception", names["perception"])
    except PluginError:  # a remote perception need not be installed here
        return None
    return getattr(perception, "RECALL_FILE", None)


def read_recall_file(path: str | Path | None) -> dict | None:
    """A perception's recall file as a mapping (None for None); PluginError naming the file if it
    cannot be read."""
    if path is None:
        return None
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise PluginError(f"the perception's recall file {path}: {exc}") from None
    if not isinstance(data, dict) or not isinstance(data.get("categories", {}), dict):
        raise PluginError(f"the perception's recall file {path}: not a {{'default', 'categories'}} mapping")
    confusion = data.get("confusion", {})
    if not isinstance(confusion, dict) or not all(
            isinstance(row, dict) and all(isinstance(v, (int, float)) and not isinstance(v, bool) and 0.0 <= v <= 1.0
                                          for v in row.values()) for row in confusion.values()):
        raise PluginError(f"the perception's recall file {path}: 'confusion' is not a "
                          f"{{category: {{other name: share in [0, 1]}}}} mapping")
    return data


def with_perception_recall(names: Mapping[str, str], options: Mapping[str, Mapping[str, Any]],
                           skip: Sequence[str] = ()) -> dict[str, dict[str, Any]]:
    """``options`` with the planner's recall option set to the perception's recall file, where
    the planner takes one (:attr:`PlannerPlugin.RECALL_OPTION`), the user set none and the
    perception declares one; ``skip``: kinds not built here."""
    out = {kind: dict(values) for kind, values in options.items()}
    if "planner" in skip or "planner" not in names:
        return out
    option = getattr(plugin_class("planner", names["planner"]), "RECALL_OPTION", None)
    recall = perception_recall_file(names)
    if option is not None and recall is not None and option not in out.get("planner", {}):
        out.setdefault("planner", {})[option] = str(recall)
    return out


def parse_plugin_spec(spec: str) -> tuple[str, str]:
    """``"planner.hsrn_pomdp"`` or ``"planner/hsrn_pomdp"`` -> ``("planner", "hsrn_pomdp")``.

    An import path ``pkg.module:Class`` names its kind through the class's base.
    """
    if ":" in spec:
        try:
            cls = metadata.EntryPoint(name=spec, value=spec, group=PLUGIN_GROUP).load()
        except Exception as exc:
            raise PluginError(f"cannot import {spec!r}: {type(exc).__name__}: {exc}") from exc
        for kind, base in BASES.items():
            if isinstance(cls, type) and issubclass(cls, base):
                return kind, spec
        raise PluginError(f"{spec!r} is not a perception, planner or robot plugin class")
    for sep in (".", "/"):
        kind, found, name = spec.partition(sep)
        if found and kind in KINDS and name:
            return kind, name
    # a bare name is accepted when it is unambiguous
    matches = [(k, spec) for k, names in available_plugins().items() if spec in names]
    if len(matches) == 1:
        return matches[0]
    if not matches:
        raise PluginError(f"unknown plugin {spec!r}; write it as <kind>.<name>, kinds: {', '.join(KINDS)}")
    raise PluginError(f"plugin name {spec!r} is ambiguous: " + ", ".join(f"{k}.{n}" for k, n in matches))


BASES: Mapping[str, type] = {"perception": PerceptionPlugin, "planner": PlannerPlugin, "robot": RobotPlugin}


# --------------------------------------------------------------------------- CLI extension


class Command(ABC):
    """A subcommand of ``executive`` contributed through an entry point."""

    help: ClassVar[str] = ""

    @abstractmethod
    def add_arguments(self, parser: argparse.ArgumentParser) -> None: ...

    @abstractmethod
    def run(self, args: argparse.Namespace) -> int:
        """Run the command; return the process exit code."""


def available_commands() -> dict[tuple[str, ...], Callable[[], Command]]:
    """Contributed commands by their words, e.g. ``("eval", "planners")``."""
    commands: dict[tuple[str, ...], Callable[[], Command]] = {}
    for name, entry in _entry_points(COMMAND_GROUP).items():
        commands[tuple(name.split("."))] = entry.load
    return commands
