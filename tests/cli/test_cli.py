"""The command line: outputs, negative values, one-line errors."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from ptpopt.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_optimize_with_negative_values_and_outputs(capsys, tmp_path):
    js, cv = tmp_path / "r.json", tmp_path / "r.csv"
    code, out, err = run(
        capsys,
        "optimize",
        "planar_2r",
        "--start",
        "-0.68,1.91",
        "--goal",
        "1.07,1.32",
        "--json",
        str(js),
        "--csv",
        str(cv),
        "--dt",
        "0.002",
    )
    assert code == 0, err
    assert "E_ref" in out and "bottleneck: joint1" in out and "saving" in out
    data = json.loads(js.read_text())
    assert data["q_start"] == [-0.68, 1.91] and data["bottleneck"] == ["joint1"]
    assert data["energy_opt"] < data["energy_ref"]
    assert set(data["breakdown_opt"]["joint2"]) >= {"total", "copper", "braking", "peak_torque"}
    assert "joint2" in data["parameters"] and data["version"]
    with open(cv) as fh:
        rows = list(csv.DictReader(fh))
    cols = set(rows[0])
    for k in ("q", "v", "a", "tau"):
        assert {f"{k}_joint1", f"{k}_joint2"} <= cols
    for law in ("reference", "optimal"):
        t = np.array([float(r["t"]) for r in rows if r["law"] == law])
        assert t[0] == 0.0 and t[-1] == pytest.approx(data["duration"], abs=0, rel=1e-15)
        assert np.all(np.diff(t) <= 0.002 + 1e-15)
    # the equals form works too
    code, _, _ = run(capsys, "optimize", "planar_2r", "--start=-0.68,1.91", "--goal=1.07,1.32")
    assert code == 0


def test_cartesian_task_and_gravity_switch(capsys):
    code, out, _ = run(
        capsys,
        "optimize",
        "planar_2r",
        "--start-xy",
        "0.3,0",
        "--goal-xy",
        "0,0.4",
        "--elbow",
        "lefty",
        "--no-gravity",
    )
    assert code == 0 and "E_ref = 11.6" in out


@pytest.mark.parametrize(
    "argv, message",
    [
        (["optimize", "nope", "--start", "0,0", "--goal", "0,1"], "neither a URDF file"),
        (["optimize", "planar_2r", "--start", "0,0,1", "--goal", "0,1"], "expected 2 values"),
        (["optimize", "planar_2r", "--start", "4,0", "--goal", "0,1"], "position limits"),
        (["optimize", "planar_2r", "--start", "0,1", "--goal", "0,1"], "zero-length move"),
        (["optimize", "planar_2r", "--start-xy", "0.6,0", "--goal-xy", "0,0.4"], "out of reach"),
        (["optimize", "planar_2r", "--start", "nan,0", "--goal", "0,1"], "finite"),
        (["optimize", "planar_2r", "--start", "a,b", "--goal", "0,1"], "not a comma-separated"),
        (["optimize", "planar_2r", "--goal", "0,1"], "missing --start"),
        (["optimize", "missing.urdf", "--start", "0", "--goal", "1"], "file not found"),
    ],
)
def test_bad_input_is_one_line_and_nonzero(capsys, argv, message):
    code, _, err = run(capsys, *argv)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ptpopt: error:") and message in lines[0]


def test_paper_prints_table4(capsys, tmp_path):
    js = tmp_path / "paper.json"
    code, out, _ = run(capsys, "paper", "--json", str(js))
    assert code == 0
    for label in ("(a)", "(b)", "(c)", "(d)"):
        assert label in out
    assert "618.4" in out and "mean saving" in out
    data = json.loads(js.read_text())
    assert [d["case"] for d in data] == ["a", "b", "c", "d"]
    assert all(d["result"]["energy_opt"] < d["result"]["energy_ref"] for d in data)


def test_info_and_robots(capsys):
    code, out, _ = run(capsys, "info", "planar_2r")
    assert code == 0 and "joint1" in out and "N m" in out
    code, out, _ = run(capsys, "robots")
    assert code == 0 and "planar_2r" in out and "ur5" in out and "panda" in out
