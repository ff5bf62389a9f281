"""Credentials for a two-host bus (``executive keys``; docs/protocol.md, Security).

One host runs ``executive run`` (the *executive* host, which also embeds the plugin kinds it does
not leave to the other); the other serves plugins with ``executive serve`` (the *plugins* host).
For each host this writes a folder with everything its processes pass to ``--zenoh-config``:

* ``ca.pem``: the certificate of a CA made for this setup (its key is not kept: run the command
  again to add a host), ``cert.pem`` / ``key.pem``: the host's certificate (server and client use,
  the host's address as subject alternative name, its label as common name) and private key;
* ``credentials.txt``: the zenoh user/password dictionary of who may connect to this host;
* ``zenoh.json5``: peer mode, TLS only with mutual authentication, the host's own user and
  password, its endpoints (the plugins host listens, the executive host connects), and the access
  control list, deny by default.

The ACL lets a host call only what its roles need: the executive calls robot/reset, observe,
execute and the planner's and perception's verbs; a privileged perception (``--privileged-perception``,
the oracle) calls robot/ground_truth; nothing else is allowed.  Subjects are matched by the
certificate's common name, which zenoh knows on both ends of a link (a user name only on the
accepting end); the password is checked when the link is opened.
"""

from __future__ import annotations

import datetime
import ipaddress
import json
import os
import re
import secrets
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

from .plugins import VERBS
from .vocabulary import NODE_KINDS, PLUGIN_KINDS
from .bus.keys import DEFAULT_PREFIX, InvalidKeyError, validate_part

__all__ = ["KeysError", "HostSpec", "calls_between", "host_config", "parse_hosts", "write_keys"]

EXECUTIVE, PLUGINS = "executive", "plugins"
GROUND_TRUTH = ("robot", "ground_truth")
DEFAULT_PORT = 7447
LEAF_DAYS = 825
CA_DAYS = 3650
# what `executive keys` writes into each host folder
HOST_FILES = ("ca.pem", "cert.pem", "key.pem", "credentials.txt", "zenoh.json5")


class KeysError(ValueError):
    """Bad input to ``executive keys`` (one line that names the flag)."""


# a fleet worker (``executive eval worker``) runs whole episodes for the evaluator on the executive host
WORKER_VERBS = ("run",)


@dataclass(frozen=True)
class HostSpec:
    """One host of the setup: its label (user name and certificate common name), its address and
    the roles its processes hold (``executive`` and plugin kinds)."""

    label: str
    address: str
    roles: frozenset[str]


_LABEL = re.compile(r"[A-Za-z0-9](?:[A-Za-z0-9-]{0,61}[A-Za-z0-9])?")


def check_host(text: str) -> str:
    """``text`` if it is an IP address or a DNS host name, else KeysError."""
    text = text.strip()
    try:
        return str(ipaddress.ip_address(text))
    except ValueError:
        pass
    labels = text[:-1].split(".") if text.endswith(".") else text.split(".")
    if not text or len(text) > 253 or not all(_LABEL.fullmatch(label) for label in labels) or labels[-1].isdigit():
        raise KeysError(f"--hosts: {text!r} is not a host name or IP address")
    return text


def parse_hosts(text: str, serve: Iterable[str]) -> tuple[HostSpec, HostSpec]:
    """``"EXEC_HOST,PLUGINS_HOST"`` and the kinds the plugins host serves -> the two hosts."""
    parts = [part.strip() for part in text.split(",")]
    if len(parts) != 2:
        raise KeysError(f"--hosts: give two hosts, the executive's and the plugins' (got {len(parts)}: {text!r})")
    serve = list(serve)
    unknown = [kind for kind in serve if kind not in NODE_KINDS]
    if unknown or not serve:
        raise KeysError(f"--serve: {', '.join(unknown) or 'nothing given'}: "
                        f"give node kinds, comma-separated ({', '.join(NODE_KINDS)})")
    executive_address, plugins_address = (check_host(part) for part in parts)
    embedded = {kind for kind in PLUGIN_KINDS if kind not in serve}
    return (HostSpec(EXECUTIVE, executive_address, frozenset({EXECUTIVE, *embedded})),
            HostSpec(PLUGINS, plugins_address, frozenset(serve)))


def calls_between(caller: HostSpec, callee: HostSpec, privileged_perception: bool) -> list[tuple[str, str]]:
    """The (kind, verb) services ``caller``'s processes may call on ``callee``."""
    calls: list[tuple[str, str]] = []
    if EXECUTIVE in caller.roles:
        calls += [(kind, verb) for kind in NODE_KINDS if kind in callee.roles
                  for verb in (WORKER_VERBS if kind == "worker" else VERBS[kind]) if (kind, verb) != GROUND_TRUTH]
    if privileged_perception and "perception" in caller.roles and "robot" in callee.roles:
        calls.append(GROUND_TRUTH)
    return calls


def _service_keys(calls: Sequence[tuple[str, str]], prefix: str) -> list[str]:
    return [f"{prefix}/*/{kind}/*/{verb}" for kind, verb in calls]


def access_control(local: HostSpec, other: HostSpec, privileged_perception: bool, prefix: str) -> dict:
    """The ACL of ``local``'s config: what ``other`` may call here and what we may call there.

    A call is a query one way and a reply back, and the callee's queryable must be declared to the
    caller; liveliness tokens (which nodes are up) travel both ways.
    """
    rules, names = [], []

    def rule(name: str, messages: list[str], flow: str | None, keys: list[str]) -> None:
        if keys:
            rules.append({"id": name, "permission": "allow", "messages": messages,
                          "flows": [flow] if flow else ["ingress", "egress"], "key_exprs": keys})
            names.append(name)

    theirs = _service_keys(calls_between(other, local, privileged_perception), prefix)
    ours = _service_keys(calls_between(local, other, privileged_perception), prefix)
    rule(f"{other.label} calls us", ["query"], "ingress", theirs)
    rule(f"we answer {other.label}", ["reply", "declare_queryable"], "egress", theirs)
    rule(f"we call {other.label}", ["query"], "egress", ours)
    rule(f"{other.label} answers us", ["reply", "declare_queryable"], "ingress", ours)
    rule("liveliness", ["liveliness_token", "declare_liveliness_subscriber", "liveliness_query"], None,
         [f"{prefix}/*/@alive/**"])
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": [{"id": other.label, "cert_common_names": [other.label]}],
        "policies": [{"id": f"{other.label} policy", "rules": names, "subjects": [other.label]}],
    }


def _endpoint(address: str, port: int) -> str:
    host = f"[{address}]" if ":" in address else address
    return f"tls/{host}:{port}"


def host_config(local: HostSpec, other: HostSpec, password: str, port: int, privileged_perception: bool,
                prefix: str, listener: HostSpec) -> dict:
    """The zenoh config of ``local`` (paths relative to its folder); ``listener`` is the host that
    listens, the other one connects to it."""
    listening = local is listener
    return {
        "mode": "peer",
        "listen": {"endpoints": [_endpoint(local.address, port)] if listening else []},
        "connect": {"endpoints": [] if listening else [_endpoint(other.address, port)]},
        # explicit endpoints only: no multicast discovery, no gossip-made links
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
        "transport": {
            "link": {
                "protocols": ["tls"],
                "tls": {
                    "root_ca_certificate": "ca.pem",
                    "listen_certificate": "cert.pem",
                    "listen_private_key": "key.pem",
                    "connect_certificate": "cert.pem",
                    "connect_private_key": "key.pem",
                    "enable_mtls": True,
                    "verify_name_on_connect": True,
                },
            },
            "auth": {"usrpwd": {"user": local.label, "password": password, "dictionary_file": "credentials.txt"}},
        },
        "access_control": access_control(local, other, privileged_perception, prefix),
    }


# ------------------------------------------------------------------------------- certificates


def _certificates(hosts: Sequence[HostSpec]) -> tuple[bytes, dict[str, tuple[bytes, bytes]]]:
    """A fresh CA's certificate, and per host label its (certificate, private key) PEM."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    now = datetime.datetime.now(datetime.timezone.utc)
    start = now - datetime.timedelta(minutes=5)  # tolerate a little clock skew between the hosts

    def usage(ca: bool):
        return x509.KeyUsage(digital_signature=True, key_cert_sign=ca, crl_sign=ca, content_commitment=False,
                             key_encipherment=False, data_encipherment=False, key_agreement=False,
                             encipher_only=False, decipher_only=False)

    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, f"tabletop-executive CA {secrets.token_hex(4)}")])
    ca_cert = (x509.CertificateBuilder().subject_name(ca_name).issuer_name(ca_name).public_key(ca_key.public_key())
               .serial_number(x509.random_serial_number()).not_valid_before(start)
               .not_valid_after(now + datetime.timedelta(days=CA_DAYS))
               .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
               .add_extension(usage(ca=True), critical=True)
               .add_extension(x509.SubjectKeyIdentifier.from_public_key(ca_key.public_key()), critical=False)
               .sign(ca_key, hashes.SHA256()))
    issued: dict[str, tuple[bytes, bytes]] = {}
    for host in hosts:
        key = ec.generate_private_key(ec.SECP256R1())
        try:
            alt_name = x509.IPAddress(ipaddress.ip_address(host.address))
        except ValueError:
            alt_name = x509.DNSName(host.address)
        cert = (x509.CertificateBuilder()
                .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, host.label)]))
                .issuer_name(ca_name).public_key(key.public_key()).serial_number(x509.random_serial_number())
                .not_valid_before(start).not_valid_after(now + datetime.timedelta(days=LEAF_DAYS))
                .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
                .add_extension(usage(ca=False), critical=True)
                # each host both accepts links (server) and opens them (client)
                .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH,
                                                      ExtendedKeyUsageOID.CLIENT_AUTH]), critical=False)
                .add_extension(x509.SubjectAlternativeName([alt_name]), critical=False)
                .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False)
                .sign(ca_key, hashes.SHA256()))
        issued[host.label] = (cert.public_bytes(serialization.Encoding.PEM),
                              key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                                serialization.NoEncryption()))
    return ca_cert.public_bytes(serialization.Encoding.PEM), issued


# ------------------------------------------------------------------------------------ writing

_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def to_json5(value: object, indent: str = "") -> str:
    """``value`` as JSON5 for people: bare keys, lists of plain values on one line."""
    inner = indent + "  "
    if isinstance(value, dict):
        if not value:
            return "{}"
        items = [f"{inner}{k if _IDENTIFIER.fullmatch(k) else json.dumps(k)}: {to_json5(v, inner)}," for k, v in value.items()]
        return "{\n" + "\n".join(items) + f"\n{indent}}}"
    if isinstance(value, list):
        if all(not isinstance(v, (dict, list)) for v in value):
            return "[" + ", ".join(json.dumps(v) for v in value) + "]"
        return "[\n" + "\n".join(f"{inner}{to_json5(v, inner)}," for v in value) + f"\n{indent}]"
    return json.dumps(value)



def _write(path: Path, data: bytes | str, secret: bool) -> None:
    data = data.encode() if isinstance(data, str) else data
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600 if secret else 0o644)
    with os.fdopen(fd, "wb") as handle:
        handle.write(data)
    os.chmod(path, 0o600 if secret else 0o644)  # an existing file keeps its mode otherwise


def _prepare(out: Path, labels: Sequence[str], force: bool) -> None:
    """Create ``out`` and the host folders; KeysError (one line) when that cannot be done."""
    if out.exists() and not out.is_dir():
        raise KeysError(f"--out {out}: not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise KeysError(f"--out {out}: cannot create it: {exc.strerror or exc}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise KeysError(f"--out {out}: not writable")
    existing = [label for label in labels if (out / label).exists()]
    if existing and not force:
        raise KeysError(f"--out {out}: already holds {', '.join(f'{label}/' for label in existing)} "
                        f"(use --force to replace those keys)")
    for label in labels:
        try:
            (out / label).mkdir(mode=0o700, exist_ok=True)
            os.chmod(out / label, 0o700)
        except OSError as exc:
            raise KeysError(f"--out {out}: cannot create {label}/: {exc.strerror or exc}") from None


def write_keys(out: Path, hosts: str = "127.0.0.1,127.0.0.1", serve: Iterable[str] = ("planner",),
               privileged_perception: bool = False, port: int = DEFAULT_PORT, prefix: str = DEFAULT_PREFIX,
               force: bool = False) -> tuple[HostSpec, HostSpec]:
    """Write the two host folders under ``out``; returns the hosts (executive, plugins)."""
    if not 0 < int(port) < 65536:
        raise KeysError(f"--port {port}: not a TCP port (1-65535)")
    try:
        validate_part("prefix", prefix)
    except InvalidKeyError as exc:
        raise KeysError(f"--prefix: {exc}") from None
    executive, plugins = parse_hosts(hosts, serve)
    pair = (executive, plugins)
    _prepare(out, [h.label for h in pair], force)
    ca_pem, issued = _certificates(pair)
    passwords = {h.label: secrets.token_urlsafe(24) for h in pair}
    for host in pair:
        other = plugins if host is executive else executive
        folder = out / host.label
        config = host_config(host, other, passwords[host.label], port, privileged_perception, prefix, listener=plugins)
        cert_pem, key_pem = issued[host.label]
        header = (f"// zenoh config of the {host.label} host ({host.address}) of a two-host tabletop setup, written by\n"
                  f"// `executive keys`; pass it with --zenoh-config. Paths are relative to this file's folder.\n")
        try:
            _write(folder / "ca.pem", ca_pem, secret=False)
            _write(folder / "cert.pem", cert_pem, secret=False)
            _write(folder / "key.pem", key_pem, secret=True)
            # who may open a link to this host: the other host's user
            _write(folder / "credentials.txt", f"{other.label}:{passwords[other.label]}\n", secret=True)
            _write(folder / "zenoh.json5", header + to_json5(config) + "\n", secret=True)
        except OSError as exc:
            raise KeysError(f"--out {out}: cannot write {host.label}/: {exc.strerror or exc}") from None
    return executive, plugins
