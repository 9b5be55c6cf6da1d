"""Robot programs (issue 12): parsing, executors, resume, slack, CLI."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from concurrent.futures import Executor
from pathlib import Path

import numpy as np
import pytest

import ptpopt
from ptpopt.cli import main
from ptpopt.exceptions import InvalidInputError
from ptpopt.program import ProgramError, holding_power, optimize_program, read_program
from ptpopt.program.slack import allocate, lower_hull

from ..conftest import require

ROOT = Path(__file__).resolve().parents[2]
W = [[0.2, 0.5], [1.0, 1.2], [0.3, 0.1]]  # two short planar_2r moves
OPTS = {"collision": False}


@pytest.fixture(scope="module")
def robot() -> ptpopt.Robot:
    return ptpopt.load_robot("planar_2r")


@pytest.fixture(scope="module")
def inline(robot):  # type: ignore[no-untyped-def]
    return optimize_program(robot, W, executor="inline", dwell=0.1, **OPTS)


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT)}


class NoExecutor(Executor):
    def submit(self, fn, /, *args, **kwargs):  # type: ignore[no-untyped-def]
        raise AssertionError("nothing may run before the program is validated")


def test_bad_rows_name_row_and_column_before_any_move(robot, tmp_path) -> None:  # type: ignore[no-untyped-def]
    p = tmp_path / "p.csv"
    p.write_text("joint2,joint1,dwell,duration\n0.5,0.2,0.1,\n1.2,1.0,,0.1\nx,9,,\n1.3,1.0,-1,\n")
    with pytest.raises(ProgramError) as info:
        optimize_program(robot, p, executor=NoExecutor(), **OPTS)
    msg = str(info.value)
    assert "row 3 (line 4), column 'joint2': 'x' is not a number" in msg
    assert "row 3 (line 4), column 'joint1': 9 rad is outside the joint limits" in msg
    assert "row 2 (line 3), column 'duration': 0.1 s is shorter than the move's minimum" in msg
    assert "row 4 (line 5), column 'dwell'" in msg
    p.write_text("joint1,wrist\n0,0\n1,1\n")
    with pytest.raises(ProgramError, match="column 'wrist': unknown joint"):
        read_program(robot, p)


def test_columns_in_any_order_and_left_out_joints_stay(robot, tmp_path) -> None:  # type: ignore[no-untyped-def]
    p = tmp_path / "p.csv"
    p.write_text("duration,joint2\n,0.5\n0.9,1.0\n")  # joint1 left out: 0
    prog = read_program(robot, p)
    np.testing.assert_array_equal(prog.waypoints, [[0, 0.5], [0, 1.0]])
    assert prog.move_duration(0) == 0.9 and prog.n_moves == 1
    p.write_text("joint2,joint1\n0.5,0.1\n,0.4\n")  # an empty cell keeps the row before
    np.testing.assert_array_equal(read_program(robot, p).waypoints, [[0.1, 0.5], [0.4, 0.5]])


def test_inline_program_and_its_records(robot, inline) -> None:  # type: ignore[no-untyped-def]
    assert inline.success and len(inline.moves) == 2
    for k, (m, r) in enumerate(zip(inline.moves, inline.results)):
        assert m["index"] == k and m["duration"] == m["min_duration"] == r.duration
        assert m["energy_opt"] == r.energy_opt and m["status"] == 0
    s = inline.summary
    hold = (holding_power(robot, np.array(W)) * 0.1).sum()
    assert s["energy_opt_total"] == pytest.approx(
        sum(m["energy_opt"] for m in inline.moves) + hold, rel=1e-12
    )
    assert s["cycle_time"] == pytest.approx(sum(inline.durations) + 0.3)


def _counted_optimize(monkeypatch):  # type: ignore[no-untyped-def]
    """Patch the worker's optimize (inline runs) to record each move it is asked for."""
    mod = sys.modules["ptpopt.program.worker"]
    real, calls = mod.optimize, []

    def counted(rb, q0, q1, **kw):  # type: ignore[no-untyped-def]
        calls.append((tuple(q0), tuple(q1), kw.get("duration")))
        return real(rb, q0, q1, **kw)

    monkeypatch.setattr(mod, "optimize", counted)
    return calls


CYCLE = [W[0], W[1], W[0], W[1], W[0], W[2]]  # moves 0 and 2 the same, 1 and 3 the same


def test_a_cyclic_programs_repeats_run_once_and_equal_their_own_run(robot, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    calls = _counted_optimize(monkeypatch)
    res = optimize_program(robot, CYCLE, executor="inline", **OPTS)
    assert len(calls) == 3 and len(res.moves) == 5  # A->B, B->A, A->C
    m = res.moves
    assert [r.get("same_as") for r in m] == [None, None, [0, "move"], [1, "move"], None]
    assert len({r["key"] for r in m}) == 5 and [r["index"] for r in m] == list(range(5))
    assert m[2]["wall_time"] == 0.0 and "worker" not in m[2]
    fields = ("energy_opt", "energy_ref", "status", "parameters", "message", "q_start", "q_goal")
    for k, first in ((2, 0), (3, 1)):
        assert res.results[k] is res.results[first]
        assert all(m[k][f] == m[first][f] for f in fields)
    # what a run of the repeat gives, to the bit (not merely its first occurrence's record)
    own = ptpopt.optimize(robot, np.array(CYCLE[3]), np.array(CYCLE[4]), duration=m[3]["duration"],
                          **OPTS)  # fmt: skip
    assert own.energy_opt == m[3]["energy_opt"] and own.energy_ref == m[3]["energy_ref"]
    assert m[3]["energy_opt"] != m[2]["energy_opt"]  # B->A is not A->B
    s = res.summary
    assert s["energy_moves_opt"] == pytest.approx(sum(r["energy_opt"] for r in m), rel=1e-15)
    assert s["moves"] == 5 and s["distinct_moves"] == 3


def test_a_repeat_is_copied_from_the_journal_on_resume(robot, monkeypatch, tmp_path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "m.jsonl"
    optimize_program(robot, CYCLE[:2], executor="inline", out=out, **OPTS)  # move 0 only
    calls = _counted_optimize(monkeypatch)
    res = optimize_program(robot, CYCLE, executor="inline", out=out, **OPTS)
    assert sorted(c[:2] for c in calls) == sorted([(tuple(W[1]), tuple(W[0])),
                                                   (tuple(W[0]), tuple(W[2]))])  # fmt: skip
    recs = [json.loads(x) for x in out.read_text().splitlines()]
    assert sorted(r["index"] for r in recs) == list(range(5))
    by = {r["index"]: r for r in recs}
    assert by[2]["same_as"] == [0, "move"] and by[2]["energy_opt"] == by[0]["energy_opt"]
    assert by[3]["same_as"] == [1, "move"]
    assert res.moves[2]["energy_opt"] == res.moves[0]["energy_opt"]
    calls.clear()
    again = optimize_program(robot, CYCLE, executor="inline", out=out, **OPTS)
    assert calls == []
    assert [r["energy_opt"] for r in again.moves] == [r["energy_opt"] for r in res.moves]


def test_slack_curves_of_repeated_moves_are_computed_once(robot, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    t_min = sum(read_program(robot, CYCLE).min_duration)
    run = sys.modules["ptpopt.program.run"]
    monkeypatch.setattr(run, "FACTORS", (1.0, 1.5))  # two samples per curve: the test's time
    calls = _counted_optimize(monkeypatch)
    res = optimize_program(robot, CYCLE, executor="inline", cycle_time=1.2 * t_min, **OPTS)
    assert len(calls) == len(set(calls))  # no move at one duration asked twice
    distinct = {(tuple(m["q_start"]), tuple(m["q_goal"]), m["duration"]) for m in res.moves}
    assert res.summary["distinct_moves"] == len(distinct) < len(res.moves)
    assert res.summary["cycle_time"] == pytest.approx(1.2 * t_min, rel=1e-9)


def test_holding_power_is_ra_i_squared(robot) -> None:  # type: ignore[no-untyped-def]
    q = np.array([0.3, -0.4])
    tau = robot.gravity_torque(q)
    i = np.array([tau[k] / (d.efficiency * d.gear_ratio * d.torque_constant)
                  for k, d in enumerate(robot.drives[n] for n in robot.joint_names)])  # fmt: skip
    ra = np.array([robot.drives[n].resistance for n in robot.joint_names])
    assert holding_power(robot, q)[0] == pytest.approx((ra * i**2).sum(), rel=1e-12)


def test_allocation_is_the_convex_optimum() -> None:
    t1, e1 = np.array([1.0, 1.1, 1.5, 2.0]), np.array([10.0, 8.0, 7.5, 7.4])
    t2, e2 = np.array([2.0, 2.2, 3.0, 4.0]), np.array([5.0, 4.0, 3.0, 3.2])
    assert lower_hull(t2, e2)[0].tolist() == [2.0, 2.2, 3.0, 4.0]
    a = allocate([(t1, e1), (t2, e2)], slack=0.5, wait_power=1.0)
    grid = np.linspace(0, 0.5, 101)
    best = min(
        np.interp(1 + x, t1, e1) + np.interp(2 + y, t2, e2) + 1.0 * (0.5 - x - y)
        for x in grid for y in grid if x + y <= 0.5 + 1e-12
    )  # fmt: skip
    assert a.predicted == pytest.approx(best, abs=1e-9)
    assert a.durations[1] == 2.2  # a full segment lands exactly on its sample
    # with brakes (free waiting) nothing is lengthened where that costs energy
    b = allocate([(t2, e2)], slack=5.0, wait_power=0.0)
    assert b.durations[0] == 3.0 and b.wait == pytest.approx(4.0)


def _fail_from_b(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """Every move that starts at joint1 = 1.0 (W[1]) raises in the worker."""
    mod = sys.modules["ptpopt.program.worker"]  # where a move calls optimize
    real = mod.optimize

    def flaky(rb, q0, q1, **kw):  # type: ignore[no-untyped-def]
        if q0[0] == 1.0:
            raise RuntimeError("solver exploded")
        return real(rb, q0, q1, **kw)

    monkeypatch.setattr(mod, "optimize", flaky)


def test_a_failing_move_is_recorded_and_the_program_goes_on(robot, monkeypatch, tmp_path) -> None:  # type: ignore[no-untyped-def]
    _fail_from_b(monkeypatch)
    out = tmp_path / "m.jsonl"
    res = optimize_program(robot, W, executor="inline", out=out, **OPTS)
    assert not res.success and res.summary["failed"] == [1]
    recs = [json.loads(x) for x in out.read_text().splitlines()]
    bad = next(r for r in recs if r["index"] == 1)
    assert bad["status"] == -1 and not bad["success"] and "solver exploded" in bad["message"]
    assert next(r for r in recs if r["index"] == 0)["success"]


def test_a_failed_moves_repeats_are_reported_once(monkeypatch, tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    _fail_from_b(monkeypatch)
    prog = tmp_path / "p.csv"  # A B A B A: B->A (move 1) fails, and its repeat (move 3)
    prog.write_text("joint1,joint2\n0.2,0.5\n1.0,1.2\n0.2,0.5\n1.0,1.2\n0.2,0.5\n")
    argv = ["program", "planar_2r", str(prog), "--workers", "0", "--no-collision", "--quiet"]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "move 1 failed: RuntimeError: solver exploded (and its 1 repeat)" in err
    assert "move 3" not in err


def test_resumed_repeats_name_the_first_move(robot, monkeypatch, tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    """A journal line's ``same_as`` is what it was copied from when written: after a lost
    line the program's records, and the failure report, still name the first move."""
    mod = sys.modules["ptpopt.program.worker"]
    real = mod.optimize

    def refused(rb, q0, q1, **kw):  # type: ignore[no-untyped-def]
        if q0[0] == 0.2 and q1[0] == 1.0:  # A -> B: a bad move, kept on resume
            raise InvalidInputError("A to B refused")
        return real(rb, q0, q1, **kw)

    monkeypatch.setattr(mod, "optimize", refused)
    prog, out = tmp_path / "p.csv", tmp_path / "m.jsonl"
    prog.write_text("joint1,joint2\n0.2,0.5\n1.0,1.2\n0.2,0.5\n1.0,1.2\n0.3,0.1\n")  # A B A B C
    argv = ["program", "planar_2r", str(prog), "--workers", "0", "--no-collision", "--quiet",
            "--out", str(out)]  # fmt: skip
    assert main(argv) == 1
    kept = [x for x in out.read_text().splitlines() if json.loads(x)["index"] != 0]
    out.write_text("".join(f"{x}\n" for x in kept))  # move 0's line lost, its repeat's kept
    capsys.readouterr()
    assert main(argv) == 1
    assert "move 0 failed: InvalidInputError: A to B refused (and its 1 repeat)" in (
        capsys.readouterr().err
    )
    res = optimize_program(robot, prog, executor="inline", out=out, **OPTS)
    assert [m.get("same_as") for m in res.moves] == [None, None, [0, "move"], None]
    assert not res.moves[0]["success"] and res.moves[0]["message"] == res.moves[2]["message"]


def test_outputs_of_a_resumed_cyclic_program_solve_each_move_once(monkeypatch, tmp_path) -> None:  # type: ignore[no-untyped-def]
    prog, out, csvp = tmp_path / "p.csv", tmp_path / "m.jsonl", tmp_path / "t.csv"
    prog.write_text(
        "joint1,joint2\n0.2,0.5\n1.0,1.2\n0.2,0.5\n1.0,1.2\n0.2,0.5\n"
    )  # 4 moves, 2 distinct
    argv = ["program", "planar_2r", str(prog), "--workers", "0", "--no-collision", "--quiet",
            "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    calls = _counted_optimize(monkeypatch)
    assert main([*argv, "--csv", str(csvp), "--dt", "0.01"]) == 0  # resumed: the CSV re-solves
    assert sorted(c[:2] for c in calls) == [(tuple(W[0]), tuple(W[1])), (tuple(W[1]), tuple(W[0]))]
    assert sum(r.startswith("optimal") for r in csvp.read_text().splitlines()) > 4


def test_cycle_time_beats_both_baselines(robot) -> None:  # type: ignore[no-untyped-def]
    t_min = sum(read_program(robot, W).min_duration)
    res = optimize_program(robot, W, executor="inline", cycle_time=1.25 * t_min, **OPTS)
    s = res.summary
    assert s["cycle_time"] == pytest.approx(1.25 * t_min, rel=1e-9)
    for b in s["baselines"].values():
        assert s["energy_opt_total"] <= b["energy_opt_total"] <= b["energy_ref_total"]
    assert set(s["baselines"]) == {"dwell_at_end", "uniform_override"}
    with pytest.raises(InvalidInputError, match="below the program's minimum"):
        optimize_program(robot, W, executor="inline", cycle_time=0.9 * t_min, **OPTS)


def test_executors_give_bit_identical_results(robot, inline) -> None:  # type: ignore[no-untyped-def]
    pool = optimize_program(robot, W, workers=2, dwell=0.1, **OPTS)
    one = optimize_program(robot, W, workers=1, dwell=0.1, **OPTS)
    for other in (pool, one):
        assert [m["energy_opt"] for m in other.moves] == [m["energy_opt"] for m in inline.moves]
        assert [m["energy_ref"] for m in other.moves] == [m["energy_ref"] for m in inline.moves]
        assert other.summary["energy_opt_total"] == inline.summary["energy_opt_total"]
    assert len({m["worker"] for m in pool.moves}) >= 1


def test_dask_local_cluster(robot, inline) -> None:  # type: ignore[no-untyped-def]
    distributed = require("distributed")  # the test extra installs it; CI must not skip
    with (
        distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                 host="127.0.0.1", dashboard_address=None) as cluster,
        distributed.Client(cluster) as client,
    ):  # fmt: skip
        res = optimize_program(robot, W, executor=client.get_executor(), dwell=0.1, **OPTS)
    assert [m["energy_opt"] for m in res.moves] == [m["energy_opt"] for m in inline.moves]
    assert all(m["worker"] != os.getpid() for m in res.moves)


FORK_SCRIPT = textwrap.dedent(
    """
    import multiprocessing as mp, sys
    from concurrent.futures import ProcessPoolExecutor
    import ptpopt
    from ptpopt.program import optimize_program
    W = [[0.2, 0.5], [1.0, 1.2], [0.3, 0.1]]

    def job(_):
        r = ptpopt.load_robot("planar_2r")
        return ptpopt.optimize(r, W[0], W[1], collision=False).energy_opt

    if __name__ == "__main__":
        robot = ptpopt.load_robot("planar_2r")
        ptpopt.optimize(robot, W[0], W[1], collision=False)  # starts the RNEA thread team
        if sys.argv[1] == "fork":
            with ProcessPoolExecutor(2, mp_context=mp.get_context("fork")) as ex:
                print(list(ex.map(job, range(2))))
        else:
            print(optimize_program(robot, W, workers=2, collision=False).energy_opt_total)
    """
)


def _run_with_timeout(args: list[str], timeout: float) -> subprocess.CompletedProcess | None:
    p = subprocess.Popen(args, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         start_new_session=True, text=True)  # fmt: skip
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)  # the hung pool's workers too
        p.communicate()
        return None
    return subprocess.CompletedProcess(args, p.returncode, out, err)


@pytest.mark.slow
def test_fork_pool_hangs_and_the_program_pool_does_not(tmp_path) -> None:
    script = tmp_path / "fork.py"
    script.write_text(FORK_SCRIPT)
    ok = _run_with_timeout([sys.executable, str(script), "library"], 60)
    assert ok is not None and ok.returncode == 0, ok and ok.stderr
    assert float(ok.stdout.strip()) > 0
    hung = _run_with_timeout([sys.executable, str(script), "fork"], 10)
    if hung is not None:  # pragma: no cover - a Pinocchio without OpenMP does not hang
        pytest.skip(f"the fork pool did not hang here (rc {hung.returncode})")


def test_resume_after_a_killed_run(tmp_path) -> None:
    prog = tmp_path / "p.csv"
    rows = "0.2,0.5\n1.0,1.2\n0.3,0.1\n-0.5,0.8\n0.4,0.4\n1.1,-0.3\n0.0,0.9\n-0.4,0.2\n"
    prog.write_text("joint1,joint2\n" + rows)  # 7 moves
    out = tmp_path / "m.jsonl"
    cmd = [sys.executable, "-m", "ptpopt", "program", "planar_2r", str(prog), "--workers", "0",
           "--no-collision", "--out", str(out), "--quiet"]  # fmt: skip
    p = subprocess.Popen(cmd, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and p.poll() is None:
        if out.exists() and len(out.read_text().splitlines()) >= 2:
            break
        time.sleep(0.02)
    p.kill()
    p.wait()
    before = out.read_text().splitlines()
    assert len(before) >= 2
    if len(before) == 7:  # (a loaded machine: the run finished first) drop what was in flight
        before = before[:3]
        out.write_text("".join(f"{x}\n" for x in before))
    with open(out, "a") as fh:
        fh.write('{"index": 3, "key": "trunc')  # a line cut off by the kill
    done = subprocess.run(cmd, env=_env(), capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    after = out.read_text().splitlines()
    assert after[: len(before)] == before  # finished moves were kept, not redone
    recs = [json.loads(x) for x in after]
    assert sorted(r["index"] for r in recs) == list(range(7))
    again = subprocess.run(cmd, env=_env(), capture_output=True, text=True, timeout=120)
    assert again.returncode == 0 and out.read_text().splitlines() == after  # nothing to redo


def test_cli_program_outputs(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    prog = tmp_path / "p.csv"
    prog.write_text("joint1,joint2,dwell\n0.2,0.5,0.1\n1.0,1.2,\n0.3,0.1,0.2\n")
    js, csvp, out = tmp_path / "s.json", tmp_path / "t.csv", tmp_path / "m.jsonl"
    args = ["--out", str(out), "--json", str(js), "--csv", str(csvp), "--dt", "0.01"]
    rc = main(["program", "planar_2r", str(prog), "--workers", "0", "--no-collision", *args])
    assert rc == 0
    s = json.loads(js.read_text())
    for key in ("moves", "cycle_time", "energy_ref_total", "energy_opt_total"):
        assert key in s
    for line in out.read_text().splitlines():
        rec = json.loads(line)
        for key in ("index", "duration", "min_duration", "energy_ref", "energy_opt",
                    "status", "success", "message"):  # fmt: skip
            assert key in rec
    rows = csvp.read_text().splitlines()
    assert rows[0].split(",")[:3] == ["law", "t", "q_joint1"]
    t_opt = [float(r.split(",")[1]) for r in rows[1:] if r.startswith("optimal")]
    assert t_opt[0] == 0 and np.all(np.diff(t_opt) > 0)
    assert t_opt[-1] == pytest.approx(s["cycle_time"], abs=1e-9)
    capsys.readouterr()
    prog.write_text("joint1,joint2\n0.2,0.5\n1.0,1.2\n0.2,0.5\n1.0,1.2\n")  # A B A B
    assert main(["program", "planar_2r", str(prog), "--workers", "0", "--no-collision"]) == 0
    assert "3 moves, 1 of them repeats (copied, not run again)" in capsys.readouterr().out
    prog.write_text("joint1,joint9\n0,0\n1,1\n")
    assert main(["program", "planar_2r", str(prog), "--workers", "0"]) == 2
    assert "column 'joint9': unknown joint" in capsys.readouterr().err


def test_plain_progress_lines(robot, capsys) -> None:  # type: ignore[no-untyped-def]
    optimize_program(robot, W[:2], executor="inline", progress="plain", **OPTS)
    err = capsys.readouterr().err
    assert "moves 1/1: move 0" in err and "ETA" in err


def test_a_killed_worker_is_retried(robot, inline) -> None:  # type: ignore[no-untyped-def]
    import threading

    from ptpopt.program import RobotSpec, local_pool
    from ptpopt.program.engine import run_tasks
    from ptpopt.program.worker import MoveTask

    spec = RobotSpec.of(robot)
    tasks = [
        MoveTask(k, tuple(W[k]), tuple(W[k + 1]), m["duration"], m["min_duration"], OPTS, spec)
        for k, m in enumerate(inline.moves)
    ]
    pool, made = local_pool(spec, 2), []
    got: dict[int, dict] = {}
    th = threading.Thread(
        target=run_tasks,
        args=(tasks, pool, lambda rec, res: got.setdefault(rec["index"], rec)),
        kwargs={"remake": lambda: made.append(local_pool(spec, 2)) or made[-1]},
    )
    th.start()
    deadline = time.monotonic() + 30
    while not pool._processes and time.monotonic() < deadline:  # the workers start
        time.sleep(0.01)
    os.kill(next(iter(pool._processes)), signal.SIGKILL)
    th.join(120)
    for p in [pool, *made]:
        p.shutdown()
    assert made, "the broken pool was not replaced"
    assert [got[k]["energy_opt"] for k in range(2)] == [m["energy_opt"] for m in inline.moves]


def test_tqdm_progress(capsys) -> None:  # type: ignore[no-untyped-def]
    import io

    from ptpopt.program.progress import Progress

    buf = io.StringIO()
    p = Progress(2, "tqdm", stream=buf)
    for k in range(2):
        p.update({"index": k, "duration": 1.0, "energy_opt": 1.0})
    p.close()
    assert "2/2" in buf.getvalue()
    assert Progress(2, True, stream=io.StringIO()).mode == "plain"  # not a terminal
    q = Progress(1, None, stream=buf)
    q.update({"index": 0, "duration": 1.0})
    assert q.mode == "none"


def test_a_move_in_an_uninitialised_worker_runs_with_one_blas_thread(robot, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """Dask's workers get no initializer: each move holds BLAS to one thread itself."""
    import contextlib
    import importlib

    from ptpopt.problem import build_problem
    from ptpopt.program import RobotSpec
    from ptpopt.program.worker import MoveTask, solve_move

    entered: list[int] = []

    @contextlib.contextmanager
    def spy():  # type: ignore[no-untyped-def]
        entered.append(1)
        yield

    worker = importlib.import_module("ptpopt.program.worker")
    monkeypatch.setattr(worker, "single_threaded_blas", spy)
    spec = RobotSpec.of(robot)
    T = build_problem(robot, np.array(W[0]), np.array(W[1])).duration
    for threads, expect in ((1, 1), (None, 0)):
        entered.clear()
        task = MoveTask(0, tuple(W[0]), tuple(W[1]), T, T, OPTS, spec, threads)
        rec, res = solve_move(task, robot)
        assert rec["success"] and res is not None and len(entered) == expect


def test_a_worker_takes_the_clients_choice_of_compiled_loops(robot, monkeypatch) -> None:
    """A move task carries the client's ``PTPOPT_JIT``; the worker runs with it, whatever
    its own environment says (a Dask worker started elsewhere)."""
    import importlib

    from ptpopt.problem import build_problem
    from ptpopt.program import RobotSpec
    from ptpopt.program.engine import InlineExecutor
    from ptpopt.program.worker import MoveTask

    seen = []
    worker = importlib.import_module("ptpopt.program.worker")
    real = worker.optimize

    from ptpopt._jit import setting

    def spy(*args, **kwargs):
        seen.append(setting())
        return real(*args, **kwargs)

    monkeypatch.setattr(worker, "optimize", spy)
    monkeypatch.setenv("PTPOPT_JIT", "0")
    spec = RobotSpec.of(robot)
    T = build_problem(robot, np.array(W[0]), np.array(W[1])).duration
    task = MoveTask(0, tuple(W[0]), tuple(W[1]), T, T, OPTS, spec, 1, "move", "1")
    rec, _ = worker.solve_move(task, robot)
    assert rec["success"] and seen == ["1"]
    run = importlib.import_module("ptpopt.program.run")
    made = []

    def recording(*args, **kwargs):
        made.append(MoveTask(*args, **kwargs))
        return made[-1]

    monkeypatch.setattr(run, "MoveTask", recording)
    for client in ("0", "1"):
        monkeypatch.setenv("PTPOPT_JIT", client)
        seen.clear()
        made.clear()
        optimize_program(robot, W[:2], executor=InlineExecutor(), **OPTS)
        assert seen == [client] and [t.jit for t in made] == [client]


def test_a_move_run_in_the_callers_process_leaves_its_environment_alone(robot, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """An inline or thread-pool executor runs moves in the user's process: a task's threads
    and compiled-loop choice hold for its own call, in its own thread, and end with it."""
    import importlib
    import threading

    from ptpopt._jit import setting
    from ptpopt._threads import process_team_size, team_size
    from ptpopt.problem import build_problem
    from ptpopt.program import RobotSpec
    from ptpopt.program.worker import MoveTask

    monkeypatch.delenv("PTPOPT_THREADS", raising=False)
    monkeypatch.setenv("PTPOPT_JIT", "1")
    before = dict(os.environ)
    worker = importlib.import_module("ptpopt.program.worker")
    real = worker.optimize
    seen, other = [], []

    def spy(*args, **kwargs):  # type: ignore[no-untyped-def]
        seen.append((team_size(), setting()))
        t = threading.Thread(target=lambda: other.append((team_size(), setting())))
        t.start()
        t.join()
        return real(*args, **kwargs)

    monkeypatch.setattr(worker, "optimize", spy)
    T = build_problem(robot, np.array(W[0]), np.array(W[1])).duration
    task = MoveTask(0, tuple(W[0]), tuple(W[1]), T, T, OPTS, RobotSpec.of(robot), 1, "move", "0")
    rec, _ = worker.solve_move(task, robot)
    assert rec["success"] and seen == [(1, "0")]
    assert other == [(process_team_size(), "1")]  # another thread saw the process's own
    assert dict(os.environ) == before and setting() == "1" and team_size() == process_team_size()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's allocator")
def test_a_worker_keeps_its_arrays_on_the_heap_where_dask_asks_for_trimming() -> None:
    """Dask's nanny sets MALLOC_TRIM_THRESHOLD_, which turns every 1 MB array into an
    mmap whose pages fault in again (measured 10 % more CPU per move); a tuned worker
    reuses the heap, and still gives the memory back after each move."""
    code = textwrap.dedent(
        """
        import resource
        import numpy as np
        from ptpopt.program.worker import release_memory, tune_allocator

        def faults():
            r0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
            for _ in range(200):
                a = np.ones(1 << 17)  # 1 MiB, written
                del a
            return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - r0

        before = faults()
        tuned = tune_allocator()
        faults()
        after = faults()
        release_memory()
        print(before, tuned, after, tune_allocator())
        """
    )
    env = {**os.environ, "MALLOC_TRIM_THRESHOLD_": "65536"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, timeout=120, check=True).stdout.split()  # fmt: skip
    before, tuned, after, again = int(out[0]), out[1], int(out[2]), out[3]
    assert tuned == "True" and again == "True"  # once per process, idempotent
    assert before > 200 * 128  # each 256-page array faulted in again
    assert after < 1000  # the heap is reused


@pytest.mark.parametrize(
    "given, words",
    [
        ({"grid": (4, 3)}, "grid (grid: give law_options=DoubleTrapezoidOptions(...))"),
        ({"maxiter": 3, "bogus": 1}, "bogus, maxiter (maxiter: give law_options="),
        ({"bogus": 1}, "ptpopt.optimize: bogus"),
    ],
)
def test_an_unknown_optimize_option_is_refused_before_any_move(robot, given, words) -> None:  # type: ignore[no-untyped-def]
    # before, every move failed in its worker with a TypeError and the program "succeeded"
    with pytest.raises(InvalidInputError, match="unknown option") as err:
        optimize_program(robot, [[-0.68, 1.91], [1.07, 1.32]], **given)
    assert words in str(err.value)
