"""Progress on stderr for long commands (issue 14 item 7): on a terminal only, not with --quiet."""

from __future__ import annotations

import fcntl
import io
import os
import pty
import struct
import subprocess
import sys
import termios
import time

import pytest

from ptpopt import cli
from ptpopt.program.progress import Busy, Progress

from ..cli_run import MOVE, env


class FakeTerminal(io.StringIO):
    """A text stream that says it is a terminal (forces the check)."""

    def isatty(self) -> bool:
        return True


def on_pty(*args: str, timeout: float = 300) -> tuple[int, str, str]:
    """``python -m ptpopt ARGS`` with stderr on a pseudo-terminal (100 x 30); stdout a file."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 100, 0, 0))
    out = io.BytesIO()
    with subprocess.Popen(
        [sys.executable, "-m", "ptpopt", *args],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=slave,
        env=env(),
    ) as proc:
        os.close(slave)
        chunks = []
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                data = os.read(master, 4096)
            except OSError:  # EIO: the child closed the terminal
                break
            if not data:
                break
            chunks.append(data)
        out.write(proc.stdout.read())
        rc = proc.wait(timeout=60)
    os.close(master)
    return rc, out.getvalue().decode(), b"".join(chunks).decode(errors="replace")


@pytest.fixture(scope="module")
def casadi():
    from ..conftest import require

    return require("casadi")


def test_bound_shows_progress_on_a_terminal(casadi) -> None:
    rc, stdout, tty = on_pty("bound", "planar_2r", *MOVE, "--variant", "a")
    assert rc == 0, stdout + tty
    assert "bound:" in tty and "/3" in tty, tty  # 1 planner step + 2 meshes of variant a
    assert "mesh of" in tty or "planner" in tty
    assert "3/3" in tty  # it counted every step
    # the results are on stdout, untouched by the bar
    assert stdout.startswith("robot 'planar_2r': E_ref = ")
    assert "bound (a): " in stdout and "\r" not in stdout


def test_quiet_silences_it_on_a_terminal(casadi) -> None:
    rc, stdout, tty = on_pty("bound", "planar_2r", *MOVE, "--variant", "a", "--quiet")
    assert rc == 0, stdout + tty
    assert tty == "", tty
    assert "bound (a): " in stdout


def test_non_terminal_stderr_stays_clean(casadi) -> None:
    p = subprocess.run(
        [sys.executable, "-m", "ptpopt", "bound", "planar_2r", *MOVE, "--variant", "a"],
        capture_output=True,
        text=True,
        env=env(),
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    assert p.stderr == ""
    assert "bound (a): " in p.stdout


def test_optimize_shows_elapsed_time_on_a_terminal_only() -> None:
    rc, stdout, tty = on_pty("optimize", "planar_2r", *MOVE)
    assert rc == 0, stdout + tty
    assert "optimizing: 00:0" in tty, tty
    assert "optimised" in stdout
    p = subprocess.run(
        [sys.executable, "-m", "ptpopt", "optimize", "planar_2r", *MOVE],
        capture_output=True, text=True, env=env(), timeout=300,
    )  # fmt: skip
    assert p.returncode == 0 and p.stderr == "", p.stderr
    rc, _, tty = on_pty("optimize", "planar_2r", *MOVE, "--quiet")
    assert rc == 0 and tty == "", tty


def test_paper_law_counts_its_steps_on_a_terminal(monkeypatch, capsys) -> None:
    """The wiring of ``paper --law``: each finished step of compare_laws advances the bar
    (compare_laws itself, 10-30 s of optimisations, is replaced by one that only counts)."""
    import ptpopt.paper

    calls = []

    def fake_compare_laws(law, *, knots=None, bound=True, results=None, progress=None):
        steps = 4 * (3 + 2 * bound)
        for k in range(steps):
            time.sleep(0.11)  # a real step takes seconds; tqdm redraws at most every 0.1 s
            progress(f"step {k}")
            calls.append(k)
        return "the table"

    monkeypatch.setattr(ptpopt.paper, "compare_laws", fake_compare_laws)
    for quiet, expect in ((False, True), (True, False)):
        term = FakeTerminal()
        monkeypatch.setattr(sys, "stderr", term)
        argv = ["paper", "--law", "piecewise-linear", "--no-bound"] + (["--quiet"] if quiet else [])
        assert cli.main(argv) == 0
        shown = term.getvalue()
        assert ("12/12" in shown) is expect, shown
        assert ("paper --law piecewise-linear" in shown) is expect, shown
    assert capsys.readouterr().out.count("the table") == 2
    assert len(calls) == 24


def test_progress_tty_mode_needs_a_terminal() -> None:
    term, pipe = FakeTerminal(), io.StringIO()
    for stream in (term, pipe):
        bar = Progress(3, "tty", stream, label="work", unit="step")
        bar.step("first")
        for k in range(3):
            bar.advance(f"done {k}")
        with bar.paused():
            pass
        bar.close()
        assert bar.done == 3
    assert "work" in term.getvalue() and "3/3" in term.getvalue()
    assert pipe.getvalue() == ""
    assert Progress(3, None, term).mode == "none"
    assert Progress(3, "auto", pipe).mode == "plain"  # the program command's lines, unchanged


def test_busy_ticks_on_a_terminal_and_is_silent_otherwise() -> None:
    term, pipe = FakeTerminal(), io.StringIO()
    Busy.INTERVAL = 0.05
    try:
        with Busy("working", stream=term):
            time.sleep(0.3)
        with Busy("working", stream=pipe):
            time.sleep(0.1)
        with Busy("working", enabled=False, stream=term):
            pass
    finally:
        Busy.INTERVAL = 0.5
    assert term.getvalue().count("working: 00:0") >= 3  # refreshed while the call ran
    assert pipe.getvalue() == ""


def test_the_first_compiles_note_shows_on_a_terminal_on_a_line_of_its_own(monkeypatch) -> None:
    """The CLI's notes: the compile's on a terminal only (it is progress, like the Busy
    line), every other note on a pipe too; each on its own line, above a Busy line."""
    import logging

    from ptpopt import _jit
    from ptpopt.cli.optimize import _notes

    log = logging.getLogger("ptpopt")
    for stream, shown in ((FakeTerminal(), True), (io.StringIO(), False)):
        monkeypatch.setattr(sys, "stderr", stream)
        with Busy("optimizing"), _notes():
            time.sleep(0.05)
            log.info(_jit.COMPILE_NOTE)
            log.info("the other note")
        text = stream.getvalue()
        lines = text.replace("\r", "\n").splitlines()
        assert ("ptpopt: note: " + _jit.COMPILE_NOTE in lines) is shown, text
        assert "ptpopt: note: the other note" in lines, text
    assert not log.handlers  # the CLI's handler is gone after the block
