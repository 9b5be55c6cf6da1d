"""Smoke-run the numbered example scripts (ruckig's convention)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from .conftest import require

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"


def run(*args: str) -> str:
    out = subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_quickstart_runs():
    text = run(str(SCRIPTS / "01_quickstart.py"))
    assert "E_ref" in text and "saving" in text and "peak speeds" in text


def test_replay_script_writes_a_page(tmp_path):
    page = tmp_path / "replay.html"
    text = run(str(SCRIPTS / "04_replay.py"), "--out", str(page))
    assert page.stat().st_size > 100_000 and "wrote" in text


@pytest.mark.slow
def test_arms_savings_script_runs():
    text = run(str(SCRIPTS / "05_arms_savings.py"))
    assert "ur5" in text and "panda" in text


def test_profile_script_counts_the_inverse_dynamics():
    text = run(str(SCRIPTS / "profile_move.py"), "chain3", "0", "--top", "3")
    assert "RNEA calls" in text and "certificate" in text


def test_quality_script_compares_the_laws(tmp_path):
    import json

    out = tmp_path / "q.json"
    text = run(str(SCRIPTS / "quality.py"), "--arms", "chain3", "--moves", "2", "--json", str(out))
    assert "double-trapezoid   median time" in text and "piecewise-linear   median time" in text
    recs = json.loads(out.read_text())["chain3"]
    assert len(recs) == 2
    for r in recs:  # the richer law never does worse than the paper's, which never beats E_ref
        assert r["piecewise-linear"]["energy"] <= r["double-trapezoid"]["energy"] <= r["e_ref"]


def test_gap_script_splits_the_gap_by_joint(tmp_path):
    import json

    require("casadi")  # the bound's solver
    out = tmp_path / "g.json"
    text = run(
        str(SCRIPTS / "gap.py"), "--arms", "chain3", "--valid", "1", "--nodes", "30",
        "--samples", "201", "--json", str(out),
    )  # fmt: skip
    assert "median share of the gap per joint" in text and "bound motions closer" in text
    rec = [r for r in json.loads(out.read_text())["arms"]["chain3"] if not r.get("invalid")][0]
    e = rec["energy"]
    # per-motor energies add up to each motion's total, and the gap's shares to 1
    assert sum(e["bound"]) == pytest.approx(rec["total"]["bound"], rel=1e-9)
    assert sum(e["piecewise-linear"]) == pytest.approx(rec["total"]["piecewise-linear"], rel=1e-6)
    assert rec["motions"]["bound"]["speed_ratio"][0] <= 1 + 1e-9


def test_cost_floor_script_counts_samples_per_phase():
    text = run(str(SCRIPTS / "cost_floor.py"), "--arms", "chain3", "--moves", "2")
    assert "median inverse-dynamics samples" in text and "(a floor)" in text
    assert "coarse grid" in text and "samples needed / target" in text
    # the phases' samples are counted (a positive number on the coarse grid's line)
    lines = [ln for ln in text.splitlines() if ln.strip().startswith("coarse grid")]
    assert lines, text
    assert int(lines[0].split("ms")[1].split()[0].replace(",", "")) > 0
