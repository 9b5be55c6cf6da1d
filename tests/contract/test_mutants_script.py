"""``dev/contract/mutants.py`` still works: its list, its edits, and one cheap mutant caught.

The full mutation run takes many minutes and is not part of the suite; this
keeps CI from letting the script rot (an ``old`` text that drifted after a
refactor shows here as a failed ``--check``).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "dev" / "contract" / "mutants.py"


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=120
    )


def test_list_and_every_edit_applies():
    out = run("--list")
    assert out.returncode == 0, out.stderr
    names = [line.split()[0] for line in out.stdout.splitlines() if line.strip()]
    assert len(names) >= 15 and len(set(names)) == len(names)
    for name in ("shared_bus_per_motor", "speed_margin_sign", "gauss_legendre_off_by_one"):
        assert name in names
    check = run("--check")
    assert check.returncode == 0, check.stdout + check.stderr


def test_one_cheap_mutant_is_caught():
    # gravity pointing up: the closed-form dynamics of test_robot.py (run first)
    # disagree within seconds
    out = run("--only", "gravity_sign", "--no-baseline")
    assert out.returncode == 0, out.stdout + out.stderr
    line = next(x for x in out.stdout.splitlines() if x.startswith("gravity_sign "))
    assert line.startswith("gravity_sign caught tests/model/test_robot.py::"), line
    assert "1 caught, 0 survived, 0 errors of 1 mutants" in out.stdout


def test_unknown_name_is_a_usage_error():
    out = run("--only", "no_such_mutant")
    assert out.returncode == 2 and "no_such_mutant" in out.stderr
