r"""The RNEA's vector-Jacobian product: ``lambda . tau`` and its exact gradient, in one pass.

For weights ``lambda`` per sample, :func:`rnea_vjp` returns the torques
``tau(q, qdot, qddot)`` and the exact gradient of ``lambda . tau`` in ``q``,
``qdot`` and ``qddot``: the forward recursion of the Newton-Euler equations
(the classical form: link velocities and accelerations outward, link forces
inward), then its reverse-mode derivative, the same two sweeps backwards.
Compiled, on one thread, it costs 0.8x one of Pinocchio's RNEA samples on one
thread (1.3-1.5x its two-thread batched sample; ur5 and Panda, 120 to 20 000
samples, measured), whatever the number of joints,
where differences of the RNEA cost one sample per input (``3n``).

Pinocchio computes ``d tau / d(q, qdot, qddot)`` (``computeRNEADerivatives``)
one sample per call, about 7 us a sample for the Panda from Python: more
than the batched differences it would replace. Here the recursion runs over
the samples in one compiled loop (numba), or vectorised over the samples in
numpy (the twin, the same arithmetic: the tests hold the two to rounding).

The model is read from the robot's Pinocchio model, rotors folded in
(:mod:`ptpopt.model.rotors`): each joint's placement, axis, body inertia and
armature, and the gravity. Revolute joints only (any axis, any tree):
:func:`arrays` returns ``None`` for another joint type, and callers keep
their differences. ``tests/model/test_adjoint.py`` holds ``tau`` to
Pinocchio's ``rnea`` and the gradient to ``lambda^T`` times
``computeRNEADerivatives`` on every bundled arm and random chains.

Notation, joint ``i`` with parent ``p`` (frames of the bodies):
``R_i = R0_i Rot(z_i, q_i)`` and ``r_i`` the joint's rotation and origin in
its parent's frame, ``c_i`` the centre of mass, ``I_i`` the rotational
inertia about it, ``m_i`` the mass::

    w_i  = R_i^T om_p,          om_i  = w_i + z_i qdot_i
    dom_i = R_i^T dom_p + (w_i x z_i) qdot_i + z_i qddot_i
    acc_i = R_i^T (dom_p x r_i + om_p x (om_p x r_i) + acc_p)      (acc_root = -g)
    F_i = m_i (dom_i x c_i + om_i x (om_i x c_i) + acc_i)
    N_i = I_i dom_i + om_i x I_i om_i
    f_i = F_i + sum_children R_k f_k
    n_i = N_i + c_i x F_i + sum_children (R_k n_k + r_k x R_k f_k)
    tau_i = z_i . n_i + armature_i qddot_i
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._jit import call, compiler, enabled, vector_math

_AXES = {
    "JointModelRX": (1.0, 0.0, 0.0),
    "JointModelRY": (0.0, 1.0, 0.0),
    "JointModelRZ": (0.0, 0.0, 1.0),
}


@dataclass(frozen=True)
class ModelArrays:
    """A revolute tree's constants, one row per joint (Pinocchio's order: parents first).

    Attributes:
        parent: Parent joint's row, ``-1`` for the root's children, ``(n,)``.
        rotation: Joint placement's rotation ``R0_i``, ``(n, 3, 3)``.
        origin: Joint placement's translation ``r_i`` [m], ``(n, 3)``.
        axis: Unit joint axis ``z_i`` in the joint's frame, ``(n, 3)``.
        mass: Body mass [kg], ``(n,)``.
        com: Centre of mass [m] in the body frame, ``(n, 3)``.
        inertia: Rotational inertia about the centre of mass [kg m^2], ``(n, 3, 3)``.
        armature: Armature [kg m^2], ``(n,)``.
        base_acc: The root's linear acceleration, minus the gravity [m/s^2], ``(3,)``.
    """

    parent: np.ndarray
    rotation: np.ndarray
    origin: np.ndarray
    axis: np.ndarray
    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray
    armature: np.ndarray
    base_acc: np.ndarray


def arrays(model: Any) -> ModelArrays | None:
    """The constants of a Pinocchio model, or ``None`` if a joint is not a 1-DoF revolute one."""
    n = model.njoints - 1
    if model.nq != n or model.nv != n:
        return None
    axes = []
    for jm in list(model.joints)[1:]:
        kind = jm.shortname()
        if kind in _AXES:
            axes.append(_AXES[kind])
        elif kind == "JointModelRevoluteUnaligned":
            axes.append(tuple(np.asarray(jm.extract().axis, dtype=float)))
        else:
            return None
    place = list(model.jointPlacements)[1:]
    inert = list(model.inertias)[1:]
    c = np.ascontiguousarray
    return ModelArrays(
        parent=np.array([int(p) - 1 for p in list(model.parents)[1:]], dtype=np.int64),
        rotation=c([np.asarray(M.rotation, dtype=float) for M in place]),
        origin=c([np.asarray(M.translation, dtype=float) for M in place]),
        axis=c(np.array(axes, dtype=float)),
        mass=np.array([float(Y.mass) for Y in inert]),
        com=c([np.asarray(Y.lever, dtype=float) for Y in inert]),
        inertia=c([np.asarray(Y.inertia, dtype=float) for Y in inert]),
        armature=np.array(np.asarray(model.armature, dtype=float)),
        base_acc=-np.asarray(model.gravity.linear, dtype=float).copy(),
    )


def rnea_vjp(
    A: ModelArrays, q: np.ndarray, v: np.ndarray, a: np.ndarray, lam: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Torques and the gradient of ``lam . tau`` of ``S`` samples, each ``(S, n)``.

    Returns:
        ``(tau, d/dq, d/dqdot, d/dqddot)`` of ``sum_j lam_j tau_j``, sample by sample,
        in [N m], [N m/rad] times ``lam``'s unit, and so on; each ``(S, n)``.
        Compiled when :func:`ptpopt._jit.enabled` says so for the arm.
    """
    args = tuple(np.ascontiguousarray(x, dtype=float) for x in (q, v, a, lam))
    n = A.parent.size
    if enabled(n):
        return call(  # type: ignore[no-any-return]
            _compiled()["_vjp_loop"],
            A.parent, A.rotation, A.origin, A.axis, A.mass, A.com, A.inertia, A.armature,
            A.base_acc, *args,
        )  # fmt: skip
    return _vjp_numpy(A, *args)


def rnea_rows(
    A: ModelArrays, q: np.ndarray, v: np.ndarray, a: np.ndarray, out: np.ndarray, lo: int, hi: int
) -> None:
    """The torques of samples ``lo:hi`` into ``out[lo:hi]``, compiled, each array ``(S, n)``.

    The forward half of :func:`rnea_vjp` (:func:`_outward`, :func:`_inward`),
    without the gradient, over blocks of samples (:func:`_rnea_blocked`):
    Pinocchio's RNEA to rounding (``tests/model``), at about 0.26-0.35 us a
    ur5 or Panda sample on one thread. It releases the GIL, so
    threads can fill disjoint ranges of ``out`` at once. ``q``, ``v``, ``a``
    C-contiguous floats. Only where :func:`ptpopt._jit.enabled`; otherwise the
    caller asks Pinocchio (there is no numpy twin: Pinocchio is the reference).
    """
    model = (A.parent, A.rotation, A.origin, A.axis, A.mass, A.com, A.inertia, A.armature)
    # blocks of samples, unless numba would vectorise their sines with SVML (vector_math)
    loop = _compiled()["_rnea_loop" if vector_math() else "_rnea_blocked"]
    call(loop, (*model, A.base_acc), q, v, a, out, lo, hi)


def _cross(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Row by row ``x × y`` of ``(S, 3)`` arrays (either may be one ``(3,)`` vector).

    The same products and differences as ``np.cross`` (so the same bits),
    written into one array: no ``np.stack`` and no broadcast copies, which
    made this the numpy gradient's largest cost.
    """
    out = np.empty(np.broadcast_shapes(x.shape, y.shape))
    x0, x1, x2 = x[..., 0], x[..., 1], x[..., 2]
    y0, y1, y2 = y[..., 0], y[..., 1], y[..., 2]
    o0, o1, o2 = out[..., 0], out[..., 1], out[..., 2]
    np.multiply(x1, y2, out=o0)
    np.subtract(o0, x2 * y1, out=o0)
    np.multiply(x2, y0, out=o1)
    np.subtract(o1, x0 * y2, out=o1)
    np.multiply(x0, y1, out=o2)
    np.subtract(o2, x1 * y0, out=o2)
    return out


def _joint_rotations(A: ModelArrays, q: np.ndarray) -> np.ndarray:
    """``R_i = R0_i Rot(z_i, q_i)`` per sample, ``(n, S, 3, 3)``."""
    n = A.parent.size
    out = np.empty((n, q.shape[0], 3, 3))
    for i in range(n):
        z = A.axis[i]
        K = np.array([[0.0, -z[2], z[1]], [z[2], 0.0, -z[0]], [-z[1], z[0], 0.0]])
        s, c = np.sin(q[:, i]), np.cos(q[:, i])
        rot = np.eye(3) + s[:, None, None] * K + (1.0 - c)[:, None, None] * (K @ K)
        out[i] = A.rotation[i] @ rot
    return out


def _vjp_numpy(
    A: ModelArrays, q: np.ndarray, v: np.ndarray, a: np.ndarray, lam: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The numpy twin of :func:`_vjp_loop`: the same recursion, vectorised over samples."""
    S, n = q.shape
    R = _joint_rotations(A, q)
    T = lambda i, x: np.einsum("sji,sj->si", R[i], x)  # noqa: E731  R_i^T x
    M = lambda i, x: np.einsum("sij,sj->si", R[i], x)  # noqa: E731  R_i x
    zero = np.zeros((S, 3))
    om, dom, acc, w, F, N = ([zero] * n for _ in range(6))  # six lists, filled below
    for i in range(n):
        p = A.parent[i]
        z, r, cm, Ic = A.axis[i], A.origin[i], A.com[i], A.inertia[i]
        om_p, dom_p = (om[p], dom[p]) if p >= 0 else (zero, zero)
        acc_p = acc[p] if p >= 0 else np.broadcast_to(A.base_acc, (S, 3))
        rr = r
        w[i] = T(i, om_p)
        om[i] = w[i] + z * v[:, i, None]
        dom[i] = T(i, dom_p) + _cross(w[i], z) * v[:, i, None]
        dom[i] = dom[i] + z * a[:, i, None]
        acc[i] = T(i, _cross(dom_p, rr) + _cross(om_p, _cross(om_p, rr)) + acc_p)
        cc = cm
        F[i] = A.mass[i] * (_cross(dom[i], cc) + _cross(om[i], _cross(om[i], cc)) + acc[i])
        N[i] = dom[i] @ Ic.T + _cross(om[i], om[i] @ Ic.T)
    f, nn = [zero.copy() for _ in range(n)], [zero.copy() for _ in range(n)]
    for i in range(n - 1, -1, -1):
        cc = A.com[i]
        f[i] = F[i] + f[i]
        nn[i] = N[i] + _cross(cc, F[i]) + nn[i]
        p = A.parent[i]
        if p >= 0:
            Rf = M(i, f[i])
            f[p] = f[p] + Rf
            nn[p] = nn[p] + M(i, nn[i]) + _cross(A.origin[i], Rf)
    tau = np.stack([nn[i] @ A.axis[i] for i in range(n)], axis=1) + a * A.armature
    gq, gv = np.zeros((S, n)), np.zeros((S, n))
    ga = lam * A.armature
    # reverse of the inward sweep: root to leaves
    fb, nb = [zero] * n, [zero] * n
    for i in range(n):
        z = A.axis[i]
        p = A.parent[i]
        if p >= 0:
            af = T(i, fb[p] + _cross(nb[p], A.origin[i]))
            an = T(i, nb[p])
            gq[:, i] += np.sum(z * (_cross(f[i], af) + _cross(nn[i], an)), axis=1)
        else:
            af, an = zero, zero
        fb[i] = af
        nb[i] = an + z * lam[:, i, None]
    # reverse of the outward sweep: leaves to root
    omb, domb, accb = ([zero.copy() for _ in range(n)] for _ in range(3))
    for i in range(n - 1, -1, -1):
        z = A.axis[i]
        cc = A.com[i]
        Ic = A.inertia[i]
        Fb = fb[i] + _cross(nb[i], cc)
        Nb = nb[i]
        vcb = A.mass[i] * Fb
        domb[i] = domb[i] + Nb @ Ic + _cross(cc, vcb)
        Iom = om[i] @ Ic.T
        omb[i] = (
            omb[i] + _cross(Iom, Nb) + _cross(Nb, om[i]) @ Ic
            + _cross(_cross(om[i], cc), vcb) + _cross(cc, _cross(vcb, om[i]))
        )  # fmt: skip
        accb[i] = accb[i] + vcb
        ga[:, i] += np.sum(z * domb[i], axis=1)
        gv[:, i] += np.sum(domb[i] * _cross(w[i], z), axis=1) + np.sum(z * omb[i], axis=1)
        wb = omb[i] + _cross(z, domb[i]) * v[:, i, None]
        ub = M(i, accb[i])
        p = A.parent[i]
        dom_p = dom[p] if p >= 0 else zero
        gq[:, i] += np.sum(
            z * (_cross(wb, w[i]) + _cross(domb[i], T(i, dom_p)) + _cross(accb[i], acc[i])),
            axis=1,
        )
        if p >= 0:
            rr = A.origin[i]
            omb[p] = (
                omb[p] + M(i, wb) + _cross(_cross(om[p], rr), ub) + _cross(rr, _cross(ub, om[p]))
            )
            domb[p] = domb[p] + M(i, domb[i]) + _cross(rr, ub)
            accb[p] = accb[p] + ub
    return tau, gq, gv, ga


def _vjp_loop(
    parent: np.ndarray,
    rotation: np.ndarray,
    origin: np.ndarray,
    axis: np.ndarray,
    mass: np.ndarray,
    com: np.ndarray,
    inertia: np.ndarray,
    armature: np.ndarray,
    base_acc: np.ndarray,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    lam: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_vjp_numpy` sample by sample, scalar arithmetic (compiled by numba).

    The four sweeps are helpers compiled into this loop (numba's inlining):
    :func:`_outward`, :func:`_inward`, then their reverses
    :func:`_back_inward` and :func:`_back_outward`.
    """
    S, n = q.shape
    out = (np.empty((S, n)), np.empty((S, n)), np.empty((S, n)), np.empty((S, n)))
    # per body: R, then om, dom, acc, w, F, f, n and the adjoints fb, nb, omb, domb, accb
    R = np.empty((n, 3, 3))
    vec = np.empty((12, n, 3))
    tmp = np.empty((3, 3))  # three 3-vectors of scratch
    model = (parent, rotation, origin, axis, mass, com, inertia, armature, base_acc)
    for s in range(S):
        _outward(s, model, q, v, a, R, vec, tmp)
        _inward(s, model, a, R, vec, tmp, out[0])
        _back_inward(s, model, a, lam, R, vec, tmp, out)
        _back_outward(s, model, v, R, vec, tmp, out)
    return out


BLOCK = 128
"""Samples per block of :func:`_rnea_blocked` (the inner loops run over a block; any size
gives the same torques). Against 32 on the search's batches: 0.91-1.0x the time."""

# The blocked sweeps' scratch, flat so that every offset is a constant multiple of
# BLOCK: W holds per joint R (9 rows, R[e, c] at 3 e + c), om, dom, acc, f, n; IN
# the parent's om, dom, acc and the joint's sin q, cos q, qdot, qddot; C a child's
# force and moment in its parent's frame.
_OM, _DOM, _ACC, _FF, _NN, _NROW = 9, 12, 15, 18, 21, 24
_SN, _CS, _QD, _QDD, _NIN = 9, 10, 11, 12, 13


def _rnea_loop(
    model: tuple, q: np.ndarray, v: np.ndarray, a: np.ndarray, tau: np.ndarray, lo: int, hi: int
) -> None:
    """:func:`_vjp_loop`'s forward sweeps alone, samples ``lo:hi``, into ``tau`` (compiled).

    ``model``: the :class:`ModelArrays` fields as a tuple, in their order.
    Sample by sample; :func:`_rnea_blocked` is the same over blocks of samples.
    """
    n = model[0].shape[0]
    R = np.empty((n, 3, 3))
    vec = np.empty((12, n, 3))
    tmp = np.empty((3, 3))
    for s in range(lo, hi):
        _outward(s, model, q, v, a, R, vec, tmp)
        _inward(s, model, a, R, vec, tmp, tau)


def _rnea_blocked(
    model: tuple, q: np.ndarray, v: np.ndarray, a: np.ndarray, tau: np.ndarray, lo: int, hi: int
) -> None:
    """:func:`_rnea_loop` over blocks of :data:`BLOCK` samples, the same torques (compiled).

    The same operations as :func:`_outward` and :func:`_inward`, in the same
    order for each sample (``tests/model/test_adjoint.py``), but with the
    block innermost: each inner loop reads one flat array and writes another
    at constant offsets, which LLVM vectorises (the per-sample loop's scratch
    rows could alias; it ran scalar). Measured ``dev/bench/compiled_sample.py``:
    see ``docs/performance.md``.
    """
    parent, rotation, origin, axis, mass, com, inertia, armature, base_acc = model
    n = parent.shape[0]
    W = np.empty(n * _NROW * BLOCK)
    IN = np.empty(_NIN * BLOCK)
    C = np.empty(6 * BLOCK)
    for s0 in range(lo, hi, BLOCK):
        m = min(BLOCK, hi - s0)
        for i in range(n):
            p = parent[i]
            if p >= 0:
                op = p * _NROW * BLOCK
                for k in range(9):  # the parent's om, dom, acc
                    for b in range(m):
                        IN[k * BLOCK + b] = W[op + (_OM + k) * BLOCK + b]
            else:
                for k in range(6):
                    for b in range(m):
                        IN[k * BLOCK + b] = 0.0
                for k in range(3):
                    for b in range(m):
                        IN[(6 + k) * BLOCK + b] = base_acc[k]
            for b in range(m):
                x = q[s0 + b, i]
                IN[_SN * BLOCK + b] = np.sin(x)
                IN[_CS * BLOCK + b] = np.cos(x)
                IN[_QD * BLOCK + b] = v[s0 + b, i]
                IN[_QDD * BLOCK + b] = a[s0 + b, i]
            _out_block(IN, W, i * _NROW * BLOCK, m, i, model)
        for i in range(n - 1, -1, -1):
            p = parent[i]
            o = i * _NROW * BLOCK
            z0, z1, z2 = axis[i, 0], axis[i, 1], axis[i, 2]
            arm = armature[i]
            for b in range(m):
                t = z0 * W[o + _NN * BLOCK + b] + z1 * W[o + (_NN + 1) * BLOCK + b]
                t = t + z2 * W[o + (_NN + 2) * BLOCK + b]
                tau[s0 + b, i] = t + arm * a[s0 + b, i]
            if p >= 0:
                _in_block(W, o, C, m, origin[i, 0], origin[i, 1], origin[i, 2])
                op = p * _NROW * BLOCK
                for k in range(6):
                    row = (_FF + k) * BLOCK  # f then n: adjacent rows
                    for b in range(m):
                        W[op + row + b] += C[k * BLOCK + b]


def _axis_rotation(z0, z1, z2, sn, k):  # type: ignore[no-untyped-def]
    """``Rot(z, q) = I + sin q K + (1 - cos q) K^2``, ``K = [z]x``, by rows; ``k = 1 - cos q``."""
    r00 = 1.0 + k * (z0 * z0 - 1.0)
    r11 = 1.0 + k * (z1 * z1 - 1.0)
    r22 = 1.0 + k * (z2 * z2 - 1.0)
    r01 = k * z0 * z1 - sn * z2
    r10 = k * z0 * z1 + sn * z2
    r02 = k * z0 * z2 + sn * z1
    r20 = k * z0 * z2 - sn * z1
    r12 = k * z1 * z2 - sn * z0
    r21 = k * z1 * z2 + sn * z0
    return r00, r01, r02, r10, r11, r12, r20, r21, r22


def _mat3(A, x0, x1, x2):  # type: ignore[no-untyped-def]
    """``A x`` for a 3x3 ``A`` given row by row as a 9-tuple, each row summed left to right."""
    return (
        A[0] * x0 + A[1] * x1 + A[2] * x2,
        A[3] * x0 + A[4] * x1 + A[5] * x2,
        A[6] * x0 + A[7] * x1 + A[8] * x2,
    )


def _out_block(IN, W, o, m, i, model):  # type: ignore[no-untyped-def]
    """:func:`_outward` for joint ``i`` on a block: ``IN`` in, ``W[o:]`` out."""
    parent, rotation, origin, axis, mass, com, inertia, armature, base_acc = model
    z0, z1, z2 = axis[i, 0], axis[i, 1], axis[i, 2]
    rx, ry, rz = origin[i, 0], origin[i, 1], origin[i, 2]
    m0, m1, m2 = com[i, 0], com[i, 1], com[i, 2]
    mi = mass[i]
    b00, b01, b02 = rotation[i, 0, 0], rotation[i, 0, 1], rotation[i, 0, 2]
    b10, b11, b12 = rotation[i, 1, 0], rotation[i, 1, 1], rotation[i, 1, 2]
    b20, b21, b22 = rotation[i, 2, 0], rotation[i, 2, 1], rotation[i, 2, 2]
    Ic = (
        inertia[i, 0, 0], inertia[i, 0, 1], inertia[i, 0, 2],
        inertia[i, 1, 0], inertia[i, 1, 1], inertia[i, 1, 2],
        inertia[i, 2, 0], inertia[i, 2, 1], inertia[i, 2, 2],
    )  # fmt: skip
    B = BLOCK
    for b in range(m):
        rot = _axis_rotation(z0, z1, z2, IN[_SN * B + b], 1.0 - IN[_CS * B + b])
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = rot
        # R = R0 Rot, row e of R0 times the columns
        R0 = (b00, b01, b02, b10, b11, b12, b20, b21, b22)
        Ra, Rd, Rg = _mat3(R0, r00, r10, r20)  # column by column
        Rb, Re, Rh = _mat3(R0, r01, r11, r21)
        Rc, Rf, Rk = _mat3(R0, r02, r12, r22)
        W[o + 0 * B + b] = Ra
        W[o + 1 * B + b] = Rb
        W[o + 2 * B + b] = Rc
        W[o + 3 * B + b] = Rd
        W[o + 4 * B + b] = Re
        W[o + 5 * B + b] = Rf
        W[o + 6 * B + b] = Rg
        W[o + 7 * B + b] = Rh
        W[o + 8 * B + b] = Rk
        o0, o1, o2 = IN[0 * B + b], IN[1 * B + b], IN[2 * B + b]
        d0, d1, d2 = IN[3 * B + b], IN[4 * B + b], IN[5 * B + b]
        c0, c1, c2 = IN[6 * B + b], IN[7 * B + b], IN[8 * B + b]
        # u = dom_p x r + om_p x (om_p x r) + acc_p
        t0, t1, t2 = o1 * rz - o2 * ry, o2 * rx - o0 * rz, o0 * ry - o1 * rx
        u0 = d1 * rz - d2 * ry + o1 * t2 - o2 * t1 + c0
        u1 = d2 * rx - d0 * rz + o2 * t0 - o0 * t2 + c1
        u2 = d0 * ry - d1 * rx + o0 * t1 - o1 * t0 + c2
        qd, qdd = IN[_QD * B + b], IN[_QDD * B + b]
        # w = R^T om_p, x = R^T dom_p, acc = R^T u
        Rt = (Ra, Rd, Rg, Rb, Re, Rh, Rc, Rf, Rk)
        w0, w1, w2 = _mat3(Rt, o0, o1, o2)
        x0, x1, x2 = _mat3(Rt, d0, d1, d2)
        ac0, ac1, ac2 = _mat3(Rt, u0, u1, u2)
        W[o + _ACC * B + b] = ac0
        W[o + (_ACC + 1) * B + b] = ac1
        W[o + (_ACC + 2) * B + b] = ac2
        o0, o1, o2 = w0 + z0 * qd, w1 + z1 * qd, w2 + z2 * qd
        W[o + _OM * B + b] = o0
        W[o + (_OM + 1) * B + b] = o1
        W[o + (_OM + 2) * B + b] = o2
        d0 = x0 + (w1 * z2 - w2 * z1) * qd + z0 * qdd
        d1 = x1 + (w2 * z0 - w0 * z2) * qd + z1 * qdd
        d2 = x2 + (w0 * z1 - w1 * z0) * qd + z2 * qdd
        W[o + _DOM * B + b] = d0
        W[o + (_DOM + 1) * B + b] = d1
        W[o + (_DOM + 2) * B + b] = d2
        # F = m (dom x c + om x (om x c) + acc), N = I dom + om x I om
        t0, t1, t2 = o1 * m2 - o2 * m1, o2 * m0 - o0 * m2, o0 * m1 - o1 * m0
        F0 = mi * (d1 * m2 - d2 * m1 + o1 * t2 - o2 * t1 + ac0)
        F1 = mi * (d2 * m0 - d0 * m2 + o2 * t0 - o0 * t2 + ac1)
        F2 = mi * (d0 * m1 - d1 * m0 + o0 * t1 - o1 * t0 + ac2)
        y0, y1, y2 = _mat3(Ic, o0, o1, o2)
        e0, e1, e2 = _mat3(Ic, d0, d1, d2)
        W[o + _FF * B + b] = F0
        W[o + (_FF + 1) * B + b] = F1
        W[o + (_FF + 2) * B + b] = F2
        # n_i starts as N + c x F
        W[o + _NN * B + b] = e0 + o1 * y2 - o2 * y1 + m1 * F2 - m2 * F1
        W[o + (_NN + 1) * B + b] = e1 + o2 * y0 - o0 * y2 + m2 * F0 - m0 * F2
        W[o + (_NN + 2) * B + b] = e2 + o0 * y1 - o1 * y0 + m0 * F1 - m1 * F0


def _in_block(W, o, C, m, rx, ry, rz):  # type: ignore[no-untyped-def]
    """A child's force and moment in its parent's frame (:func:`_inward`), ``W[o:]`` into ``C``."""
    B = BLOCK
    for b in range(m):
        f0, f1, f2 = W[o + _FF * B + b], W[o + (_FF + 1) * B + b], W[o + (_FF + 2) * B + b]
        n0, n1, n2 = W[o + _NN * B + b], W[o + (_NN + 1) * B + b], W[o + (_NN + 2) * B + b]
        Ra, Rb, Rc = W[o + 0 * B + b], W[o + 1 * B + b], W[o + 2 * B + b]
        Rd, Re, Rf = W[o + 3 * B + b], W[o + 4 * B + b], W[o + 5 * B + b]
        Rg, Rh, Rk = W[o + 6 * B + b], W[o + 7 * B + b], W[o + 8 * B + b]
        R = (Ra, Rb, Rc, Rd, Re, Rf, Rg, Rh, Rk)
        x0, x1, x2 = _mat3(R, f0, f1, f2)
        y0, y1, y2 = _mat3(R, n0, n1, n2)
        C[0 * B + b] = x0
        C[1 * B + b] = x1
        C[2 * B + b] = x2
        C[3 * B + b] = y0 + ry * x2 - rz * x1
        C[4 * B + b] = y1 + rz * x0 - rx * x2
        C[5 * B + b] = y2 + rx * x1 - ry * x0


def _outward(s, model, q, v, a, R, vec, tmp):  # type: ignore[no-untyped-def]
    """Velocities and accelerations, root to leaves; ``n`` starts as ``N + c x F``."""
    parent, rotation, origin, axis, mass, com, inertia, armature, base_acc = model
    om, dom, acc, w, F, f, nn = vec[0], vec[1], vec[2], vec[3], vec[4], vec[5], vec[6]
    x, y, u = tmp[0], tmp[1], tmp[2]
    n = parent.shape[0]
    for i in range(n):
        z0, z1, z2 = axis[i, 0], axis[i, 1], axis[i, 2]
        sn, cs = np.sin(q[s, i]), np.cos(q[s, i])
        rot = _axis_rotation(z0, z1, z2, sn, 1.0 - cs)
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = rot
        for e in range(3):
            b0, b1, b2 = rotation[i, e, 0], rotation[i, e, 1], rotation[i, e, 2]
            R[i, e, 0] = b0 * r00 + b1 * r10 + b2 * r20
            R[i, e, 1] = b0 * r01 + b1 * r11 + b2 * r21
            R[i, e, 2] = b0 * r02 + b1 * r12 + b2 * r22
        p = parent[i]
        rx, ry, rz = origin[i, 0], origin[i, 1], origin[i, 2]
        if p >= 0:
            o0, o1, o2 = om[p, 0], om[p, 1], om[p, 2]
            d0, d1, d2 = dom[p, 0], dom[p, 1], dom[p, 2]
            c0, c1, c2 = acc[p, 0], acc[p, 1], acc[p, 2]
        else:
            o0 = o1 = o2 = d0 = d1 = d2 = 0.0
            c0, c1, c2 = base_acc[0], base_acc[1], base_acc[2]
        # u = dom_p x r + om_p x (om_p x r) + acc_p
        t0, t1, t2 = o1 * rz - o2 * ry, o2 * rx - o0 * rz, o0 * ry - o1 * rx
        u[0] = d1 * rz - d2 * ry + o1 * t2 - o2 * t1 + c0
        u[1] = d2 * rx - d0 * rz + o2 * t0 - o0 * t2 + c1
        u[2] = d0 * ry - d1 * rx + o0 * t1 - o1 * t0 + c2
        qd, qdd = v[s, i], a[s, i]
        for e in range(3):
            w[i, e] = R[i, 0, e] * o0 + R[i, 1, e] * o1 + R[i, 2, e] * o2
            x[e] = R[i, 0, e] * d0 + R[i, 1, e] * d1 + R[i, 2, e] * d2
            acc[i, e] = R[i, 0, e] * u[0] + R[i, 1, e] * u[1] + R[i, 2, e] * u[2]
        w0, w1, w2 = w[i, 0], w[i, 1], w[i, 2]
        om[i, 0], om[i, 1], om[i, 2] = w0 + z0 * qd, w1 + z1 * qd, w2 + z2 * qd
        dom[i, 0] = x[0] + (w1 * z2 - w2 * z1) * qd + z0 * qdd
        dom[i, 1] = x[1] + (w2 * z0 - w0 * z2) * qd + z1 * qdd
        dom[i, 2] = x[2] + (w0 * z1 - w1 * z0) * qd + z2 * qdd
        # F = m (dom x c + om x (om x c) + acc), N = I dom + om x I om
        o0, o1, o2 = om[i, 0], om[i, 1], om[i, 2]
        d0, d1, d2 = dom[i, 0], dom[i, 1], dom[i, 2]
        m0, m1, m2 = com[i, 0], com[i, 1], com[i, 2]
        t0, t1, t2 = o1 * m2 - o2 * m1, o2 * m0 - o0 * m2, o0 * m1 - o1 * m0
        mi = mass[i]
        F[i, 0] = mi * (d1 * m2 - d2 * m1 + o1 * t2 - o2 * t1 + acc[i, 0])
        F[i, 1] = mi * (d2 * m0 - d0 * m2 + o2 * t0 - o0 * t2 + acc[i, 1])
        F[i, 2] = mi * (d0 * m1 - d1 * m0 + o0 * t1 - o1 * t0 + acc[i, 2])
        for e in range(3):
            y[e] = inertia[i, e, 0] * o0 + inertia[i, e, 1] * o1 + inertia[i, e, 2] * o2
            x[e] = inertia[i, e, 0] * d0 + inertia[i, e, 1] * d1 + inertia[i, e, 2] * d2
        f[i, 0], f[i, 1], f[i, 2] = F[i, 0], F[i, 1], F[i, 2]
        # n_i starts as N + c x F
        nn[i, 0] = x[0] + o1 * y[2] - o2 * y[1] + m1 * F[i, 2] - m2 * F[i, 1]
        nn[i, 1] = x[1] + o2 * y[0] - o0 * y[2] + m2 * F[i, 0] - m0 * F[i, 2]
        nn[i, 2] = x[2] + o0 * y[1] - o1 * y[0] + m0 * F[i, 1] - m1 * F[i, 0]


def _inward(s, model, a, R, vec, tmp, tau):  # type: ignore[no-untyped-def]
    """Forces, leaves to root (each body's complete before its parent's), and the torques."""
    parent, rotation, origin, axis, mass, com, inertia, armature, base_acc = model
    f, nn = vec[5], vec[6]
    x, y = tmp[0], tmp[1]
    n = parent.shape[0]
    for i in range(n - 1, -1, -1):
        p = parent[i]
        tau[s, i] = axis[i, 0] * nn[i, 0] + axis[i, 1] * nn[i, 1] + axis[i, 2] * nn[i, 2]
        tau[s, i] += armature[i] * a[s, i]
        if p >= 0:
            rx, ry, rz = origin[i, 0], origin[i, 1], origin[i, 2]
            for e in range(3):
                x[e] = R[i, e, 0] * f[i, 0] + R[i, e, 1] * f[i, 1] + R[i, e, 2] * f[i, 2]
                y[e] = R[i, e, 0] * nn[i, 0] + R[i, e, 1] * nn[i, 1] + R[i, e, 2] * nn[i, 2]
            f[p, 0] += x[0]
            f[p, 1] += x[1]
            f[p, 2] += x[2]
            nn[p, 0] += y[0] + ry * x[2] - rz * x[1]
            nn[p, 1] += y[1] + rz * x[0] - rx * x[2]
            nn[p, 2] += y[2] + rx * x[1] - ry * x[0]


def _back_inward(s, model, a, lam, R, vec, tmp, out):  # type: ignore[no-untyped-def]
    """The reverse of :func:`_inward`, root to leaves: the force adjoints ``fb``, ``nb``."""
    parent, rotation, origin, axis, mass, com, inertia, armature, base_acc = model
    f, nn, fb, nb, omb, domb, accb = vec[5], vec[6], vec[7], vec[8], vec[9], vec[10], vec[11]
    u = tmp[2]
    _, gq, gv, ga = out
    n = parent.shape[0]
    for i in range(n):
        z0, z1, z2 = axis[i, 0], axis[i, 1], axis[i, 2]
        p = parent[i]
        g = 0.0
        if p >= 0:
            rx, ry, rz = origin[i, 0], origin[i, 1], origin[i, 2]
            # af = R^T (fb_p + nb_p x r), an = R^T nb_p
            u[0] = fb[p, 0] + nb[p, 1] * rz - nb[p, 2] * ry
            u[1] = fb[p, 1] + nb[p, 2] * rx - nb[p, 0] * rz
            u[2] = fb[p, 2] + nb[p, 0] * ry - nb[p, 1] * rx
            for e in range(3):
                fb[i, e] = R[i, 0, e] * u[0] + R[i, 1, e] * u[1] + R[i, 2, e] * u[2]
                nb[i, e] = R[i, 0, e] * nb[p, 0] + R[i, 1, e] * nb[p, 1] + R[i, 2, e] * nb[p, 2]
            # z . (f x af + n x an)
            g = (
                z0 * (f[i, 1] * fb[i, 2] - f[i, 2] * fb[i, 1])
                + z1 * (f[i, 2] * fb[i, 0] - f[i, 0] * fb[i, 2])
                + z2 * (f[i, 0] * fb[i, 1] - f[i, 1] * fb[i, 0])
                + z0 * (nn[i, 1] * nb[i, 2] - nn[i, 2] * nb[i, 1])
                + z1 * (nn[i, 2] * nb[i, 0] - nn[i, 0] * nb[i, 2])
                + z2 * (nn[i, 0] * nb[i, 1] - nn[i, 1] * nb[i, 0])
            )
        else:
            for e in range(3):
                fb[i, e] = 0.0
                nb[i, e] = 0.0
        li = lam[s, i]
        nb[i, 0] += z0 * li
        nb[i, 1] += z1 * li
        nb[i, 2] += z2 * li
        gq[s, i] = g
        gv[s, i] = 0.0
        ga[s, i] = armature[i] * li
        for e in range(3):
            omb[i, e] = 0.0
            domb[i, e] = 0.0
            accb[i, e] = 0.0


def _back_outward(s, model, v, R, vec, tmp, out):  # type: ignore[no-untyped-def]
    """The reverse of :func:`_outward`, leaves to root: the gradient's entries."""
    parent, rotation, origin, axis, mass, com, inertia, armature, base_acc = model
    om, dom, acc, w = vec[0], vec[1], vec[2], vec[3]
    fb, nb, omb, domb, accb = vec[7], vec[8], vec[9], vec[10], vec[11]
    x, y, u = tmp[0], tmp[1], tmp[2]
    _, gq, gv, ga = out
    n = parent.shape[0]
    for i in range(n - 1, -1, -1):
        z0, z1, z2 = axis[i, 0], axis[i, 1], axis[i, 2]
        m0, m1, m2 = com[i, 0], com[i, 1], com[i, 2]
        N0, N1, N2 = nb[i, 0], nb[i, 1], nb[i, 2]
        # vcb = m (fb + nb x c)
        mi = mass[i]
        v0 = mi * (fb[i, 0] + N1 * m2 - N2 * m1)
        v1 = mi * (fb[i, 1] + N2 * m0 - N0 * m2)
        v2 = mi * (fb[i, 2] + N0 * m1 - N1 * m0)
        o0, o1, o2 = om[i, 0], om[i, 1], om[i, 2]
        # x = N x om (then I x), y = I om
        x[0], x[1], x[2] = N1 * o2 - N2 * o1, N2 * o0 - N0 * o2, N0 * o1 - N1 * o0
        for e in range(3):
            y[e] = inertia[i, e, 0] * o0 + inertia[i, e, 1] * o1 + inertia[i, e, 2] * o2
        for e in range(3):
            # domb += I^T N + c x vcb ; omb += (I om) x N + I^T (N x om) + ...
            domb[i, e] += inertia[i, 0, e] * N0 + inertia[i, 1, e] * N1 + inertia[i, 2, e] * N2
            omb[i, e] += inertia[i, 0, e] * x[0] + inertia[i, 1, e] * x[1] + inertia[i, 2, e] * x[2]
        domb[i, 0] += m1 * v2 - m2 * v1
        domb[i, 1] += m2 * v0 - m0 * v2
        domb[i, 2] += m0 * v1 - m1 * v0
        omb[i, 0] += y[1] * N2 - y[2] * N1
        omb[i, 1] += y[2] * N0 - y[0] * N2
        omb[i, 2] += y[0] * N1 - y[1] * N0
        # (om x c) x vcb + c x (vcb x om)
        t0, t1, t2 = o1 * m2 - o2 * m1, o2 * m0 - o0 * m2, o0 * m1 - o1 * m0
        s0, s1, s2 = v1 * o2 - v2 * o1, v2 * o0 - v0 * o2, v0 * o1 - v1 * o0
        omb[i, 0] += t1 * v2 - t2 * v1 + m1 * s2 - m2 * s1
        omb[i, 1] += t2 * v0 - t0 * v2 + m2 * s0 - m0 * s2
        omb[i, 2] += t0 * v1 - t1 * v0 + m0 * s1 - m1 * s0
        accb[i, 0] += v0
        accb[i, 1] += v1
        accb[i, 2] += v2
        w0, w1, w2 = w[i, 0], w[i, 1], w[i, 2]
        db0, db1, db2 = domb[i, 0], domb[i, 1], domb[i, 2]
        qd = v[s, i]
        ga[s, i] += z0 * db0 + z1 * db1 + z2 * db2
        gv[s, i] += (
            db0 * (w1 * z2 - w2 * z1) + db1 * (w2 * z0 - w0 * z2) + db2 * (w0 * z1 - w1 * z0)
            + z0 * omb[i, 0] + z1 * omb[i, 1] + z2 * omb[i, 2]
        )  # fmt: skip
        # wb = omb + (z x domb) qd
        b0 = omb[i, 0] + (z1 * db2 - z2 * db1) * qd
        b1 = omb[i, 1] + (z2 * db0 - z0 * db2) * qd
        b2 = omb[i, 2] + (z0 * db1 - z1 * db0) * qd
        p = parent[i]
        if p >= 0:
            d0, d1, d2 = dom[p, 0], dom[p, 1], dom[p, 2]
        else:
            d0 = d1 = d2 = 0.0
        for e in range(3):
            x[e] = R[i, 0, e] * d0 + R[i, 1, e] * d1 + R[i, 2, e] * d2  # R^T dom_p
        a0, a1, a2 = accb[i, 0], accb[i, 1], accb[i, 2]
        c0, c1, c2 = acc[i, 0], acc[i, 1], acc[i, 2]
        gq[s, i] += (
            z0 * (b1 * w2 - b2 * w1 + db1 * x[2] - db2 * x[1] + a1 * c2 - a2 * c1)
            + z1 * (b2 * w0 - b0 * w2 + db2 * x[0] - db0 * x[2] + a2 * c0 - a0 * c2)
            + z2 * (b0 * w1 - b1 * w0 + db0 * x[1] - db1 * x[0] + a0 * c1 - a1 * c0)
        )  # fmt: skip
        if p >= 0:
            rx, ry, rz = origin[i, 0], origin[i, 1], origin[i, 2]
            for e in range(3):
                u[e] = R[i, e, 0] * a0 + R[i, e, 1] * a1 + R[i, e, 2] * a2  # ub = R accb
                x[e] = R[i, e, 0] * b0 + R[i, e, 1] * b1 + R[i, e, 2] * b2  # R wb
                y[e] = R[i, e, 0] * db0 + R[i, e, 1] * db1 + R[i, e, 2] * db2  # R domb
            o0, o1, o2 = om[p, 0], om[p, 1], om[p, 2]
            # omb_p += R wb + (om_p x r) x ub + r x (ub x om_p)
            t0, t1, t2 = o1 * rz - o2 * ry, o2 * rx - o0 * rz, o0 * ry - o1 * rx
            s0 = u[1] * o2 - u[2] * o1
            s1 = u[2] * o0 - u[0] * o2
            s2 = u[0] * o1 - u[1] * o0
            omb[p, 0] += x[0] + t1 * u[2] - t2 * u[1] + ry * s2 - rz * s1
            omb[p, 1] += x[1] + t2 * u[0] - t0 * u[2] + rz * s0 - rx * s2
            omb[p, 2] += x[2] + t0 * u[1] - t1 * u[0] + rx * s1 - ry * s0
            # domb_p += R domb + r x ub ; accb_p += ub
            domb[p, 0] += y[0] + ry * u[2] - rz * u[1]
            domb[p, 1] += y[1] + rz * u[0] - rx * u[2]
            domb[p, 2] += y[2] + rx * u[1] - ry * u[0]
            accb[p, 0] += u[0]
            accb[p, 1] += u[1]
            accb[p, 2] += u[2]


_HELPERS = (
    "_outward",
    "_inward",
    "_back_inward",
    "_back_outward",
    "_out_block",
    "_in_block",
    "_axis_rotation",
    "_mat3",
)
"""The sweeps' helpers, compiled into the loops that call them (inlined)."""

_compiled = compiler(
    globals(), "_vjp_loop", "_rnea_loop", "_rnea_blocked", *_HELPERS, inline=_HELPERS
)
