r"""The solver of ``law="piecewise-linear"``: piecewise-linear added velocity (issue 7).

Onto every free joint ``k`` (optionally also onto the bottleneck) a
:class:`~ptpopt.laws.piecewise_linear.PiecewiseLinearLaw` is added:
a velocity that is linear between knots ``tau_j`` and zero at ``0`` and
``T``, with knot velocities ``w_k`` and zero displacement ``c^T w_k = 0``.
The knots are ``knots`` uniform interior points, the reference's breakpoints
``Ta`` and ``T - Ta``, and the breakpoints of the double-trapezoid optimum
(so that the paper's optimum is one point of the family):

.. math::

    \min_{w} E(w) \quad \text{s.t.} \quad c^\top w_k = 0,\;
    |v_{ref,k}(\tau_j) + w_{k,j}| \le \dot q_{lim,k},\;
    q_{min,k} \le q_{ref,k}(t) + d_k(t; w_k) \le q_{max,k}.

The executed velocity is piecewise linear with its breakpoints among the
knots, so the speed limits at the knots are the exact limits (linear
inequalities on ``w``); the position limits are linear in ``w`` at any time
and are imposed on a time grid, then checked exactly on the result.

Search. The equality is removed by writing ``w_k = N z_k`` with ``N`` an
orthonormal basis of ``c``'s complement. SLSQP (linear inequality
constraints) optimises all joints' ``z`` together with exact gradients
(:meth:`KnotObjective.gradient`). It starts from the direct transcription's
optimum on the uniform knots (:mod:`ptpopt.optimize.transcription_start`:
IPOPT with the exact Hessian, started at the double-trapezoid optimum) where
that applies, else from the double-trapezoid optimum (and, with
``from_reference``, also from the reference). SLSQP alone stays in the
double trapezoid's basin: on the Panda's move 0 of ``scripts/quality.py`` it
ends at 12.47 J where the transcription's start ends at 8.37 J (bound (a)
7.98 J). The result is never worse than the double-trapezoid optimum, whose
breakpoints are knots.

Fast search (``search="fast"``, :mod:`ptpopt.optimize.fast_search`): the
direct transcription on the uniform knots from the reference alone, checked
exactly; no double-trapezoid solve and no SLSQP, so not guaranteed below the
double-trapezoid optimum. Where it cannot give a result, this search runs.

Reshaping the bottleneck (``reshape_bottleneck=True``). The bottleneck is at
its speed limit only while cruising; the same law added to it can make it
faster in its accelerating and braking phases and (never faster than the
limit) slower while cruising, keeping ``T`` and the goal. This is the setting
of :func:`ptpopt.bound.energy_bound` variant ``"b"``.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import logging
import math
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.polynomial import legendre as L

from ...collision import clearance_issue
from ...constraints import has_drive_limits, scale_text
from ...energy import DEFAULT_NODES, PAPER_MODEL, DriveArrays, EnergyModel, piecewise_energy
from ...energy.gradient import differentiable, node_sensitivities
from ...energy.quadrature import quadrature
from ...exceptions import InvalidInputError, SolverUnavailableError
from ...laws import Trajectory
from ...laws.piecewise_linear import (
    piecewise_linear_basis,
    zero_displacement_basis,
)
from ...model.robot import Robot
from ...problem import SPEED_MARGIN, PTPProblem, velocity_zeros
from .. import double_trapezoid
from ..budget import OutOfTime, check, check_budget, time_limit
from ..clearance import SAMPLE_MARGIN, KnotDistances
from ..result import Result, Status
from ..run import Run
from ..search import SEARCH_NODES, penalised
from . import start as transcription_start
from .fast import THOROUGH, solve_fast
from .knots import knot_times, knots_result, trajectory_from_knots

MAX_KNOTS = 200
"""Most interior knots of the piecewise-linear law (``knots=`` / ``--knots``).

The searches' cost grows with the square of the knot count and more; a
larger count is almost certainly a typo (100000 ran for minutes)."""

DEFAULT_KNOTS = 16
"""Uniform interior knots of the default law.

Measured on the paper's four cases (``scripts/07_richer.py``): share of the
bound-a saving captured with 8 / 12 / 16 / 20 uniform knots (plus the ramp,
reference and planner knots) was at worst 88 / 95 / 97 / 98 %, at about
0.3 / 0.4 / 0.5 / 0.8 s per case.
"""

FTOL = 1e-10
"""SLSQP's default tolerance on ``E / E_ref``. With exact gradients a looser
1e-7 stopped it after a few dozen iterations, 9 % above where 1e-10 ends on
the README's UR5 move (16.77 J against 15.33 J); the FD gradients' noise had
kept it going."""

FD_STEP = 1e-7
"""Forward-difference step of the gradient, relative to each joint's speed limit."""

POSITION_SAMPLES = 4
"""Times per piece at which the position limits are imposed during the search."""


_BLAS_SYMBOLS = (
    ("scipy_openblas_get_num_threads", "scipy_openblas_set_num_threads"),
    ("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
    ("openblas_get_num_threads", "openblas_set_num_threads"),
    ("openblas_get_num_threads64_", "openblas_set_num_threads64_"),
)


@contextlib.contextmanager
def single_threaded_blas() -> Iterator[None]:
    """Run the block with every loaded OpenBLAS on one thread (restored after).

    SLSQP's subproblems are tiny; with a multi-threaded OpenBLAS each of its
    LAPACK calls pays a thread wake-up, measured 75x slower on 2 cores. This
    is what ``threadpoolctl`` does, for OpenBLAS only and without the
    dependency; where the libraries cannot be found (not Linux) it does
    nothing.
    """
    saved: list[tuple[Any, int]] = []
    try:
        with open("/proc/self/maps") as fh:
            paths = {line.split()[-1] for line in fh if "openblas" in line.lower()}
    except OSError:
        paths = set()
    for path in sorted(paths):
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for get, put in _BLAS_SYMBOLS:
            if hasattr(lib, get) and hasattr(lib, put):
                saved.append((getattr(lib, put), int(getattr(lib, get)())))
                getattr(lib, put)(1)
                break
    try:
        yield
    finally:
        for put, n in saved:
            put(n)


_Tables = tuple[np.ndarray, tuple[np.ndarray, ...], tuple[np.ndarray, ...]]
"""Node times ``(P, m)``, reference ``(q, v, a)`` there, hat basis there."""


class KnotObjective:
    """Energy of many knot-velocity sets at once, on one fixed knot grid.

    Args:
        problem: The PTP problem.
        joints: Indices of the joints that carry an added law.
        knots: Interior knot times in [s], shape ``(K,)``.
        penalty: Penalise drive-limit excess (as :class:`ptpopt.optimize.BatchObjective`).
        model: The :class:`~ptpopt.energy.EnergyModel` whose drawn energy is minimised.

    Call with ``W`` of shape ``(B, len(joints), K)`` knot velocities in
    [rad/s]; returns ``(B,)`` energies in [J]. The reference and the hat
    basis are tabulated once at the quadrature nodes, so one call costs one
    batched RNEA and a few matrix products.
    """

    def __init__(
        self,
        problem: PTPProblem,
        joints: tuple[int, ...],
        knots: np.ndarray,
        penalty: bool = False,
        model: EnergyModel = PAPER_MODEL,
    ) -> None:
        self.problem = problem
        self.model = model
        self.joints = joints
        self.knots = knots
        self.T = problem.duration
        self.edges = np.concatenate([[0.0], knots, [self.T]])
        self.drives = DriveArrays.of(problem.robot)
        self.penalty = penalty
        self.e_ref = 1.0
        self.nfev = 0
        self._cache: dict[int, _Tables] = {}

    def _tables(self, nodes: int) -> _Tables:
        if nodes not in self._cache:
            x, _ = L.leggauss(nodes)
            lo, hi = self.edges[:-1], self.edges[1:]
            t = 0.5 * (lo + hi)[:, None] + 0.5 * (hi - lo)[:, None] * x  # (P, m)
            ref = self.problem.reference.at_time(t.ravel())
            ref = tuple(r.reshape(t.shape + (-1,)) for r in ref)
            self._cache[nodes] = (t, ref, piecewise_linear_basis(t, self.T, self.knots))
        return self._cache[nodes]

    def evaluate(
        self, W: np.ndarray, nodes: int = DEFAULT_NODES, peaks: bool = False
    ) -> dict[str, np.ndarray]:
        """Per-joint energy arrays (see :func:`ptpopt.energy.piecewise_energy`)."""
        W = np.asarray(W, dtype=float)
        B = W.shape[0]
        t_nodes, ref, basis = self._tables(nodes)
        cols = list(self.joints)
        T, knots, reference = self.T, self.knots, self.problem.reference

        def state(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            same = t.shape[1:] == t_nodes.shape and np.array_equal(t[0], t_nodes)
            if same and np.all(t == t[:1]):
                out = []
                for r, M in zip(ref, basis, strict=True):
                    added = np.einsum("pmk,bfk->bpmf", M, W)
                    full = np.broadcast_to(r, (B,) + r.shape).copy()
                    full[..., cols] += added
                    out.append(full)
                return out[0], out[1], out[2]
            # generic times (e.g. the end points for the inductive jumps)
            rq = reference.at_time(t.ravel())
            Ms = piecewise_linear_basis(t, T, knots)
            out = []
            for r, M in zip(rq, Ms, strict=True):
                full = r.reshape(t.shape + (-1,)).copy()
                full[..., cols] += np.einsum("b...k,bfk->b...f", M, W)
                out.append(full)
            return out[0], out[1], out[2]

        edges = np.broadcast_to(self.edges, (B, self.edges.size))
        self.nfev += B
        return piecewise_energy(
            self.problem.robot, edges, state, nodes=nodes, peaks=peaks, drives=self.drives,
            model=self.model,
        )  # fmt: skip

    def __call__(self, W: np.ndarray, nodes: int = DEFAULT_NODES) -> np.ndarray:
        """Total energy in [J] of each candidate, shape ``(B,)`` (penalised if asked)."""
        res = self.evaluate(W, nodes, peaks=self.penalty)
        if self.penalty:
            return penalised(self.problem.robot, res, res["drawn"], self.e_ref)
        return res["drawn"]

    def gradient(self, W: np.ndarray, nodes: int = DEFAULT_NODES) -> np.ndarray | None:
        """``d E / d W`` [J s/rad] of one knot-velocity set ``W`` ``(len(joints), K)``.

        The derivative of :meth:`__call__`'s function, from one motion: the
        torque's Jacobian at the nodes by differences of the batched RNEA
        (central in ``q``; in ``qdot`` central, exact for the quadratic; in
        ``qddot`` one-sided, exact for the linear), chained with
        :func:`ptpopt.energy.gradient.node_sensitivities` and the hat basis.
        ``None`` where that does not apply: a drive with an inductance, or a
        drive-limit penalty that is active at ``W`` (the caller then takes
        finite differences).
        """
        if not differentiable(self.drives):
            return None
        W = np.asarray(W, dtype=float)
        if self.penalty:
            res = self.evaluate(W[None], nodes, peaks=True)
            if penalised(self.problem.robot, res, res["drawn"], self.e_ref)[0] > res["drawn"][0]:
                return None
        _, ref, basis = self._tables(nodes)
        cols = list(self.joints)
        q, v, a = (r.copy() for r in ref)  # (P, m, nj) each
        for x, M in zip((q, v, a), basis, strict=True):
            x[..., cols] += np.einsum("pmk,fk->pmf", M, W)
        tau, jac = _torque_jacobian(self.problem.robot, q, v, a, cols)
        half = 0.5 * np.diff(self.edges)[None]  # (1, P)
        _, d_tau, d_vel = node_sensitivities(
            tau.transpose(0, 2, 1)[None], v.transpose(0, 2, 1)[None], half,
            quadrature(nodes), self.drives, self.model,
        )  # fmt: skip
        d_tau, d_vel = d_tau[0].transpose(0, 2, 1), d_vel[0].transpose(0, 2, 1)  # (P, m, nj)
        grad = np.zeros((len(cols), self.knots.size))
        for J, M, extra in zip(jac, basis, (None, d_vel[..., cols], None), strict=True):
            G = np.einsum("pmj,pmjf->pmf", d_tau, J)
            if extra is not None:
                G = G + extra
            grad += np.einsum("pmf,pmk->fk", G, M)
        return grad


JAC_STEP_Q = 1e-6
"""Step [rad] of the central differences of the torque in ``q``."""


def _torque_jacobian(
    robot: Robot, q: np.ndarray, v: np.ndarray, a: np.ndarray, cols: list[int]
) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Torque ``(..., nj)`` and its Jacobians ``(..., nj, len(cols))`` in ``q``, ``v``, ``a``.

    One batched RNEA call for the state and its ``5 len(cols)`` perturbations.
    The torque is quadratic in ``v`` and linear in ``a``, so those differences
    are exact up to rounding; the step in ``v`` is 1 rad/s, in ``a`` 1 rad/s^2.
    """
    shape, nj, nf = q.shape, q.shape[-1], len(cols)
    S = int(np.prod(shape[:-1]))
    Q0, V0, A0 = (x.reshape(S, nj) for x in (q, v, a))
    steps = ((0, JAC_STEP_Q), (0, -JAC_STEP_Q), (1, 1.0), (1, -1.0), (2, 1.0))
    batch = [np.stack([Q0, V0, A0])]
    for which, h in steps:
        for f in cols:
            x = np.stack([Q0, V0, A0])
            x[which, :, f] += h
            batch.append(x)
    X = np.concatenate(batch, axis=1)  # (3, (1 + 5 nf) S, nj)
    tau = robot.rnea_columns(X[0].T, X[1].T, X[2].T).T.reshape(1 + 5 * nf, S, nj)
    t0, blocks = tau[0], tau[1:].reshape(5, nf, S, nj)
    jq = (blocks[0] - blocks[1]) / (2 * JAC_STEP_Q)
    jv = (blocks[2] - blocks[3]) / 2.0
    ja = blocks[4] - t0
    jac = tuple(j.transpose(1, 2, 0).reshape(shape + (nf,)) for j in (jq, jv, ja))
    return t0.reshape(shape), jac  # type: ignore[return-value]


POSITION_ROUNDS = 3
"""Searches again with the position limits imposed (see :func:`extreme_times`)."""

POSITION_MARGIN = 1e-6
"""Room [rad or m] kept from a position limit where it is imposed: where the last
solution's peaks move by a little, the next one's stay inside (ur5 move 48 of
``scripts/bench_arms.py``: 3e-5 rad past the elbow's limit after one round without
it, 3e-8 after two)."""


def extreme_times(traj: Trajectory) -> np.ndarray:
    """Where any joint's position can peak: the breakpoints and the velocity's zeros [s].

    The positions are piecewise quadratic, so these are the times
    :meth:`~ptpopt.problem.PTPProblem.violations` checks. Imposed at the last
    solution's peaks, the limits hold at the next one's up to how far its
    peaks move; on ``scripts/bench_arms.py``'s ur5 moves 22 and 48 a grid of
    :data:`POSITION_SAMPLES` times per piece alone left the elbow 8e-5 rad
    past its limit between samples, and the scale-back towards the
    double-trapezoid optimum (on that limit) then kept 1-2 % of the way.
    """
    tb, _, tz, cross = velocity_zeros(traj)
    return np.union1d(tb, tz[cross])


def linear_constraints(
    problem: PTPProblem,
    joints: tuple[int, ...],
    knots: np.ndarray,
    N: np.ndarray,
    scale: np.ndarray,
    positions: bool = True,
    times: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``G x <= h`` for the flat search variables ``x`` (all joints' ``z / scale``).

    Speed limits at every interior knot (exact), acceleration limits on
    every piece (exact: the added law's acceleration on a piece is the
    difference of its knot velocities over the piece's length, the
    reference's is constant there), and with ``positions`` the position
    limits at :data:`POSITION_SAMPLES` times per piece and at ``times`` [s]
    (see :func:`extreme_times`), only where they can bind.

    Returns:
        ``(G, h)``.
    """
    robot, T = problem.robot, problem.duration
    K = knots.size
    nz = N.shape[1]
    rows, rhs = [], []
    _, v_ref, _ = problem.reference.at_time(knots)
    tau = np.concatenate([[0.0], knots, [T]])
    frac = (np.arange(POSITION_SAMPLES) + 0.5) / POSITION_SAMPLES
    ts = np.concatenate([tau, (tau[:-1, None] + np.diff(tau)[:, None] * frac).ravel()])
    ts = np.unique(np.concatenate([ts, [] if times is None else np.ravel(times)]))
    q_ref, _, _ = problem.reference.at_time(ts)
    Bd, _, _ = piecewise_linear_basis(ts, T, knots)
    BdN = Bd @ N  # (S, nz)
    alim = robot.acceleration_limit
    if alim is not None:
        cuts = np.union1d(tau, problem.reference.breakpoints)
        mid = 0.5 * (cuts[1:] + cuts[:-1])
        _, _, a_ref = problem.reference.at_time(mid)
        BaN = piecewise_linear_basis(mid, T, knots)[2] @ N  # (pieces, nz)
    for f, k in enumerate(joints):
        vlim = robot.velocity_limit[k] * (1 - SPEED_MARGIN)
        hi = np.maximum(vlim - v_ref[:, k], 0.0)  # the reference itself is always allowed
        lo = np.minimum(-vlim - v_ref[:, k], 0.0)
        block = np.zeros((K, nz * len(joints)))
        block[:, f * nz : (f + 1) * nz] = N * scale[f]
        rows += [block, -block]
        rhs += [hi, -lo]
        if alim is not None and np.isfinite(alim[k]):
            amax = alim[k] * (1 - SPEED_MARGIN)
            blk = np.zeros((len(mid), nz * len(joints)))
            blk[:, f * nz : (f + 1) * nz] = BaN * scale[f]
            rows += [blk, -blk]
            rhs += [np.maximum(amax - a_ref[:, k], 0.0), -np.minimum(-amax - a_ref[:, k], 0.0)]
        if not positions:
            continue
        # position: q_ref + Bd N z within limits; |Bd N z| <= sum|Bd| max|w|
        reach = np.abs(Bd).sum(axis=1) * (robot.velocity_limit[k] + np.abs(v_ref[:, k]).max())
        lo_q, hi_q = robot.lower[k], robot.upper[k]
        span = 1e-9 * max(1.0, abs(hi_q - lo_q) if np.isfinite(hi_q - lo_q) else 1.0)
        for sign, bound in ((1.0, hi_q - span), (-1.0, -(lo_q + span))):
            val = sign * q_ref[:, k]
            need = val + reach > bound - POSITION_MARGIN
            if np.any(need):
                blk = np.zeros((int(need.sum()), nz * len(joints)))
                blk[:, f * nz : (f + 1) * nz] = sign * BdN[need] * scale[f]
                rows.append(blk)
                # the margin, where the reference keeps it (else the reference's own room)
                room = bound - val[need]
                rhs.append(np.maximum(room - POSITION_MARGIN, np.minimum(room, 0.0)))
    return np.concatenate(rows), np.concatenate(rhs)


SEARCHES = ("thorough", "fast")
"""The searches of :class:`PiecewiseLinearOptions`."""

LOG = logging.getLogger("ptpopt")
"""Where a hand-over from the fast to the thorough search is announced (INFO)."""

FAST_MAX_TIME = 60.0
"""Default wall-clock budget [s] of ``search="fast"``, its hand-over included.

The fast search itself takes about 1 s on the bundled 6-7 joint arms; a
hand-over to the thorough search took over 150 s on a ur3 move."""

THOROUGH_STAGES = ("the double-trapezoid optimum", "the piecewise-linear search")
"""What :func:`solve` reports ran out of time, by how far the thorough search got."""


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
            ``Ta``, ``T - Ta``; :mod:`ptpopt.optimize.transcription_start`)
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
            (:mod:`ptpopt.optimize.fast_search`;
            ``Result.options["fast_search_used"]`` says which returned).
            The fast search uses ``knots`` and ``reshape_bottleneck`` only
            (the others shape the thorough search).
        max_time: Wall-clock budget of the whole search in [s], a hand-over
            to the thorough search included; ``None`` (default): none for
            the thorough search, :data:`FAST_MAX_TIME` for the fast one.
            When it runs out, the best valid motion found by then (the
            double-trapezoid optimum if it was computed, else the reference)
            is returned with ``Status.TIME_LIMIT``
            (:mod:`ptpopt.optimize.budget`).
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
        if self.search == "fast" and self.transcription_start is False:
            raise InvalidInputError(
                "search='fast' is the transcription alone; transcription_start=False contradicts it"
            )

    def recorded(self) -> dict[str, Any]:
        """The entries written to :attr:`Result.options`."""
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


def _starts_on_knots(
    base: Result, problem: PTPProblem, joints: tuple[int, ...], tk: np.ndarray, o: Any
) -> tuple[np.ndarray, list[np.ndarray]]:
    """The planner's optimum on the knots (exact: its breakpoints are knots), and the starts."""
    _, v_base, _ = base.optimal.at_time(tk)
    _, v_ref, _ = problem.reference.at_time(tk)
    W_dt = (v_base - v_ref)[:, list(joints)].T  # (n_joints_with_law, K)
    starts = [np.zeros_like(W_dt)] if base.status == Status.REFERENCE_KEPT else [W_dt]
    if o.from_reference and base.status != Status.REFERENCE_KEPT:
        starts.append(np.zeros_like(W_dt))
    return W_dt, starts


FELL_BACK = "searched from the double-trapezoid optimum"


def _transcription_starts(
    problem: PTPProblem,
    joints: tuple[int, ...],
    tk: np.ndarray,
    o: PiecewiseLinearOptions,
    base: Result,
    model: EnergyModel,
    starts: list[np.ndarray],
) -> tuple[list[np.ndarray], str]:
    """``starts`` with the transcription's optimum in place of the planner's, and a note.

    The note is empty where the start was not tried, ends with
    :data:`FELL_BACK` where IPOPT's point was not usable.
    """
    if o.transcription_start is False:
        return starts, ""
    why = transcription_start.unsupported(problem, model)
    if why is not None:
        if o.transcription_start:
            err = SolverUnavailableError if "CasADi" in why else InvalidInputError
            raise err(f"transcription_start=True, but {why}")
        return starts, ""
    mesh = knot_times(problem.duration, problem.accel_time, int(o.knots))
    W, note = transcription_start.transcription_start(problem, joints, mesh, tk, base.optimal)
    if W is None:
        return starts, f"{note}; {FELL_BACK}"
    return [W] + ([np.zeros_like(W)] if o.from_reference else []), note


def _search_phases(
    problem: PTPProblem,
    joints: tuple[int, ...],
    tk: np.ndarray,
    W_dt: np.ndarray,
    starts: list[np.ndarray],
    o: PiecewiseLinearOptions,
    e_ref: float,
    nodes: int,
    model: EnergyModel = PAPER_MODEL,
    clear: tuple[Any, float] | None = None,
) -> tuple[list[np.ndarray], int, int, bool, list[str], list[str]]:
    """SLSQP in phases; returns ``(candidates, nit, nfev, converged, messages, notes)``.

    ``notes[i]``: what the search that ended at ``candidates[i]`` imposed.

    With a reshaped bottleneck: the free joints alone (the result is a
    candidate), then all joints from the planner's optimum (measured better
    than from the free joints' optimum, which SLSQP leaves slowly).
    """
    nit, nfev, converged, why = 0, 0, True, []
    phases = [joints]
    if o.reshape_bottleneck and problem.free:
        phases = [tuple(k for k in joints if k in problem.free), joints]
    candidates: list[np.ndarray] = list(starts)
    notes = [""] * len(starts)
    for phase in phases:
        sub = [joints.index(k) for k in phase]
        found, it, ok, msgs, nf, more = _solve_phase(
            problem, phase, tk, [W[sub] for W in starts], o.slsqp_maxiter, o.ftol, e_ref, nodes,
            model, clear,
        )  # fmt: skip
        nit, nfev, converged, why = nit + it, nfev + nf, converged and ok, why + msgs
        notes += more
        for W in found:
            full = np.zeros_like(W_dt)
            full[sub] = W
            candidates.append(full)
    return candidates, nit, nfev, converged, why, notes


def solve(run: Run, options: PiecewiseLinearOptions | None = None) -> Result:
    """Minimum-energy piecewise-linear added laws, from the double-trapezoid optimum.

    Args:
        run: The prepared run (see :func:`ptpopt.optimize.run.prepare`).
        options: The law's options (default :class:`PiecewiseLinearOptions`).

    Returns:
        The :class:`Result`, with ``x`` the flat knot velocities [rad/s]
        (joint by joint, in the order of :attr:`Result.free`),
        ``parameters=()``, ``options["knot_times"]`` the knots in [s], and
        ``optimal`` a :class:`Trajectory` of :class:`SumLaw` (reference
        trapezoid plus :class:`PiecewiseLinearLaw`). Never worse than the
        double-trapezoid planner: if the search does not improve on it, its
        result is returned (``message`` says so).
    """
    o = options if options is not None else PiecewiseLinearOptions()
    budget = o.max_time if o.max_time is not None else FAST_MAX_TIME if o.search == "fast" else None
    reached: dict[str, Any] = {"stage": "the fast search" if o.search == "fast" else None}
    with time_limit(budget):
        try:
            return _solve(run, o, reached)
        except OutOfTime:
            pass
    base = reached.get("base")
    what = f"time limit of {budget:g} s reached in {reached['stage'] or THOROUGH_STAGES[0]}"
    if reached.get("handed_over"):
        what += f" (after the fast search handed over: {reached['handed_over']})"
    opts = {**run.options, **o.recorded(), "time_limit_reached": reached["stage"]}
    if base is not None and base.success and base.status != Status.REFERENCE_KEPT:
        return dataclasses.replace(
            base,
            status=Status.TIME_LIMIT,
            message=f"{what}; returned the double-trapezoid optimum",
            options={**base.options, **opts},
            wall_time=time.perf_counter() - run.t_start,
        )
    res = run.reference(f"{what}; returned the reference", status=Status.TIME_LIMIT)
    return dataclasses.replace(res, options={**res.options, **opts})


def _solve(run: Run, o: PiecewiseLinearOptions, reached: dict[str, Any]) -> Result:
    """:func:`solve` within its budget; ``reached`` says how far it got."""
    if o.search == "fast":
        fast, handed_over, (nit, nfev) = solve_fast(run, o)
        if fast is not None:
            return fast
        reached["handed_over"] = handed_over
        LOG.info("%s: the thorough search runs", handed_over.removesuffix("; " + THOROUGH))
        res = _thorough(run, o, reached)
        return dataclasses.replace(
            res,
            message=f"{res.message}; {handed_over}",
            nit=res.nit + nit,
            nfev=res.nfev + nfev,
            options={**res.options, "fast_search_used": False},
        )
    return _thorough(run, o, reached)


def _thorough(run: Run, o: PiecewiseLinearOptions, reached: dict[str, Any] | None = None) -> Result:
    """The thorough search (see :func:`solve`)."""
    reached = {} if reached is None else reached
    reached["stage"] = THOROUGH_STAGES[0]
    base = double_trapezoid.solve(run)
    reached.update(stage=THOROUGH_STAGES[1], base=base)
    opts = dict(base.options)
    opts.update(o.recorded())
    opts["transcription_start_used"] = False
    t_start = run.t_start

    def planner_result(note: str) -> Result:
        return dataclasses.replace(
            base,
            options=opts,
            message=f"{base.message}; {note}",
            wall_time=time.perf_counter() - t_start,
        )

    if base.status == Status.REFERENCE_INVALID:
        return planner_result("piecewise-linear search not run")
    problem = run.problem
    robot, nodes = problem.robot, run.settings.nodes
    joints = tuple(sorted(problem.free + (problem.bottleneck if o.reshape_bottleneck else ())))
    if not joints:
        return planner_result("no joint can carry a piecewise-linear law")
    extra = [law.breakpoints[1:-1] for law in base.optimal.laws] if o.include_breakpoints else []
    extra_knots = np.concatenate([[], *extra])
    tk = knot_times(problem.duration, problem.accel_time, int(o.knots), extra_knots)
    e_ref = base.energy_ref
    W_dt, starts = _starts_on_knots(base, problem, joints, tk, o)
    model = run.settings.energy_model
    starts, start_note = _transcription_starts(problem, joints, tk, o, base, model, starts)
    opts["transcription_start_used"] = bool(start_note) and not start_note.endswith(FELL_BACK)
    clear = None if run.checker is None else (run.checker, run.settings.min_clearance)
    candidates, nit, nf, converged, why, notes = _search_phases(
        problem, joints, tk, W_dt, starts, o, e_ref, nodes, model, clear
    )
    nfev = base.nfev + nf
    obj = KnotObjective(problem, joints, tk, penalty=has_drive_limits(robot), model=model)
    obj.e_ref = e_ref
    E = obj(np.stack(candidates), nodes)
    nfev += obj.nfev
    found, won = _lowest_valid(run, joints, tk, W_dt, candidates, E)
    imposed = notes[won]
    note = ""
    if found.issue:
        note = (
            f"the piecewise-linear optimum failed a check ({found.issue}); returned the point "
            f"{scale_text(found.scale)} of the way to it from the double-trapezoid optimum"
        )
    traj, breakdown = found.trajectory, found.breakdown
    if traj is None or breakdown.total >= base.energy_opt:
        why_not = note or "the piecewise-linear search did not improve on the double trapezoid"
        return dataclasses.replace(planner_result(why_not), nit=base.nit + nit, nfev=nfev)
    message = f"optimised (piecewise-linear law, {tk.size} interior knots)"
    if start_note:
        message += "; " + start_note
    if imposed:
        message += "; " + imposed
    if note:
        message += "; " + note
    if not converged:
        message += "; SLSQP stopped early: " + "; ".join(why)
    found_at = (traj, breakdown, found.min_distance)
    return knots_result(
        problem, base.breakdown_ref, found_at, joints, tk, converged, message,
        (base.nit + nit, nfev), opts, t_start, base.min_distance_ref,
    )  # fmt: skip


def _lowest_valid(
    run: Run,
    joints: tuple[int, ...],
    tk: np.ndarray,
    W_dt: np.ndarray,
    candidates: list[np.ndarray],
    E: np.ndarray,
) -> tuple[Any, int]:
    """The validated motion of the candidates, lowest energy first, that draws the least.

    A candidate that fails a check is scaled back towards the planner's
    optimum ``W_dt``; the next one is then validated too, until one passes as
    it is (e.g. the transcription's start, lower but colliding, before the
    search's result with the clearance imposed). Returns the
    :class:`~ptpopt.constraints.Validated` kept and its candidate's index
    (non-finite candidates are skipped; with none finite, the planner's
    optimum ``W_dt`` stands in).
    """
    problem, best, found, won = run.problem, None, None, 0
    for i in (int(i) for i in np.argsort(E)):
        W = candidates[i]
        if not (np.isfinite(E[i]) and np.all(np.isfinite(W))):
            continue
        found = run.validator.validate(
            trajectory_from_knots(problem, joints, tk, W),
            lambda s, W=W: trajectory_from_knots(problem, joints, tk, W_dt + s * (W - W_dt)),
        )
        if found.trajectory is not None and (
            best is None or found.breakdown.total < best.breakdown.total
        ):
            best, won = found, i
        if not found.issue:
            break
    if best is None and found is None:  # nothing finite: the planner's optimum itself
        found = run.validator.validate(
            trajectory_from_knots(problem, joints, tk, W_dt),
            lambda s: trajectory_from_knots(problem, joints, tk, s * W_dt),
        )
    return (best, won) if best is not None else (found, won)


def _solve_phase(
    problem: PTPProblem,
    joints: tuple[int, ...],
    knots: np.ndarray,
    starts: list[np.ndarray],
    maxiter: int,
    ftol: float,
    e_ref: float,
    nodes: int,
    model: EnergyModel = PAPER_MODEL,
    clear: tuple[Any, float] | None = None,
) -> tuple[list[np.ndarray], int, bool, list[str], int, list[str]]:
    """SLSQP over the knot velocities of ``joints`` from each start.

    Args:
        starts: Knot velocities [rad/s], each of shape ``(len(joints), K)``,
            with zero displacement.
        clear: ``(checker, clearance [m])`` where collisions are checked:
            a solution that comes closer is searched again with the clearance
            as a constraint (:class:`~.clearance.KnotDistances`).

    Returns:
        ``(found, iterations, converged, messages, energy_evaluations,
        notes)``: ``found`` the knot-velocity arrays the searches ended at
        (one or more per start), ``notes[i]`` what was imposed on
        ``found[i]`` (``""``: nothing beyond the speed and position limits).
    """
    robot, T = problem.robot, problem.duration
    N = zero_displacement_basis(T, knots)
    scale = robot.velocity_limit[list(joints)].astype(float)
    obj = KnotObjective(problem, joints, knots, penalty=has_drive_limits(robot), model=model)
    obj.e_ref = e_ref
    phase = _Phase(problem, joints, knots, N, scale, obj, e_ref, maxiter, ftol)
    G, h = linear_constraints(problem, joints, knots, N, scale, positions=False)
    found, nit, converged, why, notes = [], 0, True, [], []
    for W0 in starts:
        x0 = np.concatenate([N.T @ W0[f] / scale[f] for f in range(len(joints))])
        out, it, ok, msg = phase.solve_from(x0, G, h, clear)
        nit += it
        found += [phase.to_W(x) for x, _ in out]
        notes += [note for _, note in out]
        if not ok:
            converged = False
            why.append(msg)
    return found, nit, converged, why, obj.nfev, notes


@dataclass(frozen=True)
class _Phase:
    """One phase's search: its variables (``x = z / scale``, ``W_f = N z_f``) and SLSQP runs."""

    problem: PTPProblem
    joints: tuple[int, ...]
    knots: np.ndarray
    N: np.ndarray
    scale: np.ndarray
    obj: KnotObjective
    e_ref: float
    maxiter: int
    ftol: float

    def to_W(self, x: np.ndarray) -> np.ndarray:
        """Knot velocities ``(len(joints), K)`` [rad/s] of the flat variables ``x``."""
        return self._maps()[0](x[None])[0]

    def _maps(self) -> tuple[Any, Any]:
        N, scale, nf = self.N, self.scale, len(self.joints)

        def to_W(X: np.ndarray) -> np.ndarray:
            Z = X.reshape(X.shape[0], nf, N.shape[1]) * scale[:, None]
            return np.einsum("kz,bfz->bfk", N, Z)

        def to_W_adjoint(g: np.ndarray) -> np.ndarray:  # d/dW (nf, K) -> d/dX (nf, nz)
            return np.einsum("kz,fk->fz", N, g) * scale[:, None]

        return to_W, to_W_adjoint

    def search(
        self, x0: np.ndarray, G: np.ndarray, h: np.ndarray, extra: Any = None
    ) -> tuple[np.ndarray, int, bool, str]:
        """:func:`_search` from ``x0``."""
        return _search(self.obj, self._maps(), x0, G, h, self.e_ref, self.maxiter, self.ftol, extra)

    def trajectory(self, x: np.ndarray) -> Trajectory:
        return trajectory_from_knots(self.problem, self.joints, self.knots, self.to_W(x))

    def energy(self, x: np.ndarray) -> float:
        """The search's (penalised) energy [J] at ``x`` (NaN where ``x`` is not finite)."""
        if not np.all(np.isfinite(x)):
            return math.nan
        return float(self.obj(self._maps()[0](x[None]), SEARCH_NODES)[0])

    def solve_from(
        self, x0: np.ndarray, G: np.ndarray, h: np.ndarray, clear: tuple[Any, float] | None
    ) -> tuple[list[tuple[np.ndarray, str]], int, bool, str]:
        """The searches from ``x0``: ``([(x, note), ...], iterations, converged, message)``."""
        x, it, ok, msg = self.search(x0, G, h)
        again = self.keep_positions(x0, x, G, h)
        if again is not None:
            x, G, h, it2, ok, msg = again
            it += it2
        out = [(x, "")]
        if clear is not None and np.all(np.isfinite(x)):
            kept = self.keep_clearance(x0, x, G, h, *clear)
            if kept is not None:
                xs, it3, ok, msg, samples = kept
                it += it3
                note = f"the clearance was a constraint of the search at {samples} times"
                out += [(xc, note) for xc in xs]
        return out, it, ok, msg

    def keep_positions(
        self, x0: np.ndarray, x: np.ndarray, G: np.ndarray, h: np.ndarray, extra: Any = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, bool, str] | None:
        """Where a position limit binds: impose it and search again.

        On a time grid and where the last solution's positions peak
        (:func:`extreme_times`), up to :data:`POSITION_ROUNDS` times, from
        ``x0``, then from the last solution (``extra``: a further constraint,
        as for :func:`_search`). Returns ``(x, G, h, iterations, converged,
        message)``, ``None`` where nothing was imposed (``x`` keeps the
        limits, or is not finite).
        """
        p, times, ran = self.problem, np.empty(0), None
        for rounds in range(POSITION_ROUNDS):
            if not np.all(np.isfinite(x)):
                break
            traj = self.trajectory(x)
            if not p.violations(traj):
                break
            times = np.union1d(times, extreme_times(traj))
            G, h = linear_constraints(p, self.joints, self.knots, self.N, self.scale, True, times)
            x, it, ok, msg = self.search(x0 if rounds == 0 else x, G, h, extra)
            ran = (x, G, h, it + (ran[3] if ran else 0), ok, msg)
        return ran

    def usable(self, x: np.ndarray, checker: Any, clearance: float) -> bool:
        """Finite, below the reference's energy and keeping the clearance.

        SLSQP from a colliding solution can end far outside (ur5 moves 22 and
        48 of ``scripts/bench_arms.py``: search energies of 5e8 and 3e7 J).
        """
        if not self.energy(x) < self.e_ref:  # NaN: not finite
            return False
        return not clearance_issue(checker, self.trajectory(x), clearance)[0]

    def keep_clearance(
        self, x0: np.ndarray, x: np.ndarray, G: np.ndarray, h: np.ndarray, checker: Any,
        clearance: float,
    ) -> tuple[list[np.ndarray], int, bool, str, int] | None:  # fmt: skip
        """Where the solution comes closer than the clearance: search again with it imposed.

        At the sample times within :data:`~.clearance.BAND` of the floor on
        the solution or its start, from the solution, then the position
        limits again (:meth:`keep_positions`); where that end point is not
        usable (:meth:`usable`), also from the reference. Every finite end
        point is a candidate (the caller validates them, lowest first).
        Measured on ``scripts/bench_arms.py``'s four ur5 moves whose
        piecewise-linear optimum collides (22, 23, 44, 48): 32.3, 22.6, 29.2
        and 47.4 % saved, against 23.3, 10.5, 20.7 and 35.3 % from the
        scale-back alone (about the double trapezoid's).

        Returns:
            ``(end points, iterations, converged, message, sample times)``;
            ``None`` where ``x`` keeps the clearance or no sample is near.
        """
        issue, _ = clearance_issue(checker, self.trajectory(x), clearance)
        if not issue:
            return None
        floor = max(clearance, checker.margin) + SAMPLE_MARGIN
        dist = KnotDistances(
            self.problem, self.joints, self.knots, self.N, self.scale, checker, floor
        )
        if dist.restrict([x, x0]) == 0:
            return None
        ends, nit, ok, msg = [], 0, True, ""
        for start in (x, np.zeros_like(x)):  # the reference keeps the clearance
            x1, it, ok, msg = self.search(start, G, h, extra=dist)
            again = self.keep_positions(x1, x1, G, h, extra=dist)
            if again is not None:
                x1, _, _, it2, ok, msg = again
                it += it2
            nit += it
            if np.all(np.isfinite(x1)):
                ends.append(x1)
            if self.usable(x1, checker, clearance):
                break
        return ends, nit, ok, msg, len(dist.t)


def _search(
    obj: KnotObjective,
    maps: tuple[Any, Any],
    x0: np.ndarray,
    G: np.ndarray,
    h: np.ndarray,
    e_ref: float,
    maxiter: int,
    ftol: float,
    extra: Any = None,
) -> tuple[np.ndarray, int, bool, str]:
    """SLSQP from ``x0`` on ``E / e_ref`` subject to ``G x <= h`` (and ``extra(x) >= 0``).

    ``maps`` is ``(to_W, its adjoint)``: search variables to knot
    velocities, and gradients back. Gradients are exact
    (:meth:`KnotObjective.gradient`: one motion and the torque's Jacobian),
    or, where that does not apply, forward differences with all ``n + 1``
    points in one batched energy call.
    Whitening the variables by the Hessian was tried and measured worse: on
    these motions the energy is close to piecewise linear (mechanical work
    dominates copper loss) and its Hessian indefinite.

    Returns:
        ``(x, iterations, converged, message)``.
    """
    n = x0.size
    slack = h - G @ x0
    to_W, to_W_adjoint = maps

    def fun(y: np.ndarray) -> float:
        check()
        return float(obj(to_W((x0 + y)[None]), SEARCH_NODES)[0] / e_ref)

    def grad(y: np.ndarray) -> np.ndarray:
        check()
        x = x0 + y
        g = obj.gradient(to_W(x[None])[0], SEARCH_NODES)
        if g is not None:  # chain rule through to_W (linear): W = N Z, Z = X scale
            return (to_W_adjoint(g) / e_ref).ravel()
        Y = np.repeat(y[None], n + 1, axis=0)
        Y[np.arange(1, n + 1), np.arange(n)] += FD_STEP
        E = obj(to_W(x0 + Y), SEARCH_NODES) / e_ref
        return (E[1:] - E[0]) / FD_STEP

    from scipy.optimize import minimize  # imported here: scipy.optimize is slow to import

    cons = [{"type": "ineq", "fun": lambda y: slack - G @ y, "jac": lambda y: -G}]
    if extra is not None:  # e.g. the clearance (.clearance.KnotDistances): its own Jacobian
        cons.append({"type": "ineq", "fun": lambda y: extra(x0 + y)})
        cons[-1]["jac"] = lambda y: extra.jacobian(x0 + y)
    with single_threaded_blas():
        sol = minimize(
            fun,
            np.zeros(n),
            jac=grad,
            method="SLSQP",
            constraints=cons,
            options={"maxiter": int(maxiter), "ftol": float(ftol)},
        )
    return x0 + sol.x, int(sol.nit), bool(sol.success), str(sol.message)
