"""The registry of law families: each law name maps to its solver and its options type.

qpsolvers' ``available_solvers`` pattern: :func:`ptpopt.optimize` looks the
law up here and hands the prepared :class:`~.run.Run` to its solver, which
returns a :class:`~.result.Candidate`; no solver calls back into
:func:`ptpopt.optimize` or builds a :class:`~.result.Result`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from ..exceptions import InvalidInputError
from . import double_trapezoid, piecewise_linear
from .result import Candidate
from .run import Run


@dataclass(frozen=True)
class LawSolver:
    """One law family.

    Attributes:
        name: The ``law=`` string.
        description: One line for :func:`ptpopt.available_laws` and the CLI.
        solve: ``solve(run, options) -> Candidate``: the search, on a run whose
            reference passed :func:`~.run.check_reference`.
        options_type: The frozen dataclass of the law's own options. It has
            ``resolved(problem)`` (the options with the defaults that depend
            on the problem filled in), ``planner`` (the
            :class:`~.double_trapezoid.DoubleTrapezoidOptions` of the
            double-trapezoid search it uses or starts from) and
            ``recorded()`` (its own entries of :attr:`~.result.Result.options`).
        not_run: Entries of :attr:`~.result.Result.options` when the search
            did not run (the reference is invalid).
    """

    name: str
    description: str
    solve: Callable[[Run, Any], Candidate]
    options_type: type
    not_run: Mapping[str, Any] = field(default_factory=dict)


SOLVERS: dict[str, LawSolver] = {
    "double-trapezoid": LawSolver(
        "double-trapezoid",
        "the paper's double trapezoidal law (Fig. 3), 2 parameters per joint",
        double_trapezoid.solve,
        double_trapezoid.DoubleTrapezoidOptions,
    ),
    "piecewise-linear": LawSolver(
        "piecewise-linear",
        "velocity piecewise linear between knots, zero displacement, "
        "optimised by SLSQP from the double-trapezoid optimum (started at the direct "
        "transcription's optimum where CasADi applies), or with search='fast' by the "
        "transcription alone (ptpopt.optimize.piecewise_linear.fast)",
        piecewise_linear.solve,
        piecewise_linear.PiecewiseLinearOptions,
        {"transcription_start_used": False, "fast_search_used": False},
    ),
}
"""Law name -> solver."""

LAWS = {name: s.description for name, s in SOLVERS.items()}
"""Registry of zero-displacement law families (name -> description)."""


def available_laws() -> dict[str, str]:
    """Names of the zero-displacement law families and what they are."""
    return dict(LAWS)


def get_solver(law: str) -> LawSolver:
    """The solver of ``law``.

    Raises:
        InvalidInputError: Unknown law (the message lists the available ones).
    """
    if law not in SOLVERS:
        raise InvalidInputError(f"unknown law {law!r}; available: {', '.join(LAWS)}")
    return SOLVERS[law]
