r"""The optimality certificate: the least energy any smooth motion could use.

:func:`energy_bound` solves, by direct transcription, the optimal-control
problem that the planner (:func:`ptpopt.optimize`) only samples through its
two-parameter added laws:

.. math::

    \min_{q(\cdot)} \sum_j \int_0^T \max(P_j(t), 0)\,dt, \qquad
    P_j = (R_a i_j + k_v k_r \dot q_j)\, i_j, \quad
    i_j = \frac{\tau_j}{\eta k_r k_t}, \quad
    \tau = \mathrm{RNEA}(q, \dot q, \ddot q)

subject to the same cycle time ``T``, start and goal, ``qdot(0) = qdot(T) =
0`` (end accelerations are free), the speed limits ``|qdot_j| <= v_lim,j``,
the position limits, and the motor limits where a drive defines them
(``peak_torque`` on ``|tau / (eta kr)|``, ``max_current`` on ``|i|``,
``bus_voltage`` on ``|Ra i + kv kr qdot|``).

Transcription. The cycle is cut into ``nodes`` intervals, with the reference
breakpoints ``Ta`` and ``T - Ta`` on the mesh. Each joint's acceleration is
constant on each interval (the control), so ``q`` is a C1 piecewise-quadratic
spline, the same class of motion as the planner's trapezoid sums, and the
speed limits hold exactly when they hold at the mesh nodes. The energy is
integrated with ``quad`` Gauss-Legendre points per interval; at each point the
joint torques are NLP variables tied to ``robot.inverse_dynamics`` (batched
Pinocchio RNEA, rotors included) by equality constraints whose Jacobian is
built from batched Pinocchio calls (exact differences in ``qdot`` and
``qddot``, where the torque is quadratic and linear; central differences in
``q``). ``max(P, 0)`` is replaced by a slack ``s >= P, s >= 0`` whose
integral is minimised. The NLP is solved by IPOPT through CasADi
(``pip install ptpopt[bound]``, i.e. ``casadi``) with a limited-memory
Hessian, starting from the reference motion; each finer mesh starts from the
coarser solution.

Variants. ``"a"``: the bottleneck joint(s) keep their reference trapezoid
exactly and only the other joints move freely (the paper's setting, the
planner's search space is a subset of it). ``"b"``: every joint is free.

What the number means. It is the energy of the best motion found: a feasible
motion (limits hold at the mesh nodes, so the speed limits hold exactly) whose
energy is recomputed independently on a uniform grid of :data:`CHECK_SAMPLES`
samples with ``robot.inverse_dynamics``, ``max(P, 0)`` and the trapezoid
rule; the difference from the NLP objective is reported as
:attr:`Bound.tolerance`. The NLP is not convex, so IPOPT returns a local
optimum; it is a lower bound on what the planner can reach in the sense that
no motion of the planner's family beat it in the tests
(``tests/test_bound.py``), not a mathematical certificate.

Mesh convergence (measured with ``scripts/07_bound.py``, paper's 2R arm,
meshes of 60 and 120 intervals, 2 quadrature points each). Going from 60 to
120 intervals lowers the bound by 0.003 % (case a) to 0.27 % (case c) in
variant ``"a"`` and by up to 1.9 % (case b) in variant ``"b"``; the bound
decreases monotonically as the mesh is refined (a finer mesh is a larger
class of motions), so the 120-interval value overestimates the continuous
infimum by roughly the last change. The quadrature tolerance (NLP objective
against the fine-grid check) is below 1e-3 relative on all four cases.
Times: 0.3-1 s per mesh on the 2R arm (2 cores); a 6-joint UR5 move runs
(16 s on 60 intervals, 55 s on 120) but IPOPT's limited-memory Hessian stops
at the iteration limit there, so ``success`` is ``False``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .energy import DriveArrays
from .exceptions import InvalidInputError, PtpoptError
from .problem import PTPProblem, build_problem
from .robot import Robot

DEFAULT_NODES = 120
"""Intervals of the finest mesh used by :func:`energy_bound`."""

CHECK_SAMPLES = 20001
"""Samples of the independent fine-grid energy check."""

VARIANTS = {
    "a": "bottleneck joint(s) keep the reference trapezoid; the others are free",
    "b": "every joint is free",
}
"""Registry of the bound variants."""


class SolverUnavailableError(PtpoptError, ImportError):
    """The optional NLP solver dependency (CasADi with IPOPT) is missing."""

    def __init__(self, detail: str = "") -> None:
        """Build the message; ``detail`` is the underlying import error."""
        msg = (
            "energy_bound needs CasADi with IPOPT: pip install 'ptpopt[bound]' "
            "(or pip install casadi)"
        )
        super().__init__(f"{msg}; {detail}" if detail else msg)


def _casadi() -> Any:
    try:
        import casadi
    except ImportError as err:
        raise SolverUnavailableError(str(err)) from None
    if not casadi.has_nlpsol("ipopt"):
        raise SolverUnavailableError("this CasADi build has no IPOPT plugin")
    return casadi


@dataclass(frozen=True)
class MeshLevel:
    """The bound on one mesh.

    Attributes:
        intervals: Mesh intervals over ``[0, T]``.
        energy: Fine-grid energy of that mesh's optimal motion in [J].
        energy_nlp: The NLP objective in [J].
        status: IPOPT's return status.
        iterations: IPOPT iterations.
        wall_time: Time spent on this mesh in [s].
    """

    intervals: int
    energy: float
    energy_nlp: float
    status: str
    iterations: int
    wall_time: float


@dataclass(frozen=True)
class Bound:
    """Outcome of :func:`energy_bound`.

    Attributes:
        energy: Energy of the optimal motion on the finest mesh in [J],
            recomputed on a grid of :data:`CHECK_SAMPLES` samples.
        energy_nlp: The NLP objective on the finest mesh in [J].
        tolerance: ``|energy - energy_nlp|`` in [J]: the certified
            quadrature tolerance of the number.
        mesh_change: Change of :attr:`energy` from the previous (coarser)
            mesh to the finest, in [J] (``nan`` with one mesh).
        joint_energy: Energy per joint in [J] (fine grid), read-only.
        joint_names: Joint names.
        variant: ``"a"`` or ``"b"`` (see :data:`VARIANTS`).
        success: IPOPT converged on every mesh.
        status: IPOPT's return status on the finest mesh.
        message: Human-readable summary.
        duration: Cycle time ``T`` in [s].
        t: Mesh nodes in [s], shape ``(N + 1,)``.
        q: Joint positions at the nodes in [rad], shape ``(N + 1, n_joints)``.
        v: Joint velocities at the nodes in [rad/s], same shape.
        a: Joint accelerations in [rad/s^2], constant on each interval
            ``[t[k], t[k+1])``, shape ``(N, n_joints)``.
        mesh: One :class:`MeshLevel` per mesh, coarse to fine.
        energy_ref: Energy of the reference motion in [J] (same fine grid).
        bottleneck: Indices of the bottleneck joints.
        wall_time: Total time in [s].
    """

    energy: float
    energy_nlp: float
    tolerance: float
    mesh_change: float
    joint_energy: np.ndarray
    joint_names: tuple[str, ...]
    variant: str
    success: bool
    status: str
    message: str
    duration: float
    t: np.ndarray = field(repr=False)
    q: np.ndarray = field(repr=False)
    v: np.ndarray = field(repr=False)
    a: np.ndarray = field(repr=False)
    mesh: tuple[MeshLevel, ...] = ()
    energy_ref: float = math.nan
    bottleneck: tuple[int, ...] = ()
    wall_time: float = 0.0

    def at_time(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities and accelerations of the optimal motion.

        Args:
            t: Times in [s], any shape, clipped to ``[0, T]``.

        Returns:
            ``(q, v, a)``, each of shape ``t.shape + (n_joints,)``, in
            [rad], [rad/s], [rad/s^2].
        """
        return _spline_at(self.t, self.q, self.v, self.a, t)


def _spline_at(
    tn: np.ndarray, q: np.ndarray, v: np.ndarray, a: np.ndarray, t: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.clip(np.asarray(t, dtype=float), tn[0], tn[-1])
    k = np.clip(np.searchsorted(tn, t, side="right") - 1, 0, len(tn) - 2)
    s = (t - tn[k])[..., None]
    ak = a[k]
    return q[k] + v[k] * s + 0.5 * ak * s**2, v[k] + ak * s, ak


def _mesh(T: float, Ta: float, n: int) -> np.ndarray:
    """Mesh nodes on ``[0, T]`` with ``Ta`` and ``T - Ta`` among them."""
    lengths = np.array([Ta, T - 2 * Ta, Ta])
    keep = lengths > 1e-12 * T
    lengths = lengths[keep]
    counts = np.maximum(1, np.round(n * lengths / T).astype(int))
    counts[np.argmax(lengths)] += n - counts.sum()
    if np.any(counts < 1):
        raise InvalidInputError(f"nodes={n} is too few for this mesh")
    edges = np.concatenate([[0.0], np.cumsum(lengths)])
    edges[-1] = T
    parts = [np.linspace(edges[i], edges[i + 1], c + 1)[:-1] for i, c in enumerate(counts)]
    return np.concatenate(parts + [[T]])


def fine_grid_energy(
    robot: Robot,
    state: Any,
    duration: float,
    samples: int = CHECK_SAMPLES,
    breakpoints: Any = None,
) -> np.ndarray:
    """Energy per joint by the trapezoid rule on a fine grid.

    An independent check of an energy: ``robot.inverse_dynamics`` at every
    sample, ``max(P, 0)``, the trapezoid rule. With ``breakpoints`` (times
    where the acceleration jumps) each piece between them gets its own
    uniform grid, sampled a hair (``1e-12 T``) inside its ends, so the jumps
    cost no accuracy; without them the grid is uniform over ``[0, T]``.

    Args:
        robot: The robot.
        state: ``state(t) -> (q, v, a)`` for times of shape ``(m,)``.
        duration: ``T`` in [s].
        samples: Grid points in total (about).
        breakpoints: Optional times in [s] where the acceleration jumps.

    Returns:
        ``∫ max(P_j, 0) dt`` per joint in [J], shape ``(n_joints,)``.
    """
    edges = np.array([0.0, duration])
    if breakpoints is not None:
        edges = np.unique(np.clip(np.concatenate([edges, np.ravel(breakpoints)]), 0, duration))
        edges = edges[np.concatenate([[True], np.diff(edges) > 1e-12 * duration])]
        edges[-1] = duration
    lengths = np.diff(edges)
    counts = np.maximum(3, np.round(samples * lengths / duration).astype(int))
    eps = 1e-12 * duration
    ts, ws = [], []
    for lo, hi, m in zip(edges[:-1], edges[1:], counts, strict=True):
        t = np.linspace(lo, hi, m)
        w = np.full(m, (hi - lo) / (m - 1))
        w[[0, -1]] *= 0.5
        t[0], t[-1] = lo + eps, hi - eps
        ts.append(t)
        ws.append(w)
    t, w = np.concatenate(ts), np.concatenate(ws)
    q, v, a = state(t)
    tau = robot.rnea_columns(np.asarray(q).T, np.asarray(v).T, np.asarray(a).T).T
    d = DriveArrays.of(robot)
    i = tau * d.current_per_torque
    p = np.maximum((d.resistance * i + d.emf_per_speed * v) * i, 0.0)
    return w @ p


class _Dynamics:
    """Batched RNEA with a finite-difference Jacobian, for CasADi callbacks.

    Inputs are stacked point by point: ``x = [q_p, v_p, a_p]_p``; the
    output is ``tau = [tau_p]_p``.
    """

    def __init__(self, robot: Robot, npts: int) -> None:
        self.robot = robot
        self.n = robot.n_joints
        self.npts = npts
        self.calls = 0

    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        X = np.asarray(x, dtype=float).reshape(self.npts, 3, self.n)
        return X[:, 0].T, X[:, 1].T, X[:, 2].T

    def tau(self, x: np.ndarray) -> np.ndarray:
        q, v, a = self.split(x)
        self.calls += 1
        return self.robot.rnea_columns(q, v, a).T.ravel()

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """Blocks ``J[p, c, r] = d tau_r / d x_c`` at point ``p``."""
        q, v, a = self.split(x)
        n, P = self.n, self.npts
        hq = 1e-5
        eye = np.eye(n)
        # one batched call: base, +-q_j, +-v_j (exact: quadratic), +a_j (exact: linear)
        Qs = (
            [q]
            + [q + hq * eye[:, [j]] for j in range(n)]
            + [q - hq * eye[:, [j]] for j in range(n)]
        )
        Qs += [q] * (3 * n)
        Vs = [v] * (2 * n + 1) + [v + eye[:, [j]] for j in range(n)]
        Vs += [v - eye[:, [j]] for j in range(n)] + [v] * n
        As = [a] * (4 * n + 1) + [a + eye[:, [j]] for j in range(n)]
        tau = self.robot.rnea_columns(np.hstack(Qs), np.hstack(Vs), np.hstack(As))
        self.calls += 1
        T = tau.reshape(n, 5 * n + 1, P)  # (r, case, p)
        base = T[:, 0]
        dq = (T[:, 1 : n + 1] - T[:, n + 1 : 2 * n + 1]) / (2 * hq)
        dv = 0.5 * (T[:, 2 * n + 1 : 3 * n + 1] - T[:, 3 * n + 1 : 4 * n + 1])
        da = T[:, 4 * n + 1 :] - base[:, None]
        J = np.concatenate([dq, dv, da], axis=1)  # (r, c, p)
        return J.transpose(2, 1, 0)


def _callbacks(ca: Any, dyn: _Dynamics, keep: list[Any]) -> Any:
    """The CasADi callbacks of the RNEA and its Jacobian (kept alive by ``keep``)."""
    n, P = dyn.n, dyn.npts
    rows = (np.arange(P)[:, None, None] * n + np.arange(n)[None, None, :]) + 0 * np.arange(3 * n)[
        None, :, None
    ]
    cols = (np.arange(P)[:, None, None] * 3 * n + np.arange(3 * n)[None, :, None]) + 0 * np.arange(
        n
    )[None, None, :]
    jac_sp = ca.Sparsity.triplet(n * P, 3 * n * P, rows.ravel().tolist(), cols.ravel().tolist())

    class Jac(ca.Callback):  # type: ignore[misc]
        def __init__(self) -> None:
            ca.Callback.__init__(self)
            self.construct("rnea_jac", {})

        def get_n_in(self) -> int:
            return 2

        def get_n_out(self) -> int:
            return 1

        def get_sparsity_in(self, i: int) -> Any:
            return ca.Sparsity.dense(3 * n * P, 1) if i == 0 else ca.Sparsity(n * P, 1)

        def get_sparsity_out(self, i: int) -> Any:
            return jac_sp

        def eval(self, arg: Any) -> Any:
            J = dyn.jacobian(np.asarray(arg[0]).ravel())
            return [ca.DM(jac_sp, J.ravel())]

    class Rnea(ca.Callback):  # type: ignore[misc]
        def __init__(self) -> None:
            ca.Callback.__init__(self)
            self.construct("rnea", {})

        def get_n_in(self) -> int:
            return 1

        def get_n_out(self) -> int:
            return 1

        def get_sparsity_in(self, i: int) -> Any:
            return ca.Sparsity.dense(3 * n * P, 1)

        def get_sparsity_out(self, i: int) -> Any:
            return ca.Sparsity.dense(n * P, 1)

        def eval(self, arg: Any) -> Any:
            return [ca.DM(dyn.tau(np.asarray(arg[0]).ravel()))]

        def has_jacobian(self) -> bool:
            return True

        def has_jac_sparsity(self, oind: int, iind: int) -> bool:
            return True

        def get_jac_sparsity(self, oind: int, iind: int, symmetric: bool) -> Any:
            return jac_sp

        def get_jacobian(self, name: str, inames: Any, onames: Any, opts: Any) -> Any:
            jac = Jac()
            keep.append(jac)
            return jac

    rnea = Rnea()
    keep.append(rnea)
    return rnea


@dataclass
class _Solution:
    t: np.ndarray
    q: np.ndarray  # (N+1, n)
    v: np.ndarray  # (N+1, n)
    a: np.ndarray  # (N, n)
    energy_nlp: float
    status: str
    success: bool
    iterations: int


def _limits(robot: Robot) -> dict[str, np.ndarray]:
    """Motor limits per joint (``inf`` where a drive defines none)."""
    out = {}
    for key in ("peak_torque", "max_current", "bus_voltage"):
        vals = [getattr(robot.drives[nm], key) for nm in robot.joint_names]
        out[key] = np.array([math.inf if x is None else float(x) for x in vals])
    return out


def _solve_mesh(
    ca: Any,
    problem: PTPProblem,
    tn: np.ndarray,
    guess: Any,
    fixed: Sequence[int],
    quad: int,
    tol: float,
    max_iter: int,
    warm: bool,
) -> _Solution:
    """Build and solve the NLP on one mesh."""
    robot = problem.robot
    n, N = robot.n_joints, len(tn) - 1
    h = np.diff(tn)
    x, w = np.polynomial.legendre.leggauss(quad)
    # quadrature points: interval k(p), offset sigma(p) from its start, weight
    kp = np.repeat(np.arange(N), quad)
    sig = (h[:, None] * 0.5 * (1 + x)).ravel()
    wp = (h[:, None] * 0.5 * w).ravel()
    P = N * quad
    drv = DriveArrays.of(robot)
    c, Ra, ke = drv.current_per_torque, drv.resistance, drv.emf_per_speed
    vlim = robot.velocity_limit

    # the initial guess and the scales
    q0, v0, a0 = guess
    qg, vg, ag = q0(tn), v0(tn), a0(tn[:-1] + 0.5 * h)  # (N+1, n), (N+1, n), (N, n)
    qp_g = qg[kp] + vg[kp] * sig[:, None] + 0.5 * ag[kp] * sig[:, None] ** 2
    vp_g = vg[kp] + ag[kp] * sig[:, None]
    tau_g = robot.rnea_columns(qp_g.T, vp_g.T, ag[kp].T).T  # (P, n)
    cur_g = tau_g * c
    pow_g = (Ra * cur_g + ke * vp_g) * cur_g
    T = problem.duration
    s_v = np.maximum(vlim, 1e-3)
    s_a = np.maximum(np.abs(ag).max(axis=0), s_v / T)
    s_tau = np.maximum(np.abs(tau_g).max(axis=0), 1e-3 * max(1e-9, np.abs(tau_g).max()))
    s_tau = np.where(s_tau > 0, s_tau, 1.0)
    s_p = np.maximum(np.abs(pow_g).max(axis=0), 1e-9 + 1e-3 * np.abs(pow_g).max())
    e_scale = max(float(np.sum(wp[:, None] * np.maximum(pow_g, 0))), 1e-12)

    # decision variables (scaled), stored joint-major (n x ...) matrices
    Qs = ca.MX.sym("q", n, N + 1)
    Vs = ca.MX.sym("v", n, N + 1)
    As = ca.MX.sym("a", n, N)
    Ts = ca.MX.sym("tau", n, P)
    Ss = ca.MX.sym("s", n, P)
    Dv, Da, Dt, Dp = (ca.diag(ca.DM(s)) for s in (s_v, s_a, s_tau, s_p))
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

    dyn = _Dynamics(robot, P)
    keep: list[Any] = []
    rnea = _callbacks(ca, dyn, keep)
    X = ca.reshape(ca.vertcat(Qp, Vp, Ap), 3 * n * P, 1)
    tau_fn = ca.reshape(rnea(X), n, P)

    g, lbg, ubg = [], [], []

    def add(expr: Any, lo: float | np.ndarray, hi: float | np.ndarray) -> None:
        e = ca.vec(expr)
        g.append(e)
        m = e.shape[0]
        lbg.append(np.broadcast_to(lo, (m,)).astype(float))
        ubg.append(np.broadcast_to(hi, (m,)).astype(float))

    # exact integration of piecewise-constant accelerations (scaled by the v scale)
    Hd = ca.diag(ca.DM(h))
    inv_v = ca.diag(ca.DM(1 / s_v))
    add(inv_v @ (Q[:, 1:] - Q[:, :-1] - V[:, :-1] @ Hd - 0.5 * A @ (Hd @ Hd)), 0.0, 0.0)
    add(inv_v @ (V[:, 1:] - V[:, :-1] - A @ Hd), 0.0, 0.0)
    add(ca.diag(ca.DM(1 / s_tau)) @ (TAU - tau_fn), 0.0, 0.0)
    cur = ca.diag(ca.DM(c)) @ TAU
    volt = ca.diag(ca.DM(Ra)) @ cur + ca.diag(ca.DM(ke)) @ Vp
    power = volt * cur
    add(ca.diag(ca.DM(1 / s_p)) @ (S - power), 0.0, math.inf)
    lim = _limits(robot)
    for j in range(n):
        eta_kr = 1.0 / (c[j] * drv.torque_constant[j])
        caps = []
        if math.isfinite(lim["peak_torque"][j]):
            caps.append((TAU[j, :] / eta_kr, lim["peak_torque"][j]))
        if math.isfinite(lim["max_current"][j]):
            caps.append((cur[j, :], lim["max_current"][j]))
        if math.isfinite(lim["bus_voltage"][j]):
            caps.append((volt[j, :], lim["bus_voltage"][j]))
        for expr, cap in caps:
            add(expr / cap, -1.0, 1.0)
    objective = (ca.sum1(S) @ ca.DM(wp)) / e_scale

    # bounds: ends, speed limits, position limits, fixed joints
    big = math.inf
    lq = np.tile(robot.lower[:, None], (1, N + 1))
    uq = np.tile(robot.upper[:, None], (1, N + 1))
    lq[:, 0] = uq[:, 0] = problem.q_start
    lq[:, -1] = uq[:, -1] = problem.q_goal
    lv = np.tile((-vlim / s_v)[:, None], (1, N + 1))
    uv = -lv.copy()
    lv[:, [0, -1]] = uv[:, [0, -1]] = 0.0
    la = np.full((n, N), -big)
    ua = np.full((n, N), big)
    if fixed:
        ref = problem.reference
        qr, vr, _ = ref.at_time(tn)
        _, _, ar = ref.at_time(tn[:-1] + 0.5 * h)
        for j in fixed:
            lq[j] = uq[j] = qr[:, j]
            lv[j] = uv[j] = vr[:, j] / s_v[j]
            la[j] = ua[j] = ar[:, j] / s_a[j]
            qg[:, j], vg[:, j], ag[:, j] = qr[:, j], vr[:, j], ar[:, j]
    # the guess inside the bounds
    vg = np.clip(vg, -vlim, vlim)
    vg[[0, -1]] = 0.0
    qg[0], qg[-1] = problem.q_start, problem.q_goal

    def flat(*mats: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(m, dtype=float).ravel(order="F") for m in mats])

    wvars = ca.vertcat(ca.vec(Qs), ca.vec(Vs), ca.vec(As), ca.vec(Ts), ca.vec(Ss))
    lbx = flat(lq, lv, la, np.full((n, P), -big), np.zeros((n, P)))
    ubx = flat(uq, uv, ua, np.full((n, P), big), np.full((n, P), big))
    s_g = np.maximum(pow_g, 0) + 1e-3 * s_p
    x0 = flat(qg.T, (vg / s_v).T, (ag / s_a).T, (tau_g / s_tau).T, (s_g / s_p).T)
    x0 = np.clip(x0, lbx, ubx)
    opts = {
        "ipopt.tol": tol,
        "ipopt.acceptable_tol": 1e-5,
        "ipopt.acceptable_obj_change_tol": 1e-8,
        "ipopt.acceptable_iter": 10,
        "ipopt.constr_viol_tol": 1e-9,
        "ipopt.acceptable_constr_viol_tol": 1e-9,
        "ipopt.max_iter": max_iter,
        "ipopt.hessian_approximation": "limited-memory",
        "ipopt.limited_memory_max_history": 20,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "print_time": False,
    }
    if warm:
        opts["ipopt.mu_init"] = 1e-4
    solver = ca.nlpsol("bound", "ipopt", {"x": wvars, "f": objective, "g": ca.vertcat(*g)}, opts)
    sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=np.concatenate(lbg), ubg=np.concatenate(ubg))
    stats = solver.stats()
    xs = np.asarray(sol["x"]).ravel()
    o = 0

    def take(rows_: int, cols_: int) -> np.ndarray:
        nonlocal o
        m = xs[o : o + rows_ * cols_].reshape(cols_, rows_).T
        o += rows_ * cols_
        return m

    q_s = take(n, N + 1).T
    v_s = take(n, N + 1).T * s_v
    a_s = take(n, N).T * s_a
    return _Solution(
        tn,
        q_s,
        v_s,
        a_s,
        float(sol["f"]) * e_scale,
        str(stats.get("return_status", "")),
        bool(stats.get("success", False)),
        int(stats.get("iter_count", 0)),
    )


def energy_bound(
    robot: Robot,
    q_start: Any,
    q_goal: Any,
    *,
    variant: str = "a",
    accel_fraction: float | None = None,
    accel_time: float | None = None,
    nodes: int = DEFAULT_NODES,
    levels: int = 2,
    quad: int = 2,
    tol: float = 1e-8,
    max_iter: int = 500,
) -> Bound:
    """The least energy of any smooth motion with the planner's constraints.

    Args:
        robot: The robot (see :func:`ptpopt.load_robot`).
        q_start: Start configuration in [rad], shape ``(n_joints,)``.
        q_goal: Goal configuration in [rad], shape ``(n_joints,)``.
        variant: ``"a"`` (bottleneck joints keep the reference trapezoid) or
            ``"b"`` (every joint free); see :data:`VARIANTS`.
        accel_fraction: ``Ta / T`` of the reference trapezoids; default 1/3
            (as :func:`ptpopt.optimize`). It sets ``T`` and, in variant
            ``"a"``, the bottleneck's law.
        accel_time: ``Ta`` in [s] instead of ``accel_fraction``.
        nodes: Intervals of the finest mesh over ``[0, T]``.
        levels: Meshes solved, each twice as fine as the one before, the
            last with ``nodes`` intervals (``levels >= 2`` gives the mesh
            convergence in :attr:`Bound.mesh_change`).
        quad: Gauss-Legendre points per interval for the energy integral.
        tol: IPOPT's relative convergence tolerance.
        max_iter: IPOPT's iteration limit per mesh.

    Returns:
        The :class:`Bound`. IPOPT failing to converge is reported in
        ``success`` and ``status``, not raised.

    Raises:
        SolverUnavailableError: CasADi (with IPOPT) is not installed.
        InvalidInputError: Bad shapes or options, NaN, zero-length move.
        JointLimitViolation: Start or goal outside the joint limits.
    """
    t_start = time.perf_counter()
    if variant not in VARIANTS:
        raise InvalidInputError(f"unknown variant {variant!r}; available: {', '.join(VARIANTS)}")
    for name, val, low in (("nodes", nodes, 3), ("levels", levels, 1), ("quad", quad, 1)):
        if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or val < low:
            raise InvalidInputError(f"{name} must be an integer >= {low}, got {val!r}")
    if nodes >> (levels - 1) < 3:
        raise InvalidInputError(f"nodes={nodes} is too few for {levels} mesh levels")
    ca = _casadi()
    problem = build_problem(
        robot, q_start, q_goal, accel_fraction=accel_fraction, accel_time=accel_time
    )
    T, Ta = problem.duration, problem.accel_time
    fixed = problem.bottleneck if variant == "a" else ()
    ref = problem.reference

    def ref_state(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return ref.at_time(t)

    e_ref = float(fine_grid_energy(robot, ref_state, T, breakpoints=ref.breakpoints).sum())
    guess: Any = (
        lambda t: ref.at_time(t)[0],
        lambda t: ref.at_time(t)[1],
        lambda t: ref.at_time(t)[2],
    )
    mesh: list[MeshLevel] = []
    sol: _Solution | None = None
    per_joint = np.zeros(robot.n_joints)
    for lev in range(levels):
        t_lev = time.perf_counter()
        n_lev = max(3, nodes >> (levels - 1 - lev))
        tn = _mesh(T, Ta, n_lev)
        sol = _solve_mesh(ca, problem, tn, guess, fixed, quad, tol, max_iter, warm=lev > 0)
        s = sol

        def state(t: np.ndarray, s: _Solution = s) -> tuple[np.ndarray, ...]:
            return _spline_at(s.t, s.q, s.v, s.a, t)

        per_joint = fine_grid_energy(robot, state, T, breakpoints=tn)
        mesh.append(
            MeshLevel(
                n_lev,
                float(per_joint.sum()),
                sol.energy_nlp,
                sol.status,
                sol.iterations,
                time.perf_counter() - t_lev,
            )
        )
        guess = (lambda t, f=state: f(t)[0], lambda t, f=state: f(t)[1], lambda t, f=state: f(t)[2])
    assert sol is not None
    finest = mesh[-1]
    change = finest.energy - mesh[-2].energy if len(mesh) > 1 else math.nan
    success = all(m.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level") for m in mesh)
    per_joint.setflags(write=False)
    for arr in (sol.t, sol.q, sol.v, sol.a):
        arr.setflags(write=False)
    msg = (
        f"variant {variant}: {finest.energy:.6g} J on {finest.intervals} intervals "
        f"(NLP {finest.energy_nlp:.6g} J; previous mesh {change:+.3g} J); IPOPT: {finest.status}"
    )
    return Bound(
        energy=finest.energy,
        energy_nlp=finest.energy_nlp,
        tolerance=abs(finest.energy - finest.energy_nlp),
        mesh_change=change,
        joint_energy=per_joint,
        joint_names=robot.joint_names,
        variant=variant,
        success=success,
        status=finest.status,
        message=msg,
        duration=T,
        t=sol.t,
        q=sol.q,
        v=sol.v,
        a=sol.a,
        mesh=tuple(mesh),
        energy_ref=e_ref,
        bottleneck=problem.bottleneck,
        wall_time=time.perf_counter() - t_start,
    )
