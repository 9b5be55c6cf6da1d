"""``optimize_program``: every move of a program, its slack, on any executor."""

from __future__ import annotations

import inspect
import math
import warnings
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._jit import setting
from ..energy import PAPER_MODEL
from ..exceptions import InvalidInputError, PtpoptError
from ..model.loader import load_robot
from ..model.robot import Robot
from ..optimize import optimize
from .engine import InlineExecutor, local_pool, run_tasks, stop_workers
from .journal import Journal
from .parse import Program, read_program
from .progress import Progress
from .slack import FACTORS, allocate, holding_power
from .worker import MoveTask, RobotSpec, repeat_record, same_robot

OPTIMIZE_KEYWORDS = frozenset(inspect.signature(optimize).parameters) - {"robot"}
"""The keywords a program passes on to :func:`ptpopt.optimize` for every move."""

SEARCH_FIELDS = ("grid", "sweeps", "polish_starts", "maxiter")
"""0.1's ``optimize()`` keywords that are fields of ``DoubleTrapezoidOptions`` now."""


@dataclass
class ProgramResult:
    """The optimised program.

    Attributes:
        program: The validated :class:`~ptpopt.program.Program`.
        moves: One record per move (as written to ``--out``), by index.
        results: The :class:`~ptpopt.Result` of each move (``None`` when it
            failed or was read back from ``--out`` on resume).
        durations: ``T`` of each move in [s].
        wait: Seconds waited beyond the dwells, and at which waypoint.
        summary: The JSON summary (``--json``).
        redone: Journal records (``out``) that failed their checksum and were
            run again.
    """

    program: Program
    moves: list[dict[str, Any]]
    results: list[Any]
    durations: np.ndarray
    wait: tuple[int, float]
    summary: dict[str, Any] = field(default_factory=dict)
    redone: int = 0

    @property
    def energy_opt_total(self) -> float:
        """Moves plus holding energy of the optimised program [J]."""
        return float(self.summary["energy_opt_total"])

    @property
    def energy_ref_total(self) -> float:
        """Moves plus holding energy with the reference moves [J]."""
        return float(self.summary["energy_ref_total"])

    @property
    def success(self) -> bool:
        """Whether every move succeeded."""
        return all(m.get("success") for m in self.moves)


class _Runner:
    """Tasks -> records through the executor, the journal and the progress."""

    def __init__(self, executor: Executor, remake: Any, journal: Journal, progress: Progress):
        self.executor, self.remake, self.journal, self.progress = (
            executor,
            remake,
            journal,
            progress,
        )
        self.results: dict[str, Any] = {}

    def run(self, tasks: list[MoveTask]) -> dict[str, dict[str, Any]]:
        """Records of ``tasks`` by key: from the journal, or run once per distinct move.

        Tasks with the same inputs (:attr:`MoveTask.same_key`: a cyclic
        program's repeats) run once; the others get a copy of its record
        (:func:`repeat_record`) when it finishes, journaled at once like it.
        """
        out = {t.key: self.journal.done[t.key] for t in tasks if t.key in self.journal.done}
        for rec in out.values():
            self.progress.update(rec)
        known = {t.same_key: out[t.key] for t in tasks if t.key in out}
        groups: dict[str, list[MoveTask]] = {}
        for t in tasks:
            if t.key not in out:
                groups.setdefault(t.same_key, []).append(t)
        first = {g[0].key: g for g in groups.values()}

        def done(rec: dict[str, Any], res: Any) -> None:
            for t in first[rec["key"]]:
                r = rec if t.key == rec["key"] else repeat_record(rec, t)
                self.journal.write(r)
                out[t.key] = r
                self.results[t.key] = res
                self.progress.update(r)

        for same, group in list(groups.items()):
            rec = known.get(same)
            if rec is not None:  # journaled at another place (resumed): the same record
                for t in group:
                    r = repeat_record(rec, t)
                    self.journal.write(r)
                    out[t.key] = r
                    self.progress.update(r)
                del groups[same]
                del first[group[0].key]
        todo = [g[0] for g in groups.values()]
        if todo:
            self.executor = run_tasks(todo, self.executor, done, remake=self.remake)
        return out


def _executor(executor: Any, spec: RobotSpec | None, robot: Robot, workers: Any) -> tuple:
    """``(executor, remake, owned, threads)``."""
    if executor in ("inline", "serial"):
        return InlineExecutor(), None, False, None
    try:
        reloadable = spec is not None and same_robot(robot, spec.load())
    except PtpoptError:  # e.g. a temporary URDF that is gone
        reloadable = False
    if not reloadable:
        if executor is None:
            warnings.warn(
                "the robot cannot be reloaded from its source in a worker "
                "(loaded from a string or changed); running in this process",
                stacklevel=3,
            )
            return InlineExecutor(), None, False, None
        raise InvalidInputError("the robot cannot be reloaded from its source in a worker")
    if executor is None:
        return local_pool(spec, workers), (lambda: local_pool(spec, workers)), True, 1
    if not isinstance(executor, Executor):
        raise InvalidInputError(f"executor must be a concurrent.futures.Executor, got {executor!r}")
    return executor, None, False, 1


def _check_optimize_options(options: dict[str, Any]) -> None:
    """Refuse what :func:`ptpopt.optimize` would refuse on every move, before the first."""
    for bad in ("q_start", "q_goal"):
        if bad in options:
            raise InvalidInputError(f"{bad} is given by the program's waypoints")
    unknown = sorted(set(options) - OPTIMIZE_KEYWORDS)
    if unknown:
        moved = [k for k in unknown if k in SEARCH_FIELDS]
        hint = f" ({', '.join(moved)}: give law_options=DoubleTrapezoidOptions(...))"
        raise InvalidInputError(
            f"unknown option(s) of ptpopt.optimize: {', '.join(unknown)}" + (hint if moved else "")
        )


def optimize_program(
    robot: Robot | str,
    waypoints: Any,
    *,
    dwell: Any = None,
    duration: Any = None,
    cycle_time: float | None = None,
    executor: Any = None,
    progress: Any = None,
    out: str | Path | None = None,
    workers: int | None = None,
    brakes: bool = False,
    robot_spec: RobotSpec | None = None,
    **optimize_options: Any,
) -> ProgramResult:
    """Optimise every move of a robot program; with ``cycle_time``, share out its slack.

    Args:
        robot: The robot, or a bundled name / URDF path.
        waypoints: A program CSV file (see :mod:`ptpopt.program.parse`) or
            an array ``(n_waypoints, n_joints)``.
        dwell: Seconds waited at each waypoint (one number or one per
            waypoint), overriding the file.
        duration: Seconds for each move (one number or one per move,
            ``None`` for the minimum), overriding the file.
        cycle_time: One pass of the program (moves plus dwells) takes this
            long [s]: the slack goes to the moves (without an explicit
            duration) and to waiting where that costs least energy.
        executor: ``None`` (a local spawn-started process pool of
            ``workers``), ``"inline"`` (this process), or any
            :class:`concurrent.futures.Executor` (Dask's
            ``Client.get_executor()``, a Ray pool...).
        progress: ``None`` (quiet), ``True``/``"auto"``, ``"plain"``,
            ``"tqdm"``, or a callable ``f(done, total, record)``.
        out: JSON Lines file of the moves, written as each finishes; an
            existing file is resumed (moves whose inputs match are skipped).
        workers: Processes of the local pool (default: the usable cores).
        brakes: The brakes hold the arm while it waits (no holding energy).
        robot_spec: How workers load the robot (default: from the robot's
            source file and drives).
        **optimize_options: Passed to :func:`ptpopt.optimize` for every move.

    Returns:
        The :class:`ProgramResult`.

    Raises:
        ProgramError: Bad rows (before any optimisation).
        InvalidInputError: Bad options, a cycle time below the program's minimum.
    """
    if isinstance(robot, (str, Path)):
        robot_spec = robot_spec or RobotSpec(str(robot), (0.0, 0.0, -9.81))
        robot = load_robot(str(robot))
    _check_optimize_options(optimize_options)
    _check_numbers(workers, cycle_time)
    prog = read_program(robot, waypoints, dwell=dwell, duration=duration, **optimize_options)
    model = optimize_options.get("energy_model", PAPER_MODEL)
    power = np.zeros(len(prog.waypoints)) if brakes else holding_power(robot, prog.waypoints, model)
    spec = robot_spec if robot_spec is not None else RobotSpec.of(robot)
    ex, remake, owned, threads = _executor(executor, spec, robot, workers)
    opts = dict(optimize_options)
    jit = setting()  # the workers take the client's choice of compiled loops

    def task(k: int, T: float, tag: str = "move") -> MoveTask:
        q0, q1 = tuple(prog.waypoints[k].tolist()), tuple(prog.waypoints[k + 1].tolist())
        T0 = float(prog.min_duration[k])
        return MoveTask(k, q0, q1, float(T), T0, opts, spec, threads, tag, jit)

    runner = _Runner(ex, remake, Journal(None, set()), Progress(0))
    failed = True
    try:
        plan = _plan(prog, cycle_time, power, task, out, runner, progress)
        journal = Journal(out, {t.key for t in plan["tasks"]})
        with journal:
            for k, key in plan["reused"].items():  # a move that ends on a curve sample
                t = plan["tasks"][k]
                runner.results[t.key] = runner.results.get(key)
                if t.key not in journal.done:
                    rec = {**plan["curves"][key], "key": t.key, "tag": t.tag}
                    journal.write(rec)
                    journal.done[t.key] = rec
            runner.journal = journal
            runner.progress = Progress(len(plan["tasks"]), progress)
            recs = runner.run(plan["tasks"])
            runner.progress.close()
        redone = journal.redone + plan["redone"]
        failed = False
    finally:
        if owned:  # interrupted: do not wait for the moves in flight
            runner.executor.shutdown(wait=not failed, cancel_futures=failed)
            if failed:
                stop_workers(runner.executor)
    moves = _provenance(plan["tasks"], [recs[t.key] for t in plan["tasks"]])
    results = [runner.results.get(t.key) for t in plan["tasks"]]
    res = ProgramResult(prog, moves, results, plan["durations"], plan["wait"], redone=redone)
    # moves with the same inputs (start, goal, T, options) are one move, run once
    distinct = len({t.same_key for t in plan["tasks"]})
    res.summary = _summary(robot, prog, res, power, cycle_time, brakes, plan.get("baselines"),
                           distinct)  # fmt: skip
    return res


def _provenance(tasks: list[MoveTask], recs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The program's records with ``same_as`` naming the first earlier move of the same inputs.

    A journal line says what its record was copied from when it was written;
    after a resume (a lost line, an edited program) that can be another move,
    or none. The returned records say it of this program: the first move of
    each set of equal inputs has no ``same_as``, every later one names it.
    """
    first: dict[str, MoveTask] = {}
    out = []
    for t, rec in zip(tasks, recs):
        f = first.setdefault(t.same_key, t)
        clean = {k: v for k, v in rec.items() if k != "same_as"}
        out.append(clean if f is t else {**clean, "same_as": [f.index, f.tag]})
    return out


def _check_numbers(workers: Any, cycle_time: Any) -> None:
    """:class:`InvalidInputError` for a bad ``workers`` or ``cycle_time``."""
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1
    ):
        raise InvalidInputError(f"workers must be a number of processes >= 1, got {workers!r}")
    if cycle_time is not None and not (
        isinstance(cycle_time, (int, float, np.floating))
        and not isinstance(cycle_time, bool)
        and math.isfinite(cycle_time)
        and cycle_time > 0
    ):
        raise InvalidInputError(f"cycle_time must be a finite time > 0 s, got {cycle_time!r}")


def curves_path(out: str | Path | None) -> Path | None:
    """Where the energy-versus-duration samples of a ``cycle_time`` run are journaled."""
    if out is None:
        return None
    p = Path(out)
    return p.with_name(p.name.removesuffix(".jsonl") + ".curves.jsonl")


def _plan(prog: Program, cycle_time: Any, power: np.ndarray, task: Any, out: Any,
          runner: _Runner, progress: Any) -> dict[str, Any]:  # fmt: skip
    """The moves' durations (the slack shared out with ``cycle_time``) and their tasks."""
    n = prog.n_moves
    asked = [prog.move_duration(k) for k in range(n)]
    durations = np.array(
        [a if a is not None else prog.min_duration[k] for k, a in enumerate(asked)]
    )
    plan: dict[str, Any] = {"wait": (n, 0.0), "reused": {}, "redone": 0}
    if cycle_time is not None:
        C = float(cycle_time)
        free = [k for k in range(n) if asked[k] is None]
        fixed = float(sum(a for a in asked if a is not None))
        least = fixed + float(prog.dwell.sum()) + float(prog.min_duration[free].sum())
        if not (math.isfinite(C) and least * (1 - 1e-9) <= C):
            raise InvalidInputError(
                f"cycle time {cycle_time} s is below the program's minimum {least:.6g} s "
                "(every move at its minimum, plus the dwells)"
            )
        slack = max(C - least, 0.0)
        s = (
            (C - fixed - float(prog.dwell.sum())) / float(prog.min_duration[free].sum())
            if free
            else 1.0
        )
        factors = sorted(set(FACTORS) | {s})
        ctasks = [task(k, f * prog.min_duration[k], f"curve:{f!r}") for k in free for f in factors]
        with Journal(curves_path(out), {t.key for t in ctasks}) as cj:
            runner.journal, runner.progress = cj, Progress(len(ctasks), progress, label="curves")
            crecs = runner.run(ctasks)
            runner.progress.close()
            plan["redone"] = cj.redone
        samples = {k: [] for k in free}
        for t in ctasks:
            r = crecs[t.key]
            if r.get("success") and r.get("energy_opt") is not None:
                samples[t.index].append((t.duration, r["energy_opt"], r["energy_ref"], t.key))
        free = [k for k in free if samples[k] and samples[k][0][0] == prog.min_duration[k]]
        j = int(np.argmin(power))
        alloc = allocate(
            [(np.array([p[0] for p in samples[k]]), np.array([p[1] for p in samples[k]]))
             for k in free], slack, float(power[j]))  # fmt: skip
        for m, k in enumerate(free):
            durations[k] = alloc.durations[m]
            for p in samples[k]:
                if p[0] == durations[k]:
                    plan["reused"][k] = p[3]
        used = float(durations.sum() + prog.dwell.sum())
        plan["wait"] = (j, max(C - used, 0.0))
        plan["baselines"] = _baselines(prog, samples, free, s, slack, power)
        plan["curves"] = crecs
    plan["tasks"] = [task(k, durations[k]) for k in range(n)]
    plan["durations"] = durations
    return plan


def _baselines(prog: Program, samples: dict, free: list[int], s: float, slack: float,
               power: np.ndarray) -> dict[str, Any]:  # fmt: skip
    """The free moves' part of the two baselines (the fixed moves are added later)."""
    at_min = [samples[k][0] for k in free]
    at_s = [next(p for p in samples[k] if abs(p[0] - s * prog.min_duration[k]) <= 1e-12 * p[0])
            if any(abs(p[0] - s * prog.min_duration[k]) <= 1e-12 * p[0] for p in samples[k])
            else None for k in free]  # fmt: skip
    return {
        "free": free,
        "dwell_at_end": {
            "opt": sum(p[1] for p in at_min), "ref": sum(p[2] for p in at_min),
            "wait": slack, "wait_energy": float(power[-1]) * slack,
        },
        "uniform_override": {
            "opt": sum(p[1] for p in at_s if p), "ref": sum(p[2] for p in at_s if p),
            "factor": s, "missing": sum(p is None for p in at_s), "wait": 0.0, "wait_energy": 0.0,
        },
    }  # fmt: skip


def _summary(robot: Robot, prog: Program, res: ProgramResult, power: np.ndarray,
             cycle_time: Any, brakes: bool, base: dict | None,
             distinct: int) -> dict[str, Any]:  # fmt: skip
    """The JSON summary of a program run."""
    ok = [m for m in res.moves if m.get("energy_opt") is not None]
    e_opt = float(sum(m["energy_opt"] for m in ok))
    e_ref = float(sum(m["energy_ref"] for m in ok))
    hold = float((power * prog.dwell).sum())
    j, w = res.wait
    wait_e = float(power[min(j, len(power) - 1)]) * w
    out: dict[str, Any] = {
        "robot": robot.name,
        "joint_names": list(robot.joint_names),
        "moves": prog.n_moves,
        "distinct_moves": distinct,
        "waypoints": len(prog.waypoints),
        "cycle_time": float(res.durations.sum() + prog.dwell.sum() + w),
        "cycle_time_requested": cycle_time,
        "min_cycle_time": float(prog.min_duration.sum() + prog.dwell.sum()),
        "energy_ref_total": e_ref + hold + wait_e,
        "energy_opt_total": e_opt + hold + wait_e,
        "energy_moves_ref": e_ref,
        "energy_moves_opt": e_opt,
        "energy_hold": hold + wait_e,
        "brakes": brakes,
        "wait": {"waypoint": j, "seconds": w},
        "durations": res.durations.tolist(),
        "dwell": prog.dwell.tolist(),
        "failed": [m["index"] for m in res.moves if not m.get("success")],
        "success": res.success,
    }
    if base is not None:
        fixed = [m for m in ok if m["index"] not in set(base["free"])]
        f_opt, f_ref = sum(m["energy_opt"] for m in fixed), sum(m["energy_ref"] for m in fixed)
        out["baselines"] = {}
        for name in ("dwell_at_end", "uniform_override"):
            b = base[name]
            extra = hold + b["wait_energy"]
            out["baselines"][name] = {
                "energy_opt_total": b["opt"] + f_opt + extra,
                "energy_ref_total": b["ref"] + f_ref + extra,
                **{k: v for k, v in b.items() if k not in ("opt", "ref")},
            }
        best = min(v["energy_opt_total"] for v in out["baselines"].values())
        out["saving_vs_best_baseline"] = best - out["energy_opt_total"]
    return out
