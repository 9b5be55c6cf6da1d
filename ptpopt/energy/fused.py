r"""The search's energy integrand in one compiled pass (optional, with numba).

:func:`~ptpopt.energy.piecewise_energy` turns the torques and speeds at the
Gauss-Legendre nodes of every piece into each motor's current, voltage and
power, their integrals over each piece, and the exact integral of the
power's positive part (:func:`~ptpopt.energy.quadrature.positive_part`).
In numpy that is some forty array operations per batch, each with its own
overhead and temporary arrays; on the search's batches (a gradient's 11
candidates: about 2,000 rows of 4 nodes) the operations cost more than the
inverse dynamics they follow. :func:`node_integrals` does the same
arithmetic in one loop over the rows, compiled by numba, in blocks of
:data:`ROWS` rows (:func:`_integrals_blocked`, the same numbers to the bit).

Same model, same rule: the current and friction of
:func:`~ptpopt.energy.electrical.motor_current`, the voltage of
:func:`~ptpopt.energy.electrical.armature_voltage`, the positive part
classified on the same grid and its roots by the same safeguarded Newton
steps. Only the order of a few floating-point sums differs, so the values
agree with the numpy path to rounding (``tests/energy/test_fused.py``: to
1e-13 relative on every bundled friction model, both gearboxes and both
buses). A row whose Legendre coefficients bound it to one sign
(``|c_0| > sum |c_k|``, with a margin) skips the grid: the grid would find
the same sign.

Used only where it applies: no drive inductance (the inductive terms stay
in numpy), and the fixed rule of the search (the adaptive, error-controlled
:func:`~ptpopt.energy.energy` that every reported energy comes from is
numpy only). Without numba, or with the environment variable
:data:`ptpopt._jit.JIT_ENV` set to ``0``, the numpy path runs; the results agree to
rounding either way (:mod:`ptpopt._jit`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .._jit import call, compiler, enabled, vector_math
from .._threads import SMALL_BATCH, MeasuredThreads, split, team_size
from .quadrature import NEWTON_STEPS

if TYPE_CHECKING:
    from .electrical import DriveArrays
    from .model import EnergyModel
    from .quadrature import Quadrature

SIGN_MARGIN = 1e-12
"""A row is one-signed without the grid when ``|c_0| - sum_k |c_k| > SIGN_MARGIN sum_k |c_k|``."""

__all__ = [
    "SIGN_MARGIN",
    "drawn_applies",
    "drawn_energies",
    "enabled",
    "node_integrals",
    "positive_part_weights",
    "sum_over_pieces",
]

_THREADS: dict[tuple[int, int], MeasuredThreads] = {}
"""One thread or the team for :func:`node_integrals`'s rows, whichever is measured faster:
timed per ``(joints, nodes)`` (a row's cost grows with both)."""


def node_integrals(
    tau: np.ndarray,
    vel: np.ndarray,
    half: np.ndarray,
    Q: Quadrature,
    drv: DriveArrays,
    model: EnergyModel,
) -> dict[str, Any]:
    """Per-piece integrals of ``K`` motions, as ``integrate._pieces`` returns them.

    Args:
        tau: Rigid-body joint torques [N m] at the nodes, ``(K, P, m, nj)``
            in any memory order (the RNEA's columns, transposed).
        vel: Joint speeds [rad/s] at the nodes, same shape.
        half: Half-lengths of the pieces [s], ``(K, P)``.
        Q: The quadrature (``m`` nodes).
        drv: The drive constants (no inductance).
        model: The energy model (its ``gearbox`` and ``bus``).

    Returns:
        ``pos``, ``copper``, ``electromechanical``, ``friction`` ``(K, P, nj)``
        (``friction`` ``None`` without friction: zero),
        ``bus`` ``(K, P)`` (shared bus) or ``None``, and the node values
        ``cur``, ``volt`` ``(K, P, nj, m)``, and ``node_peaks``: the
        largest ``|cur|`` and ``|volt|`` at the nodes and piece ends, each
        ``(K, nj)`` (:func:`~ptpopt.energy.quadrature.node_peak`).
    """
    K, P, m, nj = tau.shape
    pos, copper, em, fric, bus, cur, volt, peak = _integrand(tau, vel, half, Q, drv, model)
    fr = drv.has_friction
    shape = (K, P, nj)
    return {
        "pos": pos.reshape(shape),
        "copper": copper.reshape(shape),
        "electromechanical": em.reshape(shape),
        "friction": fric.reshape(shape) if fr else None,
        "bus": bus.reshape(K, P) if model.bus == "shared" else None,
        "cur": cur.reshape(K, P, nj, m),
        "volt": volt.reshape(K, P, nj, m),
        "node_peaks": tuple(peak.reshape(K, P, nj, 2).max(axis=1).transpose(2, 0, 1)),
    }


def _integrand(
    tau: np.ndarray,
    vel: np.ndarray,
    half: np.ndarray,
    Q: Quadrature,
    drv: DriveArrays,
    model: EnergyModel,
) -> tuple[np.ndarray, ...]:
    """The compiled integrand's arrays, one row per piece of each motion (:func:`node_integrals`).

    ``(pos, copper, electromechanical, friction, bus, cur, volt, peak)``, shapes
    ``(R, nj)`` four times, ``(R,)``, ``(R, nj, m)`` twice and ``(R, nj, 2)``, with
    ``R = K P`` (the peaks: the largest ``|cur|`` and ``|volt|`` of each piece).
    """
    K, P, m, nj = tau.shape
    drive, rule, flags = _constants(Q, drv, model)
    R = K * P
    tau_r = np.ascontiguousarray(tau.reshape(R, m, nj))
    vel_r = np.ascontiguousarray(vel.reshape(R, m, nj))
    half_r = np.ascontiguousarray(half.reshape(R))
    out = (
        *(np.empty((R, nj)) for _ in range(3)),
        np.zeros((R, nj)),
        np.zeros(R),
        np.empty((R, nj, m)),
        np.empty((R, nj, m)),
        np.empty((R, nj, 2)),
    )
    # blocks of rows, unless numba would vectorise tanh with SVML (_jit.vector_math)
    if vector_math():
        loop, extra = _compiled()["_integrals"], ()
    else:  # the motions share their friction's tanh where their speeds are the same
        share = drv.sigmoid is not None and K > 1
        TF = np.empty((R, nj, m)) if share else _NO_FRICTION
        loop, extra = _compiled()["_integrals_blocked"], (P if share else 0, TF)

    def fill(lo: int, hi: int) -> None:
        call(
            loop, tau_r, vel_r, half_r, drive, flags, rule, NEWTON_STEPS, SIGN_MARGIN, out,
            lo, hi, *extra,
        )  # fmt: skip

    # each row alone: the same numbers on one thread or split over the team
    team = team_size() if R >= SMALL_BATCH else 1
    threads = _THREADS.get((nj, m)) or _THREADS.setdefault((nj, m), MeasuredThreads())
    threads.run(R, team, lambda k: split(R, k, fill))
    return out


_NO_FRICTION = np.empty((1, 1, 1))
""":func:`_integrals_blocked`'s ``TF`` when the motions share no friction torques (never read)."""


DRAWN_MAX_JOINTS = 7
""":func:`drawn_energies` takes arms up to this many joints: numpy sums a row of fewer than
eight values in order (``0 + x_0 + x_1 + ...``), which its loop repeats; from eight on,
pairwise."""


def drawn_applies(drv: DriveArrays, model: EnergyModel, n_joints: int) -> bool:
    """Whether :func:`drawn_energies` gives ``piecewise_energy``'s ``drawn`` for these drives.

    No inductance and no Coulomb friction (the numpy path cuts a piece where a
    Coulomb step reverses), one bus per motor, 2 to :data:`DRAWN_MAX_JOINTS`
    joints, and the compiled loops on (:func:`enabled`).
    """
    return (
        2 <= n_joints <= DRAWN_MAX_JOINTS
        and not drv.has_inductance
        and not drv.has_coulomb
        and model.bus != "shared"
        and enabled(n_joints)
    )


def drawn_energies(
    tau: np.ndarray,
    vel: np.ndarray,
    half: np.ndarray,
    Q: Quadrature,
    drv: DriveArrays,
    model: EnergyModel,
    limits: np.ndarray | None = None,
    scale: float = 0.0,
) -> np.ndarray:
    """The drawn energy [J] of ``K`` motions, penalised at their drive limits if asked.

    The search's value of a batch, to the bit: ``piecewise_energy``'s
    ``drawn`` (what ``integrate._sums`` and ``integrate._assemble`` make of
    the integrand's rows) plus, with ``limits``, ``scale`` times the summed
    relative excess of each joint's node peaks over them (the search's
    ``penalised``), in one compiled pass after the integrand: the same
    operations in the same order, without the per-piece arrays, the
    dictionaries and the dozen numpy calls of that path, which cost a
    one-candidate batch more than its integrand (``dev/bench/evaluation_cost.py``).
    ``tests/energy/test_fused.py`` holds the two paths to the bit. Only
    where :func:`drawn_applies`.

    Args:
        tau, vel, half, Q, drv, model: As :func:`node_integrals`.
        limits: ``(3, nj)``: the motor torque [N m], current [A] and bus
            voltage [V] each peak is held to (``inf`` where none), already
            times ``1 - margin``; ``None``: no penalty.
        scale: The penalty [J] per unit of relative excess.

    Returns:
        ``(K,)``.
    """
    K = tau.shape[0]
    E = np.empty(K)
    if K == 0:
        return E
    pos, copper, em, _, _, _, _, peak = _integrand(tau, vel, half, Q, drv, model)
    lim = np.empty((3, 0)) if limits is None else np.ascontiguousarray(limits, dtype=float)
    call(
        _compiled()["_drawn"], pos, copper, em, peak, drv.torque_constant, lim,
        float(model.recovery), limits is not None, float(scale), E,
    )  # fmt: skip
    return E


def _drawn(pos, copper, em, peak, torque_constant, limits, recovery, penalised, scale, out):  # type: ignore[no-untyped-def]
    # per motion k, the operations of integrate._sums, integrate._assemble and the
    # search's penalised, in their order: each joint's sums over the pieces from 0
    # (fused._sums), net = (copper + electromechanical) + 0 (the zero inductive
    # part), the joints' sums from 0, drawn = pos - recovery (pos - net); the peaks'
    # maxima over the pieces (a NaN kept, as numpy's), the torque's from the
    # current's, each field's excess max(peak / limit - 1, 0) summed from 0 over
    # the joints, the fields added to 0 in order, and drawn + scale * excess
    R, nj = pos.shape
    K = out.shape[0]
    P = R // K
    for k in range(K):
        r0 = k * P
        dp = 0.0
        dn = 0.0
        for j in range(nj):
            s = 0.0
            for p in range(P):
                s += pos[r0 + p, j]
            c = 0.0
            for p in range(P):
                c += copper[r0 + p, j]
            e = 0.0
            for p in range(P):
                e += em[r0 + p, j]
            dp += s
            dn += (c + e) + 0.0
        drawn = dp - recovery * (dp - dn)
        if penalised:
            excess = 0.0
            for f in range(3):
                col = 0 if f < 2 else 1  # the torque's peak is the current's
                sf = 0.0
                for j in range(nj):
                    mx = peak[r0, j, col]
                    for p in range(1, P):
                        x = peak[r0 + p, j, col]
                        if mx == mx and (x > mx or x != x):
                            mx = x
                    if f == 0:
                        mx = mx * torque_constant[j]
                    y = mx / limits[f, j] - 1.0
                    # numpy's maximum(y, 0): y where y >= 0 or y is NaN
                    sf += y if (y >= 0.0 or y != y) else 0.0
                excess += sf
            drawn = drawn + scale * excess
        out[k] = drawn


def sum_over_pieces(arrays: list[np.ndarray]) -> list[np.ndarray]:
    """``x.sum(axis=1)`` of C-contiguous ``(K, P, nj)`` arrays, ``nj >= 2``, to the bit.

    numpy reduces the middle axis of such an array in order (``0 + x[:, 0] +
    x[:, 1] + ...``: its pairwise summation applies along the axis that is
    contiguous in memory, here the ``nj >= 2`` joints, not the pieces); this
    compiled loop adds in that order, in one call for all the arrays. Another
    layout numpy may sum pairwise: the caller keeps numpy's sums there
    (``integrate._sums``). On the search's batches the numpy sums cost a
    tenth of the call (their inner loop is ``nj`` long).
    ``tests/energy/test_fused.py`` compares both, bit for bit.
    """
    if not all(x.flags.c_contiguous and x.ndim == 3 for x in arrays):
        raise ValueError("sum_over_pieces takes C-contiguous (K, P, nj) arrays")
    K, P, nj = arrays[0].shape
    out = np.empty((len(arrays), K, nj))
    call(_compiled()["_sums"], tuple(arrays), out)
    return list(out)


def _sums(arrays: tuple, out: np.ndarray) -> None:
    # out[i, k, j] = 0 + arrays[i][k, 0, j] + arrays[i][k, 1, j] + ..., in that order
    # (from numpy's +0: a sum of -0.0 is +0.0, as numpy's)
    for i in range(len(arrays)):
        x = arrays[i]
        K, P, nj = x.shape
        for k in range(K):
            for j in range(nj):
                s = 0.0
                for p in range(P):
                    s += x[k, p, j]
                out[i, k, j] = s


_CONSTANTS: dict[tuple[int, int, str, str], tuple[Any, ...]] = {}
""":func:`_constants` of the latest drives and rules, by their identity (a search evaluates
the same drives on the same rule thousands of times)."""


def _constants(Q: Quadrature, drv: DriveArrays, model: EnergyModel) -> tuple[Any, ...]:
    """``(drive, rule, flags)``: the compiled integrand's drive rows, rule and switches.

    Kept per ``drv`` and ``Q`` by identity: both are read only (a
    :class:`DriveArrays` is never changed in place; new drives are a new one).
    """
    key = (id(drv), id(Q), model.gearbox, model.bus)
    hit = _CONSTANTS.get(key)
    if hit is not None and hit[0] is drv and hit[1] is Q:  # the same objects, not new ones
        return hit[2]  # type: ignore[no-any-return]
    nj = drv.resistance.shape[0]
    zeros = np.zeros(nj)
    fr = drv.has_friction
    sig = drv.sigmoid is not None
    per = drv.current_per_torque
    # the per-torque factor where the load drives the motor back (gearbox="physical")
    back = (1.0 / (per * drv.gear_ratio_kt)) / drv.gear_ratio_kt
    drive = np.stack(
        [
            per,
            back,
            drv.resistance,
            drv.emf_per_speed,
            drv.viscous if fr else zeros,
            drv.coulomb if fr else zeros,
            *(drv.sigmoid if sig else (zeros, zeros, zeros)),
        ]
    )
    rule = _rule(Q)
    flags = (fr, sig, model.gearbox == "physical", model.bus == "shared")
    if len(_CONSTANTS) >= 8:
        _CONSTANTS.clear()
    # the entry holds drv and Q, so neither id can be reused while it is kept
    out = (drive, rule, flags)
    _CONSTANTS[key] = (drv, Q, out)
    return out


def _rule(Q: Quadrature) -> tuple[np.ndarray, ...]:
    """The quadrature's arrays as the compiled loops read them (contiguous; ``Q``'s own where
    they are already)."""
    return (
        Q.w,
        Q.grid,
        np.ascontiguousarray(Q.to_grid),
        np.ascontiguousarray(Q.to_grid_int),
        np.ascontiguousarray(Q.to_coef),
        np.ascontiguousarray(Q.integ),
        np.ascontiguousarray(Q.der_coef),
    )


def _legval(x: float, c: np.ndarray) -> float:
    # the Legendre recurrence of quadrature._legvander, summed as it goes
    n = c.shape[0]
    v0 = 1.0
    s = c[0]
    if n == 1:
        return s
    v1 = x
    s += c[1] * v1
    for i in range(2, n):
        v2 = (v1 * x * (2 * i - 1) - v0 * (i - 1)) / i
        s += c[i] * v2
        v0 = v1
        v1 = v2
    return s


def _positive(f: np.ndarray, rule: tuple, steps: int, margin: float, work: tuple) -> float:
    # int_{-1}^{1} max(p, 0) of the node interpolant p of f (as quadrature.positive_part)
    w, grid, to_grid, to_grid_int, to_coef, integ, der_coef = rule
    fg, coef, dc, ic = work
    m = f.shape[0]
    G = grid.shape[0]
    for j in range(m):
        if f[j] != f[j]:  # a NaN row is NaN, as in numpy
            return f[j]
    for i in range(m):
        s = 0.0
        for j in range(m):
            s += f[j] * to_coef[j, i]
        coef[i] = s
    rest = 0.0
    for i in range(1, m):
        rest += abs(coef[i])
    if coef[0] - rest > margin * rest:  # positive everywhere: the grid would agree
        s = 0.0
        for j in range(m):
            s += f[j] * w[j]
        return s
    if coef[0] + rest < -margin * rest:  # negative everywhere
        return 0.0
    if m == 2 and coef[1] != 0:  # a line: its one root, where the grid's search ends too
        c0 = coef[0]
        c1 = coef[1]
        r = min(1.0, max(-1.0, -c0 / c1))
        if c1 > 0:  # int_r^1 (c0 + c1 x) dx
            return c0 * (1.0 - r) + 0.5 * c1 * (1.0 - r * r)
        return c0 * (r + 1.0) + 0.5 * c1 * (r * r - 1.0)
    lo = np.inf
    hi = -np.inf
    for j in range(m):
        lo = min(lo, f[j])
        hi = max(hi, f[j])
    for g in range(G):
        s = _grid_value(f, to_grid, g)
        fg[g] = s
        lo = min(lo, s)
        hi = max(hi, s)
    if lo >= 0:
        s = 0.0
        for j in range(m):
            s += f[j] * w[j]
        return s
    if not hi > 0:
        return 0.0
    for i in range(m):
        s = 0.0
        for j in range(m):
            s += coef[j] * der_coef[j, i]
        dc[i] = s
    for i in range(m + 1):
        s = 0.0
        for j in range(m):
            s += coef[j] * integ[j, i]
        ic[i] = s
    # the grid intervals' integrals, summed run by run: over a run of intervals where the
    # power stays >= 0 the sum telescopes to the antiderivative's change, so it is read
    # at the runs' ends only (at a grid point, or at a root as in numpy)
    total = 0.0
    start = _grid_value(f, to_grid_int, 0) if fg[0] >= 0 else 0.0
    for g in range(G - 1):
        f0 = fg[g]
        f1 = fg[g + 1]
        p0 = f0 >= 0
        if p0 != (f1 >= 0):
            Fr = _legval(_root(grid[g], grid[g + 1], f0, f1, coef, dc, steps), ic)
            if p0:
                total += Fr - start
            else:
                start = Fr
    if fg[G - 1] >= 0:
        total += _grid_value(f, to_grid_int, G - 1) - start
    return total


def _grid_value(f: np.ndarray, to_grid: np.ndarray, g: int) -> float:
    # the node interpolant (or its antiderivative, with to_grid_int) at grid point g
    s = 0.0
    for j in range(f.shape[0]):
        s += f[j] * to_grid[j, g]
    return s


def _root(
    s0: float, s1: float, f0: float, f1: float, coef: np.ndarray, dc: np.ndarray, steps: int
) -> float:
    # the safeguarded Newton steps of quadrature._roots, from the linear estimate
    r = s0 + (s1 - s0) * f0 / (f0 - f1)
    b0 = s0
    b1 = s1
    for _ in range(steps):
        val = _legval(r, coef)
        der = _legval(r, dc)
        if (val >= 0) == (f0 >= 0):
            b0 = r
        else:
            b1 = r
        rn = r - val / der if der != 0 else np.nan
        new = rn if (rn >= b0 and rn <= b1) else 0.5 * (b0 + b1)
        if new == r:
            break
        r = new
    return r


def _friction(v: float, drive: np.ndarray, j: int, sigmoid: bool, at_rest: float) -> float:
    # friction_torque: viscous, Coulomb (sign(0) = 0), Gaz et al.'s sigmoid; at_rest is
    # _sigmoid_at_rest(drive, j), the sigmoid's value at v = 0 (the same for every sample)
    sgn = 1.0 if v > 0 else (-1.0 if v < 0 else 0.0)
    tf = drive[4, j] * v + drive[5, j] * sgn
    if sigmoid:
        p1, p2, p3 = drive[6, j], drive[7, j], drive[8, j]
        tf = tf + p1 * (0.5 * (1.0 + np.tanh(0.5 * (p2 * (v + p3)))) - at_rest)
    return tf


def _sigmoid_at_rest(drive: np.ndarray, j: int) -> float:
    # 0.5 (1 + tanh(phi2 phi3 / 2)): the sigmoid at rest, subtracted so that tau_f(0) = 0
    return 0.5 * (1.0 + np.tanh(0.5 * (drive[7, j] * drive[8, j])))


def _peak(x: np.ndarray, to_grid: np.ndarray) -> float:
    # max |p| at the nodes and both ends of the piece (quadrature.node_peak)
    m = x.shape[0]
    pk = 0.0
    for n in range(m):
        if x[n] != x[n]:  # NaN stays NaN, as numpy's max
            return x[n]
        pk = max(pk, abs(x[n]))
    for g in (0, to_grid.shape[1] - 1):
        pk = max(pk, abs(_grid_value(x, to_grid, g)))
    return pk


def _integrals(
    tau: np.ndarray,
    vel: np.ndarray,
    half: np.ndarray,
    drive: np.ndarray,
    flags: tuple,
    rule: tuple,
    steps: int,
    margin: float,
    out: tuple,
    lo: int,
    hi: int,
) -> None:
    # drive rows: current per torque, the same driven back, Ra, kv kr, viscous,
    # Coulomb, sigmoid phi1-3; flags: friction, sigmoid, physical gearbox, shared bus.
    # Rows lo:hi into out = (pos, copper, em, fric, bus, cur, volt, peak), fric and
    # bus zero on entry; each row alone, so threads may fill disjoint ranges
    friction, sigmoid, physical, shared = flags
    w, to_grid = rule[0], rule[2]
    m, nj = tau.shape[1], tau.shape[2]
    G = rule[1].shape[0]
    pos, copper, em, fric, bus, cur, volt, peak = out
    power, busp = np.empty(m), np.empty(m)
    work = (np.empty(G), np.empty(m), np.empty(m), np.empty(m + 1))
    at_rest = np.zeros(nj)  # one tanh per joint and call, not one per sample
    if friction and sigmoid:
        for j in range(nj):
            at_rest[j] = _sigmoid_at_rest(drive, j)
    for r in range(lo, hi):
        h = half[r]
        busp[:] = 0.0
        for j in range(nj):
            sc = 0.0
            se = 0.0
            sf = 0.0
            for n in range(m):
                v = vel[r, n, j]
                tf = _friction(v, drive, j, sigmoid, at_rest[j]) if friction else 0.0
                total = tau[r, n, j] + tf
                c = drive[1, j] if physical and not total * v >= 0 else drive[0, j]
                i = total * c
                emf = v * drive[3, j]
                u = drive[2, j] * i + emf
                cur[r, j, n] = i
                volt[r, j, n] = u
                power[n] = u * i
                busp[n] += u * i
                sc += i * i * w[n]
                se += emf * i * w[n]
                sf += v * drive[3, j] * tf * c * w[n]
            peak[r, j, 0] = _peak(cur[r, j], to_grid)
            peak[r, j, 1] = _peak(volt[r, j], to_grid)
            copper[r, j] = sc * h * drive[2, j]
            em[r, j] = se * h
            fric[r, j] = sf * h
            pos[r, j] = _positive(power, rule, steps, margin, work) * h
        if shared:
            bus[r] = _positive(busp, rule, steps, margin, work) * h


ROWS = 128
"""Rows per block of :func:`_integrals_blocked` (any size gives the same numbers).

Measured against 16 on the search's batches (one thread, best of three, two
alternated rounds, ``docs/performance.md``): 0.62-0.77x the time of a ur5
gradient's or coarse grid's batch, 0.84-0.91x a Panda's."""


def _integrals_blocked(tau, vel, half, drive, flags, rule, steps, margin, out, lo, hi, stride, TF):  # type: ignore[no-untyped-def]
    """:func:`_integrals` over blocks of :data:`ROWS` rows, the block innermost (compiled).

    The same operations in the same order for each row, so the same numbers
    to the bit (``tests/energy/test_fused.py``); the loops over a block read
    and write flat arrays at offsets that are constant multiples of the
    block, which LLVM vectorises (a row's nodes, its sums, its peaks and its
    positive part's Legendre coefficients). A row whose positive part is not one-signed
    by its coefficients, or holds a NaN, goes through :func:`_positive` (and :func:`_peak`).

    ``stride > 0``: motions of ``stride`` pieces each (a gradient's, a grid's). A node
    whose speed is the same node's one motion before, or the first motion's (in
    ``lo:hi``), takes that friction torque from ``TF`` ``(R, nj, m)``, where each is
    kept: the same number (zero and NaN speeds computed; for Gaz's sigmoid's ``tanh``).
    """
    friction, sigmoid, physical, shared = flags
    w, to_grid = rule[0], rule[2]
    m, nj = tau.shape[1], tau.shape[2]
    G = rule[1].shape[0]
    pos, copper, em, fric, bus, cur, volt, peak = out
    RB = ROWS
    TV, VV, CUR, VOLT, PW, BUS, CO = _block_rows(m)
    SC, SE, SF, H, A, Bv, RES = _block_rows(0)
    FLAG = np.empty(RB, dtype=np.bool_)
    row = np.empty(m)
    work = (np.empty(G), np.empty(m), np.empty(m), np.empty(m + 1))
    at_rest = np.zeros(nj)
    if friction and sigmoid:
        for j in range(nj):
            at_rest[j] = _sigmoid_at_rest(drive, j)
    for r0 in range(lo, hi, RB):
        mb = min(RB, hi - r0)
        for b in range(mb):
            H[b] = half[r0 + b]
        for k in range(m * RB):
            BUS[k] = 0.0
        # the joints, then (shared bus) the bus: one site each for _peaks and _positives,
        # which are inlined with the row-by-row helpers (half the code numba compiles)
        for j in range(nj + 1):
            if j == nj and not shared:
                break
            if j < nj:
                c_fwd, c_back, ra, kv = drive[0, j], drive[1, j], drive[2, j], drive[3, j]
                rest_j = at_rest[j]
                for n in range(m):
                    for b in range(mb):
                        TV[n * RB + b] = tau[r0 + b, n, j]
                        VV[n * RB + b] = vel[r0 + b, n, j]
                SC[:mb] = 0.0
                SE[:mb] = 0.0
                SF[:mb] = 0.0
                for n in range(m):
                    wn = w[n]
                    for b in range(mb):
                        v = VV[n * RB + b]
                        tf = 0.0
                        if friction:
                            r, rp = r0 + b, -1
                            if stride > 0 and r >= stride and v != 0.0:
                                # the motion before, else the first (done in this range)
                                rp = r - stride if vel[r - stride, n, j] == v else r % stride
                            if rp >= lo and vel[rp, n, j] == v:
                                tf = TF[rp, j, n]
                            else:
                                tf = _friction(v, drive, j, sigmoid, rest_j)
                            if stride > 0:
                                TF[r, j, n] = tf
                        total = TV[n * RB + b] + tf
                        c = c_back if physical and not total * v >= 0 else c_fwd
                        i = total * c
                        emf = v * kv
                        u = ra * i + emf
                        CUR[n * RB + b] = i
                        VOLT[n * RB + b] = u
                        PW[n * RB + b] = u * i
                        BUS[n * RB + b] += u * i
                        SC[b] += i * i * wn
                        SE[b] += emf * i * wn
                        SF[b] += v * kv * tf * c * wn
                for b in range(mb):
                    r = r0 + b
                    for n in range(m):
                        cur[r, j, n] = CUR[n * RB + b]
                        volt[r, j, n] = VOLT[n * RB + b]
                    h = H[b]
                    copper[r, j] = SC[b] * h * ra
                    em[r, j] = SE[b] * h
                    fric[r, j] = SF[b] * h
                for kind in range(2):
                    _peaks(CUR if kind == 0 else VOLT, mb, m, to_grid, A, FLAG, row, RES)
                    for b in range(mb):
                        peak[r0 + b, j, kind] = A[b]
            src = PW if j < nj else BUS
            _positives(src, mb, m, rule, steps, margin, work, CO, A, Bv, RES, FLAG, row)
            if j < nj:
                for b in range(mb):
                    pos[r0 + b, j] = RES[b] * H[b]
            else:
                for b in range(mb):
                    bus[r0 + b] = RES[b] * H[b]


def _block_rows(m):  # type: ignore[no-untyped-def]
    # seven scratch rows of a block, m values per row of it (m = 0: one)
    n = max(m, 1) * ROWS
    return (
        np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n),
        np.empty(n),
    )  # fmt: skip


def _peaks(X, mb, m, to_grid, PK, NANF, row, S):  # type: ignore[no-untyped-def]
    # _peak of each row of the block (a row with a NaN through _peak itself)
    RB = ROWS
    G1 = to_grid.shape[1] - 1
    for b in range(mb):
        PK[b] = 0.0
        NANF[b] = False
    for n in range(m):
        for b in range(mb):
            x = X[n * RB + b]
            NANF[b] = NANF[b] or x != x
            PK[b] = max(PK[b], abs(x))
    for g in (0, G1):
        for b in range(mb):
            S[b] = 0.0
        for k in range(m):
            t = to_grid[k, g]
            for b in range(mb):
                S[b] += X[k * RB + b] * t
        for b in range(mb):
            PK[b] = max(PK[b], abs(S[b]))
    for b in range(mb):
        if NANF[b]:
            for n in range(m):
                row[n] = X[n * RB + b]
            PK[b] = _peak(row, to_grid)


def _positives(P, mb, m, rule, steps, margin, work, CO, REST, SUMW, RES, SLOW, row):  # type: ignore[no-untyped-def]
    # _positive of each row of the block: the one-signed rows here, the others through it
    RB = ROWS
    w, to_coef = rule[0], rule[4]
    for b in range(mb):
        SLOW[b] = False
    for n in range(m):
        for b in range(mb):
            x = P[n * RB + b]
            SLOW[b] = SLOW[b] or x != x
    for i in range(m):
        for b in range(mb):
            CO[i * RB + b] = 0.0
        for k in range(m):
            t = to_coef[k, i]
            for b in range(mb):
                CO[i * RB + b] += P[k * RB + b] * t
    for b in range(mb):
        REST[b] = 0.0
        SUMW[b] = 0.0
    for i in range(1, m):
        for b in range(mb):
            REST[b] += abs(CO[i * RB + b])
    for k in range(m):
        t = w[k]
        for b in range(mb):
            SUMW[b] += P[k * RB + b] * t
    for b in range(mb):
        c0 = CO[b]
        rest = REST[b]
        if SLOW[b]:
            pass
        elif c0 - rest > margin * rest:
            RES[b] = SUMW[b]
        elif c0 + rest < -margin * rest:
            RES[b] = 0.0
        else:
            SLOW[b] = True
        if SLOW[b]:
            for n in range(m):
                row[n] = P[n * RB + b]
            RES[b] = _positive(row, rule, steps, margin, work)


_RULES: dict[int, tuple[Any, ...]] = {}
""":func:`positive_part_weights`'s rule arrays, by the quadrature's identity (kept with it)."""


def positive_part_weights(
    f: np.ndarray, Q: Quadrature, half: np.ndarray | float
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`~ptpopt.energy.quadrature.positive_part_weights` in one compiled loop.

    The same classification (the node values and the bracketing grid), the
    same roots (the safeguarded Newton steps of :func:`_root`) and the same
    weights ``∫_{p > 0} l_n``, summed in another order, so the values and
    weights agree with numpy's to rounding (``tests/energy/test_fused.py``).
    A row with a NaN or an infinity has zero weights and a NaN value (numpy's
    weights of an infinite row may be NaN; its value is NaN too).
    The exact gradient (:func:`~ptpopt.energy.gradient.node_sensitivities`)
    spent 40-45 % of its time in the numpy version (``dev/bench/gradient_cost.py``).

    Args, returns: as the numpy version (``half`` broadcast to ``f.shape[:-1]``).
    """
    shape = f.shape
    m = shape[-1]
    F = np.ascontiguousarray(f.reshape(-1, m), dtype=float)
    H = np.ascontiguousarray(np.broadcast_to(half, shape[:-1]), dtype=float).reshape(-1)
    hit = _RULES.get(id(Q))
    if hit is None or hit[0] is not Q:
        if len(_RULES) >= 8:
            _RULES.clear()
        # row n of the last: the Legendre coefficients of the antiderivative of l_n (from -1)
        hit = _RULES[id(Q)] = (Q, _rule(Q), np.ascontiguousarray(Q.to_coef @ Q.integ))
    values = np.empty(F.shape[0])
    weights = np.empty(F.shape)
    call(_compiled()["_weights_rows"], F, H, hit[1], hit[2], NEWTON_STEPS, values, weights)
    return values.reshape(shape[:-1]), weights.reshape(shape)


def _weights_rows(F, H, rule, anti, steps, values, weights):  # type: ignore[no-untyped-def]
    # per row: quadrature.positive_part_weights (its _value_range and _mixed_weights)
    w, grid, to_grid, to_grid_int, to_coef, integ, der_coef = rule
    M, m = F.shape
    G = grid.shape[0]
    fg = np.empty(G)
    coef = np.empty(m)
    dc = np.empty(m)
    for r in range(M):
        nan = False
        lo = np.inf
        hi = -np.inf
        for j in range(m):
            x = F[r, j]
            nan = nan or not abs(x) < np.inf
            lo = min(lo, x)
            hi = max(hi, x)
        for g in range(G):
            fg[g] = _grid_value(F[r], to_grid, g)
            if m > 2 or g == 0 or g == G - 1:  # two nodes: a line, its ends decide
                nan = nan or fg[g] != fg[g]
                lo = min(lo, fg[g])
                hi = max(hi, fg[g])
        for n in range(m):
            weights[r, n] = 0.0
        if nan:  # a NaN or infinite row: zero weights, so a NaN value (numpy's lo is NaN)
            pass
        elif lo >= 0:
            for n in range(m):
                weights[r, n] = w[n]
        elif hi > 0:
            for i in range(m):
                s = 0.0
                for j in range(m):
                    s += F[r, j] * to_coef[j, i]
                coef[i] = s
            for i in range(m):
                s = 0.0
                for j in range(m):
                    s += coef[j] * der_coef[j, i]
                dc[i] = s
            for g in range(G - 1):
                p0 = fg[g] >= 0
                p1 = fg[g + 1] >= 0
                if p0 and p1:
                    for n in range(m):
                        weights[r, n] += to_grid_int[n, g + 1] - to_grid_int[n, g]
                elif p0 != p1:
                    root = _root(grid[g], grid[g + 1], fg[g], fg[g + 1], coef, dc, steps)
                    for n in range(m):
                        Lr = _legval(root, anti[n])
                        if p0:
                            weights[r, n] += Lr - to_grid_int[n, g]
                        else:
                            weights[r, n] += to_grid_int[n, g + 1] - Lr
        h = H[r]
        s = 0.0
        for n in range(m):
            weights[r, n] = weights[r, n] * h
            s += F[r, n] * weights[r, n]
        values[r] = s


_HELPERS = (
    "_legval",
    "_root",
    "_grid_value",
    "_positive",
    "_friction",
    "_sigmoid_at_rest",
    "_block_rows",
    "_peak",
    "_peaks",
    "_positives",
)
"""The integrand's helpers, compiled into it (inlined)."""

_compiled = compiler(
    globals(),
    *_HELPERS,
    "_integrals",
    "_integrals_blocked",
    "_sums",
    "_weights_rows",
    "_drawn",
    inline=_HELPERS,
)
