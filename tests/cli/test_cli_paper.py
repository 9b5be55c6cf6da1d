"""``ptpopt paper``: its files with a richer law, its help text, its refusals."""

from __future__ import annotations

import json

import pytest

from ptpopt.outputs.replay import read_replay_meta

from ..cli_run import one_error_line, ptpopt
from ..conftest import require


def test_paper_with_piecewise_linear_law_writes_every_requested_file(tmp_path):
    """--json, --html and --plots hold the law's results (they used to be ignored)."""
    require("matplotlib")
    js, html, figs = tmp_path / "r.json", tmp_path / "r.html", tmp_path / "figs"
    p = ptpopt(
        "paper", "--law", "piecewise-linear", "--no-bound",
        "--json", str(js), "--html", str(html), "--plots", str(figs),
    )  # fmt: skip
    assert p.returncode == 0 and p.stderr == "", p.stderr
    for path in (js, html):
        assert f"wrote {path}" in p.stdout
    data = json.loads(js.read_text())
    assert [d["case"] for d in data] == ["a", "b", "c", "d"]
    for d in data:
        assert d["law"] == "piecewise-linear"
        assert d["result"]["options"]["law"] == "piecewise-linear"
        assert d["paper_law"]["options"]["law"] == "double-trapezoid"
        # the richer law starts from the paper's optimum: never worse
        assert d["result"]["energy_opt"] <= d["paper_law"]["energy_opt"] * (1 + 1e-9)
        assert d["bound_a"] is None and d["bound_b"] is None  # --no-bound
        assert d["robot"]["name"] == "planar_2r" and len(d["robot"]["urdf_sha256"]) == 64
    meta = read_replay_meta(html)
    assert len(meta["cases"]) == 4
    assert all("piecewise-linear" in c["label"] for c in meta["cases"])
    for c, d in zip(meta["cases"], data):
        assert c["energy_opt"] == pytest.approx(d["result"]["energy_opt"], rel=1e-12)
    assert (figs / "cases_energy.png").is_file()
    assert len([f for f in figs.rglob("*.png")]) >= 4 * 4 + 1


@pytest.mark.parametrize("args", [["--help"], ["paper", "--help"]])
def test_help_names_the_same_table_as_the_output(args):
    p = ptpopt(*args)
    assert p.returncode == 0
    assert "Table 3" in p.stdout and "Table 4" not in p.stdout


def test_paper_output_names_table_3():
    p = ptpopt("paper")
    assert p.returncode == 0, p.stderr
    assert "(Table 3)" in p.stdout.splitlines()[0]


@pytest.mark.parametrize(
    "args, flag",
    [
        (["--knots", "3"], "--knots"),
        (["--no-bound"], "--no-bound"),
        (
            ["--law", "piecewise-linear", "--accel-fraction", "0.3", "--no-bound"],
            "--accel-fraction",
        ),
    ],
)
def test_paper_refuses_options_it_would_ignore(args, flag):
    line = one_error_line(ptpopt("paper", *args))
    assert flag in line
