r"""The speed limits' interval of ``h1`` for many split times at once, compiled.

:meth:`PTPProblem.h1_bounds` intersects, at the 11 breakpoints of the
reference and of the added law, the linear constraints
``|v_ref(t) + h1 s(t)| <= v_lim`` on ``h1`` (then the acceleration and
position limits, where they may bind). The search asks for it on every
candidate batch, mostly a gradient's few rows, where numpy's per-operation
overhead is the whole cost. :func:`speed_interval` computes the speed part
per entry in one compiled loop (numba, see :mod:`ptpopt._jit`), operation
for operation as the numpy code (the tests compare both); ``h1_bounds``
uses it when numba is there, no acceleration limit is set and the position
limits cannot bind, and its numpy path otherwise.
"""

from __future__ import annotations

import numpy as np

from .._jit import call, compiler
from ..laws.double_trapezoid import breakpoints_into
from ..laws.lobe import lobe_at

__all__ = ["speed_interval"]


def speed_interval(
    alpha: np.ndarray,
    duration: float,
    ratio: float,
    ref_ratio: float,
    base_breakpoints: np.ndarray,
    vpk: np.ndarray,
    vlim: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """``(lb, ub)`` of ``h1`` within the speed limits, per entry of ``alpha``.

    Args:
        alpha: Split times [s], ``(..., nk)``: the last axis is the joint.
        duration: ``T`` [s].
        ratio: The added law's acceleration ratio.
        ref_ratio: The reference's ``Ta / T``.
        base_breakpoints: The reference's 4 breakpoints [s].
        vpk: Reference peak speeds [rad/s] of the ``nk`` joints.
        vlim: Speed limits [rad/s] with the margin, ``(nk,)``.
    """
    a = np.ascontiguousarray(alpha, dtype=float)
    flat = a.reshape(-1, a.shape[-1])
    lb, ub = call(
        _compiled()["_rows"],
        flat,
        float(duration),
        float(ratio),
        float(ref_ratio),
        base_breakpoints,
        vpk,
        vlim,
    )
    return lb.reshape(a.shape), ub.reshape(a.shape)


def _rows(
    alpha: np.ndarray,
    T: float,
    r: float,
    ref_ratio: float,
    base: np.ndarray,
    vpk: np.ndarray,
    vlim: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    R, nk = alpha.shape
    lb = np.empty((R, nk))
    ub = np.empty((R, nk))
    tb = np.empty(7 + base.shape[0])
    for i in range(R):
        for c in range(nk):
            al = alpha[i, c]
            breakpoints_into(tb, T, al, r)  # the added law's, then the reference's
            for b in range(base.shape[0]):
                tb[7 + b] = base[b]
            h2 = 1.0 * al / (T - al)
            high = vlim[c]
            low = -vlim[c]
            up_min = np.inf
            dn_max = -np.inf
            for b in range(tb.shape[0]):
                t = tb[b]
                s = lobe_at(t, 0.0, al, r, 1.0)[1] + lobe_at(t, al, T - al, r, -h2)[1]
                cc = vpk[c] * lobe_at(t, 0.0, T, ref_ratio, 1.0)[1]
                # as reference._interval: low <= cc + h s <= high
                if s > 1e-14:
                    up = (high - cc) / s
                    dn = (low - cc) / s
                elif s < -1e-14:
                    up = (low - cc) / s
                    dn = (high - cc) / s
                else:
                    up = np.inf
                    dn = -np.inf
                up_min = min(up_min, up)
                dn_max = max(dn_max, dn)
            lb[i, c] = dn_max
            ub[i, c] = up_min
    return lb, ub


_compiled = compiler(
    globals(), "lobe_at", "breakpoints_into", "_rows", inline=("breakpoints_into",)
)
