"""Round-trip latency of the bus between two processes on loopback.

    python benchmarks/bus_roundtrip.py [--small N] [--observation N]

Spawns a copy of itself (``--serve``) as an echo node, then times blocking ``Client.call``
round trips for a small request and for an observation-sized one (640x480 RGB uint8 + 640x480
uint16 depth, ~1.5 MB each way, encoded + sent + decoded in both directions). Goals:
p50 <= 1 ms small, <= 5 ms observation. Beside each figure it prints three baselines of the same
run, each a zenoh ``session.get`` to a queryable of the echo process:

- bare: the queryable echoes the payload object it received; nothing is read into Python;
- payloads read: each payload is read into Python at both ends (``to_bytes``, and a reply built
  from those bytes), as any Python handler must: zenoh-python's ``ZBytes`` is built from bytes
  by a copy and has no buffer protocol. The floor for any Python RPC layer;
- codec: as "payloads read", plus our frame encoded and decoded at both ends, the handler run on
  the queryable's callback: the floor for an RPC layer with this frame.

The variants are timed in turn, one call of each per round, so that a slow moment of the machine
weighs on all of them alike. Prints the figures and the ratios; asserts nothing.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

import numpy as np

from executive.bus import Client, NodeServer, alive_key, open_embedded_session, open_session, service_key
from executive.bus.codec import decode, encode

NAMESPACE = "bench"
RAW_KEY = "tabletop/bench/raw/echo"
READ_KEY = "tabletop/bench/raw/read"
CODEC_KEY = "tabletop/bench/raw/codec"


def serve(endpoint: str) -> None:
    session = open_session(connect=[endpoint], listen=["tcp/127.0.0.1:0"])
    node = NodeServer(session, "robot", "bench", NAMESPACE)
    node.serve("echo", lambda request: request)
    queryables = [
        session.declare_queryable(RAW_KEY, lambda query: query.reply(query.key_expr, query.payload)),
        session.declare_queryable(READ_KEY, lambda query: query.reply(query.key_expr, query.payload.to_bytes())),
        session.declare_queryable(CODEC_KEY, lambda query: query.reply(
            query.key_expr, encode(decode(query.payload.to_bytes())))),
    ]
    node.announce()
    sys.stdin.read()  # until the benchmark closes our stdin
    for queryable in queryables:
        queryable.undeclare()
    node.close()
    session.close()


def percentiles(samples: list[float]) -> str:
    ms = np.array(samples) * 1e3
    return f"p50 {np.percentile(ms, 50):7.3f} ms   p99 {np.percentile(ms, 99):7.3f} ms   (n={len(ms)})"


def variants(client: Client, session, key: str, request: object) -> dict:
    """The calls to time, each a no-argument function making one round trip."""
    frame = encode(request)

    def bare():
        replies = list(session.get(RAW_KEY, payload=frame, timeout=10))
        assert replies and replies[0].ok is not None

    def read():
        list(session.get(READ_KEY, payload=frame, timeout=10))[0].ok.payload.to_bytes()

    def codec():
        decode(list(session.get(CODEC_KEY, payload=encode(request), timeout=10))[0].ok.payload.to_bytes())

    return {"ours": lambda: client.call(key, request, timeout_s=10), "bare": bare, "payloads read": read,
            "codec": codec}


def measure(calls: dict, count: int, warmup: int) -> dict[str, list[float]]:
    """Round-trip times per variant, the variants taking turns call by call."""
    samples: dict[str, list[float]] = {name: [] for name in calls}
    for round_ in range(warmup + count):
        for name, call in calls.items():
            started = time.perf_counter()
            call()
            if round_ >= warmup:
                samples[name].append(time.perf_counter() - started)
    return samples


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument("--small", type=int, default=2000, help="small round trips to time (per variant)")
    parser.add_argument("--observation", type=int, default=200, help="observation round trips to time (per variant)")
    parser.add_argument("--serve", metavar="ENDPOINT", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.serve:
        serve(args.serve)
        return 0

    session, endpoint = open_embedded_session()
    child = subprocess.Popen([sys.executable, __file__, "--serve", endpoint], stdin=subprocess.PIPE)
    client = Client(session)
    try:
        token = alive_key("robot", "bench", NAMESPACE)
        if not client.watcher_for(token).wait_for([token], timeout_s=30):
            print("echo node did not come up", file=sys.stderr)
            return 1
        key = service_key("robot", "bench", "echo", NAMESPACE)
        small = {"type": "GraspRequest", "version": 1, "object": 3, "destination": "target"}
        rng = np.random.default_rng(0)
        observation = {
            "type": "Observation", "version": 1,
            "rgb": rng.integers(0, 256, (480, 640, 3), dtype=np.uint8),
            "depth": rng.integers(0, 4000, (480, 640), dtype=np.uint16),
        }
        size_mb = (observation["rgb"].nbytes + observation["depth"].nbytes) / 1e6
        for label, request, count, warmup in (("small request      ", small, args.small, 200),
                                              (f"observation {size_mb:.2f} MB", observation, args.observation, 20)):
            samples = measure(variants(client, session, key, request), count, warmup)
            p50 = {name: np.percentile(times, 50) for name, times in samples.items()}
            print(f"{label} {percentiles(samples['ours'])}")
            for name in ("bare", "payloads read", "codec"):
                print(f"  {name:<17} {percentiles(samples[name])}   ours / {name} p50 = {p50['ours'] / p50[name]:.2f}x"
                      + ("" if name == "bare" else f"   {name} / bare = {p50[name] / p50['bare']:.2f}x"))
    finally:
        client.close()
        assert child.stdin is not None
        child.stdin.close()
        child.wait(10)
        session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
