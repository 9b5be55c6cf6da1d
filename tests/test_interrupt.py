"""Ctrl-C stops every phase: IPOPT's included, in the library and on the command line."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from ptpopt._interrupt import interruptible
from ptpopt.program.journal import checksum

from .cli_run import env
from .conftest import require

UR5_MOVE = (
    "--start",
    "-1.9384134483162203,-2.6692094492986493,-1.7019101084080046,"
    "2.6354440632938196,-1.418801637611125,3.0936773855763295",
    "--goal",
    "1.2774554840555954,0.3899890771389085,-1.192012894857108,"
    "0.3077309912857995,-0.4167071578676582,-1.4597106251548162",
)
"""A UR5 move whose piecewise-linear search runs about 30 s, IPOPT for part of it."""


def _sigint_soon(delay: float) -> threading.Timer:
    timer = threading.Timer(delay, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    return timer


def test_a_swallowed_sigint_is_raised_when_the_call_returns() -> None:
    """What CasADi does with a SIGINT: the KeyboardInterrupt raised inside it is
    caught there and the solve returns normally. It must still stop the caller."""

    def swallowing() -> str:
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)  # the handler runs here
        except KeyboardInterrupt:
            return "returned as if solved"
        return "no interrupt"

    with pytest.raises(KeyboardInterrupt):
        interruptible(swallowing)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert interruptible(lambda: 7) == 7  # and nothing else changes


def test_ipopt_stops_on_sigint_and_raises() -> None:
    ca = require("casadi")
    n = 3000
    x = ca.MX.sym("x", n)
    f = ca.sumsqr(100 * (x[1:] - x[:-1] ** 2)) + ca.sumsqr(1 - x[:-1])
    opts = {"ipopt.print_level": 0, "print_time": 0, "ipopt.max_iter": 100000,
            "ipopt.tol": 1e-14, "ipopt.hessian_approximation": "limited-memory"}  # fmt: skip
    solver = ca.nlpsol("s", "ipopt", {"x": x, "f": f}, opts)
    timer = _sigint_soon(0.5)
    t0 = time.perf_counter()
    try:
        with pytest.raises(KeyboardInterrupt):
            interruptible(lambda: solver(x0=[-1.2] * n))
    finally:
        timer.cancel()
    assert time.perf_counter() - t0 < 20
    assert solver.stats()["return_status"] != "Solve_Succeeded"


def _interrupt(
    cmd: list[str], ready, cwd: Path, timeout: float = 60
) -> subprocess.CompletedProcess:
    """Run ``cmd``, SIGINT it once ``ready()`` holds, and wait for it to end."""
    p = subprocess.Popen(cmd, cwd=cwd, env=env(), stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)  # fmt: skip
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and p.poll() is None and not ready():
        time.sleep(0.05)
    assert p.poll() is None, "the run ended before it could be interrupted"
    p.send_signal(signal.SIGINT)
    t0 = time.monotonic()
    out, err = p.communicate(timeout=60)
    assert time.monotonic() - t0 < 20, "Ctrl-C took too long to stop the run"
    return subprocess.CompletedProcess(cmd, p.returncode, out, err)


def test_cli_optimize_stops_with_130_and_writes_nothing(tmp_path: Path) -> None:
    start = time.monotonic()
    cmd = [sys.executable, "-m", "ptpopt", "optimize", "ur5", *UR5_MOVE,
           "--law", "piecewise-linear", "--json", "r.json", "--csv", "r.csv"]  # fmt: skip
    p = _interrupt(cmd, lambda: time.monotonic() - start > 6, tmp_path)
    assert p.returncode == 130, (p.returncode, p.stderr)
    assert "Traceback" not in p.stderr and p.stderr.rstrip().endswith("ptpopt: interrupted")
    assert sorted(x.name for x in tmp_path.iterdir()) == []  # no output, no temporary


@pytest.mark.parametrize("workers", ["1", "0"])  # a pool, and this process
def test_cli_program_stops_cleanly_and_its_journal_is_intact(tmp_path: Path, workers: str) -> None:
    prog = tmp_path / "p.csv"
    rows = "0.2,0.5\n1.0,1.2\n0.3,0.1\n-0.5,0.8\n0.4,0.4\n1.1,-0.3\n0.0,0.9\n-0.4,0.2\n"
    prog.write_text("joint1,joint2\n" + rows * 3)  # 23 moves
    out = tmp_path / "m.jsonl"
    cmd = [sys.executable, "-m", "ptpopt", "program", "planar_2r", str(prog), "--workers", workers,
           "--out", str(out), "--json", "s.json", "--quiet"]  # fmt: skip
    p = _interrupt(cmd, lambda: out.exists() and len(out.read_text().splitlines()) >= 2, tmp_path)
    assert p.returncode == 130, (p.returncode, p.stderr)
    assert "Traceback" not in p.stderr and "KeyboardInterrupt" not in p.stderr
    lines = out.read_text().splitlines()
    assert 2 <= len(lines) < 23
    for line in lines:  # every record whole, and its checksum right
        rec = json.loads(line)
        assert rec["checksum"] == checksum(rec)
    assert not (tmp_path / "s.json").exists()


def test_moves_run_in_this_process_are_journaled_as_they_finish(tmp_path: Path) -> None:
    """What a Ctrl-C with ``--workers 0`` keeps: every move finished before it. Each
    move is journaled when it ends, not all of them once the last one has run."""
    prog = tmp_path / "p.csv"
    # 12 distinct waypoints: 11 moves, none a repeat (a repeat is journaled with its original)
    rows = "".join(f"{0.1 * k - 0.5:.2f},{0.7 - 0.12 * k + 0.9 * (k % 2):.2f}\n" for k in range(12))
    prog.write_text("joint1,joint2\n" + rows)  # 11 moves
    out = tmp_path / "m.jsonl"
    cmd = [sys.executable, "-m", "ptpopt", "program", "planar_2r", str(prog), "--workers", "0",
           "--out", str(out), "--quiet"]  # fmt: skip
    p = subprocess.Popen(cmd, cwd=tmp_path, env=env(), stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, text=True)  # fmt: skip
    first: dict[int, float] = {}  # line count -> when it was first seen
    while p.poll() is None:
        if out.exists():
            first.setdefault(len(out.read_text().splitlines()), time.monotonic())
        time.sleep(0.01)
    first.setdefault(len(out.read_text().splitlines()), time.monotonic())
    assert p.returncode == 0, p.stderr
    assert max(first) == 11
    # the journal grew move by move (0.03-0.1 s apart here, polled every 0.01 s), not in
    # one burst at the end (11 lines within 0.05 s when the moves were all run before any
    # was written): seen at most sizes, and over several times a burst's length
    t1 = min(t for n, t in first.items() if n)
    grown = {n: round(t - t1, 3) for n, t in first.items() if n}
    assert len(grown) >= 8 and grown[11] > 0.15, grown
