"""Status-change loggers for a running :class:`~executive.tree.Tree` (BT.CPP's StdCoutLogger and
FileLogger, in spirit).

A logger is any callable taking a :class:`StatusChange`; attach it with ``tree.add_logger(...)``.
Statuses use BT.CPP's names (IDLE, RUNNING, SUCCESS, FAILURE); py_trees' INVALID is IDLE.
"""

from __future__ import annotations

import json
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import IO, Callable

from py_trees.common import Status

_NAMES = {Status.INVALID: "IDLE", Status.RUNNING: "RUNNING", Status.SUCCESS: "SUCCESS", Status.FAILURE: "FAILURE"}


def status_name(status: Status) -> str:
    """BT.CPP's name of a py_trees status."""
    return _NAMES[status]


@dataclass(frozen=True)
class StatusChange:
    tick: int
    timestamp: float
    node: str
    node_id: str
    previous: str
    current: str
    uid: int = 0  # the node's uid, numbered as BT.CPP numbers them (Groot2, .btlog)


StatusLogger = Callable[[StatusChange], None]


class StdoutLogger:
    """Prints one line per status change: ``[tick 3] approach (MoveTo): IDLE -> RUNNING``."""

    def __init__(self, stream: IO[str] | None = None):
        self._stream = stream

    def __call__(self, change: StatusChange) -> None:
        stream = self._stream or sys.stdout
        stream.write(f"[tick {change.tick}] {change.node} ({change.node_id}): {change.previous} -> {change.current}\n")


class FileLogger:
    """Base of the loggers that write a file: ``flush``, ``close`` (idempotent), a context manager."""

    _file: IO | None = None

    def flush(self) -> None:
        if self._file is not None:
            self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self):
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class JsonLinesLogger(FileLogger):
    """Appends one JSON object per status change to a file (``tick``, ``timestamp``, ``node``,
    ``node_id``, ``previous``, ``current``). Close it, or use it as a context manager."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._file: IO[str] | None = self.path.open("a", encoding="utf-8")

    def __call__(self, change: StatusChange) -> None:
        if self._file is not None:
            self._file.write(json.dumps(asdict(change)) + "\n")



class RecordingLogger:
    """Keeps every change in ``self.changes`` (handy in tests and for post-mortems)."""

    def __init__(self) -> None:
        self.changes: list[StatusChange] = []

    def __call__(self, change: StatusChange) -> None:
        self.changes.append(change)
