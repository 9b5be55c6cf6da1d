"""Gauss-Legendre quadrature per piece, and the exact integral of a positive part.

On each piece the integrand is sampled at ``m`` Gauss-Legendre nodes and
replaced by its interpolating polynomial; :func:`positive_part` integrates
that polynomial's positive part exactly, its sign changes located by a fine
grid and Newton steps.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.polynomial import legendre as L

from ..exceptions import InvalidInputError

NEWTON_STEPS = 8
"""Safeguarded Newton steps that refine a sign change after linear interpolation on the grid."""

GRID = 33
"""Points per piece of the grid that brackets sign changes of the power."""


@dataclass(frozen=True)
class Quadrature:
    """A Gauss-Legendre rule and its interpolation matrices (see :func:`quadrature`)."""

    x: np.ndarray  # GL nodes on [-1, 1], (m,)
    w: np.ndarray  # GL weights, (m,)
    grid: np.ndarray  # bracketing grid on [-1, 1], (G,)
    to_coef: np.ndarray  # node values -> Legendre coefficients, (m, m)
    to_grid: np.ndarray  # node values -> interpolant on the grid, (m, G)
    to_grid_int: np.ndarray  # node values -> antiderivative on the grid, (m, G)
    deriv: np.ndarray  # node values -> derivative at the nodes, (m, m)
    integ: np.ndarray  # Legendre coefficients -> antiderivative coefficients (m, m+1)
    der_coef: np.ndarray  # Legendre coefficients -> derivative coefficients (m, m)


@lru_cache(maxsize=16)
def quadrature(m: int) -> Quadrature:
    """Gauss-Legendre rule with ``m`` nodes and its interpolation matrices."""
    if m < 2:
        raise InvalidInputError(f"nodes per piece must be >= 2, got {m}")
    x, w = L.leggauss(m)
    grid = np.linspace(-1.0, 1.0, GRID)
    to_coef = np.linalg.inv(L.legvander(x, m - 1))  # c = to_coef @ f
    integ = np.stack([L.legint(np.eye(m)[k], lbnd=-1) for k in range(m)])  # (m, m+1)
    to_grid = (L.legvander(grid, m - 1) @ to_coef).T
    to_grid_int = (L.legvander(grid, m) @ integ.T @ to_coef).T
    der = np.stack([np.append(L.legder(np.eye(m)[k]), 0.0) for k in range(m)])  # (m, m)
    deriv = (L.legvander(x, m - 1) @ der.T @ to_coef).T
    return Quadrature(x, w, grid, to_coef.T.copy(), to_grid, to_grid_int, deriv, integ, der)


def grid_peak(f: np.ndarray, Q: Quadrature) -> np.ndarray:
    """``max |p|`` of the node interpolants on the grid, per motion and joint."""
    return np.abs(f @ Q.to_grid).max(axis=(1, 3))


def _last_axis(f: np.ndarray, op: np.ufunc) -> np.ndarray:
    """``op.reduce(f, axis=-1)`` slice by slice: ~10x faster for a short last axis (the nodes)."""
    out = f[..., 0].copy()
    for k in range(1, f.shape[-1]):
        op(out, f[..., k], out=out)
    return out


def last_axis_min(f: np.ndarray) -> np.ndarray:
    """``f.min(axis=-1)`` for a short last axis (see :func:`_last_axis`)."""
    return _last_axis(f, np.minimum)


def last_axis_max(f: np.ndarray) -> np.ndarray:
    """``f.max(axis=-1)`` for a short last axis (see :func:`_last_axis`)."""
    return _last_axis(f, np.maximum)


def _on_grid_first(f: np.ndarray, Q: Quadrature) -> np.ndarray:
    """The node interpolants on the grid, grid axis first: ``(G, prod(f.shape[:-1]))``.

    A reduction over the grid is then over the leading axis, which numpy does
    several times faster than over a short trailing one.
    """
    return Q.to_grid.T @ f.reshape(-1, f.shape[-1]).T


def node_peak(f: np.ndarray, Q: Quadrature) -> np.ndarray:
    """``max |p|`` over the nodes and the ends of every piece (cheap; may miss the peak
    between nodes by a little: the search's drive-limit penalty only, with a margin)."""
    ends = f @ Q.to_grid[:, [0, -1]]
    peak = np.maximum(np.abs(ends[..., 0]), np.abs(ends[..., 1]))
    return np.maximum(last_axis_max(np.abs(f)), peak).max(axis=1)


REFINE = 64
"""Intervals of the refined window (two grid cells) in :func:`refined_peak`."""


@lru_cache(maxsize=16)
def _windows(m: int) -> np.ndarray:
    """Node values -> interpolant on the window around each grid point ``k``, (G, m, REFINE + 1).

    The window spans the grid cells on both sides of ``k`` (one at the ends).
    """
    Q = quadrature(m)
    k = np.arange(GRID)
    lo, hi = Q.grid[np.maximum(k - 1, 0)], Q.grid[np.minimum(k + 1, GRID - 1)]
    x = lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, REFINE + 1)  # (G, R)
    # Q.to_coef maps node values (rows) to Legendre coefficients
    return np.einsum("gxc,mc->gmx", L.legvander(x, m - 1), Q.to_coef)


def refined_peak(f: np.ndarray, Q: Quadrature) -> np.ndarray:
    """``max |p|`` with the grid maximum of every piece refined 32-fold."""
    K, P, nj, m = f.shape
    g = np.abs(f @ Q.to_grid)  # (K, P, nj, G)
    k = np.argmax(g, axis=-1).ravel()
    # (no BLAS here: a batched product of this size goes multithreaded and crawls
    # on a loaded machine)
    vals = np.einsum("rm,rmx->rx", f.reshape(-1, m), _windows(m)[k])
    best = np.maximum(np.abs(vals).max(axis=-1), g.reshape(-1, g.shape[-1]).max(axis=-1))
    return best.reshape(K, P, nj).max(axis=1)


def _value_range(f: np.ndarray, Q: Quadrature) -> tuple[np.ndarray, np.ndarray]:
    """Smallest and largest value of each node interpolant on the nodes and the grid.

    Classify on the bracketing grid (ends included), not on the nodes alone:
    the interpolant can rise above zero between two negative nodes, and the
    optimiser then finds motions whose positive power falls between nodes
    (with two nodes the interpolant is linear: its ends decide, exactly).
    """
    shape = f.shape[:-1]
    if f.shape[-1] == 2:
        fg = f @ Q.to_grid[:, [0, -1]]
        return (
            np.minimum(last_axis_min(f), last_axis_min(fg)),
            np.maximum(last_axis_max(f), last_axis_max(fg)),
        )
    fg = _on_grid_first(f, Q)
    lo = np.minimum(last_axis_min(f), fg.min(axis=0).reshape(shape))
    hi = np.maximum(last_axis_max(f), fg.max(axis=0).reshape(shape))
    return lo, hi


def positive_part(f: np.ndarray, Q: Quadrature, half: np.ndarray) -> np.ndarray:
    """``∫ max(p, 0)`` of the node interpolant ``p`` on each piece.

    Pieces whose interpolant has one sign on the grid are plain Gauss-Legendre
    sums (or zero); only pieces where the power changes sign are bracketed on
    the grid and integrated exactly up to the located roots.

    Args:
        f: Values at the nodes, shape ``(..., m)``.
        Q: The quadrature.
        half: Half-lengths of the pieces, broadcastable to ``f.shape[:-1]``.

    Returns:
        Integrals of shape ``f.shape[:-1]``.
    """
    lo, hi = _value_range(f, Q)
    # a row with a NaN is NaN (it read 0: a NaN candidate looked like a free motion)
    out = np.where((lo >= 0) | np.isnan(lo), f @ Q.w, 0.0)
    mixed = (lo < 0) & (hi > 0)
    if np.any(mixed):
        idx = np.nonzero(mixed)
        out[idx] = positive_part_mixed(f[idx], Q)
    return out * half


def positive_part_mixed(f: np.ndarray, Q: Quadrature) -> np.ndarray:
    """``∫_{-1}^{1} max(p, 0) dx`` for rows of node values ``f`` (M, m)."""
    fg = f @ Q.to_grid  # (M, G)
    Fg = f @ Q.to_grid_int
    f0, f1 = fg[:, :-1], fg[:, 1:]
    F0, F1 = Fg[:, :-1], Fg[:, 1:]
    p0, p1 = f0 >= 0, f1 >= 0
    contrib = np.where(p0 & p1, F1 - F0, 0.0)
    cross = p0 != p1
    row, col = np.nonzero(cross)
    a0 = f0[row, col]
    r = _roots(f[row], Q, col, a0, f1[row, col])
    coef = f[row] @ Q.to_coef  # (C, m) Legendre coefficients
    Fr = legval_rows(r, coef @ Q.integ)
    contrib[row, col] = np.where(a0 >= 0, Fr - F0[row, col], F1[row, col] - Fr)
    return contrib.sum(axis=-1)


def positive_part_weights(
    f: np.ndarray, Q: Quadrature, half: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`positive_part` and its derivative with respect to the node values.

    ``∫ max(p, 0)`` is ``sum_n f_n ∫_{p > 0} l_n``, with ``l_n`` the Lagrange
    polynomial of node ``n``; the roots that bound ``{p > 0}`` move with
    ``f`` but add nothing (``p = 0`` there), so ``∫_{p > 0} l_n`` is the
    exact partial derivative. Same classification and roots as
    :func:`positive_part`, so the value is the same function.

    Returns:
        ``(values, weights)``: integrals of shape ``f.shape[:-1]`` and
        ``d values / d f`` of shape ``f.shape``.
    """
    lo, hi = _value_range(f, Q)
    weights = np.where((lo >= 0)[..., None], Q.w, 0.0)
    mixed = (lo < 0) & (hi > 0)
    if np.any(mixed):
        idx = np.nonzero(mixed)
        weights[idx] = _mixed_weights(f[idx], Q)
    h = np.broadcast_to(half, f.shape[:-1])[..., None]
    weights = weights * h
    return np.einsum("...m,...m->...", f, weights), weights


def _mixed_weights(f: np.ndarray, Q: Quadrature) -> np.ndarray:
    """``∫_{p > 0} l_n`` on ``[-1, 1]`` for rows of node values ``f`` (M, m).

    The positive set as :func:`positive_part_mixed` finds it: whole grid cells
    where both ends are ``>= 0``, and the part of each cell with a sign change
    on the positive side of its root (same Newton iterations).
    """
    fg = f @ Q.to_grid
    p = fg >= 0
    full = (p[:, :-1] & p[:, 1:]).astype(float)
    G = Q.to_grid_int  # (m, G): antiderivative of each l_n on the grid
    w = full @ (G[:, 1:] - G[:, :-1]).T  # (M, m)
    row, col = np.nonzero(p[:, :-1] != p[:, 1:])
    if row.size:
        r = _roots(f[row], Q, col, fg[row, col], fg[row, col + 1])
        anti = Q.to_coef @ Q.integ  # (m, m + 1): antiderivative coefficients of l_n
        Lr = L.legvander(r, anti.shape[1] - 1) @ anti.T  # (C, m)
        up = (fg[row, col] >= 0)[:, None]  # positive on the left of the root
        part = np.where(up, Lr - G[:, col].T, G[:, col + 1].T - Lr)
        np.add.at(w, row, part)
    return w


def _roots(
    f: np.ndarray, Q: Quadrature, col: np.ndarray, a0: np.ndarray, a1: np.ndarray
) -> np.ndarray:
    """The sign change of each row's interpolant in grid cell ``col`` (as positive_part_mixed)."""
    coef = f @ Q.to_coef
    s0, s1 = Q.grid[col], Q.grid[col + 1]
    r = s0 + (s1 - s0) * a0 / (a0 - a1)
    dc = coef @ Q.der_coef
    # Newton on the interpolant, safeguarded: the bracket shrinks around the sign
    # change and a step that leaves it bisects instead (a cell can hold a bump
    # whose root is far from the linear estimate; clipping then lost the bump).
    # A step onto the bracket's end is kept: once converged, r sits on it, and
    # bisecting then undid the convergence (roots were off by up to 1e-4)
    b0, b1 = s0.copy(), s1.copy()
    # Once a step leaves every r exactly where it was, the iteration is at a
    # fixed point (the brackets were updated from those r): the remaining
    # steps would not change it, and are skipped (same result, bit for bit).
    for _ in range(NEWTON_STEPS):
        # one Vandermonde matrix for the value and the derivative (as legval_rows twice)
        vander = _legvander(r, coef.shape[1] - 1)
        val = np.einsum("kj,kj->k", vander, coef)
        der = np.einsum("kj,kj->k", vander, dc)
        same = (val >= 0) == (a0 >= 0)
        b0, b1 = np.where(same, r, b0), np.where(same, b1, r)
        with np.errstate(divide="ignore", invalid="ignore"):
            rn = r - val / der
        new = np.where((rn >= b0) & (rn <= b1), rn, 0.5 * (b0 + b1))
        if np.array_equal(new, r):
            break
        r = new
    return r


def _legvander(x: np.ndarray, deg: int) -> np.ndarray:
    """``numpy.polynomial.legendre.legvander`` for a 1-D float ``x``, without its checks.

    The same recurrence in the same order (so the same numbers, bit for bit);
    the inner loop of the root search calls it ``2 NEWTON_STEPS`` times.
    """
    v = np.empty((deg + 1, x.shape[0]))
    v[0] = 1.0
    if deg > 0:
        v[1] = x
        for i in range(2, deg + 1):
            v[i] = (v[i - 1] * x * (2 * i - 1) - v[i - 2] * (i - 1)) / i
    return v.T


def legval_rows(x: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """Evaluate row ``k`` of Legendre coefficients at ``x[k]``."""
    return np.einsum("kj,kj->k", L.legvander(x, coef.shape[1] - 1), coef)


ROOT_IMAG = 1e-3
"""Eigenvalues of the colleague matrix with ``|imag|`` up to this are taken as real roots.

Generous on purpose: a spurious root only splits an interval whose sign is then
read at its midpoint, while a real root judged complex would lose a sign change
(the eigenvalues of a double root are perturbed by ``~sqrt(eps)``)."""

TRIM = 1e-14
"""Legendre coefficients below this times the largest are dropped before root finding."""


def positive_part_exact(f: np.ndarray, Q: Quadrature, half: np.ndarray) -> np.ndarray:
    """``∫ max(p, 0)`` of the node interpolant ``p`` on each piece, with every root found.

    Unlike :func:`positive_part`, which brackets sign changes on a grid of
    :data:`GRID` points (and so misses a positive bump inside one grid cell),
    the real roots of ``p`` in ``[-1, 1]`` are all computed: as eigenvalues of
    the Legendre colleague matrix. Pieces where the
    coefficients bound ``p`` to one sign (``|c_0| >= sum_k>0 |c_k|``) skip the
    eigenvalues. The sign of ``p`` between consecutive roots is read at their
    midpoint, so a spurious near-real root costs nothing.

    Args, returns: as :func:`positive_part`.
    """
    shape = f.shape[:-1]
    m = f.shape[-1]
    F = f.reshape(-1, m)
    coef = F @ Q.to_coef  # (M, m)
    rest = np.abs(coef[:, 1:]).sum(axis=1)
    out = np.where(coef[:, 0] - rest >= 0, F @ Q.w, 0.0)
    mixed = np.abs(coef[:, 0]) < rest
    if np.any(mixed):
        idx = np.flatnonzero(mixed)
        out[idx] = _positive_part_roots(coef[idx], Q)
    return out.reshape(shape) * half


def _positive_part_roots(coef: np.ndarray, Q: Quadrature) -> np.ndarray:
    """``∫_{-1}^{1} max(p, 0)`` for rows of Legendre coefficients (M, m), roots by eigenvalues."""
    M, m = coef.shape
    big = np.abs(coef).max(axis=1, keepdims=True)
    keep = np.abs(coef) > TRIM * big
    deg = np.where(keep.any(axis=1), m - 1 - np.argmax(keep[:, ::-1], axis=1), 0)
    roots = np.ones((M, m - 1))  # padding at the end point: empty intervals
    for d in np.unique(deg):
        if d < 1:
            continue
        rows = np.flatnonzero(deg == d)
        ev = np.linalg.eigvals(_colleague(coef[rows, : d + 1]))  # (R, d)
        real = (np.abs(ev.imag) <= ROOT_IMAG) & (np.abs(ev.real) <= 1.0)
        roots[rows, :d] = np.where(real, ev.real, 1.0)
    # (no polishing: a root off by delta moves the integral by ~|p'| delta^2)
    b = np.concatenate([-np.ones((M, 1)), np.sort(roots, axis=1), np.ones((M, 1))], axis=1)
    mid = 0.5 * (b[:, 1:] + b[:, :-1])
    sign = np.einsum("kxj,kj->kx", L.legvander(mid, m - 1), coef) > 0
    anti = np.einsum("kxj,kj->kx", L.legvander(b, m), coef @ Q.integ)
    return np.where(sign, np.diff(anti, axis=1), 0.0).sum(axis=1)


def _colleague(c: np.ndarray) -> np.ndarray:
    """Batched scaled Legendre companion matrices of rows ``c`` (R, d + 1), as legcompanion."""
    R, n = c.shape[0], c.shape[1] - 1
    scl = 1.0 / np.sqrt(2 * np.arange(n) + 1)
    mat = np.zeros((n, n))
    if n > 1:
        off = np.arange(1, n) * scl[: n - 1] * scl[1:n]
        mat[np.arange(n - 1), np.arange(1, n)] = off
        mat[np.arange(1, n), np.arange(n - 1)] = off
    mats = np.broadcast_to(mat, (R, n, n)).copy()
    mats[:, :, -1] -= (c[:, :-1] / c[:, -1:]) * (scl / scl[-1]) * (n / (2 * n - 1))
    return mats
