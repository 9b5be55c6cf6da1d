"""The real command line: the installed ``ptpopt`` script and ``python -m ptpopt``.

Run as subprocesses with ``PYTHONPATH`` pointing at the package under test,
so a broken entry point, output on the wrong stream or an exit status lost
on the way out is seen. The numbers in the files are checked against
computations that do not use ptpopt's energy code.
"""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import ptpopt
from ptpopt import Trajectory
from ptpopt.laws import Trapezoid

from ..conftest import L1, L2, VLIM, require
from ..independent import closed_form_2r, dense_energies, drive_constants

ROOT = Path(__file__).resolve().parents[2]
"""The checkout whose package is under test."""

CSV_RTOL = 1e-6
"""Energy from the CSV samples vs the JSON's, beyond the estimated sampling error."""


@pytest.fixture(scope="module", params=["script", "module"])
def ptpopt_cmd(request) -> list[str]:
    """The installed console script, or ``python -m ptpopt``."""
    if request.param == "script":
        return [require("ptpopt", binary=True)]  # fails under CI when not installed
    return [sys.executable, "-m", "ptpopt"]


def run(cmd: list[str], *args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return subprocess.run(
        [*cmd, *args], capture_output=True, text=True, env=env, cwd=cwd, timeout=300
    )


def test_the_package_under_test_is_the_one_run():
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run(
        [sys.executable, "-c", "import ptpopt; print(ptpopt.__file__)"],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    assert Path(out.stdout.strip()).resolve() == (ROOT / "ptpopt" / "__init__.py").resolve()


def test_version(ptpopt_cmd):
    p = run(ptpopt_cmd, "--version")
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == f"ptpopt {ptpopt.__version__}" and p.stderr == ""


def forward(q) -> tuple[float, float]:
    """Tip of the 2R arm in its plane, Table 1 lengths."""
    return (
        L1 * math.cos(q[0]) + L2 * math.cos(q[0] + q[1]),
        L1 * math.sin(q[0]) + L2 * math.sin(q[0] + q[1]),
    )


def csv_energies(robot, path) -> dict[str, tuple[float, float]]:
    """``law -> (energy, sampling error bound)`` from the CSV's t, v and tau columns.

    The power jumps where an acceleration jumps, between two samples; there the
    trapezoid rule is off by at most ``dt / 2`` times the jump. Elsewhere its error,
    and that at a kink of ``max(P, 0)``, is covered by ``|second difference| dt / 4``.
    Also checks every sample's tau against the closed form of eqs. (4)-(9) at
    the sample's q, v, a (columns in the wrong order do not survive that).
    """
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    names = robot.joint_names
    c_i, ra, emf = drive_constants(robot)
    torque = closed_form_2r((120.0, 120.0), (6e-7, 6e-7), gravity=False)
    out = {}
    for law in ("reference", "optimal"):
        sel = [r for r in rows if r["law"] == law]
        col = {k: np.array([[float(r[f"{k}_{n}"]) for n in names] for r in sel]) for k in "qva"}
        tau = np.array([[float(r[f"tau_{n}"]) for n in names] for r in sel])
        np.testing.assert_allclose(tau, torque(col["q"], col["v"], col["a"]), rtol=1e-9, atol=1e-9)
        t = np.array([float(r["t"]) for r in sel])
        P = np.maximum((ra * tau * c_i + emf * col["v"]) * tau * c_i, 0.0)  # (n, joints)
        jumps = np.any(np.abs(np.diff(col["a"], axis=0)) > 1e-9, axis=1)
        total = float(np.trapezoid(P, t, axis=0).sum())
        bound = float((np.abs(np.diff(P, axis=0)) * np.diff(t)[:, None] / 2)[jumps].sum())
        bound += float(np.abs(np.diff(P, 2, axis=0)).sum() * np.diff(t).max() / 4)
        out[law] = (total, bound, t)
    return out


def test_optimize_writes_consistent_files(ptpopt_cmd, tmp_path, arm_flat):
    """The paper's case (d) end to end; replaces the golden 'E_ref = 11.6'."""
    js, cv = tmp_path / "r.json", tmp_path / "r.csv"
    p = run(
        ptpopt_cmd,
        "optimize",
        "planar_2r",
        "--start-xy",
        "0.3,0",
        "--goal-xy",
        "0,0.4",
        "--elbow",
        "lefty",
        "--no-gravity",
        "--json",
        str(js),
        "--csv",
        str(cv),
        "--dt",
        "0.00005",
    )
    assert p.returncode == 0, p.stderr
    assert p.stderr == ""
    assert f"wrote {js}" in p.stdout and f"wrote {cv}" in p.stdout
    data = json.loads(js.read_text())
    assert data["success"] is True and data["energy_opt"] < data["energy_ref"]
    # the move is the task of Table 2, elbow lefty (q2 < 0; righty has q2 > 0)
    q0, q1 = np.array(data["q_start"]), np.array(data["q_goal"])
    np.testing.assert_allclose(forward(q0), (0.3, 0.0), atol=1e-12)
    np.testing.assert_allclose(forward(q1), (0.0, 0.4), atol=1e-12)
    assert q0[1] < 0 and q1[1] < 0
    # E_ref from scratch: trapezoids with Ta = T/3, T set by the slower joint at
    # 4000 rpm / 120, torques by eqs. (4)-(9), energy on a dense grid
    T = float(np.max(np.abs(q1 - q0))) / VLIM / (1 - 1 / 3)
    assert data["duration"] == pytest.approx(T, rel=1e-12)
    ref = Trajectory(
        arm_flat.joint_names, tuple(Trapezoid(a, b - a, T, T / 3) for a, b in zip(q0, q1))
    )
    torque = closed_form_2r((120.0, 120.0), (6e-7, 6e-7), gravity=False)
    e_ref = dense_energies(arm_flat, ref, torque=torque)["per_motor"]
    assert data["energy_ref"] == pytest.approx(e_ref, rel=1e-6)
    # what is printed is what is in the file
    assert f"E_ref = {data['energy_ref']:.6g} J" in p.stdout
    assert f"E_opt = {data['energy_opt']:.6g} J" in p.stdout
    # the CSV: both laws from 0 to T, and energies that agree with the JSON
    for law, (value, sampling, t) in csv_energies(arm_flat, cv).items():
        assert t[0] == 0.0 and t[-1] == pytest.approx(T, rel=1e-15)
        assert np.all(np.diff(t) > 0) and np.all(np.diff(t) <= 5e-5 + 1e-15)
        reported = data[f"energy_{'ref' if law == 'reference' else 'opt'}"]
        assert abs(value - reported) <= sampling + CSV_RTOL * reported, (law, value, reported)
        assert sampling < 1e-3 * reported  # the bound is not vacuous (measured 5e-4)


@pytest.mark.parametrize(
    "args, message",
    [
        (["optimize", "nope", "--start", "0,0", "--goal", "0,1"], "neither a URDF file"),
        (["optimize", "planar_2r", "--start", "0,0,1", "--goal", "0,1"], "expected 2 values"),
        (["optimize", "planar_2r", "--start", "4,0", "--goal", "0,1"], "position limits"),
        (["optimize", "planar_2r", "--start", "0,1", "--goal", "0,1"], "zero-length move"),
        (["optimize", "planar_2r", "--start", "-0.5,0", "--goal", "0,1", "--dt", "0"], "--dt"),
        (["info", "missing.urdf"], "file not found"),
    ],
)
def test_bad_input_exits_2_with_one_line_on_stderr(ptpopt_cmd, tmp_path, args, message):
    js = tmp_path / "r.json"
    p = run(ptpopt_cmd, *args, "--json", str(js)) if args[0] == "optimize" else None
    p = p or run(ptpopt_cmd, *args)
    assert p.returncode == 2
    assert p.stdout == ""
    lines = p.stderr.splitlines()
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith("ptpopt: error:") and message in lines[0]
    assert not js.exists()


def test_usage_errors_exit_2_on_stderr(ptpopt_cmd):
    p = run(ptpopt_cmd, "optimize", "planar_2r", "--no-such-option")
    assert p.returncode == 2 and p.stdout == ""
    assert "unrecognized arguments: --no-such-option" in p.stderr


def test_result_that_is_not_a_success_exits_1(ptpopt_cmd, tmp_path):
    """The reference already exceeds a current limit: status 3, success False."""
    side, js = tmp_path / "limits.toml", tmp_path / "r.json"
    side.write_text("[defaults]\nmax_current = 0.01\n")
    p = run(
        ptpopt_cmd,
        "optimize",
        "planar_2r",
        "--start-xy",
        "0.3,0",
        "--goal-xy",
        "0,0.4",
        "--drives",
        str(side),
        "--json",
        str(js),
    )
    assert p.returncode == 1, p.stdout + p.stderr
    # the numbers on stdout, the failure's reason (one line) on stderr
    assert "violates a drive limit" in p.stdout
    assert len(p.stderr.splitlines()) == 1 and "violates a drive limit" in p.stderr
    data = json.loads(js.read_text())
    assert data["success"] is False and data["status"] == 3
