"""The ``executive`` command: run, validate and inspect task trees, serve plugins.

Errors a user can cause (a bad tree, a bad scene file, an unknown plugin) end
with one ``error: ...`` line on stderr and a non-zero exit code, never a
traceback.  Subcommands contributed by plugin families (``dataset``, ``eval``,
``calibrate``) are discovered through the ``executive.commands`` entry points.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
from pathlib import Path
from typing import Any, Sequence

from .messages import MessageError
from .options import EXIT_FAILURE, EXIT_USAGE, UserError, parse_option_values
from .plugins import DEFAULT_PLUGINS, KINDS, PluginError, available_commands, available_plugins, parse_plugin_spec

def _fail(message: str, code: int = EXIT_USAGE) -> int:
    first_line = " ".join(str(message).split("\n")[0].split())
    print(f"error: {first_line}", file=sys.stderr)
    for extra in str(message).split("\n")[1:]:
        if extra.strip():
            print(f"  {extra}", file=sys.stderr)
    return code


# --------------------------------------------------------------------------- plan


def cmd_plan(args: argparse.Namespace) -> int:
    from .messages import SceneGraph
    from .plugins import load_plugin

    try:
        scene = SceneGraph.load(args.scene)
    except MessageError as exc:
        return _fail(f"scene {args.scene}: {exc}")
    from .nodes.task_nodes import ALL_TARGETS, parse_target_spec

    try:
        wanted = parse_target_spec(args.targets)
    except ValueError as exc:
        return _fail(str(exc))
    if wanted == ALL_TARGETS:
        wanted = list(scene.ids)
    targets: list[int] = []
    for t in wanted:
        if isinstance(t, int):
            if t not in scene.ids:
                return _fail(f"unknown target id {t} (scene {args.scene} has ids {', '.join(map(str, scene.ids))})")
            targets.append(t)
        else:
            ids = scene.ids_of_category(t)
            if not ids:
                return _fail(f"unknown target {t!r}: no object of that category in {args.scene}")
            targets.extend(ids)
    try:
        planner = load_plugin("planner", args.planner, **parse_option_values(args.option))
    except (PluginError, UserError) as exc:
        return _fail(str(exc))
    try:
        plan = planner.plan(scene, sorted(set(targets)))
    except (MessageError, ValueError) as exc:
        return _fail(f"planner {args.planner}: {exc}")
    finally:
        planner.close()
    print(plan.to_json(indent=2 if args.pretty else None))
    return 0


# --------------------------------------------------------------------------- validate / nodes


def cmd_validate(args: argparse.Namespace) -> int:
    from .runner import validate_tree_file

    failed = False
    for path in args.trees:
        errors = validate_tree_file(path)
        if errors:
            failed = True
            for error in errors:
                print(str(error), file=sys.stderr)
        else:
            print(f"{path}: ok")
    return EXIT_FAILURE if failed else 0


def cmd_nodes(args: argparse.Namespace) -> int:
    from .runner import executive_registry

    registry = executive_registry()
    if args.groot:
        # the built-ins too, as BT.CPP's Groot2 publisher and file logger send them
        print(registry.groot_palette(include_builtins=True))
        return 0
    print("nodes:")
    for line in registry.describe():
        print(f"  {line}")
    print("plugins:")
    for kind, names in available_plugins().items():
        print(f"  {kind}: {', '.join(names) if names else '(none installed)'}")
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from .report import build_report

    if not (Path(args.out) / "summary.json").is_file() and not (Path(args.out) / "steps").is_dir():
        return _fail(f"{args.out} is not a run's output directory (no summary.json, no steps/)")
    try:
        path = build_report(args.out)
    except OSError as exc:
        return _fail(f"{args.out}: cannot write the report: {exc.strerror or exc}", EXIT_FAILURE)
    print(path)
    return 0


# --------------------------------------------------------------------------- run / serve


def cmd_run(args: argparse.Namespace) -> int:
    from .runner import RunError, run_tree

    try:
        return run_tree(args)
    except (RunError, PluginError, UserError, MessageError) as exc:  # raised before the first tick
        return _fail(str(exc), EXIT_USAGE)


def cmd_serve(args: argparse.Namespace) -> int:
    from .hosting import serve_forever

    try:
        kind, name = parse_plugin_spec(args.plugin)
        peers: dict[str, str] = {}
        for spec in args.peer or []:
            peer_kind, sep, peer_name = spec.partition("=")
            if not sep or peer_kind not in KINDS or not peer_name:
                raise UserError(f"--peer {spec!r} must be KIND=NAME with KIND one of {', '.join(KINDS)}")
            peers[peer_kind] = peer_name
        return serve_forever(kind, name, parse_option_values(args.option), args, peers)
    except (PluginError, UserError) as exc:
        return _fail(str(exc), EXIT_USAGE)


def cmd_keys(args: argparse.Namespace) -> int:
    from .security import KeysError, write_keys

    if not args.out:
        return _fail("keys: --out DIR is required (where the two host folders go)")
    serve = [kind.strip() for value in args.serve or ["planner"] for kind in value.split(",") if kind.strip()]
    try:
        executive, plugins = write_keys(Path(args.out), args.hosts, serve, args.privileged_perception, args.port,
                                        args.prefix, args.force)
    except KeysError as exc:
        return _fail(str(exc))
    out = Path(args.out).resolve()
    served = ",".join(sorted(plugins.roles))
    print(f"wrote {out}/{executive.label}/ and {out}/{plugins.label}/ (ca.pem, cert.pem, key.pem, credentials.txt, "
          f"zenoh.json5); copy each folder to its host, keep key.pem, credentials.txt and zenoh.json5 secret")
    print(f"on {plugins.address} ({plugins.label}): executive serve KIND.NAME "
          f"--zenoh-config {out}/{plugins.label}/zenoh.json5   (one for each of: {served})")
    print(f"on {executive.address} ({executive.label}): executive run TREE --remote {served} "
          f"--zenoh-config {out}/{executive.label}/zenoh.json5")
    holder = "executive" if "perception" in executive.roles else "plugins"
    if args.privileged_perception:
        print(f"robot/ground_truth: allowed to the perception on the {holder} host")
    elif "perception" in executive.roles and "robot" in plugins.roles or \
            "perception" in plugins.roles and "robot" in executive.roles:
        print("robot/ground_truth: refused across the hosts (the oracle perception needs --privileged-perception)")
    return 0


# --------------------------------------------------------------------------- parser


def build_parser() -> argparse.ArgumentParser:
    from .bus.session import add_bus_arguments

    parser = argparse.ArgumentParser(prog="executive", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser("run", help="run a task tree (plugins embedded unless served elsewhere)")
    p.add_argument("tree", help="BehaviorTree.CPP v4 XML file")
    p.add_argument("--targets", help="object ids as perception numbers them, or category names, comma-separated; 'all' clears the table")
    for kind in KINDS:
        p.add_argument(f"--{kind}", default=DEFAULT_PLUGINS[kind],
                       help=f"{kind} plugin: a registered name or module:Class (default: {DEFAULT_PLUGINS[kind]})")
    p.add_argument("--seed", type=int, default=0, help="scene seed (default: 0)")
    p.add_argument("--max-grasps", type=int, default=20, help="grasp guard of the task trees (default: 20)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="extra blackboard input")
    p.add_argument("--remote", action="append", default=[], metavar="KIND",
                   help="do not start this plugin kind locally: it is served by `executive serve` elsewhere "
                        "(needs --connect / --listen or a --zenoh-config that names endpoints)")
    p.add_argument("--expose", action="append", default=[], metavar="KIND",
                   help="also serve this embedded plugin on the network session, for a remote plugin that calls it "
                        "(found without the flag when the remote plugin's class is installed here)")
    p.add_argument("--option", "-o", action="append", metavar="KIND.KEY=VALUE", help="plugin option, e.g. robot.objects=4")
    p.add_argument("--tick-period", type=float, default=0.01, help="seconds between ticks (default: 0.01)")
    p.add_argument("--timeout", type=float, default=None, help="give up after this many seconds")
    p.add_argument("--out", type=Path, default=None, help="report directory (tick log, summary)")
    p.add_argument("--groot", metavar="[HOST:]PORT", default=None,
                   help="publish the running tree to Groot2 / btview on PORT and PORT+1 (host default 127.0.0.1)")
    p.add_argument("--btlog", type=Path, default=None,
                   help="write BT.CPP's .btlog replay file here (default with --out: OUT/tree.btlog)")
    p.add_argument("--one-process", action="store_true",
                   help="start every embedded plugin in this process (by default one that is slow to start, "
                        "the learned perception, starts in a process of its own beside the others, reached "
                        "over a Unix socket only this user can open)")
    add_bus_arguments(p)
    p.set_defaults(func=cmd_run, uses_bus=True)

    p = sub.add_parser("plan", help="print the Plan JSON v1 for a SceneGraph file")
    p.add_argument("--scene", required=True, help="SceneGraph JSON v1 file")
    p.add_argument("--targets", required=True, help="object ids or category names, comma-separated, or 'all'")
    p.add_argument("--planner", default=DEFAULT_PLUGINS["planner"], help="planner plugin (default: hsrn_pomdp)")
    p.add_argument("--option", "-o", action="append", metavar="KEY=VALUE", help="planner option")
    p.add_argument("--pretty", action="store_true", help="indent the JSON")
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("validate", help="check trees without running them")
    p.add_argument("trees", nargs="+", help="BehaviorTree.CPP v4 XML files")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("nodes", help="list registered tree nodes and plugins")
    p.add_argument("--groot", action="store_true",
                   help="print the Groot2 <TreeNodesModel> palette (the BT.CPP built-ins included)")
    p.set_defaults(func=cmd_nodes)

    p = sub.add_parser("report", help="rebuild OUT/index.html, the web page of a run's report")
    p.add_argument("out", metavar="OUT", help="the --out directory of `executive run`")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("serve", help="serve one plugin as a bus node")
    p.add_argument("plugin", help=f"<kind>.<name>, kinds: {', '.join(KINDS)} (e.g. planner.hsrn_pomdp)")
    p.add_argument("--option", "-o", action="append", metavar="KEY=VALUE", help="plugin option")
    p.add_argument("--peer", action="append", metavar="KIND=NAME",
                   help="the plugin of KIND this one calls, e.g. robot=sapien_ur5e (default: each kind's default plugin)")
    p.add_argument("--until-stdin-closes", action="store_true",
                   help="also stop when standard input closes (for a parent process that starts this one)")
    add_bus_arguments(p)
    p.set_defaults(func=cmd_serve, uses_bus=True)

    p = sub.add_parser("keys", help="write TLS certificates, passwords and access control for a two-host bus")
    p.add_argument("--out", metavar="DIR", default=None, help="where the two host folders go (required)")
    p.add_argument("--hosts", default="127.0.0.1,127.0.0.1", metavar="EXEC_HOST,PLUGINS_HOST",
                   help="addresses or names: the host of `executive run`, then the host of `executive serve` "
                        "(default 127.0.0.1,127.0.0.1, to try it on one machine)")
    p.add_argument("--serve", action="append", metavar="KIND[,KIND]", default=None,
                   help="kinds the plugins host serves (default planner); the executive host embeds the others; "
                        "`worker` for the workers of `executive eval episodes --fleet`")
    p.add_argument("--privileged-perception", action="store_true",
                   help="let the perception call robot/ground_truth across the hosts (the oracle perception needs it)")
    p.add_argument("--port", type=int, default=7447, help="TLS port the plugins host listens on (default 7447)")
    p.add_argument("--prefix", default="tabletop", help="first chunk of every key (default tabletop)")
    p.add_argument("--force", action="store_true", help="replace keys already in --out")
    p.set_defaults(func=cmd_keys)

    _add_contributed_commands(sub)
    return parser


def _add_contributed_commands(sub: argparse._SubParsersAction) -> None:
    groups: dict[str, argparse._SubParsersAction] = {}
    for words, factory in sorted(available_commands().items()):
        if len(words) == 1:
            parent_sub, leaf = sub, words[0]
        else:
            head = words[0]
            if head not in groups:
                group = sub.add_parser(head, help=f"{head} commands")
                groups[head] = group.add_subparsers(dest=f"{head}_command", metavar="COMMAND")
                groups[head].required = True
            parent_sub, leaf = groups[head], ".".join(words[1:])
        try:
            command = factory()()
        except Exception as exc:  # a broken plugin must not take the whole CLI down
            parser = parent_sub.add_parser(leaf, help=f"(unavailable: {exc})")
            parser.set_defaults(func=lambda _args, exc=exc, words=words: _fail(f"{' '.join(words)} is unavailable: {exc}", EXIT_FAILURE))
            continue
        parser = parent_sub.add_parser(leaf, help=command.help)
        command.add_arguments(parser)
        parser.set_defaults(func=lambda args, command=command: command.run(args))


def _environment_error(exc: BaseException) -> str | None:
    """One line for what the user's environment or flags caused (a file that cannot be written, a
    malformed endpoint or zenoh config, a port that cannot be bound); None for anything else, which
    is a bug and keeps its traceback. ``EXECUTIVE_DEBUG=1`` shows the traceback in every case."""
    if type(exc).__name__ == "ZError":  # zenoh: drop the Rust source locations and JSON5 wrapping
        text = str(exc)
        quoted = re.search(r'msg: "(.*?)", location', text)
        text = quoted.group(1) if quoted else text
        text = re.sub(r" at /\S+?\.rs:\d+\.?", "", text).strip()
        return f"bus configuration: {text}"
    if isinstance(exc, OSError) and exc.filename is not None:
        return f"{exc.filename}: {exc.strerror or exc}"
    from .bus.session import BusConfigError

    if isinstance(exc, BusConfigError):
        return str(exc)
    return None


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code = int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        code = 130
    except Exception as exc:  # noqa: BLE001 -- the last boundary: one line, not a traceback
        message = _environment_error(exc)
        if message is None or os.environ.get("EXECUTIVE_DEBUG"):
            raise
        code = _fail(message, EXIT_USAGE)
    if getattr(args, "uses_bus", False):
        # Every session is closed by now, but zenoh's native threads may still release Python
        # objects; racing the interpreter's finalisation that way can abort the process after
        # its work is done.  Nothing is left to clean up, so leave without finalising.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


if __name__ == "__main__":
    sys.exit(main())
