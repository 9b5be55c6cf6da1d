"""The RNEA inside CasADi: torques, their Jacobian and the Lagrangian's Hessian, as callbacks.

Where the arm's joints are all revolute (:attr:`~ptpopt.model.robot.Robot.has_rnea_vjp`),
the derivatives come from the RNEA's exact vector-Jacobian product
(:mod:`ptpopt.model.adjoint`): the Jacobian row by row, the Hessian from it
by differences in ``qdot`` (exact: the gradient is linear in ``qdot``) and
one-sided ones in ``q``. Otherwise, from differences of the batched RNEA.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..model.robot import Robot

HESS_STEP = 1e-4
"""Forward-difference step in ``q`` [rad] of :meth:`Dynamics.hessian` by RNEA differences."""

VJP_STEP = 1e-7
"""Forward-difference step in ``q`` [rad] of the exact gradient, in :meth:`Dynamics.hessian`.

The gradient itself is exact (no second difference), so the step can be
small: truncation about ``1e-7`` relative, rounding about ``1e-9``."""


class Dynamics:
    """Batched RNEA and its derivatives (exact VJP, or differences), for CasADi callbacks.

    Inputs are stacked point by point: ``x = [q_p, v_p, a_p]_p``; the
    output is ``tau = [tau_p]_p``. Derivatives are taken in the inputs of
    the joints ``free`` only (default: all); those of the other joints are
    zero. Variant ``"a"``'s bottleneck keeps its reference, so its inputs
    are constants of the NLP: 23-27 % fewer RNEA samples per Hessian on a
    6-7 joint arm with one bottleneck.
    """

    def __init__(self, robot: Robot, npts: int, free: Sequence[int] | None = None) -> None:
        self.robot = robot
        self.n = robot.n_joints
        self.npts = npts
        free = range(self.n) if free is None else free
        self.free = tuple(sorted({int(j) for j in free}))
        if any(not 0 <= j < self.n for j in self.free):
            raise ValueError(f"free joints {free!r} outside 0..{self.n - 1}")
        self.calls = 0
        self.exact = robot.has_rnea_vjp

    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        X = np.asarray(x, dtype=float).reshape(self.npts, 3, self.n)
        return X[:, 0].T, X[:, 1].T, X[:, 2].T

    def tau(self, x: np.ndarray) -> np.ndarray:
        q, v, a = self.split(x)
        self.calls += 1
        return self.robot.torques(q.T, v.T, a.T).ravel()

    def _columns(self) -> np.ndarray:
        """Input columns (of ``3n``) of the free joints: their ``q``, then ``v``, then ``a``."""
        F = np.array(self.free, dtype=int)
        return np.concatenate([F, self.n + F, 2 * self.n + F])

    def _vjp(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray, lam: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact ``d(lam . tau)/d(q, v, a)`` of row-major cases ``(C, n)``, each ``(C, n)``."""
        self.calls += 1
        _, gq, gv, ga = self.robot.rnea_vjp(q, v, a, lam)
        return gq, gv, ga

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """Blocks ``J[p, c, r] = d tau_r / d x_c`` at point ``p`` (zero for non-free ``c``)."""
        if self.exact:
            return self._jacobian_vjp(x)
        q, v, a = self.split(x)
        n, P, F = self.n, self.npts, self.free
        m = len(F)
        hq = 1e-5
        eye = np.eye(n)
        # one batched call: base, +-q_j, +-v_j (exact: quadratic), +a_j (exact: linear)
        Qs = [q] + [q + hq * eye[:, [j]] for j in F] + [q - hq * eye[:, [j]] for j in F]
        Qs += [q] * (3 * m)
        Vs = [v] * (2 * m + 1) + [v + eye[:, [j]] for j in F]
        Vs += [v - eye[:, [j]] for j in F] + [v] * m
        As = [a] * (4 * m + 1) + [a + eye[:, [j]] for j in F]
        tau = self.robot.rnea_columns(np.hstack(Qs), np.hstack(Vs), np.hstack(As))
        self.calls += 1
        T = tau.reshape(n, 5 * m + 1, P)  # (r, case, p)
        base = T[:, 0]
        dq = (T[:, 1 : m + 1] - T[:, m + 1 : 2 * m + 1]) / (2 * hq)
        dv = 0.5 * (T[:, 2 * m + 1 : 3 * m + 1] - T[:, 3 * m + 1 : 4 * m + 1])
        da = T[:, 4 * m + 1 :] - base[:, None]
        J = np.zeros((n, 3 * n, P))
        J[:, self._columns()] = np.concatenate([dq, dv, da], axis=1)  # (r, c, p)
        return J.transpose(2, 1, 0)

    def _jacobian_vjp(self, x: np.ndarray) -> np.ndarray:
        """:meth:`jacobian` row by row: one exact vector-Jacobian product per torque."""
        q, v, a = self.split(x)  # (n, P)
        n, P = self.n, self.npts
        rep = lambda y: np.tile(y.T, (n, 1))  # noqa: E731  (n * P, n): row r, then point
        lam = np.repeat(np.eye(n), P, axis=0)
        gq, gv, ga = self._vjp(rep(q), rep(v), rep(a), lam)
        J = np.zeros((P, 3 * n, n))
        cols = self._columns()
        G = np.concatenate([gq, gv, ga], axis=1).reshape(n, P, 3 * n)  # (r, p, c)
        J[:, cols] = G[:, :, cols].transpose(1, 2, 0)
        return J

    def _hessian_vjp(self, x: np.ndarray, mu: np.ndarray) -> np.ndarray:
        """:meth:`hessian` from the exact gradient ``g`` of ``mu . tau``.

        ``tau = M(q) qddot + c(q, qdot) + g(q)``: ``d g/d qddot`` has no
        ``qdot``-``qddot`` and ``qddot``-``qddot`` blocks, and ``g``'s
        ``qdot`` part is linear in ``qdot``, so its forward difference with a
        unit step is the exact ``qdot``-``qdot`` block. The blocks with ``q``
        are forward differences of ``g`` in ``q`` (step :data:`VJP_STEP`),
        the ``q``-``q`` one symmetrised. ``1 + 2 m`` products per point for
        ``m`` free joints (the RNEA differences: ``3 (m + 1)^2`` samples).
        """
        q, v, a = (y.T for y in self.split(x))  # (P, n)
        n, P, F = self.n, self.npts, self.free
        m = len(F)
        lam = np.asarray(mu, dtype=float).reshape(P, n)
        h = VJP_STEP
        Qs, Vs = [q], [v]
        for i in F:
            Qs.append(q.copy())
            Qs[-1][:, i] += h
            Vs.append(v)
        for i in F:
            Qs.append(q)
            Vs.append(v.copy())
            Vs[-1][:, i] += 1.0
        C = 1 + 2 * m
        gq, gv, ga = self._vjp(
            np.concatenate(Qs), np.concatenate(Vs), np.tile(a, (C, 1)), np.tile(lam, (C, 1))
        )
        Fi = list(F)
        gq, gv, ga = (g.reshape(C, P, n)[:, :, Fi] for g in (gq, gv, ga))  # (case, P, m)
        dq = [(g[1 : m + 1] - g[0]) / h for g in (gq, gv, ga)]  # (i, P, k): d g_k / d q_i
        Hqq = 0.5 * (dq[0] + dq[0].transpose(2, 1, 0))  # (i, P, k)
        Hvv = gv[m + 1 :] - gv[0]  # (i, P, k): d g_v_k / d v_i, exact
        Hs = np.zeros((P, 3 * m, 3 * m))
        Hs[:, :m, :m] = Hqq.transpose(1, 0, 2)
        Hs[:, :m, m : 2 * m] = dq[1].transpose(1, 0, 2)
        Hs[:, m : 2 * m, :m] = dq[1].transpose(1, 2, 0)
        Hs[:, :m, 2 * m :] = dq[2].transpose(1, 0, 2)
        Hs[:, 2 * m :, :m] = dq[2].transpose(1, 2, 0)
        Hs[:, m : 2 * m, m : 2 * m] = 0.5 * (Hvv + Hvv.transpose(2, 1, 0)).transpose(1, 0, 2)
        return self._all_columns(Hs)

    def _all_columns(self, Hs: np.ndarray) -> np.ndarray:
        """Free-column blocks ``(P, 3m, 3m)`` as ``(P, 3n, 3n)``, zeros elsewhere."""
        if self.free == tuple(range(self.n)):
            return Hs
        cols = self._columns()
        H = np.zeros((self.npts, 3 * self.n, 3 * self.n))
        H[:, cols[:, None], cols[None, :]] = Hs
        return H

    def hessian(self, x: np.ndarray, mu: np.ndarray) -> np.ndarray:
        """Blocks ``H[p] = d^2 (mu_p . tau(x_p)) / dx_p^2``, shape ``(P, 3n, 3n)``.

        With :attr:`exact` (every joint revolute): :meth:`_hessian_vjp`. Otherwise:

        The torque is quadratic in ``qdot`` and linear in ``qddot``
        (``tau = M(q) qddot + c(q, qdot) + g(q)``), so every block but the
        ``q``-``q`` one comes from exact differences in ``qdot`` and ``qddot``
        (and ``M`` symmetric), differenced once in ``q`` (forward, step
        :data:`HESS_STEP`); the ``q``-``q`` block is a forward second
        difference of ``mu . tau``. Forward differences (error ~1e-4
        relative) took IPOPT the same iterations to the same optimum as
        central ones on the UR5 moves tried, at 147 instead of 263 RNEA
        samples per point for 6 joints. One batched RNEA call. Rows and
        columns of joints that are not free are zero.
        """
        if self.exact:
            return self._hessian_vjp(x, mu)
        q, v, a = self.split(x)
        n, P, F = self.n, self.npts, self.free
        m = len(F)
        mu = np.asarray(mu, dtype=float).reshape(P, n).T  # (n, P)
        scale = np.abs(mu).max(axis=0)
        scale = np.where(scale > 0, scale, 1.0)
        mu_hat = mu / scale
        h = HESS_STEP
        eye = np.eye(n)
        zero = np.zeros_like(q)
        pairs = [(i, j) for i in range(m) for j in range(i + 1, m)]  # positions in F
        shifted = [q + h * eye[:, [i]] for i in F]
        # qdot-qdot: the quadratic form c(q, .), at unit speeds
        cases: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = [(q, zero, zero)]
        cases += [(q, eye[:, [i]] + zero, zero) for i in F]
        cases += [(q, eye[:, [F[i]]] + eye[:, [F[j]]] + zero, zero) for i, j in pairs]
        # q-qddot: d/dq_i of M(q) mu
        cases.append((q, zero, mu_hat))
        for qs in shifted:
            cases += [(qs, zero, mu_hat), (qs, zero, zero)]
        # q-qdot: d/dq_i of d(mu . tau)/dqdot_k = mu . (tau(v + e_k) - tau(v - e_k)) / 2
        for qs in [q, *shifted]:
            for k in F:
                cases += [(qs, v + eye[:, [k]], zero), (qs, v - eye[:, [k]], zero)]
        # q-q: second differences of mu . tau at (v, a)
        cases.append((q, v, a))
        for i, qs in zip(F, shifted, strict=True):
            cases += [(qs, v, a), (q + 2 * h * eye[:, [i]], v, a)]
        cases += [(q + h * (eye[:, [F[i]]] + eye[:, [F[j]]]), v, a) for i, j in pairs]
        tau = self.robot.rnea_columns(
            np.hstack([c[0] for c in cases]),
            np.hstack([c[1] for c in cases]),
            np.hstack([c[2] for c in cases]),
        )
        self.calls += 1
        T = tau.reshape(n, len(cases), P)
        phi = np.einsum("rcp,rp->cp", T, mu)  # mu . tau per case and point
        o = 1
        c1 = phi[o : o + m] - phi[0]  # c(e_i) . mu
        o += m
        Hvv = np.zeros((P, m, m))
        Hvv[:, range(m), range(m)] = 2.0 * c1.T
        for k, (i, j) in enumerate(pairs):
            Hvv[:, i, j] = Hvv[:, j, i] = phi[o + k] - phi[0] - c1[i] - c1[j]
        o += len(pairs)
        m_mu0 = (T[:, o] - T[:, 0]) * scale  # (r, P): M(q) mu
        o += 1
        m_mu = (T[:, o : o + 2 * m : 2] - T[:, o + 1 : o + 2 * m : 2]) * scale  # (r, i, P)
        o += 2 * m
        Hqa = (m_mu[list(F)] - m_mu0[list(F), None]) / h  # (k, i, P): d (M mu)_k / dq_i
        dv = 0.5 * (phi[o : o + 2 * m * (m + 1) : 2] - phi[o + 1 : o + 2 * m * (m + 1) : 2])
        dv = dv.reshape(m + 1, m, P)  # (shift: none then q_i, k, P)
        o += 2 * m * (m + 1)
        Hqv = (dv[1:] - dv[0]) / h  # (i, k, P)
        f0 = phi[o]
        fi = phi[o + 1 : o + 1 + 2 * m].reshape(m, 2, P)  # (i, [h, 2h], P)
        o += 1 + 2 * m
        Hqq = np.zeros((P, m, m))
        Hqq[:, range(m), range(m)] = ((fi[:, 1] - 2 * fi[:, 0] + f0) / h**2).T
        for k, (i, j) in enumerate(pairs):
            Hqq[:, i, j] = Hqq[:, j, i] = (phi[o + k] - fi[i, 0] - fi[j, 0] + f0) / (h * h)
        Hs = np.zeros((P, 3 * m, 3 * m))
        Hs[:, :m, :m] = Hqq
        Hs[:, :m, m : 2 * m] = Hqv.transpose(2, 0, 1)
        Hs[:, m : 2 * m, :m] = Hqv.transpose(2, 1, 0)
        Hs[:, :m, 2 * m :] = Hqa.transpose(2, 1, 0)
        Hs[:, 2 * m :, :m] = Hqa.transpose(2, 0, 1)
        Hs[:, m : 2 * m, m : 2 * m] = Hvv
        return self._all_columns(Hs)


def callback_class(ca: Any) -> Any:
    """A CasADi callback of fixed input and output sparsities that calls ``fn(*inputs)``."""

    class Numeric(ca.Callback):  # type: ignore[misc]
        def __init__(self, name: str, sp_in: list[Any], sp_out: Any, fn: Any) -> None:
            ca.Callback.__init__(self)
            self.sp_in, self.sp_out, self.fn = sp_in, sp_out, fn
            self.places = [_places(sp) for sp in sp_in]  # for eval_buffer
            self.construct(name, {})

        def get_n_in(self) -> int:
            return len(self.sp_in)

        def get_n_out(self) -> int:
            return 1

        def get_sparsity_in(self, i: int) -> Any:
            return self.sp_in[i]

        def get_sparsity_out(self, i: int) -> Any:
            return self.sp_out

        def eval(self, arg: Any) -> Any:
            # the DM path: CasADi calls eval_buffer below instead; this one stays the
            # reference that tests/transcription/test_callbacks.py holds it to
            values = self.fn(*(np.asarray(a).ravel() for a in arg))
            # from a list: CasADi reads a numpy array element by element (2.4x as long,
            # measured on a Hessian's 66 150 nonzeros: 8.3 against 3.4 ms)
            return [ca.DM(self.sp_out, np.asarray(values, dtype=float).ravel().tolist())]

        def has_eval_buffer(self) -> bool:
            return True

        def eval_buffer(self, arg: Any, res: Any) -> int:
            # eval's numbers on CasADi's own nonzero buffers: no DM built either way
            values = self.fn(*(_dense(p, a) for p, a in zip(self.places, arg)))
            out = np.frombuffer(res[0], dtype=np.float64)
            if out.size:  # an output CasADi does not need has no buffer
                out[:] = np.asarray(values, dtype=float).ravel()
            return 0

    return Numeric


def _places(sp: Any) -> tuple[int, int, np.ndarray | None]:
    """``(rows, columns, places)`` of an input: where its nonzeros (column-major, as CasADi
    keeps them) go in the row-major ravel of the whole matrix; ``None``: a dense column."""
    rows, cols = sp.shape
    if sp.is_dense() and cols == 1:
        return rows, cols, None
    r, c = sp.get_triplet()
    return rows, cols, np.asarray(r, dtype=np.intp) * cols + np.asarray(c, dtype=np.intp)


def _dense(places: tuple[int, int, np.ndarray | None], buffer: Any) -> np.ndarray:
    """An input's nonzeros from CasADi's buffer as :meth:`eval` has them
    (``np.asarray(DM).ravel()``): the whole matrix, row-major, zeros where it has none."""
    rows, cols, where = places
    nz = np.frombuffer(buffer, dtype=np.float64)
    nnz = rows if where is None else len(where)
    if nz.size != nnz:  # no buffer: an input of zeros
        nz = np.zeros(nnz)
    if where is None:
        return nz.copy()
    dense = np.zeros(rows * cols)
    dense[where] = nz
    return dense


def rnea_callbacks(ca: Any, dyn: Dynamics, keep: list[Any]) -> Any:
    """The CasADi callbacks of the RNEA and its Jacobian (kept alive by ``keep``)."""
    n, P = dyn.n, dyn.npts
    rows = (np.arange(P)[:, None, None] * n + np.arange(n)[None, None, :]) + 0 * np.arange(3 * n)[
        None, :, None
    ]
    cols = (np.arange(P)[:, None, None] * 3 * n + np.arange(3 * n)[None, :, None]) + 0 * np.arange(
        n
    )[None, None, :]
    jac_sp = ca.Sparsity.triplet(n * P, 3 * n * P, rows.ravel().tolist(), cols.ravel().tolist())
    x_sp = ca.Sparsity.dense(3 * n * P, 1)
    return differentiable_callback(
        ca, "rnea", x_sp, ca.Sparsity.dense(n * P, 1), jac_sp, dyn.tau, dyn.jacobian, keep
    )


def differentiable_callback(
    ca: Any, name: str, x_sp: Any, out_sp: Any, jac_sp: Any, fn: Any, jac: Any, keep: list[Any]
) -> Any:
    """A one-input CasADi callback ``fn(x)`` whose Jacobian is the callback ``jac(x)``.

    ``jac(x)`` returns the Jacobian's nonzeros in the order of ``jac_sp``
    (column-major); both callbacks are kept alive by ``keep``.
    """
    numeric = callback_class(ca)

    class WithJacobian(numeric):  # type: ignore[misc, valid-type]
        def has_jacobian(self) -> bool:
            return True

        def has_jac_sparsity(self, oind: int, iind: int) -> bool:
            return True

        def get_jac_sparsity(self, oind: int, iind: int, symmetric: bool) -> Any:
            return jac_sp

        def get_jacobian(self, *_: Any) -> Any:
            cb = numeric(
                f"{name}_jac",
                [x_sp, ca.Sparsity(out_sp.shape[0], 1)],
                jac_sp,
                lambda x, _out: np.ravel(jac(x)),
            )
            keep.append(cb)
            return cb

    cb = WithJacobian(name, [x_sp], out_sp, fn)
    keep.append(cb)
    return cb


def hessian_callback(ca: Any, dyn: Dynamics, keep: list[Any]) -> Any:
    """The CasADi callback ``(x, mu) -> blockdiag(d^2 (mu_p . tau(x_p)) / dx_p^2)``."""
    n, P = dyn.n, dyn.npts
    b = 3 * n
    # dense 3n x 3n blocks; nonzeros column-major, i.e. in (p, column, row) order;
    # H[p, r, c] is symmetric, so its C-order ravel is that order too
    sp = ca.diagcat(*[ca.Sparsity.dense(b, b)] * P)
    hess = callback_class(ca)(
        "rnea_hess",
        [ca.Sparsity.dense(b * P, 1), ca.Sparsity.dense(n * P, 1)],
        sp,
        lambda x, mu: dyn.hessian(x, mu).transpose(0, 2, 1).ravel(),
    )
    keep.append(hess)
    return hess
