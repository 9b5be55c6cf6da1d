"""Outputs and inputs under abuse: tests written for planted defects of ``dev/contract/mutants.py``.

Each test names, in its docstring, the defect it was written to catch.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import ptpopt
from ptpopt.outputs.writers import atomic_text, write_json
from ptpopt.program.journal import Journal

from ..cli_run import one_error_line
from ..cli_run import ptpopt as run_cli

# --- every JSON field read back against the Result -----------------------------------

RESULT_KEYS = {
    "version", "success", "status", "message", "joint_names", "q_start", "q_goal",
    "duration", "accel_time", "bottleneck", "free", "energy_ref", "energy_opt", "saving",
    "saving_percent", "parameters", "breakdown_ref", "breakdown_opt", "peak_speed_ref",
    "peak_speed_opt", "min_distance_ref", "min_distance_opt", "certificate", "nit", "nfev",
    "wall_time", "options", "friction_loss_ref", "friction_loss_opt", "friction_unknown",
    "friction_guessed",
    "peak_accel_ref", "peak_accel_opt", "peak_accel_step_ref", "peak_accel_step_opt",
    "acceleration_limit", "jerk_limited",
}  # fmt: skip
"""Every key of :meth:`Result.to_dict`: a new one must be read back here too."""


def _dense_peak(traj) -> np.ndarray:
    """``max |v|`` per joint on a dense grid that includes the breakpoints."""
    t = np.unique(np.concatenate([np.linspace(0.0, traj.duration, 20001), traj.breakpoints]))
    return np.abs(traj.at_time(t)[1]).max(axis=0)


def test_every_json_field_reads_back_as_the_result(tmp_path: Path) -> None:
    """Catches: a JSON field copied from the wrong quantity (``peak_speed_opt``
    from the reference's, a breakdown from the other law, ...)."""
    robot = ptpopt.load_robot("planar_2r")
    res = ptpopt.optimize(robot, [0.2, 0.5], [1.0, 1.2])
    path = tmp_path / "r.json"
    write_json(path, res.to_dict())
    d = json.loads(path.read_text())
    assert set(d) == RESULT_KEYS
    names = list(res.joint_names)
    assert d["version"] == ptpopt.__version__
    assert (d["success"], d["status"], d["message"]) == (res.success, int(res.status), res.message)
    assert d["joint_names"] == names
    assert d["q_start"] == res.q_start.tolist() and d["q_goal"] == res.q_goal.tolist()
    assert (d["duration"], d["accel_time"]) == (res.duration, res.accel_time)
    assert d["bottleneck"] == list(res.bottleneck) and d["free"] == list(res.free)
    assert (d["energy_ref"], d["energy_opt"]) == (res.energy_ref, res.energy_opt)
    assert d["saving"] == pytest.approx(d["energy_ref"] - d["energy_opt"], rel=1e-15)
    assert d["saving_percent"] == pytest.approx(100 * d["saving"] / d["energy_ref"], rel=1e-14)
    assert d["parameters"] == {
        p.joint: {"alpha": p.alpha, "h1": p.h1, "h2": p.h2, "h1_bounds": list(p.h1_bounds)}
        for p in res.parameters
    }
    for key, bd in (("breakdown_ref", res.breakdown_ref), ("breakdown_opt", res.breakdown_opt)):
        assert list(d[key]) == names
        for j in bd.joints:
            assert d[key][j.joint]["total"] == j.total
            assert d[key][j.joint]["copper"] == j.copper
            assert d[key][j.joint]["friction"] == j.friction
        # the joints' totals add up to the law's energy (paper model)
        assert sum(v["total"] for v in d[key].values()) == pytest.approx(
            d["energy_ref" if key.endswith("ref") else "energy_opt"], rel=1e-12
        )
    # the peak speeds of each law, against a dense sampling of that law
    for key, traj in (("peak_speed_ref", res.reference), ("peak_speed_opt", res.optimal)):
        assert list(d[key]) == names
        np.testing.assert_allclose(list(d[key].values()), _dense_peak(traj), rtol=1e-12)
    # peak accelerations and their steps, of each law, against the Result's own
    for which, traj in (("ref", "reference"), ("opt", "optimal")):
        assert list(d[f"peak_accel_{which}"]) == names
        np.testing.assert_array_equal(list(d[f"peak_accel_{which}"].values()), res.peak_accel(traj))
        np.testing.assert_array_equal(
            list(d[f"peak_accel_step_{which}"].values()), res.peak_accel_step(traj)
        )
    assert d["peak_accel_ref"] != d["peak_accel_opt"]
    assert d["acceleration_limit"] is None and d["jerk_limited"] == []
    # friction: none on the paper's arm (the friction run is tests/energy/test_friction.py)
    assert d["friction_unknown"] == list(res.friction_unknown) == names
    assert d["friction_guessed"] == list(res.friction_guessed) == []
    assert (d["friction_loss_ref"], d["friction_loss_opt"]) == (0.0, 0.0)
    # the premise: the two laws' peak speeds differ (a copy would show)
    assert d["peak_speed_ref"] != d["peak_speed_opt"]
    assert (d["min_distance_ref"], d["min_distance_opt"]) == (
        res.min_distance_ref,
        res.min_distance_opt,
    )
    assert d["certificate"] == res.certificate
    assert (d["nit"], d["nfev"], d["wall_time"]) == (res.nit, res.nfev, res.wall_time)
    assert d["options"]["law"] == res.options["law"]


# --- the journal: records whose worker died are run again ----------------------------


def test_resume_redoes_crashed_records_and_keeps_the_rest(tmp_path: Path) -> None:
    """Catches: records with ``error = "crash"`` kept on resume instead of run again."""
    path = tmp_path / "moves.jsonl"
    ok = {"key": "a", "index": 0, "success": True, "energy_opt": 1.5}
    crashed = {"key": "b", "index": 1, "success": False, "error": "crash"}
    raised = {"key": "c", "index": 2, "success": False, "error": "exception"}
    failed = {"key": "d", "index": 3, "success": False, "error": "infeasible"}
    with Journal(path, {"a", "b", "c", "d"}) as j:
        for rec in (ok, crashed, raised, failed):
            j.write(rec)
    with Journal(path, {"a", "b", "c", "d"}) as j:
        assert set(j.done) == {"a", "d"}  # a move that failed on its own is not redone
        assert j.done["a"]["energy_opt"] == 1.5
    kept = [json.loads(x)["key"] for x in path.read_text().splitlines()]
    assert kept == ["a", "d"]


# --- an atomic write never destroys what it replaces ---------------------------------


def test_a_failed_write_leaves_the_old_file(tmp_path: Path) -> None:
    """Catches: the output written straight to its target, so that a write that
    fails half-way deletes (or truncates) the user's existing file."""
    path = tmp_path / "r.json"
    path.write_text("old\n")
    with pytest.raises(RuntimeError), atomic_text(path) as fh:
        fh.write("half of the new content")
        raise RuntimeError("the disk is full")
    assert path.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]  # no temporary left behind
    with pytest.raises(TypeError):  # not JSON: fails before a byte is written
        write_json(path, {"x": object()})
    assert path.read_text() == "old\n"


# --- every number form the CLI accepts -----------------------------------------------

CASES = [
    ("1e-3", "12E-1", "5e-2", "+.5e+0,-2.5e-1", "2.5e-1"),
    (".5", "2.", "-0", "+1,0.3E1", ".25"),
    ("-1.", "+0.75", "-1E-2", "-.25,1e0", "+25E-2"),
]
"""``(--start, --goal, --lock joint2=, --start of both joints, --accel-fraction)``:
forms of a number that Python's ``float()`` and C's ``strtod`` both read
(exponents of either case and sign, a leading or trailing point, a sign)."""


@pytest.mark.parametrize("start, goal, lock, both, fraction", CASES)
def test_every_number_form_reaches_the_optimiser(
    tmp_path: Path, start: str, goal: str, lock: str, both: str, fraction: str
) -> None:
    """Catches: the strict number pattern losing a form (its exponent: ``--start
    1e-3,0`` and ``--lock j=5e-2`` refused). Each form is read back from the JSON
    as the value ``float()`` gives it, alone, in ``--lock`` and in a list."""
    out = tmp_path / "r.json"
    p = run_cli("optimize", "planar_2r", "--lock", f"joint2={lock}", "--start", start,
                "--goal", goal, "--json", str(out), "--quiet")  # fmt: skip
    assert p.returncode == 0, p.stderr
    d = json.loads(out.read_text())
    assert d["q_start"] == [float(start)] and d["q_goal"] == [float(goal)]
    assert d["robot"]["locked"] == {"joint2": float(lock)}
    p = run_cli("optimize", "planar_2r", "--start", both, "--goal", "1,1.5",
                "--accel-fraction", fraction, "--json", str(out), "--quiet")  # fmt: skip
    assert p.returncode == 0, p.stderr
    d = json.loads(out.read_text())
    assert d["q_start"] == [float(x) for x in both.split(",")]
    assert d["accel_time"] == pytest.approx(float(fraction) * d["duration"], rel=1e-12)


@pytest.mark.parametrize("flag", ["--accel-fraction", "--dt"])
@pytest.mark.parametrize("value", ["1_0", "0x1", "1e", ".", "1,5"])
def test_scalar_flags_refuse_what_the_lists_refuse(flag: str, value: str) -> None:
    """One rule for every number on the command line: ``float()`` alone took ``1_0``."""
    p = run_cli("optimize", "planar_2r", "--start", "0.2,0.5", "--goal", "1,1.5", flag, value)
    line = one_error_line(p)
    assert f"argument {flag}: not a number: {value!r}" in line, line
