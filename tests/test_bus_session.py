"""Session configuration, CLI options, and the default loopback rendezvous between processes."""

import argparse
import json

import pytest

from executive.bus import (
    DEFAULT_ENDPOINT,
    Client,
    NodeServer,
    add_bus_arguments,
    alive_key,
    build_config,
    bus_options_from_args,
    free_loopback_endpoint,
    open_embedded_session,
    open_session,
    service_key,
)

try:
    from bus_doubles.harness import unique_namespace
except ImportError:  # tests/ collected as a package
    from tests.bus_doubles.harness import unique_namespace


def get(config, key):
    return json.loads(config.get_json(key))


def test_default_config_is_peer_without_multicast_on_the_loopback_rendezvous():
    config = build_config()
    assert get(config, "mode") == "peer"
    assert get(config, "scouting/multicast/enabled") is False
    assert get(config, "listen/endpoints") == [DEFAULT_ENDPOINT, "tcp/127.0.0.1:0"]
    assert get(config, "connect/endpoints") == [DEFAULT_ENDPOINT]
    assert get(config, "listen/exit_on_failure") is False and get(config, "connect/timeout_ms") == -1


def test_explicit_endpoints_lease_and_extra_options_replace_the_default():
    config = build_config(listen=["tcp/0.0.0.0:9000"], connect=["tcp/10.0.0.2:7447"], lease_ms=1500,
                          extra_json5={"transport/unicast/max_sessions": 7})
    assert get(config, "listen/endpoints") == ["tcp/0.0.0.0:9000"]
    assert get(config, "connect/endpoints") == ["tcp/10.0.0.2:7447"]
    assert get(config, "transport/link/tx/lease") == 1500
    assert get(config, "transport/unicast/max_sessions") == 7


def test_config_file_values_win_over_defaults(tmp_path):
    path = tmp_path / "zenoh.json5"
    path.write_text('{ mode: "peer", scouting: { multicast: { enabled: true } },'
                    ' connect: { endpoints: ["tcp/192.0.2.1:7447"] } }')
    config = build_config(config_file=str(path))
    assert get(config, "scouting/multicast/enabled") is True
    assert get(config, "connect/endpoints") == ["tcp/192.0.2.1:7447"]
    assert get(config, "listen/endpoints") != [DEFAULT_ENDPOINT, "tcp/127.0.0.1:0"]


def test_cli_options_pass_through():
    parser = add_bus_arguments(argparse.ArgumentParser())
    args = parser.parse_args(["--connect", "tcp/a:1,tcp/b:2", "--connect", "tcp/c:3", "--zenoh-config", "z.json5",
                              "--namespace", "lab", "--lease", "2.5"])
    assert bus_options_from_args(args) == {"listen": None, "connect": ["tcp/a:1", "tcp/b:2", "tcp/c:3"],
                                           "config_file": "z.json5", "lease_ms": 2500}
    assert (args.namespace, args.prefix) == ("lab", "tabletop")
    defaults = parser.parse_args([])
    assert bus_options_from_args(defaults) == {"listen": None, "connect": None, "config_file": None, "lease_ms": None}
    with pytest.raises(SystemExit):
        parser.parse_args(["--namespace", "a/b"])


def test_embedded_sessions_get_distinct_ports():
    (a, ep_a), (b, ep_b) = open_embedded_session(), open_embedded_session()
    try:
        assert ep_a != ep_b and ep_a.startswith("tcp/127.0.0.1:")
    finally:
        a.close()
        b.close()


def test_rendezvous_works_in_any_start_order_and_survives_the_first_process_leaving():
    """What `executive serve` + `executive run` do with no options, on a private rendezvous port.

    Sessions in one process behave as separate zenoh nodes; each one listens on and connects to
    the same well-known endpoint, whoever comes first holds it.
    """
    rendezvous = free_loopback_endpoint()
    namespace = unique_namespace()
    key = service_key("planner", "echo", "plan", namespace)
    token = alive_key("planner", "echo", namespace)

    first = open_session(rendezvous=rendezvous)  # e.g. the executive, started before any plugin
    server = open_session(rendezvous=rendezvous)  # e.g. `executive serve`, started second
    node = NodeServer(server, "planner", "echo", namespace)
    node.serve("plan", lambda request: {"echo": request})
    node.announce()
    client = Client(first)
    late = late_client = None
    try:
        assert client.watcher_for(token).wait_for([token], timeout_s=15)
        assert client.call(key, 1, timeout_s=10) == {"echo": 1}
        # The holder of the rendezvous port leaves; a newcomer must still find the server.
        client.close()
        first.close()
        late = open_session(rendezvous=rendezvous)
        late_client = Client(late)
        assert late_client.watcher_for(token).wait_for([token], timeout_s=20)
        assert late_client.call(key, 2, timeout_s=10) == {"echo": 2}
    finally:
        if late_client is not None:
            late_client.close()
        if late is not None:
            late.close()
        node.close()
        server.close()
        if not first.is_closed():
            first.close()


def test_connect_alone_listens_nowhere_and_a_file_without_endpoints_keeps_that(tmp_path):
    # zenoh's own default would listen on every interface (tcp/[::]:0)
    assert get(build_config(connect=["tcp/10.0.0.2:7447"]), "listen/endpoints") == []
    path = tmp_path / "connect_only.json5"
    path.write_text('{ connect: { endpoints: ["tcp/192.0.2.1:7447"] } }')
    assert get(build_config(config_file=str(path)), "listen/endpoints") == []


def test_relative_paths_in_a_config_file_are_relative_to_the_file(tmp_path):
    folder = tmp_path / "host"
    folder.mkdir()
    path = folder / "zenoh.json5"
    path.write_text('{ connect: { endpoints: ["tls/192.0.2.1:7447"] }, transport: { link: { tls: {'
                    ' root_ca_certificate: "ca.pem", connect_certificate: "/abs/cert.pem" } },'
                    ' auth: { usrpwd: { dictionary_file: "sub/credentials.txt" } } } }')
    config = build_config(config_file=str(path))
    assert get(config, "transport/link/tls/root_ca_certificate") == str(folder / "ca.pem")
    assert get(config, "transport/link/tls/connect_certificate") == "/abs/cert.pem"
    assert get(config, "transport/auth/usrpwd/dictionary_file") == str(folder / "sub" / "credentials.txt")


def test_the_private_session_drops_every_endpoint_and_a_network_session_needs_one(tmp_path):
    from executive.bus.session import BusConfigError, network_config, private_config

    path = tmp_path / "z.json5"
    path.write_text('{ mode: "client", listen: { endpoints: ["tcp/0.0.0.0:7447"] },'
                    ' connect: { endpoints: ["tcp/192.0.2.1:7447"] }, queries_default_timeout: 1234 }')
    config = private_config(str(path))
    assert get(config, "listen/endpoints") == [] and get(config, "connect/endpoints") == []
    assert get(config, "mode") == "peer" and get(config, "scouting/gossip/enabled") is False
    assert get(config, "queries_default_timeout") == 1234  # the rest of the file still applies
    assert get(network_config("--remote x", config_file=str(path)), "connect/endpoints") == ["tcp/192.0.2.1:7447"]
    with pytest.raises(BusConfigError, match="--remote planner needs an explicit bus endpoint"):
        network_config("--remote planner")
    assert get(network_config("--remote planner", connect=["tcp/127.0.0.1:1"]), "listen/endpoints") == []
