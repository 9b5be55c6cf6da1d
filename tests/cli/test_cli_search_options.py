"""``ptpopt optimize --polish-starts``: the paper's law's starts from the command line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ..cli_run import MOVE, one_error_line
from ..cli_run import ptpopt as run_cli


@pytest.mark.parametrize("law", ["double-trapezoid", "piecewise-linear"])
def test_polish_starts_reaches_the_search_and_its_record(tmp_path: Path, law: str) -> None:
    out = tmp_path / "r.json"
    p = run_cli("optimize", "planar_2r", *MOVE, "--law", law, "--polish-starts", "1",
                "--json", str(out), "--no-collision", "--quiet")  # fmt: skip
    assert p.returncode == 0, p.stderr
    d = json.loads(out.read_text())
    assert d["options"]["law"] == law
    assert d["options"]["polish_starts"] == 1  # the 2R's default is 3
    assert d["status"] == 0 and d["energy_opt"] < d["energy_ref"]


@pytest.mark.parametrize("bad", ["0", "-2"])
def test_bad_polish_starts_are_one_line(bad: str) -> None:
    line = one_error_line(run_cli("optimize", "planar_2r", *MOVE, "--polish-starts", bad))
    assert f"--polish-starts must be an integer >= 1, got {bad}" in line


def test_polish_starts_does_not_lift_the_other_law_flags() -> None:
    line = one_error_line(
        run_cli("optimize", "planar_2r", *MOVE, "--polish-starts", "2", "--knots", "8")
    )
    assert "--knots and --reshape-bottleneck need --law piecewise-linear" in line
