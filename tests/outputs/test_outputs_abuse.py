"""Outputs that never destroy what they replace, journals that trust only what checks out.

Symlinks are followed (their target replaced atomically, the link kept);
stdout, devices and FIFOs are written through, never replaced; a failed
write leaves the old file; a journal record that was edited is run again;
a full disk leaves the journal as it was.
"""

from __future__ import annotations

import errno
import json
import os
import stat
import threading
from pathlib import Path

import pytest

from ptpopt.exceptions import PtpoptError
from ptpopt.outputs.writers import StagedOutputs, atomic_text, streamed, write_json
from ptpopt.program import journal as journal_module
from ptpopt.program.journal import Journal

from ..cli_run import MOVE, one_error_line
from ..cli_run import ptpopt as run_cli

PAYLOAD = {"energy_opt": 1.25, "joints": ["a", "b"]}
TEXT = json.dumps(PAYLOAD, indent=2) + "\n"


def _write(path: Path, staged: bool) -> None:
    """``PAYLOAD`` as JSON to ``path``, alone or through :class:`StagedOutputs`."""
    if staged:
        with StagedOutputs() as out:
            write_json(out.file(path), PAYLOAD)
            out.commit()
    else:
        write_json(path, PAYLOAD)


# --- symlinks: the target is replaced, the link stays --------------------------------


@pytest.mark.parametrize("staged", [False, True])
def test_a_symlink_stays_a_link_and_its_target_is_replaced(tmp_path: Path, staged: bool) -> None:
    target, link = tmp_path / "target.json", tmp_path / "link.json"
    target.write_text("old\n")
    link.symlink_to("target.json")  # relative, as `ln -s target.json link.json`
    _write(link, staged)
    assert link.is_symlink() and os.readlink(link) == "target.json"
    assert target.read_text() == TEXT
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.json", "target.json"]


def test_a_dangling_symlink_creates_its_target(tmp_path: Path) -> None:
    link = tmp_path / "link.json"
    link.symlink_to(tmp_path / "sub" / "new.json")
    write_json(link, PAYLOAD)
    assert link.is_symlink() and (tmp_path / "sub" / "new.json").read_text() == TEXT


# --- FIFOs and devices: written through, never replaced ------------------------------


@pytest.mark.parametrize("staged", [False, True])
def test_a_fifo_is_written_through_to_its_reader(tmp_path: Path, staged: bool) -> None:
    fifo = tmp_path / "f"
    os.mkfifo(fifo)
    got: list[bytes] = []

    def reader() -> None:
        with open(fifo, "rb") as fh:  # blocks until the writer opens the FIFO
            got.append(fh.read())

    th = threading.Thread(target=reader, daemon=True)
    th.start()
    assert streamed(fifo)
    _write(fifo, staged)
    th.join(timeout=20)
    assert not th.is_alive()
    assert got == [TEXT.encode()]
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)  # the node itself is untouched
    assert [p.name for p in tmp_path.iterdir()] == ["f"]


def test_dev_null_stays_a_device() -> None:
    # the detection first: a broken one must fail here, before anything is written
    assert streamed(os.devnull) and streamed("-")
    assert not streamed(__file__)
    write_json(os.devnull, PAYLOAD)
    assert stat.S_ISCHR(os.stat(os.devnull).st_mode)


def test_a_regular_file_is_replaced_not_written_through(tmp_path: Path) -> None:
    """The other side of the rule: a regular file is replaced by a new inode."""
    path = tmp_path / "r.json"
    path.write_text("old\n")
    before = os.stat(path).st_ino
    keep = open(path)  # noqa: SIM115 - a reader of the old file keeps the old content
    try:
        write_json(path, PAYLOAD)
        assert keep.read() == "old\n"
    finally:
        keep.close()
    assert path.read_text() == TEXT and os.stat(path).st_ino != before


def test_a_failed_write_to_a_stream_writes_nothing(tmp_path: Path) -> None:
    fifo = tmp_path / "f"
    os.mkfifo(fifo)
    with pytest.raises(RuntimeError), atomic_text(fifo) as fh:
        fh.write("half")
        raise RuntimeError("interrupted")
    # nothing opened the FIFO (an open for writing would block without a reader)
    assert [p.name for p in tmp_path.iterdir()] == ["f"]


# --- stdout via '-' on the command line ----------------------------------------------


def test_json_to_stdout_keeps_the_report_on_stderr() -> None:
    p = run_cli("optimize", "planar_2r", *MOVE, "--json", "-", "--quiet")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)  # stdout is the JSON and nothing else
    assert d["success"] is True and "E_ref" in p.stderr


def test_two_outputs_to_stdout_are_refused() -> None:
    p = run_cli("optimize", "planar_2r", *MOVE, "--json", "-", "--csv", "-")
    line = one_error_line(p)
    assert "--json and --csv" in line and "stdout" in line


def test_cli_json_through_a_symlink(tmp_path: Path) -> None:
    (tmp_path / "target.json").write_text("old\n")
    (tmp_path / "link.json").symlink_to("target.json")
    p = run_cli("optimize", "planar_2r", *MOVE, "--json", "link.json", "--quiet", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "link.json").is_symlink()
    assert json.loads((tmp_path / "target.json").read_text())["success"] is True


# --- the journal: checksums, and a full disk -----------------------------------------


def _records() -> list[dict]:
    return [
        {"key": "a", "index": 0, "success": True, "energy_opt": 1.5, "energy_ref": 2.0},
        {"key": "b", "index": 1, "success": True, "energy_opt": 3.5, "energy_ref": 4.0},
    ]


def test_an_edited_journal_record_is_run_again_and_counted(tmp_path: Path) -> None:
    path = tmp_path / "m.jsonl"
    with Journal(path, {"a", "b"}) as j:
        for rec in _records():
            j.write(rec)
    lines = path.read_text().splitlines()
    edited = json.loads(lines[1])
    edited["energy_opt"] = -123.0  # still a valid JSON line, and a plausible record
    path.write_text(lines[0] + "\n" + json.dumps(edited) + "\n")
    with Journal(path, {"a", "b"}) as j:
        assert j.redone == 1
        assert set(j.done) == {"a"} and j.done["a"] == _records()[0]  # no checksum field
    assert path.read_text().splitlines() == [lines[0]]
    # a record without a checksum (an older journal) is run again too
    path.write_text(json.dumps(_records()[0]) + "\n")
    with Journal(path, {"a", "b"}) as j:
        assert j.redone == 1 and not j.done


def _full_disk(*_: object) -> None:
    raise OSError(errno.ENOSPC, "No space left on device")


def test_a_full_disk_leaves_no_empty_journal(tmp_path: Path, monkeypatch) -> None:
    path = tmp_path / "m.jsonl"
    j = Journal(path, {"a", "b"})
    monkeypatch.setattr(journal_module.os, "fsync", _full_disk)
    with pytest.raises(PtpoptError, match="No space left on device"):
        j.write(_records()[0])
    j.close()
    assert not path.exists()  # created by this run, nothing in it: removed


def test_a_full_disk_keeps_the_journals_records(tmp_path: Path, monkeypatch) -> None:
    path = tmp_path / "m.jsonl"
    with Journal(path, {"a", "b"}) as j:
        j.write(_records()[0])
    before = path.read_text()
    j = Journal(path, {"a", "b"})
    monkeypatch.setattr(journal_module.os, "fsync", _full_disk)
    with pytest.raises(PtpoptError, match="No space left on device"):
        j.write(_records()[1])
    j.close()
    assert path.read_text() == before  # the partial line is cut off again


@pytest.mark.parametrize("where", ["folder", "under_a_file"])
def test_journal_targets_that_cannot_be_files(tmp_path: Path, where: str) -> None:
    (tmp_path / "f").write_text("x")
    path = tmp_path if where == "folder" else tmp_path / "f" / "m.jsonl"
    with pytest.raises(PtpoptError) as info:
        Journal(path, set())
    msg = str(info.value)
    assert "Errno" not in msg and str(path if where == "folder" else tmp_path / "f") in msg
