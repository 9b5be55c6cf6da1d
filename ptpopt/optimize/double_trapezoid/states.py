r"""The laws' states at the quadrature nodes of the search's pieces, compiled.

Every candidate of the double-trapezoid search is the reference (one unit
trapezoid lobe per joint, scaled by its peak speed) plus two lobes per free
joint (:func:`ptpopt.laws.lobe.lobe`). Its accelerations are constant
between breakpoints, so :class:`~.search.BatchObjective` evaluates the
laws once per piece (the start's position and speed, the middle's
acceleration) and each node as ``q_s + v_s s + a s^2 / 2``. In numpy that
is two broadcast lobe evaluations over ``(K, 2P, 2 n_free)`` arrays and a
dozen more operations; :func:`node_states` does the same arithmetic per
piece in one compiled loop (numba, see :mod:`ptpopt._jit`), and the search
uses it when numba is there. :func:`candidate_nodes` does more in the same
call: each candidate's breakpoints, their sort and the nodes on its pieces,
then the states (the objective's whole way to the torques, one Python call
instead of five). The tests compare both to the bit.
"""

from __future__ import annotations

import numpy as np

from ... import _jit
from ..._jit import call, compiler
from ...energy import StateFn
from ...laws.double_trapezoid import breakpoints_into
from ...laws.lobe import lobe, lobe_at

__all__ = ["candidate_nodes", "node_states", "numpy_state_function", "state_function"]


def state_function(
    edges: np.ndarray,
    alpha: np.ndarray,
    h1: np.ndarray,
    duration: float,
    ref_ratio: float,
    ratio: float,
    vpk: np.ndarray,
    q0: np.ndarray,
    free: np.ndarray,
    mix: np.ndarray,
) -> StateFn:
    """The states of ``K`` candidates on their pieces, as :func:`piecewise_energy` asks them.

    Compiled (:func:`node_states`) when :func:`ptpopt._jit.enabled` for the arm, else
    :func:`numpy_state_function`; both give the same numbers to the bit.

    Args:
        edges: Sorted piece boundaries [s], ``(K, P + 1)``.
        alpha, h1, duration, ref_ratio, ratio, vpk, q0, free: As
            :func:`node_states`.
        mix: Added lobe to joint incidence, ``(2 n_free, nj)``: first lobes,
            then second lobes (the numpy path's sum).
    """
    if not _jit.enabled(len(vpk)):
        return numpy_state_function(edges, alpha, h1, duration, ref_ratio, ratio, vpk, q0, mix)
    lo, mid = edges[:, :-1], 0.5 * (edges[:, :-1] + edges[:, 1:])

    def state(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return node_states(t, lo, mid, alpha, h1, duration, ref_ratio, ratio, vpk, q0, free)

    return state


def numpy_state_function(
    edges: np.ndarray,
    alpha: np.ndarray,
    h1: np.ndarray,
    duration: float,
    ref_ratio: float,
    ratio: float,
    vpk: np.ndarray,
    q0: np.ndarray,
    mix: np.ndarray,
) -> StateFn:
    """:func:`state_function` in numpy (no numba, or ``PTPOPT_JIT=0``)."""
    T, r = duration, ratio
    # The reference lobes of all joints share their shape (start 0, length
    # T, ratio Ta/T): one unit lobe scaled by each joint's peak speed. The
    # two lobes of every free joint's added law go in one vectorised call.
    start = np.concatenate([np.zeros_like(alpha), alpha], axis=1)
    length = np.concatenate([alpha, T - alpha], axis=1)
    height = np.concatenate([h1, -h1 * alpha / (T - alpha)], axis=1)
    start, length, height = (x[:, None, :] for x in (start, length, height))

    def laws(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        d0, v0, a0 = lobe(t[..., None], 0.0, T, ref_ratio, 1.0)
        d, v, a = lobe(t[..., None], start, length, r, height)
        return q0 + d0 * vpk + d @ mix, v0 * vpk + v @ mix, a0 * vpk + a @ mix

    # Accelerations are constant inside a piece: the laws are evaluated
    # once per piece (start position and speed, middle acceleration), and
    # every node of the piece follows from q0 + v0 s + a s^2 / 2.
    lo = edges[:, :-1]
    P = lo.shape[1]
    # piece starts and middles in one evaluation of the laws
    q_b, v_b, a_b = laws(np.concatenate([lo, 0.5 * (lo + edges[:, 1:])], axis=1))
    q_s, v_s, a_m = q_b[:, :P], v_b[:, :P], a_b[:, P:]
    q_s, v_s, a_m = q_s[:, :, None], v_s[:, :, None], a_m[:, :, None]

    def state(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s = (t - lo[..., None])[..., None]  # time into the piece, (K, P, m, 1)
        v = v_s + a_m * s
        return q_s + (v_s + 0.5 * a_m * s) * s, v, np.broadcast_to(a_m, v.shape)

    return state


def node_states(
    t: np.ndarray,
    lo: np.ndarray,
    mid: np.ndarray,
    alpha: np.ndarray,
    h1: np.ndarray,
    duration: float,
    ref_ratio: float,
    ratio: float,
    vpk: np.ndarray,
    q0: np.ndarray,
    free: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions, speeds and accelerations at nodes ``t`` of the search's pieces.

    Args:
        t: Node times [s], ``(K, P, m)``.
        lo: Piece starts [s], ``(K, P)``.
        mid: Piece middles [s], ``(K, P)`` (where the acceleration is read).
        alpha: Split times of the added laws [s], ``(K, n_free)``.
        h1: First lobes' heights [rad/s], ``(K, n_free)``.
        duration: ``T`` [s].
        ref_ratio: The reference lobes' acceleration ratio ``Ta / T``.
        ratio: The added lobes' acceleration ratio.
        vpk: Reference peak speeds [rad/s], ``(nj,)``.
        q0: Start positions [rad], ``(nj,)``.
        free: Joint index of each free joint, ``(n_free,)``.

    Returns:
        ``(q, v, a)``, each ``(K, P, m, nj)``.
    """
    return call(
        _compiled()["_states"],
        np.ascontiguousarray(t),
        np.ascontiguousarray(lo),
        np.ascontiguousarray(mid),
        np.ascontiguousarray(alpha),
        np.ascontiguousarray(h1),
        float(duration),
        float(ref_ratio),
        float(ratio),
        vpk,
        q0,
        free,
    )


def _states(
    t: np.ndarray,
    lo: np.ndarray,
    mid: np.ndarray,
    alpha: np.ndarray,
    h1: np.ndarray,
    T: float,
    ref_ratio: float,
    ratio: float,
    vpk: np.ndarray,
    q0: np.ndarray,
    free: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    K, P, m = t.shape
    nj = vpk.shape[0]
    nf = free.shape[0]
    q = np.empty((K, P, m, nj))
    v = np.empty((K, P, m, nj))
    a = np.empty((K, P, m, nj))
    qs = np.empty(nj)
    vs = np.empty(nj)
    am = np.empty(nj)
    added_d = np.empty(nj)
    added_v = np.empty(nj)
    added_a = np.empty(nj)
    for k in range(K):
        for p in range(P):
            t0 = lo[k, p]
            tm = mid[k, p]
            d0, v0, _ = lobe_at(t0, 0.0, T, ref_ratio, 1.0)
            _, _, a0 = lobe_at(tm, 0.0, T, ref_ratio, 1.0)
            for j in range(nj):
                added_d[j] = 0.0
                added_v[j] = 0.0
                added_a[j] = 0.0
            # first lobes of all free joints, then second lobes (the numpy sum's order)
            for half_ in range(2):
                for f in range(nf):
                    al = alpha[k, f]
                    if half_ == 0:
                        st, ln, ht = 0.0, al, h1[k, f]
                    else:
                        st, ln, ht = al, T - al, -h1[k, f] * al / (T - al)
                    d, vv, _ = lobe_at(t0, st, ln, ratio, ht)
                    _, _, aa = lobe_at(tm, st, ln, ratio, ht)
                    j = free[f]
                    added_d[j] += d
                    added_v[j] += vv
                    added_a[j] += aa
            for j in range(nj):
                qs[j] = q0[j] + d0 * vpk[j] + added_d[j]
                vs[j] = v0 * vpk[j] + added_v[j]
                am[j] = a0 * vpk[j] + added_a[j]
            for n in range(m):
                s = t[k, p, n] - t0
                for j in range(nj):
                    vn = vs[j] + am[j] * s
                    v[k, p, n, j] = vn
                    q[k, p, n, j] = qs[j] + (vs[j] + 0.5 * am[j] * s) * s
                    a[k, p, n, j] = am[j]
    return q, v, a


def candidate_nodes(
    alpha: np.ndarray,
    h1: np.ndarray,
    base_edges: np.ndarray,
    x: np.ndarray,
    duration: float,
    ref_ratio: float,
    ratio: float,
    vpk: np.ndarray,
    q0: np.ndarray,
    free: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Pieces and node states of ``K`` candidates in one compiled call.

    What :meth:`~.search.BatchObjective.evaluate_ah` and
    :func:`ptpopt.energy.piecewise_energy` compute before the torques, operation
    for operation (so to the bit): each candidate's breakpoints (``base_edges``
    and the added laws' :func:`~ptpopt.laws.double_trapezoid.inner_breakpoints`,
    sorted), the pieces' half lengths, the Gauss-Legendre nodes ``x`` mapped
    onto them and :func:`node_states` there. Only where :func:`ptpopt._jit.enabled`.
    ``alpha`` and ``h1`` are taken as float64 (every caller's; numpy would compute
    float32 inputs in float32). The sort may order a -0.0 and a 0.0 otherwise than
    numpy's, which no breakpoint here can be (``alpha`` lies inside ``ALPHA_RANGE``).

    Args:
        alpha, h1: The added laws' split times [s] and first heights [rad/s],
            ``(K, n_free)``.
        base_edges: The reference's breakpoints and the subdivision [s], sorted, ``(B,)``.
        x: Nodes on ``[-1, 1]``, ``(m,)``.
        duration, ref_ratio, ratio, vpk, q0, free: As :func:`node_states`.

    Returns:
        ``(edges, half, q, v, a)``: ``(K, P + 1)``, ``(K, P)`` and ``(K, P, m, nj)`` each,
        with ``P = B + 5 n_free - 1``.
    """
    return call(  # type: ignore[no-any-return]
        _compiled()["_candidate_nodes"],
        np.ascontiguousarray(alpha, dtype=float),
        np.ascontiguousarray(h1, dtype=float),
        base_edges,
        x,
        float(duration),
        float(ref_ratio),
        float(ratio),
        vpk,
        q0,
        free,
    )


def _candidate_nodes(
    alpha: np.ndarray,
    h1: np.ndarray,
    base: np.ndarray,
    x: np.ndarray,
    T: float,
    ref_ratio: float,
    ratio: float,
    vpk: np.ndarray,
    q0: np.ndarray,
    free: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    K, nf = alpha.shape
    B = base.shape[0]
    E = B + 5 * nf
    m = x.shape[0]
    edges = np.empty((K, E))
    row = np.empty(E)
    tb = np.empty(7)  # one law's breakpoints, the inner five of them kept
    for k in range(K):
        for i in range(B):  # element by element: a slice assignment's shape check
            row[i] = base[i]  # and its message cost 6-7 s of the first compile
        for f in range(nf):  # inner_breakpoints, joint by joint (its reshape's order)
            breakpoints_into(tb, T, alpha[k, f], ratio)
            for e in range(5):
                row[B + 5 * f + e] = tb[e + 1]
        srt = np.sort(row)
        for i in range(E):
            edges[k, i] = srt[i]
    P = E - 1
    lo = np.empty((K, P))
    mid = np.empty((K, P))
    half = np.empty((K, P))
    t = np.empty((K, P, m))
    for k in range(K):
        for p in range(P):
            a0 = edges[k, p]
            b0 = edges[k, p + 1]
            h = 0.5 * (b0 - a0)
            c = (a0 + b0) * 0.5
            lo[k, p] = a0
            mid[k, p] = c  # state_function's 0.5 * (lo + hi): the same product
            half[k, p] = h
            for n in range(m):
                t[k, p, n] = c + h * x[n]
    q, v, a = _states(t, lo, mid, alpha, h1, T, ref_ratio, ratio, vpk, q0, free)
    return edges, half, q, v, a


_compiled = compiler(
    globals(),
    "lobe_at",
    "breakpoints_into",
    "_states",
    "_candidate_nodes",
    inline=("breakpoints_into",),
)
