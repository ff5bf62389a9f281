"""docs/protocol.md is enough to talk to the plugins: a client written from it alone (zenoh, numpy
and the standard library; nothing of this project) calls served plugins and reads their replies."""

from __future__ import annotations

import json
import socket
import struct
import subprocess
import sys
import time

import numpy as np
import pytest
import zenoh

from tests.conftest import DOUBLES, REPO, executive_env

# ---- the client, from docs/protocol.md only ------------------------------------------------------

MAGIC, VERSION, ALIGN = b"TTBF", 1, 64


def _pad(n: int) -> int:
    return (n + ALIGN - 1) // ALIGN * ALIGN


def encode_frame(tree) -> bytes:
    arrays: list[np.ndarray] = []
    specs: list[dict] = []

    def walk(value):
        if isinstance(value, np.ndarray):
            value = np.ascontiguousarray(value)
            end = specs[-1]["offset"] + specs[-1]["nbytes"] if specs else 0
            offset = _pad(end)
            specs.append({"dtype": value.dtype.str, "shape": list(value.shape), "offset": offset, "nbytes": value.nbytes})
            arrays.append(value)
            return {"__nd__": len(arrays) - 1}
        if isinstance(value, dict):
            return {k: walk(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [walk(v) for v in value]
        return value

    header = json.dumps({"body": walk(tree), "arrays": specs}).encode()
    head = struct.pack("<4sB3xI", MAGIC, VERSION, len(header)) + header
    frame = bytearray(head + bytes(_pad(len(head)) - len(head)))
    data_start = len(frame)
    for spec, array in zip(specs, arrays):
        frame += bytes(data_start + spec["offset"] - len(frame))
        frame += array.tobytes()
    return bytes(frame)


def decode_frame(frame: bytes):
    magic, version, size = struct.unpack_from("<4sB3xI", frame)
    assert magic == MAGIC and version == VERSION
    header = json.loads(frame[12:12 + size])
    data = _pad(12 + size)

    def walk(value):
        if isinstance(value, dict):
            if set(value) == {"__nd__"}:
                spec = header["arrays"][value["__nd__"]]
                raw = frame[data + spec["offset"]: data + spec["offset"] + spec["nbytes"]]
                return np.frombuffer(raw, dtype=spec["dtype"]).reshape(spec["shape"])
            if set(value) == {"__esc__"}:
                return {k: walk(v) for k, v in value["__esc__"].items()}
            return {k: walk(v) for k, v in value.items()}
        if isinstance(value, list):
            return [walk(v) for v in value]
        return value

    return walk(header["body"])


def call(session, key: str, request: dict, caller: str | None = None):
    """(ok, tree): one query on ``key``; ok False with the error frame's tree. ``caller``: the
    calling session's id, sent as the query attachment (Runs)."""
    attachment = json.dumps({"caller": caller}).encode() if caller is not None else None
    for reply in session.get(key, payload=encode_frame(request), attachment=attachment, timeout=60.0):
        if reply.ok is not None:
            return True, decode_frame(reply.ok.payload.to_bytes())
        return False, decode_frame(reply.err.payload.to_bytes())
    raise TimeoutError(key)


# ---- the servers: plugins as a user serves them ------------------------------------------------------

def _endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def _serve(spec: str, endpoint: str) -> tuple[subprocess.Popen, str]:
    """Start ``executive serve`` and return it with the key prefix it announces."""
    process = subprocess.Popen([sys.executable, "-m", "executive.cli", "serve", spec, "--listen", endpoint,
                                "--namespace", "doc"], cwd=REPO, env=executive_env(),
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    for line in process.stderr:
        if line.startswith("serving "):
            return process, line.split(" on ")[1].split()[0].rstrip("*").rstrip("/")
    raise RuntimeError(f"{spec} did not start: {process.wait()}")


def client_config(endpoints: list[str]) -> zenoh.Config:
    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')  # a client would attach to one of the three only
    config.insert_json5("connect/endpoints", json.dumps(endpoints))
    return config


@pytest.fixture(scope="module")
def bus():
    endpoints, processes, prefixes = [], [], {}
    try:
        for kind, spec in (("robot", f"{DOUBLES}:TableRobot"), ("planner", "planner.traversal"),
                           ("perception", "perception.hsrn")):
            endpoint = _endpoint()
            process, prefix = _serve(spec, endpoint)
            endpoints.append(endpoint)
            processes.append(process)
            prefixes[kind] = prefix
        session = zenoh.open(client_config(endpoints))
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:  # every node's liveliness token, as the doc says to wait
            alive = {str(r.ok.key_expr) for r in session.liveliness().get("tabletop/doc/@alive/**", timeout=2.0) if r.ok}
            if len(alive) == 3:
                break
            time.sleep(0.2)
        assert len(alive) == 3, alive
        yield session, prefixes, endpoints
        session.close()
    finally:
        for process in processes:
            process.terminate()
        for process in processes:
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()


def test_a_client_written_from_the_doc_observes_perceives_and_plans(bus):
    session, keys, _ = bus
    ok, observation = call(session, f"{keys['robot']}/observe", {})
    assert ok and observation["type"] == "Observation"
    body = observation["body"]
    assert body["rgb"].dtype == np.uint8 and body["rgb"].shape[2] == 3 and body["depth"].dtype == np.uint16

    # perceive a real image: the robot double's frame is blank, so send one of the stored test frames
    import cv2

    rgb = cv2.imread(str(REPO / "tests/data/perception/test_s000000_v0.png"))[..., ::-1].copy()
    request = {"observation": {"type": "Observation", "body": {
        "version": 1, "rgb": rgb, "depth": np.zeros(rgb.shape[:2], np.uint16),
        "intrinsics": np.eye(3), "camera_pose": np.eye(4), "stamp": 0.0, "frame_id": "doc"}}}
    ok, graph = call(session, f"{keys['perception']}/perceive", request)
    assert ok, graph
    scene = graph["body"]
    assert graph["type"] == "SceneGraph" and scene["version"] == 1 and len(scene["objects"]) >= 2
    probs = np.array(scene["pair_probs"]["probs"])
    assert scene["pair_probs"]["classes"] == ["op", "oc", "np", "nc", "none"]
    assert probs.shape == (len(scene["objects"]),) * 2 + (5,)

    ok, truth = call(session, f"{keys['robot']}/ground_truth", {})
    assert ok and truth["type"] == "SceneGraph"
    target = truth["body"]["objects"][0]["id"]
    ok, plan = call(session, f"{keys['planner']}/plan", {"scene": truth, "targets": [target]})
    assert ok and plan["type"] == "Plan"
    assert plan["body"]["chain"] and plan["body"]["chain"][-1]["object"] == target


def test_the_doc_error_frames(bus):
    session, keys, _ = bus
    ok, error = call(session, f"{keys['planner']}/plan", {"scene": {"type": "SceneGraph", "body": {"version": 1}}})
    assert not ok and error["error"]["type"] == "MessageError" and "targets" in error["error"]["message"]
    replies = list(session.get(f"{keys['planner']}/plan", payload=b"not a frame", timeout=10.0))
    assert decode_frame(replies[0].err.payload.to_bytes())["error"]["type"] == "CodecError"


def test_the_session_that_resets_the_robot_owns_it(bus):
    """Runs: a reset with the caller attachment claims the robot for that session; another
    session's reset is refused with ForeignRun until the owner's session is gone."""
    session, keys, endpoints = bus
    spec = {"spec": {"type": "SceneSpec", "body": {"version": 1, "seed": 0, "options": {}}}}
    run = zenoh.open(client_config(endpoints))
    me, other = str(run.info.zid()), str(session.info.zid())
    try:
        ok, reply = call(run, f"{keys['robot']}/reset", spec, caller=me)
        assert ok and reply == {}
        ok, error = call(session, f"{keys['robot']}/reset", spec, caller=other)
        assert not ok and error["error"]["type"] == "ForeignRun" and me in error["error"]["message"]
        ok, observation = call(run, f"{keys['robot']}/observe", {}, caller=me)
        assert ok and observation["type"] == "Observation"
    finally:
        run.close()
    deadline = time.monotonic() + 10
    while not call(session, f"{keys['robot']}/reset", spec, caller=other)[0]:
        assert time.monotonic() < deadline, "the claim outlived its session"
        time.sleep(0.1)
