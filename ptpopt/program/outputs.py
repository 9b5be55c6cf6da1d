"""A program's outputs: the whole trajectory as CSV, the moves as an HTML replay."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import InvalidInputError
from ..model.robot import Robot
from ..outputs.replay import replay_html_cases
from ..outputs.writers import atomic_text
from .worker import MoveTask, solve_move

HTML_MAX_MOVES = 16
"""Moves shown side by side in ``--html`` (the first ones)."""


def move_results(robot: Robot, res: Any, options: dict[str, Any]) -> list[Any]:
    """The :class:`~ptpopt.Result` of every move; moves read back on resume are re-run here
    (once per distinct move: a repeat takes its first occurrence's)."""
    out: list[Any] = []
    done: dict[str, Any] = {}
    for rec, r in zip(res.moves, res.results):
        if r is None and rec.get("success"):
            task = MoveTask(rec["index"], tuple(rec["q_start"]), tuple(rec["q_goal"]),
                            rec["duration"], rec["min_duration"], options, None, None)  # fmt: skip
            if task.same_key not in done:
                done[task.same_key] = solve_move(task, robot)[1]
            r = done[task.same_key]
        out.append(r)
    return out


def _segments(robot: Robot, res: Any, results: list[Any], which: str) -> list[tuple]:
    """``(t0, trajectory or None, q, T)`` pieces of one pass: dwells, moves, the wait."""
    prog = res.program
    j_wait, wait = res.wait
    pieces, t = [], 0.0
    for j in range(len(prog.waypoints)):
        hold = float(prog.dwell[j]) + (wait if j == j_wait else 0.0)
        if hold > 0:
            pieces.append((t, None, prog.waypoints[j], hold))
            t += hold
        if j < prog.n_moves:
            r = results[j]
            if r is None:
                raise InvalidInputError(f"move {j} failed: no trajectory to write")
            traj = r.reference if which == "reference" else r.optimal
            pieces.append((t, traj, None, r.duration))
            t += r.duration
    return pieces


def write_program_csv(path: str | Path, robot: Robot, res: Any, results: list[Any],
                      dt: float = 1e-3) -> None:  # fmt: skip
    """The program's trajectory, in the columns of ``ptpopt optimize --csv``.

    ``law,t,q_<joint>...,v_<joint>...,a_<joint>...,tau_<joint>...``; the time
    runs through every dwell (the arm held still) and move of one pass.
    Written atomically, as every output (:mod:`ptpopt.outputs.writers`).
    """
    names = robot.joint_names
    header = ["law", "t"] + [f"{k}_{n}" for k in ("q", "v", "a", "tau") for n in names]
    with atomic_text(path, newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for label in ("reference", "optimal"):
            first = True
            for t0, traj, q_hold, T in _segments(robot, res, results, label):
                n = max(int(np.ceil(T / dt - 1e-9)), 1)
                ts = np.linspace(0.0, T, n + 1) if traj is None else traj.sample(dt)
                if traj is None:
                    q = np.tile(q_hold, (len(ts), 1))
                    v = a = np.zeros_like(q)
                else:
                    q, v, a = traj.at_time(ts)
                tau = robot.inverse_dynamics(q, v, a)
                start = 0 if first else 1  # the joint sample is the previous piece's last
                first = False
                for k in range(start, len(ts)):
                    w.writerow(
                        [label, repr(float(t0 + ts[k]))]
                        + [repr(float(x)) for x in np.concatenate([q[k], v[k], a[k], tau[k]])]
                    )


def write_program_html(path: str | Path, robot: Robot, res: Any, results: list[Any],
                       meshes: str = "auto") -> Path:  # fmt: skip
    """The first :data:`HTML_MAX_MOVES` moves side by side, reference vs optimal."""
    cases = [(f"move {k}", robot, r) for k, r in enumerate(results) if r is not None]
    cases = cases[:HTML_MAX_MOVES]
    if not cases:
        raise InvalidInputError("no move succeeded: nothing to replay")
    return replay_html_cases(cases, path, title="ptpopt program", meshes=meshes)
