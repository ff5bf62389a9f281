"""BehaviorTree.CPP's ``.btlog`` files (its FileLogger2): a run that Groot2 can replay.

Layout, little-endian, as BT.CPP 4.8 writes it:

* the 18 ASCII bytes ``BTCPP4-FileLogger2`` and one protocol byte, 1;
* an int32 length and the tree XML with ``_uid`` / ``_fullpath`` (:func:`.tree_xml.tree_to_xml`);
* an int64: the logger's start, microseconds since the Unix epoch;
* one 9-byte record per status change: 6 bytes of microseconds since the start, the node's uid
  (uint16), its new status (0 IDLE, 1 RUNNING, 2 SUCCESS, 3 FAILURE; a skipped node keeps IDLE
  and writes nothing, as in BT.CPP).

Records are written as they happen and flushed after each tick, so a crash loses at most one tick.
"""

from __future__ import annotations

import struct
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TYPE_CHECKING

from .logging import FileLogger, StatusChange
from .tree_xml import tree_to_xml

if TYPE_CHECKING:
    from .tree import Tree

__all__ = ["BtLog", "FileLogger2", "MAGIC", "STATUS_CODES", "read_btlog"]

MAGIC = b"BTCPP4-FileLogger2"
PROTOCOL = 1
STATUS_CODES = {"IDLE": 0, "RUNNING": 1, "SUCCESS": 2, "FAILURE": 3, "SKIPPED": 4}
_RECORD = 9


class FileLogger2(FileLogger):
    """Writes every status change of ``tree`` to ``path`` (which must end in ``.btlog``, as
    BT.CPP requires). Attach with ``tree.add_logger(logger)``; ``close()`` when the run is over."""

    def __init__(self, tree: "Tree", path: str | Path):
        self.path = Path(path)
        if self.path.suffix != ".btlog":
            raise ValueError(f"{self.path}: a FileLogger2 file must end in .btlog")
        xml = tree_to_xml(tree).encode("utf-8")
        self._file: IO[bytes] | None = self.path.open("wb")
        self._start_us = int(time.time() * 1e6)
        self._file.write(MAGIC + bytes([PROTOCOL]) + struct.pack("<i", len(xml)) + xml + struct.pack("<q", self._start_us))
        self._file.flush()
        self._tick = 0

    def __call__(self, change: StatusChange) -> None:
        if self._file is None:
            return
        offset = max(0, int(change.timestamp * 1e6) - self._start_us) & 0xFFFF_FFFF_FFFF
        self._file.write(offset.to_bytes(6, "little") + struct.pack("<HB", change.uid, STATUS_CODES[change.current]))
        if change.tick != self._tick:  # one flush per tick: cheap, and a crash loses little
            self._tick = change.tick
            self._file.flush()


@dataclass(frozen=True)
class BtLog:
    """A ``.btlog`` file read back: the tree XML, the start time and the ``(offset_us, uid, status)`` records."""

    xml: str
    start_us: int
    transitions: tuple[tuple[int, int, int], ...]


def read_btlog(path: str | Path) -> BtLog:
    """Parse a ``.btlog`` file (ours or BT.CPP's); ValueError when it is not one."""
    data = Path(path).read_bytes()
    head = len(MAGIC) + 1
    if not data.startswith(MAGIC) or len(data) < head + 4:
        raise ValueError(f"{path}: not a BT.CPP FileLogger2 file (no {MAGIC.decode()} header)")
    (size,) = struct.unpack_from("<i", data, head)
    body = head + 4 + size
    if size < 0 or len(data) < body + 8:
        raise ValueError(f"{path}: truncated .btlog header")
    (start,) = struct.unpack_from("<q", data, body)
    records = data[body + 8:]
    whole = len(records) - len(records) % _RECORD  # a crash may leave half a record at the end
    transitions = tuple((int.from_bytes(records[k:k + 6], "little"), records[k + 6] | records[k + 7] << 8, records[k + 8])
                        for k in range(0, whole, _RECORD))
    return BtLog(data[head + 4:body].decode("utf-8"), start, transitions)
