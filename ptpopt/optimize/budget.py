"""A wall-clock budget for a search (``max_time=``, ``--time-limit``).

:func:`time_limit` sets a deadline for the code it wraps; the searches'
inner loops call :func:`check` (the objective, its gradient and the
clearance constraints of every SLSQP call, and before and after each
transcription of the fast search), which raises :class:`OutOfTime` once the
deadline has passed; an IPOPT solve is given the time left as its
``max_wall_time`` (:func:`remaining`).
The search catches it and returns the best valid motion it has (the
double-trapezoid optimum when it was computed, else the reference) with
:attr:`~ptpopt.optimize.result.Status.TIME_LIMIT`. A deadline is checked
between evaluations, so a search stops within one evaluation of it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar

from ..exceptions import InvalidInputError

_DEADLINE: ContextVar[float | None] = ContextVar("ptpopt_deadline", default=None)


class OutOfTime(Exception):
    """The budget of :func:`time_limit` has run out (raised by :func:`check`)."""


def check_budget(seconds: object, name: str = "max_time") -> float | None:
    """``seconds`` as a float, or :class:`InvalidInputError` unless it is ``None`` or > 0."""
    if seconds is None:
        return None
    if (
        isinstance(seconds, bool)
        or not isinstance(seconds, (int, float))
        or not (math.isfinite(seconds) and seconds > 0)
    ):
        raise InvalidInputError(f"{name} must be a finite time > 0 s or None, got {seconds!r}")
    return float(seconds)


@contextmanager
def time_limit(seconds: float | None) -> Iterator[None]:
    """Run the block with a deadline ``seconds`` from now (``None``: no deadline)."""
    if seconds is None:
        yield
        return
    token = _DEADLINE.set(time.perf_counter() + seconds)
    try:
        yield
    finally:
        _DEADLINE.reset(token)


def remaining() -> float | None:
    """Seconds left before the current deadline (at least 0), ``None`` without one."""
    deadline = _DEADLINE.get()
    return None if deadline is None else max(deadline - time.perf_counter(), 0.0)


def check() -> None:
    """Raise :class:`OutOfTime` if the current deadline has passed."""
    deadline = _DEADLINE.get()
    if deadline is not None and time.perf_counter() > deadline:
        raise OutOfTime
