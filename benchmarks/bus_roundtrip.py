"""Round-trip latency of the bus between two processes on loopback.

    python benchmarks/bus_roundtrip.py [--small N] [--observation N]

Spawns a copy of itself (``--serve``) as an echo node, then times blocking ``Client.call``
round trips for a small request and for an observation-sized one (640x480 RGB uint8 + 640x480
uint16 depth, ~1.5 MB each way, encoded + sent + decoded in both directions). Goals:
p50 <= 1 ms small, <= 5 ms observation. Beside each figure it prints the baseline of the same
run: a bare zenoh ``session.get`` to a queryable that echoes the raw payload from its callback
(no codec, no worker thread, no liveliness), so the ratio is what our layer adds to zenoh-python
on this machine. A second baseline reads each payload into Python at both ends (``to_bytes`` and
a reply built from those bytes, as any Python handler must: zenoh-python's ``ZBytes`` takes only
``bytes`` and has no buffer protocol), the floor for a Python RPC layer. Prints the figures;
asserts nothing.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

import numpy as np

from executive.bus import Client, NodeServer, alive_key, open_embedded_session, open_session, service_key
from executive.bus.codec import encode

NAMESPACE = "bench"
RAW_KEY = "tabletop/bench/raw/echo"
READ_KEY = "tabletop/bench/raw/read"


def serve(endpoint: str) -> None:
    session = open_session(connect=[endpoint], listen=["tcp/127.0.0.1:0"])
    node = NodeServer(session, "robot", "bench", NAMESPACE)
    node.serve("echo", lambda request: request)
    raw = session.declare_queryable(RAW_KEY, lambda query: query.reply(query.key_expr, query.payload))
    read = session.declare_queryable(READ_KEY, lambda query: query.reply(query.key_expr, query.payload.to_bytes()))
    node.announce()
    sys.stdin.read()  # until the benchmark closes our stdin
    raw.undeclare()
    read.undeclare()
    node.close()
    session.close()


def percentiles(samples: list[float]) -> str:
    ms = np.array(samples) * 1e3
    return f"p50 {np.percentile(ms, 50):7.3f} ms   p99 {np.percentile(ms, 99):7.3f} ms   (n={len(ms)})"


def measure(client: Client, key: str, request: object, count: int, warmup: int) -> list[float]:
    for _ in range(warmup):
        client.call(key, request, timeout_s=10)
    samples = []
    for _ in range(count):
        started = time.perf_counter()
        client.call(key, request, timeout_s=10)
        samples.append(time.perf_counter() - started)
    return samples


def measure_raw(session, payload: bytes, count: int, warmup: int, key: str = RAW_KEY, read: bool = False) -> list[float]:
    for _ in range(warmup):
        list(session.get(key, payload=payload, timeout=10))
    samples = []
    for _ in range(count):
        started = time.perf_counter()
        replies = list(session.get(key, payload=payload, timeout=10))
        if read:
            replies[0].ok.payload.to_bytes()
        samples.append(time.perf_counter() - started)
        assert replies and replies[0].ok is not None
    return samples


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument("--small", type=int, default=2000, help="small round trips to time")
    parser.add_argument("--observation", type=int, default=200, help="observation round trips to time")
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
            ours = measure(client, key, request, count, warmup)
            bare = measure_raw(session, encode(request), count, warmup)
            floor = measure_raw(session, encode(request), count, warmup, READ_KEY, read=True)
            ratio = np.percentile(ours, 50) / np.percentile(bare, 50)
            print(f"{label} {percentiles(ours)}")
            print(f"  bare zenoh get    {percentiles(bare)}   ours / bare p50 = {ratio:.2f}x")
            print(f"  payloads read     {percentiles(floor)}   ours / that p50 = "
                  f"{np.percentile(ours, 50) / np.percentile(floor, 50):.2f}x")
    finally:
        client.close()
        assert child.stdin is not None
        child.stdin.close()
        child.wait(10)
        session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
