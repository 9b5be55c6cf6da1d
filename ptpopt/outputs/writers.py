"""Plain-file outputs: the sampled trajectories as CSV, results as JSON.

Every file is written atomically: to a temporary file beside its target,
renamed onto the target only once it is complete, so a full disk or an
interrupted run never leaves a file cut mid-row, and a failed write leaves
the old file as it was. :class:`StagedOutputs` extends that to several
outputs at once (all of them, or none).

What is replaced is always a regular file. A symbolic link is followed: the
file it points to is replaced (atomically, beside itself) and the link stays
a link. A target that is not a regular file (``-`` for standard output, a
device such as ``/dev/null``, a FIFO, a socket) is written through: the
output is completed in a temporary file first, then copied into the target
in one go; the node itself is never replaced.
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import secrets
import shutil
import stat
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from ..exceptions import InvalidInputError, PtpoptError

CSV_MAX_ROWS = 2_000_000
"""Most data rows :func:`write_csv` writes (both laws together).

About 0.4 GB for a 2-joint arm and 1.2 GB for a 7-joint one; a smaller
``dt`` than that is almost certainly a typo (``--dt 1e-7`` on a 0.75 s move
would be 15 million rows, 2.5 GB)."""


STDOUT = "-"
"""The output path that means standard output."""


def streamed(path: str | os.PathLike[str]) -> bool:
    """Whether an output to ``path`` is written through instead of replacing a file.

    True for :data:`STDOUT` and for an existing node (symlinks followed) that is
    neither a regular file nor a folder: a device, a FIFO, a socket.
    """
    if os.fspath(path) == STDOUT:
        return True
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return not (stat.S_ISREG(mode) or stat.S_ISDIR(mode))


def replaced_path(path: str | os.PathLike[str]) -> Path:
    """The file that an output to ``path`` replaces: a symlink's final target, else ``path``."""
    p = Path(path)
    return Path(os.path.realpath(p)) if p.is_symlink() else p


def stream_temp(target: str | os.PathLike[str]) -> Path:
    """A fresh temporary file in the system's temporary folder, for a streamed output."""
    fd, name = tempfile.mkstemp(prefix="ptpopt-", suffix=Path(os.fspath(target)).suffix)
    os.close(fd)
    return Path(name)


def stream_into(src: Path, target: str | os.PathLike[str]) -> None:
    """Copy the complete file ``src`` into the stream ``target`` (stdout for ``-``)."""
    with open(src, "rb") as fh:
        if os.fspath(target) == STDOUT:
            sys.stdout.flush()
            shutil.copyfileobj(fh, sys.stdout.buffer)
            sys.stdout.buffer.flush()
            return
        with open(target, "wb") as out:  # an existing device or FIFO: opened, not created
            shutil.copyfileobj(fh, out)


def temp_path(target: str | os.PathLike[str]) -> Path:
    """A fresh temporary path beside ``target`` (same folder, same suffix).

    Hidden (leading dot) and unique; on the same file system as ``target``,
    so :func:`os.replace` onto it is atomic.
    """
    t = Path(target)
    return t.with_name(f".{t.name}.{secrets.token_hex(4)}.tmp{t.suffix}")


def _discard(path: Path) -> None:
    with suppress(OSError):
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink()


@contextmanager
def atomic_text(path: str | os.PathLike[str], newline: str | None = None) -> Iterator[TextIO]:
    """Open a temporary file beside ``path`` for writing; rename it onto ``path`` on success.

    Missing parent folders are created (as :func:`~ptpopt.outputs.replay_html`
    and :func:`~ptpopt.outputs.plots.write_plots` do). On any error the
    temporary file is removed and ``path`` is untouched. A symlink's target
    is replaced, not the link; stdout (``-``), a device or a FIFO is written
    through once the content is complete (see the module docstring).
    """
    if streamed(path):
        tmp = stream_temp(path)
        try:
            with open(tmp, "w", newline=newline, encoding="utf-8") as fh:
                yield fh
            stream_into(tmp, path)
        finally:
            _discard(tmp)
        return
    target = replaced_path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_path(target)
    try:
        with open(tmp, "w", newline=newline, encoding="utf-8") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        _discard(tmp)
        raise


def csv_rows(result: Any, dt: float) -> int:
    """Data rows :func:`write_csv` would write for ``result`` every ``dt`` [s]."""
    return int(sum(len(traj.sample(dt)) for traj in (result.reference, result.optimal)))


def check_csv_rows(result: Any, dt: float, max_rows: int = CSV_MAX_ROWS) -> int:
    """The row count of the CSV, or :class:`InvalidInputError` above ``max_rows``."""
    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not (np.isfinite(dt) and dt > 0):
        raise InvalidInputError(f"dt must be a finite time > 0 s, got {dt!r}")
    n = int(sum(np.floor(traj.duration / dt) + 2 for traj in (result.reference, result.optimal)))
    if n > max_rows:  # estimate first: sampling 10^7 points just to count them is slow
        raise InvalidInputError(
            f"dt = {dt:g} s would write about {n:,} CSV rows (T = {result.duration:g} s, "
            f"two laws), more than the limit of {max_rows:,} rows; use a larger dt"
        )
    rows = csv_rows(result, dt)
    if rows > max_rows:
        raise InvalidInputError(
            f"dt = {dt:g} s would write {rows:,} CSV rows (T = {result.duration:g} s, "
            f"two laws), more than the limit of {max_rows:,} rows; use a larger dt"
        )
    return rows


def sampled(
    robot: Any, traj: Any, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(t, q, v, a, tau)`` of ``traj`` every ``dt`` [s]: what :func:`write_csv` writes.

    ``t = traj.sample(dt)`` (``0, dt, 2 dt, ..., T``, ``T`` always the last
    sample) in [s]; ``q, v, a`` in [rad], [rad/s], [rad/s^2] and the joint
    torques ``tau = robot.inverse_dynamics(q, v, a)`` in [N m] (rotors
    included), each of shape ``(len(t), n_joints)``. The one sampling rule
    of every sampled output (CSV, ROS trajectories).
    """
    t = traj.sample(dt)
    q, v, a = traj.at_time(t)
    return t, q, v, a, robot.inverse_dynamics(q, v, a)


def write_csv(
    path: str | os.PathLike[str],
    robot: Any,
    result: Any,
    dt: float = 1e-3,
    *,
    max_rows: int = CSV_MAX_ROWS,
) -> None:
    """Write reference and optimal trajectories sampled every ``dt`` [s].

    Columns: ``law,t,q_<joint>...,v_<joint>...,a_<joint>...,tau_<joint>...``
    in [s], [rad], [rad/s], [rad/s^2], [N m]; ``t = 0`` and ``t = T`` are
    always included. Written atomically (see the module docstring); missing
    parent folders are created.

    Raises:
        InvalidInputError: More than ``max_rows`` rows (:data:`CSV_MAX_ROWS`).
        OSError: The file cannot be written (``path`` is then untouched).
    """
    check_csv_rows(result, dt, max_rows)
    names = robot.joint_names
    header = ["law", "t"] + [f"{k}_{n}" for k in ("q", "v", "a", "tau") for n in names]
    with atomic_text(path, newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for label, traj in (("reference", result.reference), ("optimal", result.optimal)):
            t, q, v, a, tau = sampled(robot, traj, dt)
            for k in range(len(t)):
                w.writerow(
                    [label, repr(float(t[k]))]
                    + [repr(float(x)) for x in np.concatenate([q[k], v[k], a[k], tau[k]])]
                )


def write_json(path: str | os.PathLike[str], payload: Any) -> None:
    """Write ``payload`` as indented JSON with a final newline, atomically (folders created)."""
    text = json.dumps(payload, indent=2) + "\n"
    with atomic_text(path) as fh:
        fh.write(text)


def file_sha256(path: str | os.PathLike[str]) -> str:
    """SHA-256 of a file's bytes, as hex."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def check_target(path: str | os.PathLike[str], folder: bool = False) -> None:
    """Raise :class:`PtpoptError` if ``path`` cannot become an output file (or ``folder``).

    Cheap checks only, for use before long work: the nearest existing
    ancestor must be a folder, and the target itself a file (a folder).
    A file may also be stdout (``-``), a device or a FIFO (written through),
    or a symlink (its target is checked); a folder may not.
    """
    if streamed(path):
        if folder:
            raise PtpoptError(f"cannot write {os.fspath(path)}: a folder of files is needed")
        return
    t = replaced_path(path)
    if t.exists() and t.is_dir() != folder:
        what = "not a folder" if folder else "a folder"
        raise PtpoptError(f"cannot write {t}: it is {what}")
    p = t.parent
    while not p.exists() and p != p.parent:
        p = p.parent
    if not p.is_dir():
        raise PtpoptError(f"cannot write {t}: {p} is not a folder")


class StagedOutputs:
    """Several output files written all together, or not at all.

    Each output is first written to a temporary path beside its target
    (:meth:`file` for one file, :meth:`directory` for a folder of files,
    :meth:`new_directory` for a folder that must not exist yet);
    :meth:`commit` renames them all onto their targets, :meth:`discard`
    removes every temporary and every folder this object created. Missing
    parent folders of every target are created (one rule for all outputs).
    Used as a context manager, an exception discards.
    """

    def __init__(self) -> None:
        self._files: list[tuple[Path, Path]] = []
        self._dirs: list[tuple[Path, Path]] = []
        self._new: list[tuple[Path, Path]] = []
        self._made: list[Path] = []
        self._streams: list[tuple[Path, str]] = []

    def __enter__(self) -> StagedOutputs:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is not None:
            self.discard()

    def _parents(self, target: Path) -> None:
        check_target(target.parent, folder=True)
        missing = []
        p = target.parent
        while not p.exists() and p != p.parent:
            missing.append(p)
            p = p.parent
        for d in reversed(missing):
            try:
                d.mkdir()
            except FileExistsError:
                continue
            except OSError as err:
                raise PtpoptError(f"cannot create folder {d}: {err}") from None
            self._made.append(d)

    def file(self, target: str | os.PathLike[str]) -> Path:
        """The temporary path to write ``target``'s content to.

        For a symlink, its target is what :meth:`commit` replaces; stdout
        (``-``), a device or a FIFO is written through by :meth:`commit`.
        """
        if streamed(target):
            if any(os.fspath(target) == dst for _, dst in self._streams):
                raise PtpoptError(f"cannot write two outputs to {os.fspath(target)}")
            tmp = stream_temp(target)
            self._streams.append((tmp, os.fspath(target)))
            return tmp
        t = replaced_path(target)
        check_target(t)
        self._parents(t)
        tmp = temp_path(t)
        self._files.append((tmp, t))
        return tmp

    def directory(self, target: str | os.PathLike[str]) -> Path:
        """A temporary folder whose files go into ``target`` (same relative paths)."""
        t = Path(target)
        check_target(t, folder=True)
        self._parents(t / "x")
        tmp = temp_path(t)
        try:
            tmp.mkdir()
        except OSError as err:
            raise PtpoptError(f"cannot create folder {tmp}: {err}") from None
        self._dirs.append((tmp, t))
        return tmp

    def new_directory(self, target: str | os.PathLike[str]) -> Path:
        """A path, not existing yet, at which to create the folder ``target`` whole.

        For folders that a library insists on creating itself (a rosbag2).
        The path has ``target``'s own name, inside a hidden temporary folder
        beside ``target``; :meth:`commit` renames it onto ``target``, which
        must not exist, now or then (:class:`PtpoptError` otherwise).
        """
        t = Path(target)
        if t.exists() or t.is_symlink():
            raise PtpoptError(f"cannot write {t}: it already exists")
        self._parents(t)
        holder = temp_path(t)
        try:
            holder.mkdir()
        except OSError as err:
            raise PtpoptError(f"cannot create folder {holder}: {err}") from None
        self._new.append((holder, t))
        return holder / t.name

    def commit(self) -> None:
        """Rename every staged output onto its target.

        If a rename fails, the outputs already renamed are removed again (best
        effort) and the error is raised.
        """
        moves = [(tmp, final) for tmp, final in self._files]
        for tmp, final in self._dirs:
            for f in sorted(tmp.rglob("*")):
                if f.is_file():
                    moves.append((f, final / f.relative_to(tmp)))
        done: list[Path] = []
        try:
            for src, dst in moves:
                if not src.is_file():
                    raise PtpoptError(f"output {dst} was not written")
                self._parents(dst)
                os.replace(src, dst)
                done.append(dst)
            for holder, dst in self._new:
                self._rename_new(holder / dst.name, dst)
                done.append(dst)
        except BaseException:
            for d in done:
                _discard(d)
            self.discard()
            raise
        try:  # last: what is written into a stream cannot be taken back
            for tmp, dst in self._streams:
                stream_into(tmp, dst)
        finally:
            for tmp, _ in self._dirs + self._new + self._streams:
                _discard(tmp)
            self._files, self._dirs, self._new, self._made, self._streams = [], [], [], [], []

    def _rename_new(self, src: Path, dst: Path) -> None:
        if not src.is_dir():
            raise PtpoptError(f"output {dst} was not written")
        if dst.exists() or dst.is_symlink():  # os.rename would replace an empty folder
            raise PtpoptError(f"cannot write {dst}: it already exists")
        self._parents(dst)
        os.rename(src, dst)

    def discard(self) -> None:
        """Remove every temporary output and the folders created for them."""
        for tmp, _ in self._files + self._dirs + self._new + self._streams:
            _discard(tmp)
        for d in reversed(self._made):
            with suppress(OSError):
                d.rmdir()
        self._files, self._dirs, self._new, self._made, self._streams = [], [], [], [], []
