"""Program files: one waypoint per CSV row, checked row by row before any optimisation.

Columns are named after the robot's joints (radians, any order; a joint left
out keeps the value it has in the first row's absence: 0 clipped into its
limits; an empty cell keeps the previous row's value), plus the optional
``dwell`` (seconds the arm waits at the waypoint after arriving, default 0)
and ``duration`` (seconds allowed for the move *into* the waypoint, empty for
the minimum). The first row is the start.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import InvalidInputError
from ..model.robot import Robot
from ..problem import build_problem

SPECIAL = ("dwell", "duration")
"""Columns that are not joints."""

MAX_REPORTED = 20
"""Errors listed in one :class:`ProgramError` (the rest are counted)."""


class ProgramError(InvalidInputError):
    """A program file with bad rows; :attr:`errors` lists ``(row, column, what)``."""

    def __init__(self, source: str, errors: list[tuple[int, str, str]]) -> None:
        self.source = source
        self.errors = errors = sorted(errors, key=lambda e: e[0])
        lines = [
            f"{source}: row {r} (line {r + 1}), column {c!r}: {w}" if c else f"{source}: {w}"
            for r, c, w in errors[:MAX_REPORTED]
        ]
        if len(errors) > MAX_REPORTED:
            lines.append(f"... and {len(errors) - MAX_REPORTED} more")
        super().__init__("\n".join(lines))


@dataclass(frozen=True)
class Program:
    """A validated robot program.

    Attributes:
        waypoints: Joint values in [rad], shape ``(n_waypoints, n_joints)``.
        dwell: Seconds waited at each waypoint after arriving, ``(n_waypoints,)``.
        duration: Seconds allowed for the move into each waypoint, NaN for
            the minimum, ``(n_waypoints,)`` (entry 0 unused).
        min_duration: Shortest time of each move ``k`` (waypoint ``k`` to
            ``k + 1``), ``(n_waypoints - 1,)``.
        source: Where the program came from (for messages).
    """

    waypoints: np.ndarray
    dwell: np.ndarray
    duration: np.ndarray
    min_duration: np.ndarray
    source: str = "<program>"

    @property
    def n_moves(self) -> int:
        """Number of moves (waypoints minus one)."""
        return len(self.waypoints) - 1

    def move_duration(self, k: int) -> float | None:
        """The duration asked for move ``k``, or ``None`` for its minimum."""
        d = float(self.duration[k + 1])
        return None if math.isnan(d) else d


def _number(text: str, row: int, col: str, errors: list[tuple[int, str, str]]) -> float | None:
    try:
        x = float(text)
    except ValueError:
        errors.append((row, col, f"{text!r} is not a number"))
        return None
    if not math.isfinite(x):
        errors.append((row, col, f"{text!r} is not finite"))
        return None
    return x


def _check_columns(robot: Robot, header: Sequence[str], source: str) -> list[str]:
    names = [h.strip() for h in header]
    errors = []
    seen = set()
    for c in names:
        if c in seen:
            errors.append((0, c, "column given twice"))
        seen.add(c)
        if c not in SPECIAL and c not in robot.joint_names and c not in robot.locked:
            errors.append(
                (0, c, f"unknown joint; the robot's joints: {', '.join(robot.joint_names)}")
            )
    if not any(c in robot.joint_names for c in names):
        errors.append((0, "", "no column names a joint of the robot"))
    if errors:
        raise ProgramError(source, errors)
    return names


def _rows(robot: Robot, names: list[str], rows: list[list[str]], errors: list) -> tuple:
    """Waypoints, dwells, durations of the data rows (row numbers from 1)."""
    n = robot.n_joints
    prev = np.clip(np.zeros(n), robot.lower, robot.upper)
    wps, dwell, dur = [], [], []
    for r, cells in enumerate(rows, start=1):
        if len(cells) != len(names):
            errors.append((r, "", f"row {r}: {len(cells)} cells, the header has {len(names)}"))
            cells = (list(cells) + [""] * len(names))[: len(names)]
        q, d_w, d_t = prev.copy(), 0.0, math.nan
        for c, text in zip(names, cells):
            text = text.strip()
            if text == "":
                continue
            x = _number(text, r, c, errors)
            if x is None:
                continue
            if c == "dwell":
                d_w = x if x >= 0 else errors.append((r, c, f"dwell {x:g} s is negative")) or 0.0
            elif c == "duration":
                if r == 1:
                    errors.append((r, c, "the first row is the start: no move leads into it"))
                elif x <= 0:
                    errors.append((r, c, f"duration {x:g} s must be > 0"))
                else:
                    d_t = x
            elif c in robot.locked:
                if abs(x - robot.locked[c]) > 1e-9:
                    errors.append((r, c, f"locked joint at {robot.locked[c]:g} rad, got {x:g}"))
            else:
                k = robot.joint_index(c)
                if not robot.lower[k] - 1e-12 <= x <= robot.upper[k] + 1e-12:
                    errors.append(
                        (r, c, f"{x:g} rad is outside the joint limits "
                               f"[{robot.lower[k]:g}, {robot.upper[k]:g}]")
                    )  # fmt: skip
                q[k] = x
        wps.append(q)
        dwell.append(d_w)
        dur.append(d_t)
        prev = q
    return np.array(wps).reshape(-1, n), np.array(dwell), np.array(dur)


def _min_durations(
    robot: Robot, wps: np.ndarray, dur: np.ndarray, options: dict[str, Any], errors: list
) -> np.ndarray:
    out = np.full(max(len(wps) - 1, 0), math.nan)
    bad = {r for r, _, _ in errors}
    for k in range(len(wps) - 1):
        if k + 1 in bad or k + 2 in bad:
            continue
        try:
            t_min = build_problem(robot, wps[k], wps[k + 1], **options).duration
        except InvalidInputError as err:
            errors.append((k + 2, "", f"the move from row {k + 1} to row {k + 2}: {err}"))
            continue
        out[k] = t_min
        if not math.isnan(dur[k + 1]) and dur[k + 1] < t_min * (1 - 1e-9):
            errors.append(
                (k + 2, "duration", f"{dur[k + 1]:.6g} s is shorter than the move's "
                                    f"minimum {t_min:.6g} s")
            )  # fmt: skip
    return out


PROBLEM_OPTIONS = ("accel_fraction", "accel_time")
"""Options of :func:`ptpopt.optimize` that change a move's minimum duration."""


def read_program(
    robot: Robot,
    source: str | os.PathLike[str] | Sequence[Sequence[Any]] | np.ndarray,
    *,
    dwell: Any = None,
    duration: Any = None,
    **options: Any,
) -> Program:
    """Read and validate a program: a CSV path, or an array ``(n_waypoints, n_joints)``.

    Args:
        robot: The robot.
        source: The CSV file (see the module's docstring), or the waypoints.
        dwell: Seconds to wait at each waypoint (a number for all, or one per
            waypoint); overrides the file's ``dwell`` column.
        duration: Seconds for each move (a number for all, or one per move;
            ``None`` entries for the minimum); overrides the file's column.
        **options: ``accel_fraction`` / ``accel_time`` (others are ignored).

    Raises:
        ProgramError: Listing every bad row and column (unknown joint, not a
            number, outside the joint limits, a duration below the minimum).
    """
    errors: list[tuple[int, str, str]] = []
    if isinstance(source, (str, os.PathLike)):
        where = str(source)
        try:
            with open(Path(source), newline="") as fh:
                table = [row for row in csv.reader(fh) if any(c.strip() for c in row)]
        except OSError as err:
            raise InvalidInputError(f"cannot read program {where}: {err}") from None
        if not table:
            raise ProgramError(where, [(0, "", "empty file")])
        names = _check_columns(robot, table[0], where)
        wps, dw, du = _rows(robot, names, table[1:], errors)
    else:
        where = "<waypoints>"
        arr = np.asarray(source, dtype=float)
        if arr.ndim != 2 or arr.shape[1] != robot.n_joints:
            raise InvalidInputError(
                f"waypoints must have shape (n_waypoints, {robot.n_joints}), got {arr.shape}"
            )
        names = list(robot.joint_names)
        wps, dw, du = _rows(robot, names, [[repr(float(x)) for x in row] for row in arr], errors)
    if len(wps) < 2 and not errors:
        errors.append((0, "", f"a program needs at least 2 waypoints, got {len(wps)}"))
    if dwell is not None:
        dw = _per(dwell, len(wps), "dwell", "waypoint")
        if np.any(~np.isfinite(dw) | (dw < 0)):
            raise InvalidInputError(f"dwell must be finite and >= 0 s, got {dwell!r}")
    if duration is not None:
        du = np.concatenate([[math.nan], _per(duration, len(wps) - 1, "duration", "move")])
    opts = {k: options[k] for k in PROBLEM_OPTIONS if options.get(k) is not None}
    t_min = _min_durations(robot, wps, du, opts, errors)
    if errors:
        raise ProgramError(where, errors)
    return Program(wps, dw, du, t_min, where)


def _per(value: Any, n: int, what: str, each: str) -> np.ndarray:
    if np.ndim(value) == 0:
        return np.full(n, math.nan if value is None else float(value))
    vals = [math.nan if v is None else float(v) for v in value]
    if len(vals) != n:
        raise InvalidInputError(f"{what}: expected one value per {each} ({n}), got {len(vals)}")
    return np.array(vals)
