"""The options of ``law="piecewise-linear"``: knots, searches, budget."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...exceptions import InvalidInputError
from ..budget import check_budget
from ..double_trapezoid import DoubleTrapezoidOptions

MAX_KNOTS = 200
"""Most interior knots of the piecewise-linear law (``knots=`` / ``--knots``).

The searches' cost grows with the square of the knot count and more; a
larger count is almost certainly a typo (100000 ran for minutes)."""


DEFAULT_KNOTS = 16
"""Uniform interior knots of the default law.

Measured on the paper's four cases (``examples/05_richer.py``): share of the
bound-a saving captured with 8 / 12 / 16 / 20 uniform knots (plus the ramp,
reference and planner knots) was at worst 88 / 95 / 97 / 98 %, at about
0.3 / 0.4 / 0.5 / 0.8 s per case.
"""


FTOL = 1e-10
"""SLSQP's default tolerance on ``E / E_ref``. With exact gradients a looser
1e-7 stopped it after a few dozen iterations, 9 % above where 1e-10 ends on
the README's UR5 move (16.77 J against 15.33 J); the FD gradients' noise had
kept it going."""


SEARCHES = ("thorough", "fast")
"""The searches of :class:`PiecewiseLinearOptions`."""


FAST_MAX_TIME = 60.0
"""Default wall-clock budget [s] of ``search="fast"``, its hand-over included.

The fast search itself takes about 1 s on the bundled 6-7 joint arms; a
hand-over to the thorough search took over 150 s on a ur3 move."""


@dataclass(frozen=True)
class PiecewiseLinearOptions:
    """Options of ``law="piecewise-linear"`` (see :func:`ptpopt.optimize`).

    Attributes:
        knots: Uniform interior knots of the added laws (``Ta``, ``T - Ta``
            and the double-trapezoid optimum's breakpoints are added).
        reshape_bottleneck: Also add a law to the bottleneck joint(s), never
            exceeding their speed limit (bound variant ``"b"``'s setting).
        include_breakpoints: Put the double-trapezoid optimum's breakpoints
            among the knots, so the result is never worse than it.
        from_reference: Also start a search from the reference (besides the
            transcription's or the double-trapezoid optimum); measured to
            find the same energies on the paper's cases, at twice the time.
        slsqp_maxiter: Iteration limit of each SLSQP run.
        ftol: SLSQP's tolerance on the (relative) energy.
        transcription_start: Start SLSQP from the direct transcription's
            optimum (IPOPT with the exact Hessian on the uniform knots and
            ``Ta``, ``T - Ta``; :mod:`.start`)
            instead of the double-trapezoid optimum. ``None`` (default): where
            it applies (CasADi installed, the paper's energy model, no
            inductance); ``True``: an error where it does not apply (an
            IPOPT point that is not usable still falls back, as the message
            says); ``False``: never. ``Result.options["transcription_start_used"]``
            says whether the search started there.
        search: ``"thorough"`` (default): the double-trapezoid optimum, the
            transcription's start and SLSQP, never worse than the
            double-trapezoid optimum; ``"fast"``: the direct transcription
            from the reference alone, checked exactly, with the thorough
            search where it does not apply or fails a check
            (:mod:`.fast`;
            ``Result.options["fast_search_used"]`` says which returned).
            The fast search uses ``knots`` and ``reshape_bottleneck`` only
            (the others shape the thorough search).
        max_time: Wall-clock budget of the whole search in [s], a hand-over
            to the thorough search included (it starts once the reference
            has passed its checks); ``None`` (default): none for
            the thorough search, :data:`FAST_MAX_TIME` for the fast one.
            When it runs out, the best valid motion found by then (the
            double-trapezoid optimum if it was computed, else the reference)
            is returned with ``Status.TIME_LIMIT``
            (:mod:`ptpopt.optimize.budget`).
        planner: The options of the double-trapezoid search whose optimum
            the thorough search starts from (and never returns worse than).
    """

    knots: int = DEFAULT_KNOTS
    reshape_bottleneck: bool = False
    include_breakpoints: bool = True
    from_reference: bool = False
    slsqp_maxiter: int = 200
    ftol: float = FTOL
    transcription_start: bool | None = None
    search: str = "thorough"
    max_time: float | None = None
    planner: DoubleTrapezoidOptions = field(default_factory=DoubleTrapezoidOptions)

    def __post_init__(self) -> None:
        """Validate the knot count, the start and the search."""
        k = self.knots
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 0:
            raise InvalidInputError(f"knots must be an integer >= 0, got {k!r}")
        if k > MAX_KNOTS:
            raise InvalidInputError(f"knots must be at most {MAX_KNOTS}, got {k!r}")
        if self.transcription_start not in (None, True, False):
            raise InvalidInputError(
                f"transcription_start must be None, True or False, got {self.transcription_start!r}"
            )
        if self.search not in SEARCHES:
            raise InvalidInputError(
                f"search must be one of {', '.join(map(repr, SEARCHES))}, got {self.search!r}"
            )
        check_budget(self.max_time)
        if not isinstance(self.planner, DoubleTrapezoidOptions):
            raise InvalidInputError(
                f"planner must be a DoubleTrapezoidOptions, got {self.planner!r}"
            )
        if self.search == "fast" and self.transcription_start is False:
            raise InvalidInputError(
                "search='fast' is the transcription alone; transcription_start=False contradicts it"
            )

    def resolved(self, problem: Any) -> PiecewiseLinearOptions:
        """These options with the planner's defaults for ``problem`` filled in."""
        return dataclasses.replace(self, planner=self.planner.resolved(problem))

    def recorded(self) -> dict[str, Any]:
        """The law's own entries of :attr:`Result.options` (its planner's are recorded
        with the shared options, :meth:`DoubleTrapezoidOptions.search_recorded`)."""
        return {
            "law": "piecewise-linear",
            "knots": int(self.knots),
            "reshape_bottleneck": bool(self.reshape_bottleneck),
            "include_breakpoints": bool(self.include_breakpoints),
            "from_reference": bool(self.from_reference),
            "slsqp_maxiter": int(self.slsqp_maxiter),
            "ftol": float(self.ftol),
            "transcription_start": self.transcription_start,
            "max_time": self.max_time,
            "search": self.search,
        }
