"""Call a robot's verbs over the bus and print what happened, as one JSON line.

    bus_probe.py [--zenoh-config F] [--connect E] --namespace NS --robot NAME --calls reset,observe,...

It plays a legitimate executive host or an intruder, depending on the credentials it is given.
Each call reports ok with a short value (observe: the frame's stamp, execute: success, ground_truth:
the number of objects) or the error kind (no_server, timeout, remote_error...).  The line also
lists this process's listening sockets.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from executive.bus import Client, open_session  # noqa: E402
from executive.hosting import PluginCalls  # noqa: E402
from executive.messages import GraspAction, SceneSpec  # noqa: E402
from tests.bus_doubles.sockets import listeners  # noqa: E402

ONE_BOWL = {"version": 1, "objects": [{"id": 0, "category": "bowl", "bbox": [10, 10, 30, 30]}], "relations": [],
            "pair_probs": None}
ARGUMENTS = {
    "reset": lambda: (SceneSpec(seed=0, options={"scene": ONE_BOWL}),),
    "observe": lambda: (),
    "execute": lambda: (GraspAction(object=0, category="bowl", bbox=(10, 10, 30, 30), destination="target"),),
    "ground_truth": lambda: (),
}
SUMMARY = {
    "reset": lambda value: None,
    "observe": lambda value: value.stamp,
    "execute": lambda value: value.success,
    "ground_truth": lambda value: len(value.objects),
}


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--zenoh-config")
    parser.add_argument("--connect")
    parser.add_argument("--namespace", required=True)
    parser.add_argument("--robot", required=True)
    parser.add_argument("--calls", required=True)
    parser.add_argument("--wait", type=float, default=15.0, help="seconds to wait for the robot's node")
    parser.add_argument("--timeout", type=float, default=5.0, help="seconds per call")
    args = parser.parse_args()
    session = open_session(connect=[args.connect] if args.connect else None, listen=[] if args.connect else None,
                           config_file=args.zenoh_config)
    try:
        calls = PluginCalls(Client(session), {"robot": args.robot}, args.namespace)
        report = {"alive": not calls.wait_for_nodes(["robot"], args.wait), "calls": []}
        for verb in args.calls.split(","):
            outcome = calls.call_async("robot", verb, *ARGUMENTS[verb](), timeout_s=args.timeout).wait()
            entry = {"verb": verb, "ok": outcome.ok}
            if outcome.ok:
                entry["value"] = SUMMARY[verb](outcome.value)
            else:
                entry["kind"], entry["error"] = outcome.kind, outcome.error
            report["calls"].append(entry)
        report["listening"] = [s.local for s in listeners(os.getpid())]
        calls.client.close()
    finally:
        session.close()
    print(json.dumps(report), flush=True)
    os._exit(0)  # as the CLI does: no racing zenoh's threads at interpreter exit


if __name__ == "__main__":
    raise SystemExit(main())
