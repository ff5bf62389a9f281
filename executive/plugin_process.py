"""Embedded plugins served by a child process of the run (``Plugin.START_APART``).

:class:`ApartPlugin` is one such child, ``executive serve --until-stdin-closes`` joined to the
run's private session over an owner-only Unix socket; :class:`CallOnceUp` is a call to it made
while it is still starting, sent as soon as its node is up, so that the tree (a robot reset) goes
on while the model loads.  docs/design.md 4.4.
"""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any, Mapping

from .plugin_calls import Outcome, PendingPluginCall, PluginCalls
from .plugins import plugin_class


class ApartPlugin:
    """One embedded plugin served by an ``executive serve`` child process of the run, connected
    to the run's private session over its owner-only Unix socket ``endpoint``.

    The child's output goes to ``<log_dir>/<kind>.log`` (the run's output directory, so that it
    outlives the run and its socket's directory).  It ends with the run: :meth:`stop`
    at the run's close, and by itself should the run's process die (its stdin, a pipe from the
    run, closes: ``executive serve --until-stdin-closes``).  It has its own process group, so a
    Ctrl-C at the terminal reaches the run, which halts the tree first.
    """

    def __init__(self, kind: str, name: str, options: Mapping[str, Any], endpoint: str, log_dir: str | Path,
                 namespace: str, prefix: str, max_request_bytes: int, max_objects: int, peers: Mapping[str, str]):
        self.kind, self.name = kind, name
        self.privileged = plugin_class(kind, name).PRIVILEGED
        self.log_path = Path(log_dir) / f"{kind}.log"
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        spec = name if ":" in name else f"{kind}.{name}"
        argv = [sys.executable, "-m", "executive.cli", "serve", spec, "--connect", endpoint,
                "--namespace", namespace, "--prefix", prefix, "--until-stdin-closes",
                "--max-request-mib", repr(max_request_bytes / (1024 * 1024)), "--max-objects", str(max_objects)]
        for key, value in options.items():
            argv += ["--option", f"{key}={json.dumps(value)}"]
        for peer_kind, peer_name in peers.items():
            if peer_kind != kind:
                argv += ["--peer", f"{peer_kind}={peer_name}"]
        with self.log_path.open("w") as log:
            self.process = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=log, stderr=subprocess.STDOUT,
                                            start_new_session=True)

    def failure(self) -> str | None:
        """Why the child exited (its last line of output), or None while it runs."""
        code = self.process.poll()
        if code is None:
            return None
        lines = [line for line in self.log_path.read_text(errors="replace").splitlines() if line.strip()]
        last = lines[-1].strip() if lines else "no output"
        return f"{self.kind} plugin {self.name!r}, started in a process of its own, exited with code {code}: {last}"

    def ask_to_stop(self) -> None:
        """Close the child's stdin: it stops serving and exits."""
        if self.process.stdin is not None and not self.process.stdin.closed:
            with contextlib.suppress(OSError):
                self.process.stdin.close()

    def stop(self, timeout_s: float = 1.0) -> None:
        """Wait ``timeout_s`` for the child asked to stop, then terminate it (and kill it if need be)."""
        self.ask_to_stop()
        for end in (None, self.process.terminate, self.process.kill):
            if end is not None:
                with contextlib.suppress(OSError):
                    end()
            try:
                self.process.wait(timeout_s)
                return
            except subprocess.TimeoutExpired:
                continue


class CallOnceUp:
    """A call to a plugin whose child process is still starting, made as soon as its node is up
    (the interface of :class:`PendingPluginCall`): the tree goes on meanwhile, a robot reset
    runs beside the model's load.  It fails with the child's own words if the child exits, and
    after ``wait_s`` if the node never comes up."""

    def __init__(self, calls: PluginCalls, child: ApartPlugin, wait_s: float, verb: str, args: tuple,
                 timeout_s: float):
        # an unknown verb or a bad argument fails now, in the caller, as for any call
        request = calls._verb(child.kind, verb).encode_request(*args)
        self._lock = threading.Lock()
        self._done = threading.Event()
        self._outcome: Outcome | None = None
        self._pending: PendingPluginCall | None = None
        self._cancelled = False
        threading.Thread(target=self._run, args=(calls, child, wait_s, verb, request, timeout_s), daemon=True,
                         name=f"{child.kind} call once up").start()

    def _run(self, calls: PluginCalls, child: ApartPlugin, wait_s: float, verb: str, request: Any,
             timeout_s: float) -> None:
        try:
            self._wait_and_call(calls, child, wait_s, verb, request, timeout_s)
        except Exception as exc:  # a caller waiting on this call must hear of it
            self._finish(Outcome(ok=False, error=f"{type(exc).__name__}: {exc}", kind="remote_error"))

    def _wait_and_call(self, calls: PluginCalls, child: ApartPlugin, wait_s: float, verb: str, request: Any,
                       timeout_s: float) -> None:
        deadline = time.monotonic() + wait_s
        while True:
            with self._lock:
                if self._cancelled:
                    return self._finish(Outcome(ok=False, error="cancelled", kind="cancelled"))
            why = child.failure()
            if why is not None:
                return self._finish(Outcome(ok=False, error=why, kind="node_lost"))
            if not calls.wait_for_nodes([child.kind], 0.1):
                break
            if time.monotonic() >= deadline:
                return self._finish(Outcome(ok=False, error=f"the {child.kind} node did not start within {wait_s:g} s "
                                                            f"(its output: {child.log_path})", kind="timeout"))
        with self._lock:
            self._pending = calls.send(child.kind, verb, request, timeout_s)
            if self._cancelled:
                self._pending.cancel()
        self._finish(self._pending.wait())

    def _finish(self, outcome: Outcome | None) -> None:
        self._outcome = outcome
        self._done.set()

    def poll(self) -> Outcome | None:
        return self._outcome if self._done.is_set() else None

    def wait(self, timeout_s: float | None = None) -> Outcome | None:
        self._done.wait(timeout_s)
        return self.poll()

    def cancel(self) -> None:
        with self._lock:
            self._cancelled = True
            if self._pending is not None:
                self._pending.cancel()
