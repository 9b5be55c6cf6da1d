"""The direct transcription of the bound's optimal-control problem, solved by IPOPT.

One mesh at a time (:func:`solve_mesh`): the decision variables are the
node positions and speeds, the interval accelerations, the torques and the
power slacks at the quadrature points; the torques are tied to Pinocchio's
RNEA through CasADi callbacks (:func:`rnea_callbacks`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._interrupt import interruptible
from ..collision import distance_gradient
from ..constraints import LIMIT_FIELDS, limit_values
from ..energy import DriveArrays, motor_power_columns
from ..exceptions import SolverUnavailableError
from ..model.robot import Robot
from ..problem import PTPProblem
from .spline import spline_at


def load_casadi() -> Any:
    """The ``casadi`` module, with IPOPT.

    Raises:
        SolverUnavailableError: CasADi is missing or has no IPOPT plugin.
    """
    try:
        import casadi
    except ImportError as err:
        raise SolverUnavailableError(str(err)) from None
    if not casadi.has_nlpsol("ipopt"):
        raise SolverUnavailableError("this CasADi build has no IPOPT plugin")
    return casadi


HESS_STEP = 1e-4
"""Central-difference step in ``q`` [rad] of :meth:`Dynamics.hessian`."""


class Dynamics:
    """Batched RNEA with a finite-difference Jacobian, for CasADi callbacks.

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

    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        X = np.asarray(x, dtype=float).reshape(self.npts, 3, self.n)
        return X[:, 0].T, X[:, 1].T, X[:, 2].T

    def tau(self, x: np.ndarray) -> np.ndarray:
        q, v, a = self.split(x)
        self.calls += 1
        return self.robot.rnea_columns(q, v, a).T.ravel()

    def _columns(self) -> np.ndarray:
        """Input columns (of ``3n``) of the free joints: their ``q``, then ``v``, then ``a``."""
        F = np.array(self.free, dtype=int)
        return np.concatenate([F, self.n + F, 2 * self.n + F])

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """Blocks ``J[p, c, r] = d tau_r / d x_c`` at point ``p`` (zero for non-free ``c``)."""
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

    def hessian(self, x: np.ndarray, mu: np.ndarray) -> np.ndarray:
        """Blocks ``H[p] = d^2 (mu_p . tau(x_p)) / dx_p^2``, shape ``(P, 3n, 3n)``.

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
        if self.free == tuple(range(n)):
            return Hs
        cols = self._columns()
        H = np.zeros((P, 3 * n, 3 * n))
        H[:, cols[:, None], cols[None, :]] = Hs
        return H


def _callback_class(ca: Any) -> Any:
    """A CasADi callback of fixed input and output sparsities that calls ``fn(*inputs)``."""

    class Numeric(ca.Callback):  # type: ignore[misc]
        def __init__(self, name: str, sp_in: list[Any], sp_out: Any, fn: Any) -> None:
            ca.Callback.__init__(self)
            self.sp_in, self.sp_out, self.fn = sp_in, sp_out, fn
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
            values = self.fn(*(np.asarray(a).ravel() for a in arg))
            return [ca.DM(self.sp_out, values)]

    return Numeric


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
    numeric = _callback_class(ca)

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
    hess = _callback_class(ca)(
        "rnea_hess",
        [ca.Sparsity.dense(b * P, 1), ca.Sparsity.dense(n * P, 1)],
        sp,
        lambda x, mu: dyn.hessian(x, mu).transpose(0, 2, 1).ravel(),
    )
    keep.append(hess)
    return hess


CLEARANCE_BAND = 0.02
"""Mesh nodes whose distance on the first solution is within this [m] of the clearance are
constrained."""

DIST_STEP = 1e-5
"""Central-difference step [rad] of the collision distance in ``q`` (forward differences
left IPOPT's dual infeasibility at 4e-8, above its tolerance). Measured on a UR5 move
(ur5 23 of ``scripts/bench_arms.py``): 227 iterations on the fine mesh with 1e-5, 500
(the limit) with 1e-6; the convex hulls' distance kinks where its closest features
change, so what a smaller step gains in accuracy it loses in IPOPT's path."""

DIST_HESS_STEP = 1e-4
"""Step [rad] of the second differences of the collision distance in ``q``."""

DIST_SCALE = 0.01
"""Scale [m] of the distance rows of the NLP."""


@dataclass(frozen=True)
class Clearance:
    """The clearance the bound's motion must keep, and the checker that measures it.

    The bound imposes it at mesh nodes only, as ``d(q_k) >= clearance``: every
    motion that keeps it at every instant keeps it there, so the bound stays a
    relaxation of the planner's problem (its motion may dip below between
    nodes, which :attr:`~ptpopt.bound.Bound.clearance_issue` then reports).

    Attributes:
        checker: A :class:`~ptpopt.collision.CollisionChecker`.
        clearance: Distance in [m] the motion must stay above (the planner's
            clearance or the checker's own margin, the larger).
    """

    checker: Any
    clearance: float

    def distances(self, q: np.ndarray) -> np.ndarray:
        """Smallest pair distance [m] at each row of ``q`` ``(K, n)``."""
        return np.asarray(self.checker.min_distance(q), dtype=float)

    def near(self, q: np.ndarray, shifts: np.ndarray) -> np.ndarray:
        """Smallest pair distance [m] at ``q_k + shifts_m``, ``(K, M)`` (``q`` ``(K, n)``)."""
        return np.asarray(
            self.checker.min_distance_near(q, q[:, None, :] + shifts[None]), dtype=float
        )

    def keeps(self, sol: Solution, per_interval: int = 8) -> bool:
        """Whether the solution keeps the clearance at ``per_interval`` samples per interval."""
        u = np.linspace(0.0, 1.0, per_interval + 1)[:-1]
        t = np.append((sol.t[:-1, None] + np.diff(sol.t)[:, None] * u[None]).ravel(), sol.t[-1])
        q, _, _ = spline_at(sol.t, sol.q, sol.v, sol.a, t)
        return bool(self.distances(q).min() >= self.clearance)

    def keeps_at_nodes(self, sol: Solution) -> bool:
        """Whether the solution keeps the clearance at its mesh nodes (to 1 um)."""
        return bool(self.distances(np.asarray(sol.q)).min() >= self.clearance - 1e-6)


def distance_callback(ca: Any, clear: Clearance, n: int, K: int, keep: list[Any]) -> Any:
    """CasADi callback ``q (n K) -> distances (K)``, its Jacobian by central differences.

    Each point's distance depends on that point's ``q`` only: the Jacobian is
    block diagonal, ``2 n`` distance evaluations per point.
    """
    rows = np.repeat(np.arange(K), n)
    cols = np.arange(n * K)
    jac_sp = ca.Sparsity.triplet(K, n * K, rows.tolist(), cols.tolist())
    x_sp = ca.Sparsity.dense(n * K, 1)

    def dist(x: np.ndarray) -> np.ndarray:
        return clear.distances(x.reshape(K, n))

    def jac(x: np.ndarray) -> np.ndarray:
        # (K, n) row-major: the triplet order
        return distance_gradient(clear.checker, x.reshape(K, n), DIST_STEP).ravel()

    return differentiable_callback(
        ca, "distance", x_sp, ca.Sparsity.dense(K, 1), jac_sp, dist, jac, keep
    )


def distance_hessian(clear: Clearance, q: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """``lam_k d^2 d_k / dq_k^2`` per point, ``(K, n, n)``, by central differences.

    Args:
        clear: The clearance (its checker's distances).
        q: Points ``(K, n)``.
        lam: Weight of each point's distance ``(K,)``.
    """
    K, n = q.shape
    h = DIST_HESS_STEP
    eye = np.eye(n) * h
    shifts = [np.zeros(n)] + [s * eye[i] for i in range(n) for s in (1, -1)]
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    shifts += [
        a * eye[i] + b * eye[j] for i, j in pairs for a, b in ((1, 1), (1, -1), (-1, 1), (-1, -1))
    ]
    S = np.asarray(shifts)  # (M, n)
    D = clear.near(q, S)  # (K, len(S))
    H = np.zeros((K, n, n))
    d0 = D[:, 0]
    for i in range(n):
        H[:, i, i] = (D[:, 1 + 2 * i] - 2 * d0 + D[:, 2 + 2 * i]) / h**2
    base = 1 + 2 * n
    for k, (i, j) in enumerate(pairs):
        pp, pm, mp, mm = (D[:, base + 4 * k + c] for c in range(4))
        H[:, i, j] = H[:, j, i] = (pp - pm - mp + mm) / (4 * h**2)
    return H * lam[:, None, None]


@dataclass
class Solution:
    """IPOPT's solution on one mesh (node values, interval accelerations)."""

    t: np.ndarray
    q: np.ndarray  # (N+1, n)
    v: np.ndarray  # (N+1, n)
    a: np.ndarray  # (N, n)
    energy_nlp: float
    status: str
    success: bool
    iterations: int
    clear_nodes: tuple[int, ...] = ()  # mesh nodes where the collision distance was constrained
    evaluations: int = 0  # IPOPT's objective evaluations, all solves of the mesh

    @property
    def constrained(self) -> int:
        """How many mesh nodes had the collision distance as a constraint."""
        return len(self.clear_nodes)


def drive_limits(robot: Robot) -> dict[str, np.ndarray]:
    """Motor limits per joint from :data:`~ptpopt.constraints.LIMIT_FIELDS` (``inf`` if none).

    The drives' own limits: the URDF's effort limit is not among them (the
    bound stays a lower bound, of a larger set); the fast search folds it into
    the drives where its motion exceeds it
    (:func:`~ptpopt.constraints.effort_as_drive_limit`).
    """
    drives_only = dataclasses.replace(robot, effort_limit=None)
    return {key: limit_values(drives_only, key) for _, key, _ in LIMIT_FIELDS}


@dataclass
class _Mesh:
    """One mesh, its quadrature points and the guess and scales of the NLP."""

    tn: np.ndarray
    h: np.ndarray
    kp: np.ndarray  # interval of each quadrature point
    sig: np.ndarray  # offset of each point from its interval's start
    wp: np.ndarray  # weight of each point
    P: int
    qg: np.ndarray
    vg: np.ndarray
    ag: np.ndarray
    tau_g: np.ndarray
    pow_g: np.ndarray
    s_v: np.ndarray
    s_a: np.ndarray
    s_tau: np.ndarray
    s_p: np.ndarray
    e_scale: float
    qp_g: np.ndarray | None = None  # the guess's positions at the quadrature points (P, n)


def _mesh_and_guess(problem: PTPProblem, tn: np.ndarray, guess: Any, quad: int) -> _Mesh:
    """Quadrature points of the mesh, the initial guess there, and the variable scales."""
    robot = problem.robot
    N = len(tn) - 1
    h = np.diff(tn)
    x, w = np.polynomial.legendre.leggauss(quad)
    # quadrature points: interval k(p), offset sigma(p) from its start, weight
    kp = np.repeat(np.arange(N), quad)
    sig = (h[:, None] * 0.5 * (1 + x)).ravel()
    wp = (h[:, None] * 0.5 * w).ravel()
    vlim = robot.velocity_limit
    q0, v0, a0 = guess
    qg, vg, ag = q0(tn), v0(tn), a0(tn[:-1] + 0.5 * h)  # (N+1, n), (N+1, n), (N, n)
    qp_g = qg[kp] + vg[kp] * sig[:, None] + 0.5 * ag[kp] * sig[:, None] ** 2
    vp_g = vg[kp] + ag[kp] * sig[:, None]
    tau_g = robot.rnea_columns(qp_g.T, vp_g.T, ag[kp].T).T  # (P, n)
    pow_g = motor_power_columns(tau_g, vp_g, DriveArrays.of(robot))
    T = problem.duration
    s_v = np.maximum(vlim, 1e-3)
    s_a = np.maximum(np.abs(ag).max(axis=0), s_v / T)
    s_tau = np.maximum(np.abs(tau_g).max(axis=0), 1e-3 * max(1e-9, np.abs(tau_g).max()))
    s_tau = np.where(s_tau > 0, s_tau, 1.0)
    s_p = np.maximum(np.abs(pow_g).max(axis=0), 1e-9 + 1e-3 * np.abs(pow_g).max())
    e_scale = max(float(np.sum(wp[:, None] * np.maximum(pow_g, 0))), 1e-12)
    return _Mesh(
        tn, h, kp, sig, wp, N * quad, qg, vg, ag, tau_g, pow_g, s_v, s_a, s_tau, s_p, e_scale,
        qp_g,
    )  # fmt: skip


def _nlp(
    ca: Any,
    robot: Robot,
    m: _Mesh,
    keep: list[Any],
    exact: bool = False,
    limit_scale: float = 1.0,
    positions: bool = False,
    clear: tuple[Clearance, np.ndarray] | None = None,
    free: Sequence[int] | None = None,
    room: float = 0.0,
) -> tuple[Any, Any, Any, Any, Any, Any]:
    """``(wvars, objective, g, lbg, ubg, hess_lag)`` of one mesh.

    ``hess_lag``: the exact Hessian of the Lagrangian (``None`` unless ``exact``);
    drive limits scaled by ``limit_scale``; with ``positions`` the position limits
    at the quadrature points too, ``room`` inside them where the guess is; with
    ``clear = (clearance, idx)`` the distance above the clearance at the mesh nodes
    ``idx`` (rows last); ``free``: :class:`Dynamics`.
    """
    n, N, P = robot.n_joints, len(m.tn) - 1, m.P
    kp, sig = m.kp, m.sig
    drv = DriveArrays.of(robot)
    c, Ra, ke = drv.current_per_torque, drv.resistance, drv.emf_per_speed
    # decision variables (scaled), stored joint-major (n x ...) matrices
    Qs = ca.MX.sym("q", n, N + 1)
    Vs = ca.MX.sym("v", n, N + 1)
    As = ca.MX.sym("a", n, N)
    Ts = ca.MX.sym("tau", n, P)
    Ss = ca.MX.sym("s", n, P)
    Dv, Da, Dt, Dp = (ca.diag(ca.DM(s)) for s in (m.s_v, m.s_a, m.s_tau, m.s_p))
    Q, V, A, TAU, S = Qs, Dv @ Vs, Da @ As, Dt @ Ts, Dp @ Ss

    # state at the quadrature points: linear maps of the node values
    rows = np.arange(P)
    B0 = ca.DM(ca.Sparsity.triplet(N + 1, P, kp.tolist(), rows.tolist()), np.ones(P))
    Bv = ca.DM(ca.Sparsity.triplet(N + 1, P, kp.tolist(), rows.tolist()), sig)
    Ba = ca.DM(ca.Sparsity.triplet(N, P, kp.tolist(), rows.tolist()), 0.5 * sig**2)
    Bk = ca.DM(ca.Sparsity.triplet(N, P, kp.tolist(), rows.tolist()), np.ones(P))
    Qp = Q @ B0 + V @ Bv + A @ Ba
    Vp = V @ B0
    Ap = A @ Bk
    Vp = Vp + A @ ca.DM(ca.Sparsity.triplet(N, P, kp.tolist(), rows.tolist()), sig)

    dyn = Dynamics(robot, P, free)
    rnea = rnea_callbacks(ca, dyn, keep)
    X = ca.reshape(ca.vertcat(Qp, Vp, Ap), 3 * n * P, 1)
    tau_fn = ca.MX.sym("tau_rnea", n, P)  # stands for RNEA(X) until the end

    g, lbg, ubg = [], [], []

    def add(expr: Any, lo: float | np.ndarray, hi: float | np.ndarray) -> None:
        e = ca.vec(expr)
        g.append(e)
        k = e.shape[0]
        lbg.append(np.broadcast_to(lo, (k,)).astype(float))
        ubg.append(np.broadcast_to(hi, (k,)).astype(float))

    # exact integration of piecewise-constant accelerations (scaled by the v scale)
    Hd = ca.diag(ca.DM(m.h))
    inv_v = ca.diag(ca.DM(1 / m.s_v))
    add(inv_v @ (Q[:, 1:] - Q[:, :-1] - V[:, :-1] @ Hd - 0.5 * A @ (Hd @ Hd)), 0.0, 0.0)
    add(inv_v @ (V[:, 1:] - V[:, :-1] - A @ Hd), 0.0, 0.0)
    add(ca.diag(ca.DM(1 / m.s_tau)) @ (TAU - tau_fn), 0.0, 0.0)
    # the electrical model of ptpopt.energy.electrical with La = 0 (energy_bound refuses La > 0)
    supplied = TAU + _friction(ca, drv, Vp, robot.velocity_limit) if drv.has_friction else TAU
    cur = ca.diag(ca.DM(c)) @ supplied
    volt = ca.diag(ca.DM(Ra)) @ cur + ca.diag(ca.DM(ke)) @ Vp
    add(ca.diag(ca.DM(1 / m.s_p)) @ (S - volt * cur), 0.0, math.inf)  # S >= the power
    lim = drive_limits(robot)
    for j in range(n):
        motor_torque = supplied[j, :] / (1.0 / (c[j] * drv.torque_constant[j]))  # / (eta kr)
        for expr, key in ((motor_torque, "peak_torque"), (cur[j, :], "max_current"),
                          (volt[j, :], "bus_voltage")):  # fmt: skip
            if math.isfinite(lim[key][j]):
                add(expr / lim[key][j], -limit_scale, limit_scale)
    # position limits at the quadrature points too (the nodes are bounded in lbx/ubx):
    # between nodes the quadratic q can overshoot a limit that binds
    bounded = [j for j in range(n) if np.isfinite(robot.lower[j]) or np.isfinite(robot.upper[j])]
    if positions and bounded:
        lo, hi = np.tile(robot.lower[bounded], P), np.tile(robot.upper[bounded], P)
        if room > 0 and m.qp_g is not None:
            lo, hi = _inside(lo, hi, room, m.qp_g[:, bounded].ravel())
        add(Qp[bounded, :], lo, hi)
    objective = (ca.sum1(S) @ ca.DM(m.wp)) / m.e_scale
    wvars = ca.vertcat(ca.vec(Qs), ca.vec(Vs), ca.vec(As), ca.vec(Ts), ca.vec(Ss))
    g_ph = ca.vertcat(*g)
    g_all = ca.substitute(g_ph, tau_fn, ca.reshape(rnea(X), n, P))
    extra = None
    if clear is not None:
        rows, extra = _distance_rows(ca, Q, clear, keep)
        g_all = ca.vertcat(g_all, rows)
        lbg.append(np.zeros(extra[2]))
        ubg.append(np.full(extra[2], math.inf))
    hess = None
    if exact:
        hess = _hess_lag(
            ca, wvars, objective, g_ph, tau_fn, X, 2 * n * N, m.s_tau, dyn, keep, extra
        )
    return wvars, objective, g_all, np.concatenate(lbg), np.concatenate(ubg), hess


COULOMB_WIDTH = 1e-2
"""Width of the NLP's smooth Coulomb step, ``c tanh(qdot / (w v_lim))``, as a share of
each joint's speed limit ``v_lim`` (IPOPT needs derivatives; the exact model's
step is ``c sign(qdot)``, and every motion the NLP returns is checked with it)."""


def _friction(ca: Any, drv: DriveArrays, V: Any, vlim: np.ndarray) -> Any:
    """The joint friction torque of :func:`ptpopt.energy.electrical.friction_torque` in CasADi.

    ``V`` is ``(n, P)``; Coulomb's step is smoothed over :data:`COULOMB_WIDTH`.
    """
    assert drv.viscous is not None and drv.coulomb is not None
    width = ca.DM(1.0 / (COULOMB_WIDTH * np.maximum(vlim, 1e-6)))
    tf = ca.diag(ca.DM(drv.viscous)) @ V + ca.diag(ca.DM(drv.coulomb)) @ ca.tanh(ca.diag(width) @ V)
    if drv.sigmoid is not None:
        p1, p2, p3 = (ca.DM(x) for x in drv.sigmoid)
        arg = ca.diag(p2) @ (V + ca.repmat(p3, 1, V.shape[1]))
        sig = 0.5 * (1 + ca.tanh(0.5 * arg))
        sig0 = 0.5 * (1 + np.tanh(0.5 * drv.sigmoid[1] * drv.sigmoid[2]))
        tf = tf + ca.diag(p1) @ (sig - ca.repmat(ca.DM(sig0), 1, V.shape[1]))
    return tf


def _inside(
    lo: np.ndarray, hi: np.ndarray, room: float, guess: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The bounds ``room`` inside ``[lo, hi]``, but never excluding the guess (feasible)."""
    return np.minimum(lo + room, guess), np.maximum(hi - room, guess)


def _distance_rows(
    ca: Any, Q: Any, clear: tuple[Clearance, np.ndarray], keep: list[Any]
) -> tuple[Any, tuple[Clearance, Any, int]]:
    """The NLP rows ``(d(q_k) - clearance) / DIST_SCALE >= 0`` at the nodes ``clear[1]``.

    Returns the rows and ``(clearance, points, K)`` for :func:`_hess_lag`.
    """
    spec, idx = clear
    n = Q.shape[0]
    pts = ca.vec(Q[:, [int(i) for i in idx]])
    dist = distance_callback(ca, spec, n, len(idx), keep)(pts)
    return (dist - spec.clearance) / DIST_SCALE, (spec, pts, len(idx))


def _hess_lag(
    ca: Any,
    wvars: Any,
    objective: Any,
    g_ph: Any,
    tau_fn: Any,
    X: Any,
    offset: int,
    s_tau: np.ndarray,
    dyn: Dynamics,
    keep: list[Any],
    extra: tuple[Clearance, Any, int] | None = None,
) -> Any:
    """IPOPT's exact Hessian of the Lagrangian (CasADi's ``hess_lag`` option).

    Everything but the RNEA is polynomial in the variables and differentiated
    by CasADi; the RNEA rows ``(tau - RNEA(X)) / s_tau`` (from ``offset`` in
    ``g``) add ``Mx^T blockdiag(d^2 (mu_p . RNEA(X_p))) Mx`` with ``X = Mx w``
    and ``mu = -lam / s_tau`` (:meth:`Dynamics.hessian`). With ``extra =
    (clearance, pts, K)``, the last ``K`` rows of the NLP's ``g`` are the
    scaled collision distances at the points ``pts`` (linear in the
    variables), whose curvature :func:`distance_hessian` adds the same way.
    """
    n_extra = 0 if extra is None else extra[2]
    n, P = dyn.n, dyn.npts
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", g_ph.shape[0] + n_extra)  # the last n_extra: distances
    par = ca.MX.sym("p", 0)
    lag = lam_f * objective + ca.dot(lam_g[: g_ph.shape[0]], g_ph)
    h_sym = ca.hessian(lag, wvars)[0]
    h_sym = ca.substitute(h_sym, tau_fn, ca.MX.zeros(n, P))
    mu = -ca.vec(ca.diag(ca.DM(1 / s_tau)) @ ca.reshape(lam_g[offset : offset + n * P], n, P))
    mx = ca.Function("mx", [wvars], [ca.jacobian(X, wvars)])(ca.DM.zeros(wvars.shape[0]))
    h_x = hessian_callback(ca, dyn, keep)(X, mu)
    h = h_sym + ca.mtimes([mx.T, h_x, mx])
    if extra is not None:
        clear, pts, K = extra
        mq = ca.Function("mq", [wvars], [ca.jacobian(pts, wvars)])(ca.DM.zeros(wvars.shape[0]))
        sp = ca.diagcat(*[ca.Sparsity.dense(n, n)] * K)
        h_d = _callback_class(ca)(
            "distance_hess",
            [ca.Sparsity.dense(n * K, 1), ca.Sparsity.dense(K, 1)],
            sp,
            lambda x, lam: distance_hessian(clear, x.reshape(K, n), lam).ravel(),
        )
        keep.append(h_d)
        h = h + ca.mtimes([mq.T, h_d(pts, lam_g[g_ph.shape[0] :] / DIST_SCALE), mq])
    return ca.Function(
        "nlp_hess_l",
        [wvars, par, lam_f, lam_g],
        [ca.triu(h)],
        ["x", "p", "lam_f", "lam_g"],
        ["triu_hess_gamma_x_x"],
    )


def _flat(*mats: np.ndarray) -> np.ndarray:
    return np.concatenate([np.asarray(m, dtype=float).ravel(order="F") for m in mats])


def _variable_bounds(
    problem: PTPProblem, m: _Mesh, fixed: Sequence[int], speed_scale: float = 1.0,
    room: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """``(lbx, ubx, x0)``: ends, speed limits (times ``speed_scale``), position limits
    (``room`` inside them where the guess is), fixed joints, the guess."""
    robot = problem.robot
    n, N, P = robot.n_joints, len(m.tn) - 1, m.P
    vlim, s_v, s_a = robot.velocity_limit * speed_scale, m.s_v, m.s_a
    qg, vg, ag = m.qg, m.vg, m.ag
    big = math.inf
    lq = np.tile(robot.lower[:, None], (1, N + 1))
    uq = np.tile(robot.upper[:, None], (1, N + 1))
    if room > 0:
        lq, uq = _inside(lq, uq, room, qg.T)
    lq[:, 0] = uq[:, 0] = problem.q_start
    lq[:, -1] = uq[:, -1] = problem.q_goal
    lv = np.tile((-vlim / s_v)[:, None], (1, N + 1))
    uv = -lv.copy()
    lv[:, [0, -1]] = uv[:, [0, -1]] = 0.0
    la = np.full((n, N), -big)
    ua = np.full((n, N), big)
    if fixed:
        ref = problem.reference
        qr, vr, _ = ref.at_time(m.tn)
        _, _, ar = ref.at_time(m.tn[:-1] + 0.5 * m.h)
        for j in fixed:
            lq[j] = uq[j] = qr[:, j]
            lv[j] = uv[j] = vr[:, j] / s_v[j]
            la[j] = ua[j] = ar[:, j] / s_a[j]
            qg[:, j], vg[:, j], ag[:, j] = qr[:, j], vr[:, j], ar[:, j]
    # the guess inside the bounds
    vg = np.clip(vg, -vlim, vlim)
    vg[[0, -1]] = 0.0
    qg[0], qg[-1] = problem.q_start, problem.q_goal
    lbx = _flat(lq, lv, la, np.full((n, P), -big), np.zeros((n, P)))
    ubx = _flat(uq, uv, ua, np.full((n, P), big), np.full((n, P), big))
    s_g = np.maximum(m.pow_g, 0) + 1e-3 * m.s_p
    x0 = _flat(qg.T, (vg / s_v).T, (ag / s_a).T, (m.tau_g / m.s_tau).T, (s_g / m.s_p).T)
    return lbx, ubx, np.clip(x0, lbx, ubx)


def ipopt_options(
    tol: float, max_iter: int, warm: bool, hessian: str = "limited-memory"
) -> dict[str, Any]:
    """IPOPT's options, quiet; ``warm`` lowers the initial barrier.

    ``hessian``: ``"exact"`` (the caller passes ``hess_lag``) or
    ``"limited-memory"`` (IPOPT's L-BFGS approximation).
    """
    opts: dict[str, Any] = {
        "ipopt.tol": tol,
        "ipopt.acceptable_tol": 1e-5,
        "ipopt.acceptable_obj_change_tol": 1e-8,
        "ipopt.acceptable_iter": 10,
        "ipopt.constr_viol_tol": 1e-9,
        "ipopt.acceptable_constr_viol_tol": 1e-9,
        "ipopt.max_iter": max_iter,
        "ipopt.hessian_approximation": hessian,
        "ipopt.print_level": 0,
        # fixed variables (start, goal, variant a's bottleneck) leave the problem, so the
        # RNEA's derivatives need not be taken in them (Dynamics.free)
        "ipopt.fixed_variable_treatment": "make_parameter",
        "ipopt.sb": "yes",
        "print_time": False,
    }
    if hessian == "limited-memory":
        opts["ipopt.limited_memory_max_history"] = 20
    if warm:
        opts["ipopt.mu_init"] = 1e-4
    return opts


def solve_mesh(
    ca: Any,
    problem: PTPProblem,
    tn: np.ndarray,
    guess: Any,
    fixed: Sequence[int],
    quad: int,
    tol: float,
    max_iter: int,
    warm: bool,
    hessian: str = "limited-memory",
    limit_scale: float = 1.0,
    clearance: Clearance | None = None,
    coarser: Solution | None = None,
    speed_scale: float = 1.0,
    position_room: float = 0.0,
    time_left: Callable[[], float | None] | None = None,
) -> Solution:
    """Build and solve the NLP on one mesh.

    Args:
        ca: The ``casadi`` module.
        problem: The PTP problem.
        tn: Mesh nodes in [s].
        guess: ``(q(t), v(t), a(t))`` functions of the initial guess.
        fixed: Joints that keep their reference law (variant ``"a"``).
        quad: Gauss-Legendre points per interval.
        tol: IPOPT's tolerance.
        max_iter: IPOPT's iteration limit.
        warm: Whether ``guess`` is a coarser mesh's solution.
        hessian: ``"exact"`` (:meth:`Dynamics.hessian` inside CasADi's
            ``hess_lag``) or ``"limited-memory"``.
        limit_scale: Factor on every drive limit (below 1: a margin).
        clearance: The collision clearance to keep (``None``: none).
        coarser: The coarser mesh's solution (``guess``). Where it had the
            clearance as a constraint, this mesh imposes it from its first
            solve, at its nodes within the longest coarse interval of those
            the coarser mesh constrained and where ``guess`` is near contact
            (:func:`_clear_from_coarser`).
        speed_scale: Factor on every speed limit of the free joints (below
            1: room for IPOPT's bound relaxation, 1e-8 of a bound).
        position_room: Distance [rad or m] kept inside the position limits,
            at the nodes and (from the first solve) at the quadrature points,
            except where the guess itself is closer to a limit.
        time_left: Seconds left of a search's budget, read before each IPOPT
            solve as its ``max_wall_time`` (``None``: no budget).

    Position limits hold at the nodes; where the solution leaves one between
    nodes, the NLP is solved again from it with the limits imposed at the
    quadrature points too. Likewise, where the solution comes closer than
    ``clearance`` (at 8 samples per interval), it is solved again with the
    distance constrained at the nodes that came within :data:`CLEARANCE_BAND`
    of it (see :class:`Clearance`), and the position limits are checked
    again. That solve starts from ``guess`` (the reference or the coarser
    mesh's motion, which keep the clearance; a colliding ``start=`` given to
    the bound need not), not from the colliding solution, and with the warm
    barrier: measured lower
    and in fewer iterations on the three constrained bounds of
    ``scripts/quality.py`` (UR5 move 3 (a) 10.256 J in 40 iterations against
    10.767 J in 61, (b) 9.004 J in 70 against 9.024 J in 162; Panda move 8
    (b), 60 intervals, 50.466 J in 104 against 51.086 J in 136), the same on
    the tests' ball. IPOPT's default barrier from the guess: 9.106 J in 79
    on UR5 move 3 (b), 50.441 J in 130 on the Panda's move. Only then:
    inactive constraints change IPOPT's path and can change its local
    optimum. The iterations of all solves are counted.
    """
    run = _MeshSolve(
        ca, problem, tn, tuple(fixed), quad, tol, max_iter, hessian, limit_scale, speed_scale,
        position_room, time_left,
    )  # fmt: skip
    near = None
    if clearance is not None and coarser is not None and coarser.constrained:
        near = (clearance, _clear_from_coarser(tn, guess, coarser, clearance))
    forced = position_room > 0
    sol = run.once(guess, warm, forced, near)
    positions = forced or leaves_position_limits(problem.robot, sol)
    if positions and not forced:  # a limit binds between nodes: at the quadrature points too
        sol = run.again(sol, True, near)
    short = False
    if clearance is not None:
        # unconstrained: too close anywhere; constrained: at a node it did not constrain
        short = not (clearance.keeps(sol) if near is None else clearance.keeps_at_nodes(sol))
    if short and clearance is not None:
        idx = _near_contact(sol.q, clearance)
        if near is not None:
            idx = np.union1d(idx, near[1])
        near = (clearance, idx)
        # from the mesh's guess, which keeps the clearance (the reference, or the coarser
        # mesh's motion), not from the colliding solution, with the warm barrier even on
        # the coarsest mesh (see solve_mesh's docstring)
        tried, evaluated = sol.iterations, sol.evaluations
        sol = run.once(guess, True, positions, near)
        sol = dataclasses.replace(
            sol, iterations=sol.iterations + tried, evaluations=sol.evaluations + evaluated
        )
        if not positions and leaves_position_limits(problem.robot, sol):
            sol = run.again(sol, True, near)
    if near is not None:
        sol = dataclasses.replace(sol, clear_nodes=tuple(int(k) for k in near[1]))
    return sol


def _clear_from_coarser(
    tn: np.ndarray, guess: Any, coarser: Solution, clearance: Clearance
) -> np.ndarray:
    """Nodes of ``tn`` where a finer mesh imposes the clearance from its first solve.

    Those within the coarser mesh's longest interval of a node it
    constrained, and those where ``guess`` is near contact. The guess alone was not
    enough: the Panda's move 8 of ``scripts/quality.py`` (variant b) ends its
    constrained 60-interval solve 3.8 cm clear of contact, so no node of the
    120-interval guess was near; its first solve then went back into contact
    and needed a second (243 iterations, 34 s) with the clearance at 37 nodes.
    """
    t_c = coarser.t[list(coarser.clear_nodes)]
    reach = float(np.diff(coarser.t).max())
    close = np.abs(tn[:, None] - t_c[None]).min(axis=1) <= reach * (1 + 1e-9)
    return np.union1d(np.flatnonzero(close), _near_contact(guess[0](tn), clearance))


@dataclass(frozen=True)
class _MeshSolve:
    """What every IPOPT solve of one mesh shares (see :func:`solve_mesh`)."""

    ca: Any
    problem: PTPProblem
    tn: np.ndarray
    fixed: tuple[int, ...]
    quad: int
    tol: float
    max_iter: int
    hessian: str
    limit_scale: float
    speed_scale: float = 1.0
    position_room: float = 0.0
    time_left: Callable[[], float | None] | None = None

    def once(
        self, guess: Any, warm: bool, positions: bool, clear: tuple[Clearance, np.ndarray] | None
    ) -> Solution:
        """One IPOPT solve from ``guess`` (``warm``: a lower initial barrier)."""
        ca = self.ca
        problem, tn = self.problem, self.tn
        robot = problem.robot
        n, N = robot.n_joints, len(tn) - 1
        m = _mesh_and_guess(problem, tn, guess, self.quad)
        if clear is not None:
            clear = _satisfiable(problem, clear, N)
        keep: list[Any] = []
        exact = self.hessian == "exact"
        free = tuple(j for j in range(n) if j not in self.fixed)
        room = self.position_room
        wvars, objective, g, lbg, ubg, hess = _nlp(
            ca, robot, m, keep, exact, self.limit_scale, positions, clear, free, room
        )
        lbx, ubx, x0 = _variable_bounds(problem, m, self.fixed, self.speed_scale, room)
        opts = ipopt_options(self.tol, self.max_iter, warm, self.hessian)
        left = None if self.time_left is None else self.time_left()
        if left is not None:  # a search's max_time (IPOPT stops; the caller then says so)
            opts["ipopt.max_wall_time"] = max(left, 1e-3)
        if exact:
            opts["hess_lag"] = hess
        solver = ca.nlpsol("bound", "ipopt", {"x": wvars, "f": objective, "g": g}, opts)
        sol = interruptible(lambda: solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg))
        stats = solver.stats()
        xs = np.asarray(sol["x"]).ravel()
        o = 0

        def take(rows_: int, cols_: int) -> np.ndarray:
            nonlocal o
            out = xs[o : o + rows_ * cols_].reshape(cols_, rows_).T
            o += rows_ * cols_
            return out

        q_s = take(n, N + 1).T
        v_s = take(n, N + 1).T * m.s_v
        a_s = take(n, N).T * m.s_a
        return Solution(
            tn,
            q_s,
            v_s,
            a_s,
            float(sol["f"]) * m.e_scale,
            str(stats.get("return_status", "")),
            bool(stats.get("success", False)),
            int(stats.get("iter_count", 0)),
            evaluations=int(stats.get("n_call_nlp_f", 0)),
        )

    def again(
        self, sol: Solution, positions: bool, clear: tuple[Clearance, np.ndarray] | None
    ) -> Solution:
        """A solve from ``sol``'s motion; the iterations of both counted."""
        start = split_state(lambda t: spline_at(sol.t, sol.q, sol.v, sol.a, t))
        # from a motion that violates the new constraints IPOPT's default barrier does
        # better than the warm one (UR5 move: 195 iterations against 342)
        new = self.once(start, clear is None, positions, clear)
        return dataclasses.replace(
            new,
            iterations=new.iterations + sol.iterations,
            evaluations=new.evaluations + sol.evaluations,
            clear_nodes=() if clear is None else tuple(int(k) for k in clear[1]),
        )


def _satisfiable(
    problem: PTPProblem, clear: tuple[Clearance, np.ndarray], N: int
) -> tuple[Clearance, np.ndarray] | None:
    """``clear`` without the end nodes (fixed: start and goal) whose distance is below its floor.

    Their rows are constants; the reference keeps the planner's clearance
    there, but a floor with a margin (the fast search's,
    :func:`ptpopt.optimize.fast_search._clearance`) can be above it, and a
    violated constant row makes the NLP infeasible. ``None``: no row left.
    """
    spec, idx = clear
    ends = [k for k in (0, N) if k in set(int(i) for i in idx)]
    if not ends:
        return clear
    d = spec.distances(np.array([problem.q_start if k == 0 else problem.q_goal for k in ends]))
    keep = np.setdiff1d(idx, [k for k, dk in zip(ends, d, strict=True) if dk < spec.clearance])
    return (spec, keep) if keep.size else None


def _near_contact(q: np.ndarray, clearance: Clearance) -> np.ndarray:
    """Mesh nodes (rows of ``q``) whose distance is within :data:`CLEARANCE_BAND` of the floor.

    Nodes only: constraining the quadrature points as well (three nearly
    dependent rows per interval) made IPOPT stop at the "acceptable" level
    after 444 iterations on a UR5 move that the nodes alone solve in 320.
    """
    d = clearance.distances(np.asarray(q, dtype=float))
    near = np.flatnonzero(d < clearance.clearance + CLEARANCE_BAND)
    return near if len(near) else np.array([int(np.argmin(d))])


def split_state(state: Any) -> tuple[Any, Any, Any]:
    """The guess :func:`solve_mesh` takes, ``(q(t), v(t), a(t))``, from ``state(t)``."""
    return (lambda t: state(t)[0], lambda t: state(t)[1], lambda t: state(t)[2])


def leaves_position_limits(robot: Robot, sol: Solution, per_interval: int = 16) -> bool:
    """Whether the solution's piecewise-quadratic ``q`` leaves a position limit between nodes."""
    u = np.linspace(0.0, 1.0, per_interval + 1)[1:-1]
    t = (sol.t[:-1, None] + np.diff(sol.t)[:, None] * u[None]).ravel()
    q, _, _ = spline_at(sol.t, sol.q, sol.v, sol.a, t)
    return bool(np.any(q > robot.upper) or np.any(q < robot.lower))
