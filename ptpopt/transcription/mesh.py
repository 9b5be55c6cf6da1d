"""The NLP of one mesh: variables and scales, constraints, bounds, the Hessian of the Lagrangian."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..energy import DriveArrays, motor_power_columns
from ..model.robot import Robot
from ..problem import PTPProblem
from ..problem.constraints import LIMIT_FIELDS, limit_values
from .clearance import DIST_SCALE, Clearance, distance_callback, distance_hessian
from .dynamics import Dynamics, callback_class, hessian_callback, rnea_callbacks


def drive_limits(robot: Robot) -> dict[str, np.ndarray]:
    """Motor limits per joint (``inf`` if none), of
    :data:`~ptpopt.problem.constraints.LIMIT_FIELDS`.

    The drives' own limits: the URDF's effort limit is not among them (the
    bound stays a lower bound, of a larger set); the fast search folds it into
    the drives where its motion exceeds it
    (:func:`~ptpopt.problem.constraints.effort_as_drive_limit`).
    """
    drives_only = dataclasses.replace(robot, effort_limit=None)
    return {key: limit_values(drives_only, key) for _, key, _ in LIMIT_FIELDS}


@dataclass
class Mesh:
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


def mesh_and_guess(problem: PTPProblem, tn: np.ndarray, guess: Any, quad: int) -> Mesh:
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
    return Mesh(
        tn, h, kp, sig, wp, N * quad, qg, vg, ag, tau_g, pow_g, s_v, s_a, s_tau, s_p, e_scale,
        qp_g,
    )  # fmt: skip


def build_nlp(
    ca: Any,
    robot: Robot,
    m: Mesh,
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
        h_d = callback_class(ca)(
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


def variable_bounds(
    problem: PTPProblem, m: Mesh, fixed: Sequence[int], speed_scale: float = 1.0,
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
