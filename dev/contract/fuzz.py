#!/usr/bin/env python3
"""The numerical contract in numbers (issue 13, item 6): random moves, every guarantee counted.

Runs ``--n`` seeded random point-to-point moves (default 10 000: most on
``planar_2r``, which is fast, the rest on ``ur5``, ``panda`` and random
serial chains of 3-7 joints), optimises each with default options and
checks every returned :class:`ptpopt.Result` against the guarantees the
README states, with code of its own that uses only the public API:

==  ===========================================================================
0   the checker's premise: the acceleration is constant between
    ``trajectory.breakpoints`` (what makes checks 3, 4 and 6 exact), tested at
    every integration node of every piece longer than 1e-9 T
1a  ``q(0) = q_start`` and ``q(T) = q_goal`` within 1e-12 rad (both motions)
1b  ``v(0) = v(T) = 0`` exactly (both motions)
2a  ``result.duration``, the reference's and the optimum's ``T`` are the same
    float, bit for bit
2b  the reference's ``T`` is the largest trapezoid time of any joint,
    ``max_j |dq_j| / (v_lim,j (1 - 1/3))``, recomputed here (1e-13 relative),
    and ``Ta = T/3``
3   ``|v| <= v_lim`` at every instant (velocity is piecewise linear: checked at
    all breakpoints, no tolerance), both motions
4   ``lower <= q <= upper`` at every instant (position is piecewise quadratic:
    checked at breakpoints and at the velocity's zero crossings), both motions
5   ``E_opt <= E_ref``
6a  ``|E_ref - E_indep| <= 1e-6 E_ref`` and 6b the same for ``E_opt``, where
    ``E_indep`` is an independent integration (below)
6c  the independent integration's own error estimate is below 1e-8 E_ref
    (100 times below the tolerance it checks)
7   ``min_distance_opt > 0`` strictly, for every success that reports one
8   ``|tau + tau_f| <= effort`` of the URDF's ``<limit effort>`` (enforced by
    default), at 16 points inside every piece, both motions (torques from
    ``robot.inverse_dynamics``, friction from the drive fields)
9   ``|qddot| <= a_lim`` at every instant on robots with acceleration limits
    (``--accel``; accelerations are piecewise constant: checked on every
    piece between breakpoints, no tolerance), both motions
==  ===========================================================================

With acceleration limits row 2b recomputes ``T`` and ``Ta`` of the shortest
synchronised trapezoid within both limits from the documented closed form
(every joint limited here: ``C = max |dq|/v``, ``P = max |dq|/a``; a
trapezoid ``Ta/T = (P/C)/(C + P/C)`` when ``C^2 >= P``, else a triangle
``Ta/T = 1/2``; ``Ta/T >= 0.001``; ``T = max(C/(1-f), sqrt(P/(f(1-f))))``).

A move whose reference is invalid (``status == 3``: it collides or exceeds a
drive limit, documented) is counted but not checked. A move on which
:func:`ptpopt.optimize` raises is a violation of its own row, ``raised``;
an exception in the checker is one too (``checker error``): nothing is
excluded silently.

Independent energy. ``E = sum_j ∫ max(P_j, 0) dt`` with ``i = tau/(eta kr
kt)``, ``P = (Ra i + La di/dt + kv kr qdot) i``, ``tau`` from
``robot.inverse_dynamics`` and the constants from ``robot.drives``. The
motion is split at its breakpoints (the integrand is smooth in between) and
each piece into uniform sub-intervals (``--subintervals`` over T in all);
on each sub-interval the power of every motor is sampled at its ends and at
Gauss-Legendre nodes, every sign change between consecutive samples is
located by bisection (60 halvings), and ``max(P, 0)`` is integrated by
Gauss-Legendre on each sign-definite segment. With ``La > 0``, ``di/dt``
comes from central differences along the piece's quadratic and the current
jumps at breakpoints add ``max(La (i+^2 - i-^2) / 2, 0)``, the convention of
``ptpopt.energy`` (the current at rest before and after the move). The whole
integration runs at two resolutions (S and 2S sub-intervals); the finer is
``E_indep``, their difference the error estimate of row 6c.

Moves (per-move seeds from ``--seed`` and the move's index): every joint
uniform inside its limits (20-80 % of the range on ``ur5``/``panda``, the whole
range on ``planar_2r`` and the chains, [-pi, pi] where unbounded); 15 % short
moves (some joints move 1e-11 to 1e-2 rad, below and above ptpopt's 1e-9
"stationary" threshold); 15 % near-bottleneck ties (a second joint needs the
bottleneck's time times ``1 - eps``, ``eps`` 0 or 1e-13 to 1e-2); the
``planar_2r`` moves with gravity on or off at random. Fixed reproductions
come first unless ``--no-fixed``: issue 13's moves (near-zero ``E_opt``, UR5
clearance 0, a short move), the paper's four cases, and the paper's case (a)
with 5 mH of armature inductance on both drives (``planar_2r-la``: ``La`` is
documented, but no bundled arm has it).

Friction. ``panda`` carries its bundled friction (Gaz et al.'s identified
sigmoid); with ``--friction`` every random move runs on its robot with one of
:data:`FRICTION_SETS` seeded random friction sets added to its drives
(``planar_2r+fr3``: viscous ``b`` and Coulomb ``c`` per joint, on a third of
the sets also Gaz's sigmoid form). The independent integration adds the
friction torque, written here from the drive fields, ``b v + c sign(v) +
phi1 / (1 + exp(-phi2 (v + phi3))) - phi1 / (1 + exp(-phi2 phi3))``, and cuts
the pieces where a speed changes sign (the Coulomb step; exact by row 0's
premise, the speed being linear inside a piece). With ``--friction`` the
fixed cases also hold the paper's case (a) with armature inductance *and*
friction (``planar_2r-la+fr<k>``): the current then jumps at the Coulomb
cuts as well, and the jump energy there uses the friction's one-sided limits
(the sign of the speed inside each piece).

Acceleration limits. With ``--accel`` a share :data:`ACCEL_SHARE` of the
random moves runs on its robot with one of :data:`ACCEL_SETS` seeded sets of
acceleration limits on every joint (``<robot>+acc<k>``: ``a_lim = v_lim u``,
``u`` uniform in :data:`ACCEL_PER_SPEED` [1/s]), binding on some moves and
loose on others.

Output: a table per guarantee (cases checked, violations, worst value,
tolerance), per-robot status counts and timing, the violating moves with a
reproduction, and ``VIOLATIONS: N``. With ``--out FILE.jsonl`` every move is
written as one JSON line as soon as it is done (flushed); a rerun with the
same file and options skips the moves already done (a cut last line is
redone); the plan of ``n`` moves is a prefix of the plan of more, so a larger
``--n`` on the same file continues it. ``--report`` only prints the table of
what the file holds (it may be read while a run writes it). Exit status 0
for a completed run, with ``--strict`` 1 when N > 0.

Run: ``python dev/contract/fuzz.py [--quick] [--n 10000] [--seed 0]
[--robots planar_2r:7000,ur5:1000,panda:1000,chain:1000] [--workers 2]
[--out fuzz.jsonl] [--report] [--strict]``.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import contextlib
import dataclasses
import json
import math
import multiprocessing as mp
import os
import statistics
import sys
import tempfile
import time
import traceback
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.polynomial.legendre import leggauss

import ptpopt
from ptpopt.model.chains import random_chain_urdf

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
from bench_arms import LAWS, law_keywords  # noqa: E402  (dev/bench/: the --law names)

DEFAULT_ROBOTS = {"planar_2r": 7000, "ur5": 1000, "panda": 1000, "chain": 1000}
"""Default mix of the 10 000 moves (proportions when ``--n`` differs)."""

QUICK_N = 200
"""Random moves of ``--quick``."""

CHAIN_JOINTS = (3, 7)
"""Joint counts of the random chains (inclusive)."""

CHAIN_SEEDS = 4
"""Random chains per joint count (``random_chain_urdf(n, seed)``, seed 0..3)."""

REAL_ARMS = ("ur5", "panda")
"""Arms whose moves stay in 20-80 % of each joint's range."""

SHORT_SHARE = 0.15
"""Share of moves with some joints moving 1e-11 to 1e-2 rad."""

TIE_SHARE = 0.15
"""Share of moves where a second joint nearly ties the bottleneck."""

ACCEL_FRACTION = 1.0 / 3.0
"""The documented default ``Ta / T``."""

ENDPOINT_TOL = 1e-12
"""[rad] start and goal."""

T_RTOL = 1e-13
"""Relative agreement of ``T`` with the recomputed trapezoid time (and of ``Ta/T`` with 1/3)."""

ENERGY_RTOL = 1e-6
"""The energy contract, relative to ``E_ref``."""

INTEGRATOR_RTOL = 1e-8
"""Largest accepted error estimate of the independent integration, relative to ``E_ref``."""

ACCEL_RTOL = 1e-9
"""Premise check: acceleration inside a piece vs its midpoint value, relative to max |a|."""

SUBINTERVALS = 192
"""Sub-intervals over T of the coarser independent integration (the finer has twice as many)."""

GL_NODES = 8
"""Gauss-Legendre nodes per sub-interval and per sign-definite segment."""

INDUCTANCE = 5e-3
"""[H] armature inductance of the ``planar_2r-la`` variant (the README documents ``La``)."""

FRICTION_SETS = 16
"""Seeded random friction sets of ``--friction`` (``<robot>+fr<k>``, ``k < FRICTION_SETS``)."""

FRICTION_MAX = {"viscous_friction": 5.0, "coulomb_friction": 5.0}
"""Largest random friction per joint: [N m s/rad], [N m] (the 2R's gravity torque is ~40 N m)."""

ACCEL_SETS = 8
"""Seeded acceleration-limit sets of ``--accel`` (``<robot>+acc<k>``, ``k < ACCEL_SETS``)."""

ACCEL_SHARE = 0.25
"""Share of the random moves that get an acceleration-limit set with ``--accel``."""

ACCEL_PER_SPEED = (1.0, 20.0)
"""Range of ``a_lim / v_lim`` [1/s] of the random acceleration limits (the paper's
reference on the 2R arm accelerates its bottleneck at about ``4 v_lim`` 1/s)."""

MIN_ACCEL_FRACTION = 1e-3
"""The documented floor of ``Ta / T`` with acceleration limits (row 2b)."""

LA_FRICTION_SETS = (0, 1)
"""Friction sets of the fixed inductance-and-friction cases (set 0 has the sigmoid too)."""

EFFORT_RTOL = 1e-9
"""Rounding allowed over a URDF effort limit (row 8)."""

EFFORT_SAMPLES = 16
"""Samples inside each piece between breakpoints for row 8 (a sampled maximum is
below the true one, so the row cannot be violated by sampling)."""

BISECTIONS = 60
"""Halvings of each bracketed sign change of a motor's power."""


# --------------------------------------------------------------------------------------------
# the guarantees


@dataclass(frozen=True)
class Check:
    """One row of the table.

    Attributes:
        key: Short name (the JSON key).
        title: What is checked.
        tolerance: The tolerance, as printed.
        limit: A case violates when its value ``> limit`` (``< limit`` with ``lower``).
        lower: The worst value is the smallest (clearance), not the largest.
        unit: Unit of the value.
    """

    key: str
    title: str
    tolerance: str
    limit: float
    lower: bool = False
    unit: str = ""

    def violates(self, value: float) -> bool:
        """Whether ``value`` breaks the guarantee (NaN always does; infinities compare)."""
        if math.isnan(value):
            return True
        return value <= self.limit if self.lower else value > self.limit


CHECKS: tuple[Check, ...] = (
    Check("raised", "raised: optimize() raised an exception", "none", 0.5),
    Check("checker", "checker error (this script failed on a result)", "none", 0.5),
    Check("accel", "0  accel. constant between breakpoints", f"{ACCEL_RTOL:g} rel.", ACCEL_RTOL),
    Check(
        "endpoint_q", "1a q(0)=q_start, q(T)=q_goal [rad]", f"{ENDPOINT_TOL:g} rad", ENDPOINT_TOL
    ),
    Check("endpoint_v", "1b v(0)=v(T)=0 [rad/s]", "0 (exact)", 0.0),
    Check("t_same", "2a duration == reference T, bitwise [s]", "0 (bitwise)", 0.0),
    Check("t_trapezoid", "2b T, Ta of the reference recomputed [rel.]", f"{T_RTOL:g} rel.", T_RTOL),
    Check("speed", "3  max |v|/v_lim at breakpoints", "<= 1 exactly", 1.0),
    Check("position", "4  max excess over position limits [rad]", "<= 0 exactly", 0.0),
    Check("e_order", "5  (E_opt - E_ref)/E_ref", "<= 0", 0.0),
    Check("energy_ref", "6a |E_ref - E_indep|/E_ref", f"{ENERGY_RTOL:g}", ENERGY_RTOL),
    Check("energy_opt", "6b |E_opt - E_indep|/E_ref", f"{ENERGY_RTOL:g}", ENERGY_RTOL),
    Check(
        "integrator",
        "6c independent integr. error est./E_ref",
        f"{INTEGRATOR_RTOL:g}",
        INTEGRATOR_RTOL,
    ),
    Check("clearance", "7  min_distance_opt of successes [m]", "> 0 strictly", 0.0, lower=True),
    Check("effort", "8  max |tau + tau_f| / URDF effort, samples", "<= 1", 1.0 + EFFORT_RTOL),
    Check("accel_limit", "9  max |qddot| / a_lim on every piece", "<= 1 exactly", 1.0),
)
CHECK_BY_KEY = {c.key: c for c in CHECKS}


# --------------------------------------------------------------------------------------------
# independent energy integration


@dataclass(frozen=True)
class DriveConstants:
    """The drives' constants as arrays over joints (read from ``robot.drives``)."""

    amp_per_nm: np.ndarray  # 1 / (eta kr kt)
    ra: np.ndarray
    la: np.ndarray
    emf: np.ndarray  # kv kr
    friction: np.ndarray  # (5, nj): b, c, phi1, phi2, phi3 (joint side)

    @classmethod
    def of(cls, robot: Any) -> DriveConstants:
        """Constants of ``robot``'s drives, in joint order."""
        ds = [robot.drives[n] for n in robot.joint_names]
        fr = ("viscous_friction", "coulomb_friction", "sigmoid_friction", "sigmoid_slope")
        return cls(
            np.array([1.0 / (d.efficiency * d.gear_ratio * d.torque_constant) for d in ds]),
            np.array([float(d.resistance) for d in ds]),
            np.array([float(d.inductance) for d in ds]),
            np.array([d.kv * d.gear_ratio for d in ds]),
            np.array([[float(getattr(d, f)) for d in ds] for f in (*fr, "sigmoid_offset")]),
        )

    def friction_torque(self, v: np.ndarray, side: np.ndarray | None = None) -> np.ndarray:
        """``b v + c sign(v) + phi1 / (1 + e^(-phi2 (v + phi3))) - phi1 / (1 + e^(-phi2 phi3))``.

        ``side``: speeds whose sign the Coulomb term takes instead of ``v``'s
        (a one-sided limit at a point where ``v`` crosses zero).
        """
        b, c, p1, p2, p3 = self.friction
        out = b * v + c * np.sign(v if side is None else side)
        if np.any(p1):
            with np.errstate(over="ignore"):
                out = out + p1 / (1 + np.exp(-p2 * (v + p3))) - p1 / (1 + np.exp(-p2 * p3))
        return out

    @property
    def coulomb(self) -> bool:
        """Whether some joint's friction jumps at rest."""
        return bool(np.any(self.friction[1] > 0))


@dataclass
class Integral:
    """An independent energy integral and what it took."""

    total: float
    per_joint: np.ndarray
    roots: int
    samples: int
    accel_dev: float  # premise check: max |a(node) - a(piece)| / max |a|


def _power(
    robot: Any,
    dc: DriveConstants,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    side: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Motor power [W] and current [A] at states ``(N, nj)``; ``La di/dt`` added by the caller.

    ``side``: see :meth:`DriveConstants.friction_torque`.
    """
    tau = robot.inverse_dynamics(q, v, a) + dc.friction_torque(v, side)
    cur = tau * dc.amp_per_nm
    return (dc.ra * cur + dc.emf * v) * cur, cur


def _didt(
    robot: Any, dc: DriveConstants, q: np.ndarray, v: np.ndarray, a: np.ndarray, h: float
) -> np.ndarray:
    """``di/dt`` by central differences along the piece's quadratic ``q + v s + a s^2/2``.

    The Coulomb step keeps the sign of ``v`` on both sides (its derivative is 0
    inside a piece): a difference straddling a zero of the speed, at ``t = 0``
    or ``T`` where the arm starts or stops, would see the step as a spike.
    """
    qp, vp = q + v * h + 0.5 * a * h * h, v + a * h
    qm, vm = q - v * h + 0.5 * a * h * h, v - a * h
    tp = robot.inverse_dynamics(qp, vp, a) + dc.friction_torque(vp, v)
    tm = robot.inverse_dynamics(qm, vm, a) + dc.friction_torque(vm, v)
    return (tp - tm) * dc.amp_per_nm / (2 * h)


def _full_power(
    robot: Any, dc: DriveConstants, q: np.ndarray, v: np.ndarray, a: np.ndarray, h: float
) -> np.ndarray:
    p, cur = _power(robot, dc, q, v, a)
    if np.any(dc.la > 0):
        p = p + dc.la * _didt(robot, dc, q, v, a, h) * cur
    return p


def integrate_energy(
    robot: Any,
    traj: Any,
    subintervals: int = SUBINTERVALS,
    nodes: int = GL_NODES,
    drives: DriveConstants | None = None,
) -> Integral:
    """``sum_j ∫_0^T max(P_j, 0) dt`` of ``traj``, independently of ``ptpopt.energy``.

    Args:
        robot: The robot (``inverse_dynamics``, ``drives``).
        traj: A trajectory (``duration``, ``breakpoints``, ``at_time``).
        subintervals: Sub-intervals over T (each piece gets its share, at least one).
        nodes: Gauss-Legendre nodes per sub-interval and per sign-definite segment.
        drives: Precomputed :class:`DriveConstants`.
    """
    dc = drives or DriveConstants.of(robot)
    nj = len(robot.joint_names)
    T = float(traj.duration)
    edges = np.asarray(traj.breakpoints, dtype=float)
    if edges[0] != 0.0 or edges[-1] != T:
        edges = np.unique(np.concatenate([[0.0, T], edges]))
    if dc.coulomb:  # the friction torque jumps where a speed changes sign: cut there
        _, vb, _ = traj.at_time(edges)
        edges = np.unique(np.concatenate([edges, *_zero_crossings(edges, np.atleast_2d(vb))]))
    lo, hi = edges[:-1], edges[1:]
    keep = hi > lo
    lo, hi = lo[keep], hi[keep]
    P = len(lo)
    a_piece = np.atleast_2d(traj.at_time(0.5 * (lo + hi))[2])  # (P, nj)
    fd_h = 1e-6 * T
    x, w = leggauss(nodes)

    counts = np.maximum(1, np.ceil(subintervals * (hi - lo) / T)).astype(int)
    pid = np.repeat(np.arange(P), counts)  # piece of each sub-interval
    k = np.arange(len(pid)) - np.repeat(np.cumsum(counts) - counts, counts)
    width = (hi - lo)[pid] / counts[pid]
    s_lo = lo[pid] + k * width
    s_hi = np.where(k == counts[pid] - 1, hi[pid], lo[pid] + (k + 1) * width)
    S = len(pid)
    half = 0.5 * (s_hi - s_lo)
    tn = 0.5 * (s_lo + s_hi)[:, None] + half[:, None] * x  # (S, m) nodes
    # samples: [start, nodes..., end] of every sub-interval, time-ordered
    ts = np.concatenate([s_lo[:, None], tn, s_hi[:, None]], axis=1)  # (S, m + 2)
    qs, vs, as_ = (np.array(y).reshape(S, nodes + 2, nj) for y in traj.at_time(ts.ravel()))
    # premise: the acceleration at the nodes is the piece's (pieces longer than 1e-9 T)
    scale = max(float(np.max(np.abs(a_piece))), 1e-300)
    long_piece = ((hi - lo) > 1e-9 * T)[pid]
    dev = np.abs(as_[:, 1:-1, :] - a_piece[pid][:, None, :]).max(axis=(1, 2))
    accel_dev = float(dev[long_piece].max() / scale) if np.any(long_piece) else 0.0
    # at the sub-interval ends (which may be breakpoints) the piece's acceleration
    as_[:, 0, :] = a_piece[pid]
    as_[:, -1, :] = a_piece[pid]
    n = S * (nodes + 2)
    pw = _full_power(
        robot, dc, qs.reshape(n, nj), vs.reshape(n, nj), as_.reshape(n, nj), fd_h
    ).reshape(S, nodes + 2, nj)
    samples = n
    contrib = np.einsum("m,smj->sj", w, np.maximum(pw[:, 1:-1, :], 0.0)) * half[:, None]

    # sign changes between consecutive samples, located by bisection
    pos = pw > 0
    sb, cb, jb = np.nonzero(pos[:, :-1, :] != pos[:, 1:, :])
    roots = len(sb)
    if roots:
        tl, th = ts[sb, cb].copy(), ts[sb, cb + 1].copy()
        pl = pos[sb, cb, jb]  # sign at the left end
        ab = a_piece[pid[sb]]
        for _ in range(BISECTIONS):
            tm = 0.5 * (tl + th)
            qm, vm, _ = traj.at_time(tm)
            pm = _full_power(robot, dc, np.atleast_2d(qm), np.atleast_2d(vm), ab, fd_h)
            samples += len(tm)
            pm = pm[np.arange(len(tm)), jb] > 0
            same = pm == pl
            tl = np.where(same, tm, tl)
            th = np.where(same, th, tm)
        r = 0.5 * (tl + th)
        # re-integrate each (sub-interval, joint) with a sign change, segment by segment
        pairs: dict[tuple[int, int], list[float]] = {}
        for s, j, t in zip(sb.tolist(), jb.tolist(), r.tolist()):
            pairs.setdefault((s, j), []).append(t)
        seg_lo, seg_hi, seg_s, seg_j = [], [], [], []
        for (s, j), rs in pairs.items():
            cuts = np.concatenate([[s_lo[s]], np.sort(rs), [s_hi[s]]])
            seg_lo.extend(cuts[:-1])
            seg_hi.extend(cuts[1:])
            seg_s.extend([s] * (len(cuts) - 1))
            seg_j.extend([j] * (len(cuts) - 1))
        g_lo, g_hi = np.array(seg_lo), np.array(seg_hi)
        g_s, g_j = np.array(seg_s), np.array(seg_j)
        g_half = 0.5 * (g_hi - g_lo)
        gt = 0.5 * (g_lo + g_hi)[:, None] + g_half[:, None] * x  # (G, m)
        gq, gv, ga = traj.at_time(gt.ravel())
        gp = _full_power(robot, dc, gq, gv, ga, fd_h).reshape(len(g_lo), nodes, nj)
        samples += gt.size
        gval = (w * np.maximum(gp[np.arange(len(g_lo)), :, g_j], 0.0)).sum(axis=1) * g_half
        redo = np.zeros_like(contrib)
        np.add.at(redo, (g_s, g_j), gval)
        for s, j in pairs:
            contrib[s, j] = redo[s, j]
    per_joint = contrib.sum(axis=0)

    if np.any(dc.la > 0):
        # current jumps at the breakpoints: 1/2 La (i+^2 - i-^2) where drawn (> 0)
        # the piece boundaries b_0 = 0 < ... < b_P = T; before 0 and after T the arm rests
        qe, ve, _ = (np.atleast_2d(y) for y in traj.at_time(np.append(lo, hi[-1])))
        zero = np.zeros_like(qe[:1])
        rest0 = _power(robot, dc, qe[:1], zero, zero)[1]
        rest1 = _power(robot, dc, qe[-1:], zero, zero)[1]
        # the Coulomb step takes the sign of the speed inside the piece on each side
        v_in = np.atleast_2d(traj.at_time(0.5 * (lo + hi))[1])
        i_after = np.vstack([_power(robot, dc, qe[:-1], ve[:-1], a_piece, v_in)[1], rest1])
        i_before = np.vstack([rest0, _power(robot, dc, qe[1:], ve[1:], a_piece, v_in)[1]])
        jumps = 0.5 * dc.la * (i_after**2 - i_before**2)
        per_joint = per_joint + np.maximum(jumps, 0.0).sum(axis=0)
    return Integral(float(per_joint.sum()), per_joint, roots, samples, accel_dev)


def checked_energy(
    robot: Any, traj: Any, subintervals: int = SUBINTERVALS, drives: DriveConstants | None = None
) -> tuple[float, float, Integral]:
    """``(E_indep, error estimate, finer Integral)`` from S and 2S sub-intervals."""
    coarse = integrate_energy(robot, traj, subintervals, drives=drives)
    fine = integrate_energy(robot, traj, 2 * subintervals, drives=drives)
    return fine.total, abs(fine.total - coarse.total), fine


# --------------------------------------------------------------------------------------------
# checking one result


def _zero_crossings(tb: np.ndarray, vb: np.ndarray) -> list[np.ndarray]:
    """Per joint, the times inside pieces where the piecewise-linear velocity crosses zero."""
    v0, v1 = vb[:-1], vb[1:]
    cross = v0 * v1 < 0
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(cross, v0 / (v0 - v1), 0.0)
    tz = tb[:-1, None] + frac * np.diff(tb)[:, None]
    return [tz[cross[:, k], k] for k in range(vb.shape[1])]


def trapezoid_time(robot: Any, q_start: np.ndarray, q_goal: np.ndarray) -> float:
    """The reference cycle time recomputed: the slowest joint's trapezoid at its limit."""
    dq = np.abs(np.asarray(q_goal, float) - np.asarray(q_start, float))
    return float(np.max(dq / (np.asarray(robot.velocity_limit) * (1.0 - ACCEL_FRACTION))))


def synchronised_time(robot: Any, q_start: np.ndarray, q_goal: np.ndarray) -> tuple[float, float]:
    """``(T, Ta/T)`` of the shortest synchronised trapezoid within speed and acceleration limits.

    The documented closed form (README guide *controller limits*), every
    joint having an acceleration limit (as the ``+acc`` sets give).
    """
    D = np.abs(np.asarray(q_goal, float) - np.asarray(q_start, float))
    C = float(np.max(D / np.asarray(robot.velocity_limit, float)))
    P = float(np.max(D / np.asarray(robot.acceleration_limit, float)))
    f = (P / C) / (C + P / C) if C * C >= P else 0.5
    f = max(f, MIN_ACCEL_FRACTION)
    return max(C / (1 - f), math.sqrt(P / (f * (1 - f)))), f


def _piece_accelerations(traj: Any) -> np.ndarray:
    """The acceleration at the middle of every piece between breakpoints ``(B - 1, nj)``."""
    tb = np.asarray(traj.breakpoints, float)
    mid = 0.5 * (tb[:-1] + tb[1:])[tb[1:] > tb[:-1]]
    return np.atleast_2d(traj.at_time(mid)[2])


def check_result(
    robot: Any,
    q_start: Sequence[float],
    q_goal: Sequence[float],
    result: Any,
    subintervals: int = SUBINTERVALS,
) -> dict[str, float]:
    """Value of every applicable guarantee for one result (see :data:`CHECKS`).

    Args:
        robot: The robot the result was computed for.
        q_start: The start the caller passed [rad].
        q_goal: The goal the caller passed [rad].
        result: The :class:`ptpopt.Result`.
        subintervals: Resolution of the independent energy integration.

    Returns:
        ``{check key: value}``; a check that does not apply is absent. A value
        violates when ``CHECK_BY_KEY[key].violates(value)``.
    """
    qs, qg = np.asarray(q_start, float), np.asarray(q_goal, float)
    vlim = np.asarray(robot.velocity_limit, float)
    lower, upper = np.asarray(robot.lower, float), np.asarray(robot.upper, float)
    ref, opt = result.reference, result.optimal
    out: dict[str, float] = {}
    dc = DriveConstants.of(robot)

    dur = result.duration
    same = dur == ref.duration and dur == opt.duration
    out["t_same"] = 0.0 if same else max(abs(dur - ref.duration), abs(dur - opt.duration), 1e-300)
    alim = getattr(robot, "acceleration_limit", None)
    if alim is None:
        T_ind, f_ind = trapezoid_time(robot, qs, qg), ACCEL_FRACTION
    else:
        T_ind, f_ind = synchronised_time(robot, qs, qg)
    out["t_trapezoid"] = max(
        abs(ref.duration - T_ind) / T_ind,
        abs(result.accel_time / ref.duration - f_ind) / f_ind,
    )
    if alim is not None:
        out["accel_limit"] = max(
            float(np.max(np.abs(_piece_accelerations(traj)) / np.asarray(alim, float)))
            for traj in (ref, opt)
        )

    eq = ev = speed = 0.0
    position = -math.inf  # largest excess over a finite limit (negative: the margin)
    finite_lo, finite_hi = np.isfinite(lower), np.isfinite(upper)
    for traj in (ref, opt):
        q0, v0, _ = traj.at_time(0.0)
        q1, v1, _ = traj.at_time(traj.duration)
        eq = max(eq, float(np.max(np.abs(q0 - qs))), float(np.max(np.abs(q1 - qg))))
        ev = max(ev, float(np.max(np.abs(v0))), float(np.max(np.abs(v1))))
        tb = np.asarray(traj.breakpoints, float)
        qb, vb, _ = traj.at_time(tb)
        speed = max(speed, float(np.max(np.abs(vb) / vlim)))
        tz = _zero_crossings(tb, vb)
        for k in range(len(qs)):
            ts = np.concatenate([tb, tz[k]])
            qk = np.atleast_2d(traj.at_time(ts)[0])[:, k]
            if finite_lo[k]:
                position = max(position, float(np.max(lower[k] - qk)))
            if finite_hi[k]:
                position = max(position, float(np.max(qk - upper[k])))
    out["endpoint_q"], out["endpoint_v"], out["speed"] = eq, ev, speed
    if position > -math.inf:
        out["position"] = position

    e_ref = result.energy_ref
    out["e_order"] = (result.energy_opt - e_ref) / e_ref
    ei_ref, est_ref, int_ref = checked_energy(robot, ref, subintervals, dc)
    if opt is ref:
        ei_opt, est_opt, int_opt = ei_ref, est_ref, int_ref
    else:
        ei_opt, est_opt, int_opt = checked_energy(robot, opt, subintervals, dc)
    out["energy_ref"] = abs(e_ref - ei_ref) / e_ref
    out["energy_opt"] = abs(result.energy_opt - ei_opt) / e_ref
    out["integrator"] = max(est_ref, est_opt) / e_ref
    out["accel"] = max(int_ref.accel_dev, int_opt.accel_dev)
    out["_e_indep_ref"], out["_e_indep_opt"] = ei_ref, ei_opt
    out["_roots"] = float(int_ref.roots + int_opt.roots)

    if result.success and result.min_distance_opt is not None:
        out["clearance"] = float(result.min_distance_opt)
    effort = getattr(robot, "effort_limit", None)
    if effort is not None and np.any(np.isfinite(effort)):
        out["effort"] = max(
            _effort_ratio(robot, dc, traj, np.asarray(effort)) for traj in (ref, opt)
        )
    return out


def _effort_ratio(robot: Any, dc: DriveConstants, traj: Any, effort: np.ndarray) -> float:
    """``max |tau + tau_f| / effort`` over :data:`EFFORT_SAMPLES` points inside every piece."""
    tb = np.asarray(traj.breakpoints, float)
    lo, hi = tb[:-1], tb[1:]
    keep = hi > lo
    frac = (np.arange(EFFORT_SAMPLES) + 0.5) / EFFORT_SAMPLES
    t = (lo[keep, None] + (hi - lo)[keep, None] * frac).ravel()
    q, v, a = (np.atleast_2d(x) for x in traj.at_time(t))
    tau = robot.inverse_dynamics(q, v, a) + dc.friction_torque(v)
    finite = np.isfinite(effort)
    return float(np.max(np.abs(tau[:, finite]) / effort[finite]))


# --------------------------------------------------------------------------------------------
# moves


@dataclass(frozen=True)
class Case:
    """One planned move: which robot, what kind, and (for fixed cases) the configurations."""

    index: int
    robot: str  # "planar_2r" / "planar_2r-flat" / "planar_2r-la" / "ur5" / "panda" / "chainN-S"
    kind: str  # "uniform" / "short" / "tie" / "fixed:<name>"
    q_start: tuple[float, ...] | None = None
    q_goal: tuple[float, ...] | None = None

    @property
    def category(self) -> str:
        """The ``--robots`` category of the robot."""
        if self.robot.startswith("chain"):
            return "chain"
        return base_key(self.robot).split("-")[0]


UR5_CLEARANCE = (
    (
        -2.0903477201919722,
        -1.4434298701235253,
        -0.6617997283575137,
        0.5655203786698815,
        -1.2608844397791454,
        -1.3054361089611675,
    ),
    (
        2.497824589916581,
        -3.67835487525447,
        -1.8651270535072755,
        -3.339261910580475,
        2.7561459072999774,
        1.0083762391827475,
    ),
)

FIXED: tuple[tuple[str, str, tuple[float, ...], tuple[float, ...]], ...] = (
    # issue 13 defect 2: near-zero optimal energy, 8 GL nodes 7x off
    (
        "issue13-2-near-zero-E_opt",
        "planar_2r",
        (0.6159633162234668, 1.3140487376752459),
        (-0.44070087361507193, 1.5111369375159214),
    ),
    # issue 13 defect 1: clearance 0.0 reported on a success
    ("issue13-1-ur5-clearance", "ur5", UR5_CLEARANCE[0], UR5_CLEARANCE[1]),
    # issue 13 defect 3: short move (the global search misses; not a guarantee here)
    (
        "issue13-3-short-move",
        "planar_2r",
        (-1.5146996264775674, -2.2567095691065675),
        (-1.5151732274844296, -0.17426584061321249),
    ),
)
"""Fixed reproductions: (name, robot key, q_start, q_goal)."""

PAPER_XY = ((0.300, 0.0), (0.0, 0.400))
"""The paper's task (Table 2) in the 2R arm's plane [m]."""


def parse_robots(text: str) -> dict[str, int]:
    """``"planar_2r:7000,ur5:1000"`` -> ``{"planar_2r": 7000, "ur5": 1000}``."""
    out: dict[str, int] = {}
    for item in text.split(","):
        item = item.strip()
        if not item:
            continue
        name, _, count = item.partition(":")
        name = name.strip()
        if name not in DEFAULT_ROBOTS:
            raise SystemExit(f"fuzz.py: unknown robot {name!r}; use {', '.join(DEFAULT_ROBOTS)}")
        try:
            out[name] = int(count) if count else 1
        except ValueError:
            raise SystemExit(f"fuzz.py: bad count in {item!r}") from None
        if out[name] < 0:
            raise SystemExit(f"fuzz.py: negative count in {item!r}")
    if not out or sum(out.values()) == 0:
        raise SystemExit("fuzz.py: --robots selects no moves")
    return out


def reduced(weights: Mapping[str, int]) -> dict[str, int]:
    """``weights`` divided by their greatest common divisor, zeros dropped."""
    g = 0
    for w in weights.values():
        g = math.gcd(g, int(w))
    return {k: int(w) // g for k, w in weights.items() if w > 0}


def categories(weights: Mapping[str, int], n: int) -> list[str]:
    """``n`` robot categories in proportion to ``weights``, evenly interleaved.

    Smooth weighted round robin: every prefix is within one move per category
    of the exact proportions, so the plan of ``n`` moves is a prefix of the plan
    of more (a file of 3000 moves resumes into one of 10 000).
    """
    w = reduced(weights)
    total = sum(w.values())
    credit = dict.fromkeys(w, 0)
    out = []
    for _ in range(n):
        for c in w:
            credit[c] += w[c]
        best = max(w, key=lambda c: credit[c])
        credit[best] -= total
        out.append(best)
    return out


def make_plan(
    weights: Mapping[str, int],
    n: int,
    seed: int,
    fixed: bool = True,
    friction: bool = False,
    accel: bool = False,
) -> list[Case]:
    """The planned moves: fixed reproductions first, then ``n`` seeded random moves.

    With ``friction`` every random move's robot gets a seeded friction set
    (``+fr<k>``) and the fixed cases hold the inductance-and-friction ones;
    with ``accel`` a share :data:`ACCEL_SHARE` of the random moves gets a
    seeded acceleration-limit set (``+acc<k>``), which leaves the other
    moves of the plan as they are.
    """
    plan: list[Case] = []
    if fixed:
        for name, robot, qs, qg in FIXED:
            if weights.get(robot.split("-")[0], 0) > 0:
                plan.append(Case(len(plan), robot, f"fixed:{name}", qs, qg))
        if weights.get("planar_2r", 0) > 0:
            for elbow in ("righty", "lefty"):
                for robot in ("planar_2r", "planar_2r-flat"):
                    plan.append(Case(len(plan), robot, f"fixed:paper-{elbow}"))
            # the paper's case (a) with armature inductance La > 0 on the drives (documented,
            # but no bundled arm has it)
            plan.append(Case(len(plan), "planar_2r-la", "fixed:paper-righty"))
            if friction:  # inductance and the Coulomb step together: jumps at the cuts
                for k in LA_FRICTION_SETS:
                    plan.append(Case(len(plan), f"planar_2r-la+fr{k}", "fixed:paper-righty"))
    for cat in categories(weights, n):
        i = len(plan)
        sub = np.random.default_rng([seed, i, 1])
        if cat == "planar_2r":
            key = "planar_2r" if sub.random() < 0.5 else "planar_2r-flat"
        elif cat == "chain":
            nj = int(sub.integers(CHAIN_JOINTS[0], CHAIN_JOINTS[1] + 1))
            key = f"chain{nj}-{int(sub.integers(0, CHAIN_SEEDS))}"
        else:
            key = cat
        u = sub.random()
        kind = "short" if u < SHORT_SHARE else "tie" if u < SHORT_SHARE + TIE_SHARE else "uniform"
        if friction:
            key += f"+fr{int(np.random.default_rng([seed, i, 3]).integers(FRICTION_SETS))}"
        if accel:
            acc = np.random.default_rng([seed, i, 4])
            if acc.random() < ACCEL_SHARE:
                key += f"+acc{int(acc.integers(ACCEL_SETS))}"
        plan.append(Case(i, key, kind))
    return plan


def move_box(robot: Any, key: str) -> tuple[np.ndarray, np.ndarray]:
    """Where starts and goals are drawn: 20-80 % of the range on real arms, else all of it."""
    lo = np.where(np.isfinite(robot.lower), robot.lower, -math.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, math.pi)
    a, b = (0.2, 0.8) if base_key(key) in REAL_ARMS else (0.001, 0.999)
    return lo + a * (hi - lo), lo + b * (hi - lo)


def make_move(robot: Any, case: Case, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Start and goal of a planned move (seeded by ``seed`` and the case's index)."""
    if case.q_start is not None and case.q_goal is not None:
        return np.array(case.q_start, float), np.array(case.q_goal, float)
    if case.kind.startswith("fixed:paper-"):
        elbow = case.kind.rsplit("-", 1)[1]
        return (
            ptpopt.planar_ik(robot, PAPER_XY[0], elbow),
            ptpopt.planar_ik(robot, PAPER_XY[1], elbow),
        )
    rng = np.random.default_rng([seed, case.index, 2])
    lo, hi = move_box(robot, case.robot)
    nj = len(lo)
    vlim = np.asarray(robot.velocity_limit, float)
    qs = rng.uniform(lo, hi)
    qg = rng.uniform(lo, hi)
    if case.kind == "short":
        tiny = rng.random(nj) < 0.5
        if tiny.all():
            tiny[rng.integers(nj)] = False
        if not tiny.any():
            tiny[rng.integers(nj)] = True
        for k in np.flatnonzero(tiny):
            d = 10.0 ** rng.uniform(-11, -2) * rng.choice((-1.0, 1.0))
            if not lo[k] <= qs[k] + d <= hi[k]:
                d = -d
            qg[k] = qs[k] + d
    elif case.kind == "tie":
        b, k = rng.choice(nj, size=2, replace=False)
        sign = np.where(rng.random(nj) < 0.5, -1.0, 1.0)
        room = np.where(sign > 0, hi - qs, qs - lo)
        flip = room < 0.25 * (hi - lo)
        sign = np.where(flip, -sign, sign)
        room = np.where(sign > 0, hi - qs, qs - lo)
        tau = rng.uniform(0.3, 1.0) * min(room[b] / vlim[b], room[k] / vlim[k])
        eps = 0.0 if rng.random() < 0.2 else 10.0 ** rng.uniform(-13, -2)
        dq = sign * rng.uniform(0.0, 1.0, nj) * np.minimum(room, tau * vlim * (1 - 1e-3))
        dq[b] = sign[b] * tau * vlim[b]
        dq[k] = sign[k] * tau * vlim[k] * (1.0 - eps)
        qg = np.clip(qs + dq, lo, hi)
    return qs, qg


# --------------------------------------------------------------------------------------------
# running moves (in a worker process or in this one)

_ROBOTS: dict[str, Any] = {}
_TMP: list[tempfile.TemporaryDirectory[str]] = []


def friction_set(robot: Any, k: int) -> dict[str, Any]:
    """``robot``'s drives with the ``k``-th seeded random friction set added."""
    rng = np.random.default_rng([FRICTION_SETS, k])
    out = {}
    for j in robot.joint_names:
        fr = {f: float(rng.uniform(0.0, top)) for f, top in FRICTION_MAX.items()}
        if k % 3 == 0:  # Gaz et al.'s smooth form too
            fr.update(
                sigmoid_friction=float(rng.uniform(0.0, 2.0)),
                sigmoid_slope=float(rng.uniform(2.0, 20.0)),
                sigmoid_offset=float(rng.uniform(-0.05, 0.05)),
            )
        out[j] = dataclasses.replace(robot.drives[j], **fr)
    return out


def accel_set(robot: Any, k: int) -> list[float]:
    """The ``k``-th seeded acceleration-limit set of ``robot`` [rad/s^2], one per joint."""
    rng = np.random.default_rng([ACCEL_SETS, k, 7])
    u = rng.uniform(*ACCEL_PER_SPEED, len(robot.joint_names))
    return (np.asarray(robot.velocity_limit, float) * u).tolist()


def base_key(key: str) -> str:
    """The robot key without its friction and acceleration sets (``ur5+fr3+acc1`` -> ``ur5``)."""
    return key.partition("+")[0]


def get_robot(key: str) -> Any:
    """The robot of a case key, loaded once per process."""
    if key not in _ROBOTS and "+acc" in key:
        head, _, k = key.rpartition("+acc")
        base = get_robot(head)
        _ROBOTS[key] = ptpopt.load_robot(
            base.source,
            drives=dict(base.drives),
            gravity=base.gravity.tolist(),
            lock=dict(base.locked),
            acceleration_limits=accel_set(base, int(k)),
        )
    if key not in _ROBOTS and "+fr" in key:
        base = get_robot(base_key(key))
        drives = friction_set(base, int(key.partition("+fr")[2]))
        _ROBOTS[key] = ptpopt.load_robot(
            base.source, drives=drives, gravity=base.gravity.tolist(), lock=dict(base.locked)
        )
    if key not in _ROBOTS:
        if key.startswith("chain"):
            n, s = (int(x) for x in key[5:].split("-"))
            if not _TMP:
                _TMP.append(tempfile.TemporaryDirectory(prefix="fuzz-chains-"))
            path = Path(_TMP[0].name) / f"{key}.urdf"
            path.write_text(random_chain_urdf(n, s))
            _ROBOTS[key] = ptpopt.load_robot(path)
        else:
            name, _, variant = key.partition("-")
            robot = ptpopt.load_robot(name, gravity=variant != "flat")
            if variant == "la":  # the same arm with armature inductance on every drive
                drives = {
                    j: dataclasses.replace(robot.drives[j], inductance=INDUCTANCE)
                    for j in robot.joint_names
                }
                robot = ptpopt.load_robot(name, drives=drives)
            _ROBOTS[key] = robot
    return _ROBOTS[key]


def run_case(
    case: Case, seed: int, subintervals: int = SUBINTERVALS, law: str = "double-trapezoid"
) -> dict[str, Any]:
    """Optimise one planned move with ``law`` and check its result: the move's JSON record."""
    rec: dict[str, Any] = {"index": case.index, "robot": case.robot, "kind": case.kind}
    try:
        robot = get_robot(case.robot)
        qs, qg = make_move(robot, case, seed)
    except Exception as err:  # noqa: BLE001 - the checker's own failure is a row
        rec["checks"] = {"checker": 1.0}
        rec["error"] = f"setup: {type(err).__name__}: {err}"
        return rec
    rec["q_start"], rec["q_goal"] = qs.tolist(), qg.tolist()
    t0 = time.perf_counter()
    try:
        result = ptpopt.optimize(robot, qs, qg, **law_keywords(law))
    except Exception as err:  # noqa: BLE001 - any exception is counted
        rec["t_opt"] = time.perf_counter() - t0
        rec["checks"] = {"raised": 1.0}
        rec["error"] = f"{type(err).__name__}: {err}"
        return rec
    rec["t_opt"] = time.perf_counter() - t0
    rec.update(
        status=int(result.status),
        success=bool(result.success),
        message=result.message,
        T=result.duration,
        e_ref=result.energy_ref,
        e_opt=result.energy_opt,
        min_distance_opt=result.min_distance_opt,
        free=list(result.free),
    )
    checks: dict[str, float] = {"raised": 0.0}
    if result.status == 3:
        rec["checks"] = checks
        return rec
    t1 = time.perf_counter()
    try:
        values = check_result(robot, qs, qg, result, subintervals)
    except Exception as err:  # noqa: BLE001 - the checker's own failure is a row
        checks["checker"] = 1.0
        rec["error"] = f"checker: {type(err).__name__}: {err}\n{traceback.format_exc(limit=3)}"
        values = {}
    else:
        checks["checker"] = 0.0
    rec["t_check"] = time.perf_counter() - t1
    for k, v in values.items():
        if k.startswith("_"):
            rec[k[1:]] = v
        else:
            checks[k] = v
    rec["checks"] = checks
    return rec


def _init_worker(counter: Any, pin: bool) -> None:
    """Worker start: one BLAS/OpenMP thread; with as many workers as CPUs, one CPU each."""
    if pin and hasattr(os, "sched_setaffinity"):
        with counter.get_lock():
            k = counter.value
            counter.value += 1
        cpus = sorted(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpus[k % len(cpus)]})


def _run_task(args: tuple[Case, int, int, str]) -> dict[str, Any]:
    return run_case(*args)


THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def run_cases(
    cases: Sequence[Case],
    seed: int,
    workers: int,
    subintervals: int = SUBINTERVALS,
    law: str = "double-trapezoid",
) -> Iterable[dict[str, Any]]:
    """Records of ``cases`` as they complete (any order)."""
    if workers <= 1:
        for c in cases:
            yield run_case(c, seed, subintervals, law)
        return
    old = {v: os.environ.get(v) for v in THREAD_VARS}
    for v in THREAD_VARS:
        os.environ[v] = "1"
    ctx = mp.get_context("spawn")
    counter = ctx.Value("i", 0)
    try:
        ncpu = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
        with cf.ProcessPoolExecutor(
            workers,
            mp_context=ctx,
            initializer=_init_worker,
            initargs=(counter, workers >= ncpu > 1),
        ) as pool:
            todo = iter(cases)
            running: set[cf.Future[dict[str, Any]]] = set()
            for c in todo:
                running.add(pool.submit(_run_task, (c, seed, subintervals, law)))
                if len(running) >= 4 * workers:
                    break
            while running:
                done, running = cf.wait(running, return_when=cf.FIRST_COMPLETED)
                for f in done:
                    yield f.result()
                    nxt = next(todo, None)
                    if nxt is not None:
                        running.add(pool.submit(_run_task, (nxt, seed, subintervals, law)))
    finally:
        for v, val in old.items():
            if val is None:
                os.environ.pop(v, None)
            else:
                os.environ[v] = val


# --------------------------------------------------------------------------------------------
# the JSONL file (resumable)


def read_done(
    path: Path, header: dict[str, Any], truncate: bool = True
) -> dict[int, dict[str, Any]]:
    """Records already in ``path`` (written with the same ``header``); a cut last line is dropped.

    Raises:
        SystemExit: The file was written with other options, or a line other
            than the last is unreadable.
    """
    if not path.exists() or path.stat().st_size == 0:
        return {}
    raw = path.read_bytes()
    lines = raw.split(b"\n")
    good_end = 0
    records: dict[int, dict[str, Any]] = {}
    seen_header = False
    pos = 0
    for n, line in enumerate(lines):
        end = pos + len(line) + 1
        last = n == len(lines) - 1
        if not line.strip():
            pos = end
            continue
        try:
            obj = json.loads(line)
            if last:  # no newline after it: written only in part
                raise ValueError("no newline")
        except ValueError:
            if last or all(not x.strip() for x in lines[n + 1 :]):
                break
            raise SystemExit(
                f"fuzz.py: {path}: line {n + 1} is not JSON; use another --out"
            ) from None
        if not seen_header:
            if obj.get("header") != header:
                raise SystemExit(
                    f"fuzz.py: {path} was written with other options ({obj.get('header')}); "
                    "use another --out or the same options"
                )
            seen_header = True
        else:
            records[int(obj["index"])] = obj
        good_end = end
        pos = end
    if truncate and good_end < len(raw):
        with open(path, "r+b") as f:
            f.truncate(good_end)
    if not seen_header:
        return {}
    return records


# --------------------------------------------------------------------------------------------
# the table


@dataclass
class Row:
    """Aggregate of one check over the moves."""

    check: Check
    cases: int = 0
    bad: list[int] = field(default_factory=list)
    worst: float | None = None
    worst_index: int | None = None

    def add(self, index: int, value: float) -> None:
        """Count one case."""
        self.cases += 1
        if self.check.violates(value):
            self.bad.append(index)
        if self.worst is None or math.isnan(self.worst):
            worse = self.worst is None
        elif math.isnan(value):
            worse = True
        else:
            worse = value < self.worst if self.check.lower else value > self.worst
        if worse:
            self.worst, self.worst_index = value, index


def aggregate(records: Iterable[dict[str, Any]]) -> dict[str, Row]:
    """Rows of the table from move records."""
    rows = {c.key: Row(c) for c in CHECKS}
    for rec in records:
        for key, value in rec.get("checks", {}).items():
            if key in rows:
                rows[key].add(int(rec["index"]), float(value))
    return rows


def _fmt(v: float | None, key: str) -> str:
    if v is None:
        return "-"
    if key in ("raised", "checker"):
        return f"{int(v)}"
    if v == 0:
        return "0"
    if key == "speed":
        return f"{v:.17g}"
    return f"{v:.3g}"


def report(
    records: Sequence[dict[str, Any]], wall: float | None = None, planned: int | None = None
) -> tuple[str, int]:
    """The printed report and the number of violations."""
    rows = aggregate(records)
    by_index = {int(r["index"]): r for r in records}
    lines = [
        f"{'guarantee':<44} {'cases':>7} {'violations':>10} {'worst':>22}  tolerance",
        "-" * 100,
    ]
    total = 0
    for c in CHECKS:
        row = rows[c.key]
        total += len(row.bad)
        lines.append(
            f"{c.title:<44} {row.cases:>7} {len(row.bad):>10} {_fmt(row.worst, c.key):>22}  "
            f"{c.tolerance}"
        )
    lines.append("")
    # statuses and timing per robot category
    cats: dict[str, list[dict[str, Any]]] = {}
    for r in records:
        cat = "chain" if r["robot"].startswith("chain") else r["robot"]
        cats.setdefault(cat, []).append(r)
    lines.append(
        f"{'robot':<16} {'moves':>6} {'st0':>5} {'st1':>5} {'st2':>5} {'st3':>5} {'raised':>6} "
        f"{'opt med':>8} {'opt p90':>8} {'opt max':>8} {'check med':>9} {'check max':>9}  [s]"
    )
    for cat in sorted(cats):
        rs = cats[cat]
        st = [sum(1 for r in rs if r.get("status") == s) for s in range(4)]
        raised = sum(1 for r in rs if r.get("checks", {}).get("raised", 0) > 0)
        to = sorted(r["t_opt"] for r in rs if "t_opt" in r)
        tc = sorted(r["t_check"] for r in rs if "t_check" in r)

        def q(xs: list[float], p: float) -> str:
            return f"{xs[min(len(xs) - 1, int(p * len(xs)))]:.3f}" if xs else "-"

        lines.append(
            f"{cat:<16} {len(rs):>6} {st[0]:>5} {st[1]:>5} {st[2]:>5} {st[3]:>5} {raised:>6} "
            f"{(f'{statistics.median(to):.3f}' if to else '-'):>8} {q(to, 0.9):>8} "
            f"{(f'{to[-1]:.3f}' if to else '-'):>8} "
            f"{(f'{statistics.median(tc):.3f}' if tc else '-'):>9} "
            f"{(f'{tc[-1]:.3f}' if tc else '-'):>9}"
        )
    n_roots = sum(r.get("roots", 0) for r in records)
    lines.append(
        f"independent integration: {SUBINTERVALS} and {2 * SUBINTERVALS} sub-intervals over T, "
        f"{GL_NODES} Gauss-Legendre nodes each, {int(n_roots)} power sign changes located"
    )
    if wall is not None:
        lines.append(f"wall time of this run: {wall:.1f} s")
    if planned is not None and planned != len(records):
        lines.append(f"INCOMPLETE: {len(records)} of {planned} planned moves in this table")
    # the violations, with reproductions
    bad_moves = sorted({i for row in rows.values() for i in row.bad})
    if bad_moves:
        lines.append("")
        lines.append(f"violating moves ({len(bad_moves)}):")
        for i in bad_moves[:60]:
            r = by_index[i]
            what = ", ".join(
                f"{k}={_fmt(float(v), k)}"
                for k, v in r.get("checks", {}).items()
                if k in CHECK_BY_KEY and CHECK_BY_KEY[k].violates(float(v))
            )
            lines.append(f"  #{i} {r['robot']} {r['kind']} status={r.get('status')}: {what}")
            lines.append(
                f"     robot = {_robot_expr(r['robot'])}; "
                f"optimize(robot, {r.get('q_start')}, {r.get('q_goal')})"
            )
            if "e_ref" in r:
                nan = float("nan")
                lines.append(
                    f"     E_ref={r['e_ref']:.10g} (indep {r.get('e_indep_ref', nan):.10g})"
                    f" E_opt={r['e_opt']:.10g} (indep {r.get('e_indep_opt', nan):.10g})"
                    f" min_distance_opt={r.get('min_distance_opt')}"
                )
            if r.get("error"):
                lines.append("     " + r["error"].splitlines()[0])
        if len(bad_moves) > 60:
            lines.append(f"  ... and {len(bad_moves) - 60} more (see the JSONL file)")
    lines.append("")
    lines.append(f"VIOLATIONS: {total}")
    return "\n".join(lines), total


def _robot_expr(key: str) -> str:
    """How to load the robot of a case key (for the reproduction lines)."""
    if "+acc" in key:
        head, _, k = key.rpartition("+acc")
        return f"{_robot_expr(head)} with acceleration_limits=accel_set(<it>, {k})"
    if "+fr" in key:
        k = key.partition("+fr")[2]
        base = _robot_expr(base_key(key))
        return f"{base} with drives=friction_set(<it>, {k}) (dev/contract/fuzz.py)"
    if key.startswith("chain"):
        n, s = key[5:].split("-")
        return f"load_robot(<a file holding random_chain_urdf({n}, {s})>)"
    name, _, variant = key.partition("-")
    if variant == "flat":
        return f"load_robot({name!r}, gravity=False)"
    if variant == "la":
        return f"load_robot({name!r}, drives=<bundled drives with inductance={INDUCTANCE:g}>)"
    return f"load_robot({name!r})"


# --------------------------------------------------------------------------------------------


def main(argv: Sequence[str] | None = None) -> int:
    """Command line; returns the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=None, help="random moves (default 10000)")
    ap.add_argument("--quick", action="store_true", help=f"{QUICK_N} random moves")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--robots",
        default=None,
        help="mix, e.g. planar_2r:7000,ur5:1000,panda:1000,chain:1000 (counts; proportions "
        "when --n or --quick is given)",
    )
    ap.add_argument("--workers", type=int, default=1, help="processes (spawn), default 1")
    ap.add_argument(
        "--law",
        default="double-trapezoid",
        choices=LAWS,
        help="the law optimised (default the paper's double trapezoid; "
        "piecewise-linear-fast: the richer law's fast search)",
    )
    ap.add_argument("--out", type=Path, default=None, help="JSONL file, one move per line")
    ap.add_argument("--no-fixed", action="store_true", help="leave out the fixed reproductions")
    ap.add_argument(
        "--friction",
        action="store_true",
        help=f"random joint friction on every random move (one of {FRICTION_SETS} seeded sets)",
    )
    ap.add_argument(
        "--accel",
        action="store_true",
        help=f"acceleration limits on {100 * ACCEL_SHARE:.0f} %% of the random moves "
        f"(one of {ACCEL_SETS} seeded sets)",
    )
    ap.add_argument("--subintervals", type=int, default=SUBINTERVALS, help=argparse.SUPPRESS)
    ap.add_argument("--strict", action="store_true", help="exit 1 when there are violations")
    ap.add_argument(
        "--report", action="store_true", help="only print the table of what --out holds"
    )
    ap.add_argument("--progress", type=float, default=30.0, help="seconds between progress lines")
    args = ap.parse_args(argv)

    weights = parse_robots(args.robots) if args.robots else dict(DEFAULT_ROBOTS)
    if args.n is not None:
        n = args.n
    elif args.quick:
        n = QUICK_N
    elif args.robots:
        n = sum(weights.values())
    else:
        n = sum(DEFAULT_ROBOTS.values())
    if n < 0:
        raise SystemExit("fuzz.py: --n must be >= 0")
    plan = make_plan(
        weights, n, args.seed, fixed=not args.no_fixed, friction=args.friction, accel=args.accel
    )
    counts: dict[str, int] = {}
    for c in plan:
        if not c.kind.startswith("fixed:"):
            counts[c.category] = counts.get(c.category, 0) + 1
    header = {
        "seed": args.seed,
        "weights": reduced(weights),
        "fixed": not args.no_fixed,
        "subintervals": args.subintervals,
        "ptpopt": ptpopt.__version__,
    }
    if args.law != "double-trapezoid":  # files of the default law keep their old header
        header["law"] = args.law
    if args.friction:
        header["friction"] = FRICTION_SETS
    if args.accel:
        header["accel"] = [ACCEL_SETS, ACCEL_SHARE]
    print(
        f"fuzz.py: {len(plan)} moves ({n} random: "
        + ", ".join(f"{k} {v}" for k, v in counts.items())
        + f"; {len(plan) - n} fixed), seed {args.seed}, "
        f"{args.workers} worker(s), ptpopt {ptpopt.__version__} from "
        f"{Path(ptpopt.__file__).parent}",
        flush=True,
    )
    done: dict[int, dict[str, Any]] = {}
    t0 = last = time.perf_counter()
    with contextlib.ExitStack() as stack:
        out = None
        if args.out is not None:
            args.out.parent.mkdir(parents=True, exist_ok=True)
            done = read_done(args.out, header, truncate=not args.report)
            if done:
                print(f"{args.out}: {len(done)} moves done", flush=True)
            if not args.report:
                out = stack.enter_context(open(args.out, "a", encoding="utf-8"))
                if args.out.stat().st_size == 0:
                    out.write(json.dumps({"header": header}) + "\n")
                    out.flush()
        for c in plan:
            r = done.get(c.index)
            if r is not None and (r["robot"], r["kind"]) != (c.robot, c.kind):
                raise SystemExit(f"fuzz.py: {args.out}: move {c.index} is not this plan's")
        todo = [] if args.report else [c for c in plan if c.index not in done]
        records = [done[c.index] for c in plan if c.index in done]
        for rec in run_cases(todo, args.seed, args.workers, args.subintervals, args.law):
            records.append(rec)
            if out is not None:
                out.write(json.dumps(rec) + "\n")
                out.flush()
            now = time.perf_counter()
            if args.progress > 0 and now - last >= args.progress:
                last = now
                nbad = sum(len(r.bad) for r in aggregate(records).values())
                print(
                    f"  {len(records)}/{len(plan)} moves, {now - t0:.0f} s, {nbad} violations",
                    flush=True,
                )
    records.sort(key=lambda r: int(r["index"]))
    text, total = report(records, None if args.report else time.perf_counter() - t0, len(plan))
    print(text, flush=True)
    return 1 if (args.strict and total > 0) else 0


if __name__ == "__main__":
    sys.exit(main())
