r"""The SQP's speed and position constraint rows, compiled.

:class:`~.active_set.Constraints` gives SLSQP, at every iterate, the speed
limit at the six breakpoints where each free joint's speed can peak and the
exact position range of each joint whose limits can bind; its Jacobian takes
four more such rows. On one point at a time numpy's per-operation overhead
is the whole cost (a quarter of a slow UR5 move's time, profiled).
:func:`limit_rows` computes the same rows in one compiled loop (numba, see
:mod:`ptpopt._jit`), operation for operation, so to the bit (the tests
compare both); ``Constraints.values`` uses it when numba is there and no
acceleration limit is set.
"""

from __future__ import annotations

import numpy as np

from ..._jit import call, compiler
from ...laws.double_trapezoid import breakpoints_into
from ...laws.lobe import lobe_at

__all__ = ["limit_rows"]


def limit_rows(
    alpha: np.ndarray,
    h1: np.ndarray,
    duration: float,
    accel_time: float,
    ratio: float,
    vpk: np.ndarray,
    vlim: np.ndarray,
    q0: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    pos: np.ndarray,
) -> np.ndarray:
    """``Constraints.values`` without acceleration limits: ``(K, 12 nf + 2 n_pos)``.

    Args:
        alpha, h1: The added laws' split times [s] and first heights [rad/s],
            ``(K, nf)``.
        duration, accel_time, ratio: ``T``, ``Ta`` and the added laws' ratio.
        vpk, vlim, q0, lo, hi: Per free joint: reference peak speed, speed
            limit with margin, start and position limits.
        pos: Per free joint, whether its position limits can bind.
    """
    width = np.where(np.isfinite(hi - lo), hi - lo, 1.0)
    return call(
        _compiled()["_rows"],
        np.ascontiguousarray(alpha, dtype=float),
        np.ascontiguousarray(h1, dtype=float),
        float(duration),
        float(accel_time),
        float(ratio),
        vpk,
        vlim,
        q0,
        lo,
        hi,
        np.ascontiguousarray(pos, dtype=np.bool_),
        width,
    )


def _state(
    t: float, T: float, Ta: float, r: float, al: float, h: float, vpk: float, q0: float
) -> tuple[float, float]:
    # position and speed of one joint: reference plus h1 times the unit double trapezoid
    h2 = 1.0 * al / (T - al)
    d1, v1, _ = lobe_at(t, 0.0, al, r, 1.0)
    d2, v2, _ = lobe_at(t, al, T - al, r, -h2)
    dref, unit, _ = lobe_at(t, 0.0, T, Ta / T, 1.0)
    return q0 + vpk * dref + h * (d1 + d2), vpk * unit + h * (v1 + v2)


def _rows(
    alpha: np.ndarray,
    h1: np.ndarray,
    T: float,
    Ta: float,
    r: float,
    vpk: np.ndarray,
    vlim: np.ndarray,
    q0: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    pos: np.ndarray,
    width: np.ndarray,
) -> np.ndarray:
    K, nf = alpha.shape
    npos = 0
    for f in range(nf):
        if pos[f]:
            npos += 1
    out = np.empty((K, 12 * nf + 2 * npos))
    tb = np.empty(6)
    ts = np.empty(9)
    for k in range(K):
        c = 0
        for f in range(nf):
            al = alpha[k, f]
            rest = T - al
            tb[0] = r * al
            tb[1] = al - r * al
            tb[2] = al + r * rest
            tb[3] = T - r * rest
            tb[4] = Ta
            tb[5] = T - Ta
            lim = vlim[f]
            for b in range(6):
                _, v = _state(tb[b], T, Ta, r, al, h1[k, f], vpk[f], 0.0)
                out[k, 6 * f + b] = (lim - v) / lim
                out[k, 6 * nf + 6 * f + b] = (lim + v) / lim
            if not pos[f]:
                continue
            # the exact position range: breakpoints of both laws, sorted, and zero crossings
            breakpoints_into(ts, T, al, r)
            ts[7] = Ta
            ts[8] = T - Ta
            ts.sort()
            qmin = np.inf
            qmax = -np.inf
            qp, vp = _state(ts[0], T, Ta, r, al, h1[k, f], vpk[f], q0[f])
            qmin = min(qmin, qp)
            qmax = max(qmax, qp)
            for b in range(1, 9):
                q, v = _state(ts[b], T, Ta, r, al, h1[k, f], vpk[f], q0[f])
                qmin = min(qmin, q)
                qmax = max(qmax, q)
                frac = vp / (vp - v) if vp * v < 0 else 0.0
                qz, _ = _state(
                    ts[b - 1] + frac * (ts[b] - ts[b - 1]), T, Ta, r, al, h1[k, f], vpk[f], q0[f]
                )
                qmin = min(qmin, qz)
                qmax = max(qmax, qz)
                vp = v
            out[k, 12 * nf + c] = (hi[f] - qmax) / width[f]
            out[k, 12 * nf + npos + c] = (qmin - lo[f]) / width[f]
            c += 1
    return out


_compiled = compiler(
    globals(), "lobe_at", "breakpoints_into", "_state", "_rows", inline=("breakpoints_into",)
)
