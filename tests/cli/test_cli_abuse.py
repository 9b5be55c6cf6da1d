"""The command line under abuse: one clear line and a non-zero exit, never a traceback."""

from __future__ import annotations

import json
import resource
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from ..cli_run import MOVE, env, one_error_line
from ..cli_run import ptpopt as run_cli

PROGRAM = "joint1,joint2\n0.2,0.5\n1.0,1.2\n0.3,0.1\n"


@pytest.fixture()
def program(tmp_path: Path) -> Path:
    p = tmp_path / "p.csv"
    p.write_text(PROGRAM)
    return p


@pytest.mark.parametrize(
    "extra, expected",
    [
        (["--workers", "-1"], "--workers must be 0 (this process) or a number of processes >= 1"),
        (["--cycle-time", "nan"], "--cycle-time must be a finite time > 0 s"),
        (["--cycle-time", "-inf"], "--cycle-time must be a finite time > 0 s"),
        (["--dt", "nan"], "--dt must be a finite time > 0 s"),
    ],
)
def test_bad_program_numbers_are_one_line(program: Path, extra: list[str], expected: str) -> None:
    line = one_error_line(run_cli("program", "planar_2r", str(program), *extra))
    assert expected in line, line


def test_knots_have_a_documented_maximum() -> None:
    p = run_cli("optimize", "planar_2r", *MOVE, "--law", "piecewise-linear", "--knots", "100000")
    line = one_error_line(p)
    assert "--knots must be at most 200, got 100000" in line, line
    assert "at most 200" in run_cli("optimize", "--help").stdout


@pytest.mark.parametrize("where", ["folder", "under_a_file"])
def test_program_out_that_cannot_be_a_file(program: Path, tmp_path: Path, where: str) -> None:
    (tmp_path / "f").write_text("x")
    out = tmp_path if where == "folder" else tmp_path / "f" / "m.jsonl"
    line = one_error_line(run_cli("program", "planar_2r", str(program), "--workers", "0",
                                  "--out", str(out)))  # fmt: skip
    assert "Errno" not in line and "journal: cannot write" in line, line
    assert ("it is a folder" if where == "folder" else "is not a folder") in line, line


@pytest.mark.skipif(sys.platform != "linux", reason="RLIMIT_FSIZE semantics")
def test_a_full_disk_under_program_out_leaves_no_empty_journal(program: Path, tmp_path: Path):
    def preexec() -> None:  # a "full disk": writes beyond 64 bytes fail with EFBIG
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (64, 64))

    out = tmp_path / "m.jsonl"
    p = subprocess.run(
        [sys.executable, "-m", "ptpopt", "program", "planar_2r", str(program), "--workers", "0",
         "--no-collision", "--out", str(out), "--quiet"],
        capture_output=True, text=True, env=env(), timeout=300, preexec_fn=preexec,
    )  # fmt: skip
    line = one_error_line(p)
    assert f"journal: cannot write {out}" in line and "too large" in line.lower(), line
    assert not out.exists()


def test_an_edited_journal_record_is_redone_and_said(program: Path, tmp_path: Path) -> None:
    out, js = tmp_path / "m.jsonl", tmp_path / "s.json"
    cmd = ("program", "planar_2r", str(program), "--workers", "0", "--no-collision",
           "--out", str(out), "--json", str(js), "--quiet")  # fmt: skip
    first = run_cli(*cmd)
    assert first.returncode == 0, first.stderr
    total = json.loads(js.read_text())["energy_opt_total"]
    lines = out.read_text().splitlines()
    rec = json.loads(lines[0])
    rec["energy_opt"] = -123.0
    out.write_text("\n".join([json.dumps(rec)] + lines[1:]) + "\n")
    again = run_cli(*cmd)
    assert again.returncode == 0, again.stderr
    assert "1 journal records failed their checksum and were redone" in again.stderr
    assert json.loads(js.read_text())["energy_opt_total"] == pytest.approx(total, rel=1e-12)
    assert all(json.loads(x)["energy_opt"] > 0 for x in out.read_text().splitlines())
