"""dev/contract/fuzz.py counts what it should: a smoke run, and corrupted results it must catch."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import ptpopt

SCRIPT = Path(__file__).resolve().parents[2] / "dev" / "contract" / "fuzz.py"


@pytest.fixture(scope="module")
def fuzz():
    spec = importlib.util.spec_from_file_location("ptpopt_fuzz_script", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    yield module
    sys.modules.pop(spec.name, None)


@pytest.fixture(scope="module")
def case_a(fuzz):
    """The paper's case (a): a move on which every guarantee holds."""
    robot = ptpopt.load_robot("planar_2r")
    qs, qg = fuzz.make_move(robot, fuzz.Case(0, "planar_2r", "fixed:paper-righty"), 0)
    return robot, qs, qg, ptpopt.optimize(robot, qs, qg)


def violated(fuzz, values):
    return {
        k for k, v in values.items() if k in fuzz.CHECK_BY_KEY and fuzz.CHECK_BY_KEY[k].violates(v)
    }


def test_paper_case_passes_every_check(fuzz, case_a):
    robot, qs, qg, result = case_a
    values = fuzz.check_result(robot, qs, qg, result)
    # the paper's arm has no torque or acceleration limit: rows 8 and 9 do not apply
    assert robot.effort_limit is None and "effort" not in values
    assert robot.acceleration_limit is None and "accel_limit" not in values
    expected = set(fuzz.CHECK_BY_KEY) - {"raised", "checker", "effort", "accel_limit"}
    assert expected <= set(values)
    assert violated(fuzz, values) == set()
    assert values["integrator"] < 1e-12  # far below the 1e-6 it checks
    assert values["speed"] <= 1.0


def test_independent_energy_matches_a_fine_ptpopt_integration(fuzz, case_a):
    robot, _, _, result = case_a
    for traj in (result.reference, result.optimal):
        e, est, _ = fuzz.checked_energy(robot, traj)
        fine = ptpopt.energy(robot, traj, nodes=48).total
        assert abs(e - fine) < 1e-10 * result.energy_ref
        assert est < 1e-12 * result.energy_ref


def test_independent_energy_with_inductance(fuzz):
    """With La > 0: di/dt by differences and the current jumps at breakpoints."""
    robot = fuzz.get_robot("planar_2r-la")
    assert all(robot.drives[j].inductance > 0 for j in robot.joint_names)
    qs, qg = fuzz.make_move(robot, fuzz.Case(0, "planar_2r-la", "fixed:paper-righty"), 0)
    plain = ptpopt.load_robot("planar_2r")
    result = ptpopt.optimize(plain, qs, qg, collision=False)
    for traj in (result.reference, result.optimal):
        e, est, _ = fuzz.checked_energy(robot, traj)
        fine = ptpopt.energy(robot, traj, nodes=48).total
        assert abs(e - fine) < 1e-10 * fine and est < 1e-10 * fine
        assert abs(e - ptpopt.energy(plain, traj).total) > 1e-6 * fine  # La matters here


@pytest.mark.parametrize("k", [0, 1])  # set 0 has the sigmoid form, set 1 only b and c
def test_independent_energy_with_friction(fuzz, k):
    """A friction set: the independent friction torque, cut at the speed zeros."""
    key = f"planar_2r+fr{k}"
    robot = fuzz.get_robot(key)
    plain = ptpopt.load_robot("planar_2r")
    d = robot.drives["joint1"]
    assert d.viscous_friction > 0 and d.coulomb_friction > 0
    assert (d.sigmoid_friction > 0) == (k % 3 == 0)
    qs, qg = fuzz.make_move(robot, fuzz.Case(0, key, "fixed:paper-righty"), 0)
    result = ptpopt.optimize(robot, qs, qg, collision=False)
    assert any(law.__class__.__name__ == "SumLaw" for law in result.optimal.laws)
    for traj in (result.reference, result.optimal):
        e, est, _ = fuzz.checked_energy(robot, traj)
        fine = ptpopt.energy(robot, traj, nodes=48).total
        assert abs(e - fine) < 1e-9 * fine and est < 1e-9 * fine
        assert abs(e - ptpopt.energy(plain, traj).total) > 1e-3 * fine  # friction matters here


def test_friction_plan_gives_every_random_move_a_set(fuzz):
    plan = fuzz.make_plan({"planar_2r": 3, "ur5": 1}, 40, 5, friction=True)
    random = [c for c in plan if not c.kind.startswith("fixed")]
    assert len(random) == 40 and all("+fr" in c.robot for c in random)
    assert {c.category for c in random} == {"planar_2r", "ur5"}
    fixed_fr = [c.robot for c in plan if c.kind.startswith("fixed") and "+fr" in c.robot]
    assert fixed_fr == [f"planar_2r-la+fr{k}" for k in fuzz.LA_FRICTION_SETS]
    assert [c.robot for c in fuzz.make_plan({"planar_2r": 3, "ur5": 1}, 40, 5)] != [
        c.robot for c in plan
    ]


@pytest.mark.parametrize("k", [0, 1])
def test_independent_energy_with_inductance_and_friction(fuzz, k):
    """La > 0 with the Coulomb step: the current jumps where the arm starts and stops.

    The central difference of ``di/dt`` must not straddle the step there (a
    defect this test found in the checker: +2e-8 E_ref on set 0, linear in La).
    """
    key = f"planar_2r-la+fr{k}"
    robot = fuzz.get_robot(key)
    d = robot.drives["joint2"]
    assert d.inductance == fuzz.INDUCTANCE and d.coulomb_friction > 0
    qs, qg = fuzz.make_move(robot, fuzz.Case(0, key, "fixed:paper-righty"), 0)
    result = ptpopt.optimize(fuzz.get_robot(f"planar_2r+fr{k}"), qs, qg, collision=False)
    la_only = fuzz.get_robot("planar_2r-la")
    for traj in (result.reference, result.optimal):
        e, est, _ = fuzz.checked_energy(robot, traj)
        fine = ptpopt.energy(robot, traj, nodes=48).total
        assert abs(e - fine) < 1e-12 * fine and est < 1e-10 * fine
        assert abs(e - ptpopt.energy(la_only, traj).total) > 1e-3 * fine  # friction matters


def test_accel_plan_adds_limits_to_a_share_and_keeps_the_rest(fuzz):
    plain = fuzz.make_plan(fuzz.DEFAULT_ROBOTS, 400, 2, friction=True)
    plan = fuzz.make_plan(fuzz.DEFAULT_ROBOTS, 400, 2, friction=True, accel=True)
    assert [c.robot.partition("+acc")[0] for c in plan] == [c.robot for c in plain]
    assert [c.kind for c in plan] == [c.kind for c in plain]
    share = sum("+acc" in c.robot for c in plan) / 400
    assert abs(share - fuzz.ACCEL_SHARE) < 0.07
    robot = fuzz.get_robot("ur5+fr3+acc2")
    assert robot.drives["elbow_joint"].coulomb_friction > 0  # friction kept
    ratio = np.asarray(robot.acceleration_limit) / np.asarray(robot.velocity_limit)
    assert np.all((ratio >= fuzz.ACCEL_PER_SPEED[0]) & (ratio <= fuzz.ACCEL_PER_SPEED[1]))


def test_accel_row_counts_an_acceleration_over_the_limit(fuzz):
    """Row 9 and row 2b with acceleration limits: a result passes on its robot, not on a
    robot whose limits are below the motions' accelerations."""
    key = "planar_2r+acc0"
    robot = fuzz.get_robot(key)
    qs, qg = fuzz.make_move(robot, fuzz.Case(0, key, "fixed:paper-righty"), 0)
    result = ptpopt.optimize(robot, qs, qg, collision=False)
    values = fuzz.check_result(robot, qs, qg, result)
    assert violated(fuzz, values) == set() and values["accel_limit"] <= 1.0
    assert values["t_trapezoid"] < fuzz.T_RTOL
    peak = np.abs(fuzz._piece_accelerations(result.optimal)).max(axis=0)
    tight = dataclasses.replace(robot, acceleration_limit=0.9 * peak)
    assert {"accel_limit", "t_trapezoid"} <= violated(
        fuzz, fuzz.check_result(tight, qs, qg, result)
    )
    # without limits the paper's T = max trapezoid time is the check, and row 9 is absent
    plain = dataclasses.replace(robot, acceleration_limit=None)
    assert "accel_limit" not in fuzz.check_result(plain, qs, qg, result)


def test_corrupted_results_are_counted(fuzz, case_a):
    robot, qs, qg, result = case_a
    rep = dataclasses.replace

    def bad(res, q_start=qs, q_goal=qg):
        return violated(fuzz, fuzz.check_result(robot, q_start, q_goal, res))

    assert bad(rep(result, energy_opt=result.energy_opt * (1 + 1e-4))) == {"energy_opt"}
    assert bad(rep(result, energy_ref=result.energy_ref * (1 + 1e-5))) == {"energy_ref"}
    assert bad(rep(result, energy_opt=result.energy_ref * 1.01)) == {"e_order", "energy_opt"}
    assert bad(rep(result, min_distance_opt=0.0)) == {"clearance"}
    assert bad(rep(result, min_distance_opt=-1e-9)) == {"clearance"}
    assert bad(rep(result, duration=float(np.nextafter(result.duration, 1.0)))) == {"t_same"}
    # the caller's goal moved by 1e-9 rad: endpoints off, and T no longer its trapezoid time
    assert bad(result, q_goal=qg + np.array([0.0, 1e-9])) == {"endpoint_q"}
    assert "t_trapezoid" in bad(result, q_goal=qg + np.array([1e-6, 0.0]))

    # a trajectory whose added law is too large: too fast, out of range, and not its energy
    free = result.joint_names.index(result.free[0])
    laws = list(result.reference.laws)
    laws[free] = ptpopt.laws.SumLaw(
        laws[free], ptpopt.laws.DoubleTrapezoid(result.duration, 0.5 * result.duration, 30.0, 1 / 3)
    )
    fast = ptpopt.Trajectory(result.joint_names, tuple(laws))
    assert bad(rep(result, optimal=fast)) == {"speed", "position", "energy_opt"}
    # a trajectory that does not end at the goal (and is too fast on the bottleneck)
    laws = list(result.reference.laws)
    b = laws[0]
    laws[0] = ptpopt.laws.Trapezoid(b.start, b.displacement * 1.001, b.duration, b.accel_time)
    off = ptpopt.Trajectory(result.joint_names, tuple(laws))
    assert {"endpoint_q", "speed", "energy_opt"} <= bad(rep(result, optimal=off))


def test_effort_row_counts_a_torque_over_the_urdf_effort(fuzz, case_a):
    """Row 8: an effort limit below the motions' peak torque is counted, one above it not."""
    robot, qs, qg, result = case_a
    peak = max(
        float(
            np.max(
                np.abs(robot.inverse_dynamics(*traj.at_time(np.linspace(0, traj.duration, 4001))))
            )
        )
        for traj in (result.reference, result.optimal)
    )
    tight = dataclasses.replace(robot, effort_limit=np.full(robot.n_joints, 0.9 * peak))
    assert violated(fuzz, fuzz.check_result(tight, qs, qg, result)) == {"effort"}
    loose = dataclasses.replace(robot, effort_limit=np.full(robot.n_joints, 1.1 * peak))
    values = fuzz.check_result(loose, qs, qg, result)
    assert not violated(fuzz, values) and 0.85 < values["effort"] <= 1 / 1.1 + 1e-9


def test_report_counts_every_violation(fuzz, case_a):
    robot, qs, qg, result = case_a
    good = fuzz.check_result(robot, qs, qg, result)
    worse = fuzz.check_result(
        robot,
        qs,
        qg,
        dataclasses.replace(result, energy_opt=result.energy_opt * 1.1, min_distance_opt=0.0),
    )
    records = [
        {
            "index": 0,
            "robot": "planar_2r",
            "kind": "uniform",
            "status": 0,
            "checks": {"raised": 0.0, "checker": 0.0, **good},
        },
        {
            "index": 1,
            "robot": "planar_2r",
            "kind": "uniform",
            "status": 0,
            "checks": {"raised": 0.0, "checker": 0.0, **worse},
            "q_start": qs.tolist(),
            "q_goal": qg.tolist(),
        },
        {
            "index": 2,
            "robot": "ur5",
            "kind": "short",
            "checks": {"raised": 1.0},
            "error": "InvalidInputError: boom",
        },
        {"index": 3, "robot": "ur5", "kind": "uniform", "status": 3, "checks": {"raised": 0.0}},
    ]
    rows = fuzz.aggregate(records)
    assert rows["raised"].cases == 4 and rows["raised"].bad == [2]
    assert rows["energy_opt"].cases == 2 and rows["energy_opt"].bad == [1]
    assert rows["clearance"].bad == [1] and rows["clearance"].worst == 0.0
    assert rows["speed"].cases == 2 and rows["speed"].bad == []
    text, total = fuzz.report(records)
    assert total == 4  # raised, e_order, energy_opt, clearance
    assert "VIOLATIONS: 4" in text and "#1 planar_2r" in text and "#2 ur5" in text


def test_smoke_run_streams_and_resumes(fuzz, tmp_path, capsys):
    out = tmp_path / "fuzz.jsonl"
    args = [
        "--robots",
        "planar_2r:3",
        "--no-fixed",
        "--seed",
        "5",
        "--out",
        str(out),
        "--progress",
        "0",
    ]
    assert fuzz.main(args) == 0
    lines = out.read_text().splitlines()
    assert json.loads(lines[0])["header"]["seed"] == 5
    recs = [json.loads(x) for x in lines[1:]]
    assert sorted(r["index"] for r in recs) == [0, 1, 2]
    for r in recs:
        assert r["checks"]["raised"] == 0.0
        if r["status"] != 3:
            assert {"speed", "position", "energy_opt", "integrator"} <= set(r["checks"])
    first = capsys.readouterr().out
    table = first[first.index("guarantee") : first.index("VIOLATIONS")]
    # a cut last line is redone, the others are kept
    out.write_text("\n".join(lines[:3]) + "\n" + lines[3][: len(lines[3]) // 2])
    assert fuzz.main(args) == 0
    second = capsys.readouterr().out
    assert "2 moves done" in second
    again = [json.loads(x) for x in out.read_text().splitlines()[1:]]
    assert sorted(r["index"] for r in again) == [0, 1, 2]
    assert again[2]["q_start"] == recs[2]["q_start"] and again[2]["e_opt"] == recs[2]["e_opt"]
    assert (
        second[second.index("guarantee") : second.index("VIOLATIONS")].split("\n")[:15]
        == (table.split("\n")[:15])
    )
    # more moves, same file: the three are kept; --report only reads
    fuzz.main([*args[:2], "--n", "4", *args[2:]])
    assert "3 moves done" in capsys.readouterr().out
    assert len(out.read_text().splitlines()) == 5
    assert fuzz.main([*args, "--report"]) == 0
    assert "INCOMPLETE: 3 of 3" not in capsys.readouterr().out
    # other options, same file: refused
    with pytest.raises(SystemExit):
        fuzz.main(["--robots", "planar_2r:3", "--no-fixed", "--seed", "6", "--out", str(out)])


def test_strict_exit_status(fuzz, monkeypatch, capsys):
    def one_bad(case, seed, subintervals=0, law="double-trapezoid"):
        return {
            "index": case.index,
            "robot": case.robot,
            "kind": case.kind,
            "status": 0,
            "checks": {"raised": 0.0, "checker": 0.0, "energy_opt": 1e-3},
        }

    monkeypatch.setattr(fuzz, "run_case", one_bad)
    args = ["--robots", "planar_2r:2", "--no-fixed", "--progress", "0"]
    assert fuzz.main(args) == 0
    assert "VIOLATIONS: 2" in capsys.readouterr().out
    assert fuzz.main([*args, "--strict"]) == 1


def test_plan_is_seeded_mixed_and_prefix_stable(fuzz):
    a, b = fuzz.make_plan(fuzz.DEFAULT_ROBOTS, 200, 3), fuzz.make_plan(fuzz.DEFAULT_ROBOTS, 200, 3)
    assert a == b and a != fuzz.make_plan(fuzz.DEFAULT_ROBOTS, 200, 4)
    assert fuzz.make_plan(fuzz.DEFAULT_ROBOTS, 1000, 3)[: len(a)] == a
    counts = {}
    for c in a:
        if not c.kind.startswith("fixed:"):
            counts[c.category] = counts.get(c.category, 0) + 1
    assert counts == {"planar_2r": 140, "ur5": 20, "panda": 20, "chain": 20}
    assert a[0].kind.startswith("fixed:issue13-2")
    kinds = {c.kind for c in a}
    assert {"uniform", "short", "tie"} <= kinds
    robots = {c.robot for c in a}
    assert {"planar_2r", "planar_2r-flat", "ur5", "panda"} <= robots
    assert any(r.startswith("chain") for r in robots)
    # the moves stay inside the limits, ties tie, short moves are short
    robot = ptpopt.load_robot("ur5")
    for c in a:
        if c.robot != "ur5" or c.kind.startswith("fixed"):
            continue
        qs, qg = fuzz.make_move(robot, c, 3)
        lo, hi = fuzz.move_box(robot, "ur5")
        assert np.all((lo <= qs) & (qs <= hi) & (lo <= qg) & (qg <= hi))
        need = np.sort(np.abs(qg - qs) / robot.velocity_limit)
        if c.kind == "tie":
            assert need[-2] >= need[-1] * (1 - 1e-2)
        if c.kind == "short":
            assert np.min(np.abs(qg - qs)) <= 1e-2


def test_help_runs():
    out = subprocess.run(
        [sys.executable, str(SCRIPT), "--help"], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0 and "--workers" in out.stdout
