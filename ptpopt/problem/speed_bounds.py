r"""The speed and position limits' interval of ``h1`` for many split times at once, compiled.

:meth:`PTPProblem.h1_bounds` intersects, at the 11 breakpoints of the
reference and of the added law, the linear constraints
``|v_ref(t) + h1 s(t)| <= v_lim`` on ``h1`` (then the acceleration and
position limits, where they may bind). The search asks for it on every
candidate batch, mostly a gradient's few rows, where numpy's per-operation
overhead is the whole cost. :func:`speed_interval` computes the speed part
per entry in one compiled loop (numba, see :mod:`ptpopt._jit`), and
:func:`position_interval` the position part where it may bind (the law
sorted at its breakpoints, the bracketing root find of
``reference._position_interval``), each operation for operation as the
numpy code: the same bits, signed zeros included (the tests compare both).
``h1_bounds`` uses them when numba is there and no acceleration limit is
set, and its numpy path otherwise. On the Panda, whose position limits
often may bind, the compiled position part took ``h1_bounds`` from 0.67 to
0.12 s of a profile of three moves.
"""

from __future__ import annotations

import numpy as np

from .._jit import call, compiler
from ..laws.double_trapezoid import breakpoints_into
from ..laws.lobe import lobe_at

__all__ = ["box_parameters", "position_interval", "speed_interval"]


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


def position_interval(
    alpha: np.ndarray,
    need: np.ndarray,
    duration: float,
    ratio: float,
    ref_ratio: float,
    base_breakpoints: np.ndarray,
    vpk: np.ndarray,
    starts: np.ndarray,
    low: np.ndarray,
    high: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    iters: int,
    rtol: float,
) -> tuple[np.ndarray, np.ndarray]:
    """``(lb, ub)`` narrowed to the position limits where ``need``, per entry, compiled.

    The position part of :meth:`PTPProblem.h1_bounds` (its numpy code:
    ``reference._position_interval`` on the law sorted at its breakpoints),
    operation for operation, entry by entry: the same bits (the tests compare
    both). ``alpha``, ``need``, ``lb``, ``ub``: ``(..., nk)``; ``vpk``,
    ``starts``: the joints' reference peak speeds and starts; ``low``,
    ``high``: their position limits with the margin, each ``(nk,)``.
    """
    a = np.ascontiguousarray(alpha, dtype=float)
    shape = a.shape
    flat = (-1, shape[-1])
    lo, hi = call(
        _compiled()["_position_rows"],
        a.reshape(flat),
        np.ascontiguousarray(need).reshape(flat),
        (float(duration), float(ratio), float(ref_ratio), float(rtol)),
        int(iters),
        base_breakpoints,
        np.ascontiguousarray(np.stack([vpk, starts, low, high])),
        np.array(lb, dtype=float).reshape(flat),
        np.array(ub, dtype=float).reshape(flat),
    )
    return lo.reshape(shape), hi.reshape(shape)


def box_parameters(
    X: np.ndarray, consts: np.ndarray, iters: int, base_breakpoints: np.ndarray, joints: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(alpha, h1, lb, ub)`` of box coordinates ``X`` ``(..., nk, 2)``, in one compiled call.

    The search's map from ``(a, u)`` to ``(alpha = a T, h1)``, with ``h1 = u
    ub(alpha)`` for ``u >= 0`` and ``-u lb(alpha)`` below, and the interval
    ``(lb, ub)`` of :meth:`PTPProblem.h1_bounds` (its compiled path: the
    speed part, the position part where it may bind): the numbers of
    ``alpha = X[..., 0] * T``, ``h1_bounds`` and ``np.where`` to the bit, at
    one call's overhead instead of a dozen numpy calls' (see
    ``docs/performance.md``). The bounds depend on ``alpha`` only, so an
    entry whose ``a`` has the bits of the row before's or the first row's (a
    coarse grid's rows, a gradient's) takes theirs. Each output has
    ``X.shape[:-1]``.

    Args:
        consts: ``(4,)``: ``T`` [s], the added law's acceleration ratio, the
            reference's ``Ta / T`` and the position part's relative tolerance.
        iters: The position part's iterations.
        base_breakpoints: The reference's 4 breakpoints [s].
        joints: ``(8, nk)``: rows reference peak speed, start, the position
            limits kept to (low, high), the speed limit with its margin, the
            position limits (lower, upper) and the reference's displacement.
    """
    a = X if X.dtype == np.float64 and X.flags.c_contiguous else np.ascontiguousarray(X, float)
    flat = a if a.ndim == 3 else a.reshape(-1, a.shape[-2], 2)
    rows = _compiled()["_box_rows"]
    out = call(rows, flat, flat.view(np.int64), consts, iters, base_breakpoints, joints)
    if a.ndim == 3:
        return out[0], out[1], out[2], out[3]
    alpha, h1, lb, ub = (x.reshape(a.shape[:-1]) for x in out)
    return alpha, h1, lb, ub


_EIGHT_EPS = 8 * float(np.finfo(float).eps)
"""``8 * eps``, as ``reference._position_interval``'s tolerance is written (a power of two)."""


def _maximum(x: float, y: float) -> float:
    # np.maximum of two floats: a NaN wins, ties keep the first (its sign of zero)
    if x != x:
        return x
    if y != y:
        return y
    return x if x >= y else y


def _minimum(x: float, y: float) -> float:
    if x != x:
        return x
    if y != y:
        return y
    return x if x <= y else y


def _np_minimum(x: float, y: float) -> float:
    # np.minimum of two floats as numpy computes it here (x86): a NaN wins, ties go to
    # the second, so np.minimum(-0.0, 0.0) is 0.0 (the box test holds the loop to it).
    # _minimum keeps the first; the position part's zeros end as +0.0 at the clamp anyway
    if x != x:
        return x
    if y != y:
        return y
    return x if x < y else y


def _np_maximum(x: float, y: float) -> float:
    if x != x:
        return x
    if y != y:
        return y
    return x if x > y else y


def _clip(x: float, lo: float, hi: float) -> float:
    # np.clip: max(x, lo) then min(., hi), each keeping x's NaN, ties going to the bound
    if x != x:
        return x
    y = x if x > lo else lo
    return y if y < hi else hi


def _excursion(law: np.ndarray, B: int, low: float, high: float, h: float, work: np.ndarray):
    """``reference._excursion`` of one entry: ``(F(h), dF/dh)``.

    ``law``: rows t, qr, vr, d, s, dt, curv of the sorted law (dt, curv on
    ``B - 1`` pieces); ``work``: rows for the candidate positions and their
    slopes, ``(2, 2 B - 1)``.
    """
    qa, da = work[0], work[1]
    for b in range(B):
        qa[b] = law[1, b] + h * law[3, b]
        da[b] = law[3, b]
    for b in range(B - 1):
        v0 = law[2, b] + h * law[4, b]
        v1 = law[2, b + 1] + h * law[4, b + 1]
        tau = v0 / (v0 - v1) * law[5, b] if (v0 * v1 < 0) and (law[5, b] > 0) else 0.0
        qa[B + b] = qa[b] + 0.5 * v0 * tau
        da[B + b] = law[3, b] + (law[4, b] + 0.5 * law[6, b] * tau) * tau
    kmax = kmin = 0
    nan_at = -1
    for k in range(2 * B - 1):  # np.argmax / argmin: the first NaN, else the first extreme
        x = qa[k]
        if x != x:
            nan_at = k
            break
        if x > qa[kmax]:
            kmax = k
        if x < qa[kmin]:
            kmin = k
    if nan_at >= 0:
        kmax = kmin = nan_at
    up = qa[kmax] - high
    dn = low - qa[kmin]
    return _maximum(up, dn), (da[kmax] if up >= dn else -da[kmin])


def _position_end(law, B, low, high, sign, bound, F0, iters, rtol, work):  # type: ignore[no-untyped-def]
    """``reference._position_interval`` of one entry (the same steps, the same bits).

    ``F0``: the excursion at ``h = 0`` (the reference's), the same for both ends.
    """
    b = _maximum(bound, 0.0) if np.isfinite(bound) else 0.0
    a = 0.0
    Fa = F0
    Fb, gb = _excursion(law, B, low, high, sign * b, work)
    gb = sign * gb
    start_out = Fa > 0
    top = abs(law[1, 0])  # np.abs(qr).max(), then np.maximum(., 1.0)
    for k in range(1, B):
        top = _maximum(top, abs(law[1, k]))
    ftol = _EIGHT_EPS * _maximum(top, 1.0)
    active = (not start_out) and (Fb > 0)
    pts, Fp, gp = np.empty(3), np.empty(3), np.empty(3)
    for _ in range(iters):
        if not active:
            break
        chord = _clip(a - Fa * (b - a) / (Fb - Fa), a, b)
        newton = b - Fb / gb
        newton = _clip(newton if (gb > 0 and np.isfinite(newton)) else b, a, b)
        pts[0], pts[1], pts[2] = chord, 0.5 * (a + b), newton
        for k in range(3):
            F, g = _excursion(law, B, low, high, sign * pts[k], work)
            Fp[k], gp[k] = F, sign * g
        ka = kb = 0
        for k in range(1, 3):  # argmax / argmin of the ok / bad points (first on ties)
            if Fp[k] <= 0 and pts[k] > (pts[ka] if Fp[ka] <= 0 else -np.inf):
                ka = k
            if Fp[k] > 0 and pts[k] < (pts[kb] if Fp[kb] > 0 else np.inf):
                kb = k
        take_a = Fp[ka] <= 0 and pts[ka] > a
        take_b = Fp[kb] > 0 and pts[kb] < b
        if take_a:
            a, Fa = pts[ka], Fp[ka]
        if take_b:
            b, Fb, gb = pts[kb], Fp[kb], gp[kb]
        active = (b - a > rtol * b) and (Fa < -ftol) and (take_a or take_b)
    if start_out:
        return 0.0
    return b if Fb <= 0 else a


def _sorted_law(tb, al, T, r, ref_ratio, vpk, start, law, order):  # type: ignore[no-untyped-def]
    """The entry's law at its breakpoints ``tb``, sorted (stable), into ``law`` (see above)."""
    B = tb.shape[0]
    for k in range(B):  # insertion sort: np.argsort(kind="stable")
        order[k] = k
        m = k
        while m > 0 and tb[order[m - 1]] > tb[order[m]]:
            order[m - 1], order[m] = order[m], order[m - 1]
            m -= 1
    h2 = 1.0 * al / (T - al)
    for k in range(B):
        t = tb[order[k]]
        d1, v1, _ = lobe_at(t, 0.0, al, r, 1.0)
        d2, v2, _ = lobe_at(t, al, T - al, r, -h2)
        dref, unit, _ = lobe_at(t, 0.0, T, ref_ratio, 1.0)
        law[0, k] = t
        law[1, k] = start + vpk * dref
        law[2, k] = vpk * unit
        law[3, k] = d1 + d2
        law[4, k] = v1 + v2
    for k in range(B - 1):
        dt = law[0, k + 1] - law[0, k]
        law[5, k] = dt
        law[6, k] = (law[4, k + 1] - law[4, k]) / dt if dt > 0 else 0.0


def _position_entry(tb, order, law, work, al, consts, iters, base, joints, c, lb, ub):  # type: ignore[no-untyped-def]
    """One entry of :func:`_position_rows`: ``(lb, ub)`` of joint column ``c`` narrowed."""
    T, r, ref_ratio, rtol = consts
    B = tb.shape[0]
    breakpoints_into(tb, T, al, r)
    for b in range(base.shape[0]):
        tb[7 + b] = base[b]
    _sorted_law(tb, al, T, r, ref_ratio, joints[0, c], joints[1, c], law, order)
    low, high = joints[2, c], joints[3, c]
    F0 = _excursion(law, B, low, high, 0.0, work)[0]
    lo = _position_end(law, B, low, high, -1.0, -lb, F0, iters, rtol, work)
    hi = _position_end(law, B, low, high, 1.0, ub, F0, iters, rtol, work)
    return _maximum(lb, -lo), _minimum(ub, hi)


def _scratch(base):  # type: ignore[no-untyped-def]
    """The position part's work arrays: breakpoints, their order, the sorted law, excursions."""
    B = 7 + base.shape[0]
    return np.empty(B), np.empty(B, dtype=np.int64), np.zeros((7, B)), np.empty((2, 2 * B - 1))


def _position_rows(alpha, need, consts, iters, base, joints, lb, ub):  # type: ignore[no-untyped-def]
    R, nk = alpha.shape
    tb, order, law, work = _scratch(base)
    for i in range(R):
        for c in range(nk):
            if not need[i, c]:
                continue
            lb[i, c], ub[i, c] = _position_entry(
                tb, order, law, work, alpha[i, c], consts, iters, base, joints, c,
                lb[i, c], ub[i, c],
            )  # fmt: skip
    return lb, ub


def _speed_entry(tb, al, T, r, ref_ratio, base, vpk, vlim):  # type: ignore[no-untyped-def]
    """One entry of :func:`_rows`: ``(lb, ub)`` of ``h1`` within the speed limit ``vlim``."""
    breakpoints_into(tb, T, al, r)  # the added law's, then the reference's
    for b in range(base.shape[0]):
        tb[7 + b] = base[b]
    h2 = 1.0 * al / (T - al)
    high = vlim
    low = -vlim
    up_min = np.inf
    dn_max = -np.inf
    for b in range(tb.shape[0]):
        t = tb[b]
        s = lobe_at(t, 0.0, al, r, 1.0)[1] + lobe_at(t, al, T - al, r, -h2)[1]
        cc = vpk * lobe_at(t, 0.0, T, ref_ratio, 1.0)[1]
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
    return dn_max, up_min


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
            lb[i, c], ub[i, c] = _speed_entry(
                tb, alpha[i, c], T, r, ref_ratio, base, vpk[c], vlim[c]
            )
    return lb, ub


def _box_rows(X, bits, consts, iters, base, joints):  # type: ignore[no-untyped-def]
    """:func:`box_parameters`' loop: rows alpha, h1, lb, ub of each entry, ``(4, R, nk)``.

    ``joints``: rows vpk, starts, low, high (as :func:`_position_rows`'), then
    vlim, lo, hi, disp. An entry whose ``X[..., 0]`` has the bits of the row
    before's or the first row's in its column takes that row's bounds (the
    same input, so the same numbers); the others are computed in the order of
    ``PTPProblem.h1_bounds``: the speed part, the position part where
    ``reference._position_may_bind``, both ends held to 0.
    """
    T, r, ref_ratio, rtol = consts[0], consts[1], consts[2], consts[3]
    R, nk = X.shape[0], X.shape[1]
    out = np.empty((4, R, nk))
    tb, order, law, work = _scratch(base)
    for i in range(R):
        for c in range(nk):
            al = X[i, c, 0] * T
            u = X[i, c, 1]
            if i > 0 and bits[i, c, 0] == bits[i - 1, c, 0]:
                lb, ub = out[2, i - 1, c], out[3, i - 1, c]
            elif i > 1 and bits[i, c, 0] == bits[0, c, 0]:
                lb, ub = out[2, 0, c], out[3, 0, c]
            else:
                lb, ub = _speed_entry(tb, al, T, r, ref_ratio, base, joints[0, c], joints[4, c])
                # reference._position_may_bind, operation for operation
                reach = _np_maximum(-lb, ub) * al * (1.0 - r)
                st = joints[1, c]
                end = st + joints[7, c]
                need = (joints[5, c] > _np_minimum(st, end) - reach) or (
                    joints[6, c] < _np_maximum(st, end) + reach
                )
                if need:
                    lb, ub = _position_entry(
                        tb, order, law, work, al, (T, r, ref_ratio, rtol), iters, base, joints,
                        c, lb, ub,
                    )  # fmt: skip
                lb, ub = _np_minimum(lb, 0.0), _np_maximum(ub, 0.0)
            out[0, i, c] = al
            out[1, i, c] = u * ub if u >= 0 else -u * lb
            out[2, i, c] = lb
            out[3, i, c] = ub
    return out


_INLINE = (
    "breakpoints_into",
    "_maximum",
    "_minimum",
    "_clip",
    "_sorted_law",
    "_np_minimum",
    "_np_maximum",
    "_scratch",
    "_speed_entry",
)
"""Helpers compiled into their callers (numba's IR inlining: typed again at each site)."""

_CALLED = ("_excursion", "_position_entry")
"""Helpers compiled once and called (not inlined): each inlined site of these cost seconds
of the first compile, and they run only where the position limits may bind."""

_compiled = compiler(
    globals(),
    "lobe_at",
    "breakpoints_into",
    "_rows",
    "_position_end",
    "_position_rows",
    "_box_rows",
    *_CALLED,
    *_INLINE[1:],
    inline=_INLINE,
)
