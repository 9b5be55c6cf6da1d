"""``--out moves.jsonl``: one JSON object per finished move, flushed at once; resume.

On opening, the existing file is read: lines that parse and whose ``key``
(the hash of the move's inputs) matches a move of this run are kept, a
truncated last line or a stale move is dropped, and the file is rewritten
with the kept lines (atomically). Kept moves are not run again, except those
whose worker died (``error = "crash"``) or that raised unexpectedly.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

REDO = ("crash", "exception")
"""``error`` kinds that a resumed run tries again."""


class Journal:
    """An append-only JSON Lines file of move records (``path=None``: in memory only)."""

    def __init__(self, path: str | os.PathLike[str] | None, keys: set[str]) -> None:
        self.path = None if path is None else Path(path)
        self.done: dict[str, dict[str, Any]] = {}
        self._fh: Any = None
        if self.path is None:
            return
        kept = []
        if self.path.exists():
            for line in self.path.read_text().splitlines():
                try:
                    rec = json.loads(line)
                except json.JSONDecodeError:
                    continue  # a truncated line (the run was killed while writing)
                if not isinstance(rec, dict) or rec.get("key") not in keys:
                    continue
                if rec.get("error") in REDO:
                    continue
                self.done[rec["key"]] = rec
                kept.append(line)
            tmp = self.path.with_name(self.path.name + ".tmp")
            tmp.write_text("".join(f"{x}\n" for x in kept))
            os.replace(tmp, self.path)
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.path, "a")  # noqa: SIM115 - closed in close()

    def write(self, rec: dict[str, Any]) -> None:
        """Append one record and flush it to the disk."""
        if self._fh is None:
            return
        self._fh.write(json.dumps(rec, allow_nan=True) + "\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        """Close the file."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def __enter__(self) -> Journal:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
