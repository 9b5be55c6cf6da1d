"""Reference computations written independently of ``ptpopt.energy``.

Only the robot's inverse dynamics (or a closed form given by the caller) and
its drive constants are used; the integration is a plain trapezoid rule on a
uniform grid inside every piece between breakpoints, so a defect in the
package's quadrature, its positive part, its bus model or its drive handling
shows up as a disagreement.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

GRID = 4001
"""Samples per piece between breakpoints (trapezoid rule error ~1e-8 relative here)."""


def drive_constants(robot):
    """``(1/(eta kr kt), Ra, kv kr)`` per joint, read from ``robot.drives`` by name."""
    ds = [robot.drives[name] for name in robot.joint_names]
    c_i = np.array([1.0 / (d.efficiency * d.gear_ratio * d.torque_constant) for d in ds])
    ra = np.array([d.resistance for d in ds])
    emf = np.array([d.kv * d.gear_ratio for d in ds])
    return c_i, ra, emf


def friction(robot, v):
    """Joint friction torque [N m] from the drives' fields, ``v`` of shape ``(n, n_joints)``.

    ``b v + c sign(v) + phi1 (1 / (1 + exp(-phi2 (v + phi3))) - 1 / (1 + exp(-phi2 phi3)))``.
    """
    ds = [robot.drives[name] for name in robot.joint_names]
    out = np.zeros_like(v)
    for k, d in enumerate(ds):
        x = v[:, k]
        out[:, k] = d.viscous_friction * x + d.coulomb_friction * np.sign(x)
        if d.sigmoid_friction:
            p1, p2, p3 = d.sigmoid_friction, d.sigmoid_slope, d.sigmoid_offset
            out[:, k] += p1 / (1 + np.exp(-p2 * (x + p3))) - p1 / (1 + np.exp(-p2 * p3))
    return out


def speed_zeros(traj, lo: float, hi: float, samples: int = 400) -> list[float]:
    """Where some joint's speed changes sign strictly inside ``(lo, hi)``, by bisection."""
    t = np.linspace(lo, hi, samples)
    _, v, _ = traj.at_time(t)
    out = []
    for k in range(v.shape[1]):
        for i in np.nonzero(v[:-1, k] * v[1:, k] < 0)[0]:
            a, b = t[i], t[i + 1]
            va = traj.at_time(np.array([a]))[1][0, k]
            for _ in range(200):
                m = 0.5 * (a + b)
                if m in (a, b):
                    break
                vm = traj.at_time(np.array([m]))[1][0, k]
                if vm * va > 0:
                    a, va = m, vm
                else:
                    b = m
            out.append(0.5 * (a + b))
    return out


def powers_on_grid(robot, traj, torque: Callable | None = None, n: int = GRID, constants=None):
    """Yield ``(t, P)`` per piece: times ``(n,)`` and motor powers ``(n, n_joints)`` [W].

    ``P = v_a i`` with ``i = (tau + tau_f) / (eta kr kt)`` and ``v_a = Ra i + kv kr qdot``
    (no inductance; ``tau_f`` is :func:`friction`, zero without friction data).
    ``torque(q, v, a)`` defaults to ``robot.inverse_dynamics`` and
    ``constants`` (as from :func:`drive_constants`) to the robot's drives.
    Samples stay strictly inside each piece, where the accelerations are
    smooth; with Coulomb friction pieces are also cut where a speed changes sign.
    """
    torque = torque or robot.inverse_dynamics
    c_i, ra, emf = constants or drive_constants(robot)
    edges = traj.breakpoints
    if any(robot.drives[name].coulomb_friction for name in robot.joint_names):
        cuts = [z for lo, hi in zip(edges[:-1], edges[1:]) for z in speed_zeros(traj, lo, hi)]
        edges = np.unique(np.concatenate([edges, cuts]))
    for lo, hi in zip(edges[:-1], edges[1:]):
        if hi - lo < 1e-12:
            continue
        t = np.linspace(lo, hi, n)
        # strictly inside: on a short piece 1e-13 of its length is below one ulp
        # of t, and the end sample then took the next phase's acceleration
        inset = max(1e-13 * (hi - lo), 16 * np.spacing(abs(hi)))
        t[0], t[-1] = lo + inset, hi - inset
        q, v, a = traj.at_time(t)
        i = (torque(q, v, a) + friction(robot, v)) * c_i
        yield t, (ra * i + emf * v) * i


def dense_energies(
    robot, traj, torque: Callable | None = None, n: int = GRID, constants=None
) -> dict:
    """Dense-grid energies [J] of one motion under several supply models.

    Returns:
        ``per_motor``: ``sum_j ∫ max(P_j, 0)``; ``shared``: ``∫ max(sum_j P_j, 0)``;
        ``net``: ``∫ sum_j P_j``; ``joints``: ``∫ max(P_j, 0)`` per joint;
        ``exchanged``: ``∫ min(sum of positive P_j, sum of negative -P_j)``,
        the power one motor could hand to another in the same instant;
        ``absolute``: ``sum_j ∫ |P_j|``, the scale of the quadrature's error.
    """
    out = {"per_motor": 0.0, "shared": 0.0, "net": 0.0, "exchanged": 0.0, "absolute": 0.0}
    joints = np.zeros(robot.n_joints)
    for t, P in powers_on_grid(robot, traj, torque, n, constants):
        joints += positive_part(P, t)
        bus = P.sum(axis=1)
        out["shared"] += positive_part(bus, t)
        out["net"] += np.trapezoid(bus, t)
        out["absolute"] += np.trapezoid(np.abs(P), t, axis=0).sum()
        give = np.maximum(-P, 0.0).sum(axis=1)
        take = np.maximum(P, 0.0).sum(axis=1)
        out["exchanged"] += np.trapezoid(np.minimum(give, take), t)
    out["joints"] = joints
    out["per_motor"] = float(joints.sum())
    return out


def positive_part(p, t):
    """``∫ max(p, 0) dt`` of the piecewise-linear interpolant of samples ``p`` (axis 0).

    Exact for that interpolant: an interval where ``p`` changes sign contributes
    the triangle on its positive side, so a zero crossing costs O(h^2), not the
    O(h |p|) of the trapezoid rule applied to ``max(p, 0)``.
    """
    p0, p1 = p[:-1], p[1:]
    h = np.diff(t).reshape((-1,) + (1,) * (p.ndim - 1))
    both = np.where((p0 >= 0) & (p1 >= 0), 0.5 * (p0 + p1) * h, 0.0)
    cross = (p0 >= 0) != (p1 >= 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        pos = np.maximum(p0, p1)
        tri = np.where(cross, 0.5 * pos * pos / np.abs(p1 - p0) * h, 0.0)
    return (both + tri).sum(axis=0)


def closed_form_2r(kr, im, gravity: bool = True):
    """``torque(q, v, a)`` of the paper's 2R arm, eqs. (4)-(9), batched.

    Link data are the paper's Table 1 (``tests/conftest.py``, written out
    independently of the URDF); ``kr`` and ``im`` are the two drives' gear
    ratios and rotor inertias. The rotor of joint 2 rides on link 1, hence
    ``I_m2`` in ``m11`` and ``kr2 I_m2`` in ``m12`` (eqs. 4, 5).
    """
    from .conftest import IZZ1, IZZ2, L1, LC1, LC2, M1, M2, G

    kr1, kr2 = kr
    im1, im2 = im
    g0 = G if gravity else 0.0

    def torque(q, v, a):
        c2, s2 = np.cos(q[:, 1]), np.sin(q[:, 1])
        m11 = (
            IZZ1
            + M1 * LC1**2
            + kr1**2 * im1
            + IZZ2
            + M2 * (L1**2 + LC2**2 + 2 * L1 * LC2 * c2)
            + im2
        )
        m12 = IZZ2 + M2 * (LC2**2 + L1 * LC2 * c2) + kr2 * im2
        m22 = IZZ2 + M2 * LC2**2 + kr2**2 * im2
        h = -M2 * L1 * LC2 * s2
        v1, v2 = v[:, 0], v[:, 1]
        cv1 = h * v2 * v1 + h * (v1 + v2) * v2  # eq. (7): C v
        cv2 = -h * v1 * v1
        c1, c12 = np.cos(q[:, 0]), np.cos(q[:, 0] + q[:, 1])
        g1 = (M1 * LC1 + M2 * L1) * g0 * c1 + M2 * LC2 * g0 * c12  # eq. (8)
        g2 = M2 * LC2 * g0 * c12  # eq. (9)
        tau1 = m11 * a[:, 0] + m12 * a[:, 1] + cv1 + g1
        tau2 = m12 * a[:, 0] + m22 * a[:, 1] + cv2 + g2
        return np.stack([tau1, tau2], axis=-1)

    return torque
