"""Run the real ``ptpopt`` command (``python -m ptpopt``) as a subprocess.

Shared by the ``test_cli_*.py`` files: ``PYTHONPATH`` points at the
checkout under test, so what is run is this package, its entry point and
its exit status as a user's shell sees them.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
"""The checkout whose package is under test."""

MOVE = ("--start-xy", "0.3,0", "--goal-xy", "0,0.4")
"""The paper's task (Table 2) on the bundled 2R arm: a sub-second optimisation."""


def env() -> dict[str, str]:
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(ROOT), e.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    e["PYTHONDONTWRITEBYTECODE"] = "1"
    return e


def ptpopt(*args: str, cwd: Path | None = None, **kw: Any) -> subprocess.CompletedProcess:
    """``python -m ptpopt ARGS``, output captured as text."""
    return subprocess.run(
        [sys.executable, "-m", "ptpopt", *args],
        capture_output=True,
        text=True,
        env=env(),
        cwd=cwd,
        timeout=600,
        **kw,
    )


def one_error_line(p: subprocess.CompletedProcess, code: int = 2) -> str:
    """The single stderr line of a failed run, with its exit status checked."""
    assert p.returncode == code, (p.returncode, p.stdout, p.stderr)
    lines = p.stderr.splitlines()
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith("ptpopt"), lines[0]
    return lines[0]
