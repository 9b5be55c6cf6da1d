"""``--out moves.jsonl``: one JSON object per finished move, flushed at once; resume.

Every record carries a ``checksum``: the SHA-256 of its own content (every
other field, the ``key`` included, which is the hash of the move's inputs)
in a canonical JSON form. On opening, the existing file is read: lines that
parse, whose ``key`` matches a move of this run and whose checksum matches
are kept; a truncated last line or a stale move is dropped, and a record
that fails its checksum (edited by hand, damaged, or written by a version
without checksums) is run again and counted in :attr:`Journal.redone`. The
file is then rewritten with the kept lines (atomically). Kept moves are not
run again, except those whose worker died (``error = "crash"``) or that
raised unexpectedly.

A write that fails (a full disk) leaves the file as it was before that
record: the partial line is cut off again, and a journal this run created
and could not write a first record to is removed.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from typing import Any

from ..exceptions import PtpoptError
from ..outputs.writers import atomic_text, check_target, replaced_path

REDO = ("crash", "exception")
"""``error`` kinds that a resumed run tries again."""


def checksum(rec: dict[str, Any]) -> str:
    """SHA-256 (hex) of ``rec`` without its ``checksum`` field, in a canonical JSON form."""
    body = {k: v for k, v in rec.items() if k != "checksum"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


class Journal:
    """An append-only JSON Lines file of move records (``path=None``: in memory only).

    Attributes:
        done: The kept records by key (without their checksums).
        redone: Records of this run's moves that failed their checksum on
            opening (they are run again).
    """

    def __init__(self, path: str | os.PathLike[str] | None, keys: set[str]) -> None:
        self.path = None if path is None else replaced_path(path)
        self.done: dict[str, dict[str, Any]] = {}
        self.redone = 0
        self._fh: Any = None
        self._created = False
        if self.path is None:
            return
        try:
            check_target(self.path)
        except PtpoptError as err:
            raise PtpoptError(f"journal: {err}") from None
        try:
            self._open(keys)
        except OSError as err:
            raise PtpoptError(f"journal: cannot write {self.path}: {err.strerror or err}") from None

    def _open(self, keys: set[str]) -> None:
        assert self.path is not None
        if self.path.exists():
            kept = []
            for line in self.path.read_text().splitlines():
                try:
                    rec = json.loads(line)
                except json.JSONDecodeError:
                    continue  # a truncated line (the run was killed while writing)
                if not isinstance(rec, dict) or rec.get("key") not in keys:
                    continue
                if rec.get("checksum") != checksum(rec):
                    self.redone += 1
                    continue
                if rec.get("error") in REDO:
                    continue
                self.done[rec["key"]] = {k: v for k, v in rec.items() if k != "checksum"}
                kept.append(line)
            with atomic_text(self.path) as fh:
                fh.write("".join(f"{x}\n" for x in kept))
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._created = True
        self._fh = open(self.path, "a")  # noqa: SIM115 - closed in close()

    def write(self, rec: dict[str, Any]) -> None:
        """Append one record (with its checksum) and flush it to the disk.

        Raises:
            PtpoptError: The record could not be written; the file is as it
                was before it.
        """
        if self._fh is None:
            return
        line = json.dumps({**rec, "checksum": checksum(rec)}, allow_nan=True) + "\n"
        start = self._fh.tell()
        try:
            self._fh.write(line)
            self._fh.flush()
            os.fsync(self._fh.fileno())
        except OSError as err:
            self._undo(start)
            raise PtpoptError(f"journal: cannot write {self.path}: {err.strerror or err}") from None

    def _undo(self, start: int) -> None:
        """Cut the file back to ``start`` bytes (remove it if this run created it empty)."""
        assert self.path is not None
        fh, self._fh = self._fh, None
        with contextlib.suppress(OSError):  # the buffered part of the line is dropped
            fh.close()
        try:
            if self._created and start == 0:
                self.path.unlink()
            else:
                os.truncate(self.path, start)
        except OSError:
            pass

    def close(self) -> None:
        """Close the file."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def __enter__(self) -> Journal:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
