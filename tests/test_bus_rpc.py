"""Request/reply between separate OS processes, and the error kinds a caller can see."""

import threading
import time

import numpy as np
import pytest

from executive.bus import (
    CallError,
    Client,
    ErrorKind,
    RemoteError,
    Service,
    alive_key,
    decode,
    open_embedded_session,
    service_key,
)

try:
    from bus_doubles.harness import NodeProcess, unique_namespace
except ImportError:  # tests/ collected as a package
    from tests.bus_doubles.harness import NodeProcess, unique_namespace


@pytest.fixture(scope="module")
def bus():
    session, endpoint = open_embedded_session()
    yield session, endpoint
    session.close()


@pytest.fixture(scope="module")
def echo_node(bus):
    """One echo node process for the module, and a client that has seen its token."""
    session, endpoint = bus
    namespace = unique_namespace()
    client = Client(session)
    with NodeProcess(endpoint, namespace) as node:
        node.expect("READY")
        token = alive_key("robot", "echo", namespace)
        assert client.watcher_for(token).wait_for([token], timeout_s=20)
        yield client, (lambda verb: service_key("robot", "echo", verb, namespace))
    client.close()


def test_request_reply_between_processes_with_arrays(echo_node):
    client, key = echo_node
    request = {"type": "Observation", "version": 1,
               "rgb": np.random.default_rng(1).integers(0, 255, (480, 640, 3), dtype=np.uint8),
               "depth": np.arange(480 * 640, dtype=np.uint16).reshape(480, 640)[:, ::-1]}
    reply = client.call(key("echo"), request, timeout_s=10)
    assert reply["type"] == "Observation"
    assert (reply["rgb"] == request["rgb"]).all() and (reply["depth"] == request["depth"]).all()
    assert client.call(key("echo"), [1, "two", None], timeout_s=10) == [1, "two", None]


def test_malformed_payload_gets_an_error_reply_and_the_node_keeps_serving(bus, echo_node):
    session, _ = bus
    client, key = echo_node
    replies = list(session.get(key("echo"), payload=b"\x00not a frame", timeout=10))
    assert len(replies) == 1 and replies[0].err is not None
    error = decode(replies[0].err.payload.to_bytes())["error"]
    assert error["type"] == "CodecError" and "malformed request" in error["message"]
    assert client.call(key("echo"), {"still": "serving"}, timeout_s=10) == {"still": "serving"}


def test_handler_exception_becomes_remote_error(echo_node):
    client, key = echo_node
    with pytest.raises(RemoteError) as caught:
        client.call(key("fail"), {"why": "test"}, timeout_s=10)
    assert caught.value.kind is ErrorKind.REMOTE_ERROR
    assert caught.value.remote_type == "ValueError" and "asked to fail" in caught.value.remote_message
    result = client.call_async(key("fail"), 1, timeout_s=10).wait()
    assert not result.ok and result.kind == "remote_error" and result.remote_type == "ValueError"
    assert client.call(key("echo"), 2, timeout_s=10) == 2


def test_poll_returns_none_while_waiting_and_never_blocks(echo_node):
    client, key = echo_node
    pending = client.call_async(key("slow"), {"sleep_s": 0.5}, timeout_s=10)
    started = time.monotonic()
    polls = 0
    while (result := pending.poll()) is None:
        polls += 1
        time.sleep(0.005)
    assert polls > 5  # it was RUNNING for a while, one cheap poll per "tick"
    assert result.ok and result.value == {"sleep_s": 0.5}
    assert pending.poll() is result  # final and cached
    assert time.monotonic() - started >= 0.45


def test_timeout_when_no_reply_comes_in_time(echo_node):
    client, key = echo_node
    started = time.monotonic()
    result = client.call_async(key("slow"), {"sleep_s": 3}, timeout_s=0.5).wait()
    elapsed = time.monotonic() - started
    assert result.kind is ErrorKind.TIMEOUT and 0.45 <= elapsed < 2.5
    with pytest.raises(CallError) as caught:
        client.call(key("slow"), {"sleep_s": 3}, timeout_s=0.3)
    assert caught.value.kind is ErrorKind.TIMEOUT


def test_no_server_when_nothing_serves_the_key(echo_node):
    client, key = echo_node
    started = time.monotonic()
    result = client.call_async(key("no_such_verb"), 1, timeout_s=10).wait()
    assert result.kind is ErrorKind.NO_SERVER and time.monotonic() - started < 1
    with pytest.raises(CallError) as caught:
        client.call(service_key("robot", "nobody", "grasp", unique_namespace()), 1, timeout_s=10)
    assert caught.value.kind is ErrorKind.NO_SERVER


def test_cancel_reports_cancelled_and_leaves_the_node_usable(echo_node):
    client, key = echo_node
    pending = client.call_async(key("echo"), {"sleep": 0}, timeout_s=10)
    other = client.call_async(key("slow"), {"sleep_s": 1}, timeout_s=10)
    other.cancel()
    assert other.poll().kind is ErrorKind.CANCELLED
    assert pending.wait().ok
    assert client.call(key("echo"), 3, timeout_s=10) == 3


# ------------------------------------------------------------- in-process service (same session)


def test_service_in_process_unencodable_reply_and_close(bus):
    session, _ = bus
    namespace = unique_namespace()
    gate = threading.Event()
    started = threading.Event()

    def handler(request):
        if request == "bad":
            return object()  # cannot go on the wire
        if request == "block":
            started.set()
            gate.wait(5)
        return {"got": request}

    key = service_key("planner", "inproc", "plan", namespace)
    service = Service(session, key, handler)
    client = Client(session)
    try:
        assert client.call(key, 7, timeout_s=10, alive_key=None) == {"got": 7}
        with pytest.raises(RemoteError, match="cannot be sent"):
            client.call(key, "bad", timeout_s=10, alive_key=None)
        blocked = client.call_async(key, "block", timeout_s=10, alive_key=None)
        queued = client.call_async(key, "queued", timeout_s=10, alive_key=None)
        closer = threading.Thread(target=service.close)
        deadline = time.monotonic() + 5
        # "block" running (not merely queued: a queued one would rightly get ServiceClosed), "queued" waiting
        while (not started.is_set() or service.backlog < 1) and time.monotonic() < deadline:
            time.sleep(0.005)
        closer.start()
        while not service.closing and time.monotonic() < deadline:
            time.sleep(0.005)
        gate.set()
        closer.join(5)
        assert blocked.wait().value == {"got": "block"}  # the running request completes
        result = queued.wait()
        assert result.kind is ErrorKind.REMOTE_ERROR and result.remote_type == "ServiceClosed"
        assert client.call_async(key, 1, timeout_s=2, alive_key=None).wait().kind is ErrorKind.NO_SERVER
    finally:
        service.close()
        client.close()
