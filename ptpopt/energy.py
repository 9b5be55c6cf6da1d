r"""Electrical energy drawn by the DC motors along a motion (paper eqs. 10-15).

For each joint ``j`` with drive ``(kr, eta, kt, kv, Ra, La)``:

.. math::

    i = \frac{\tau}{\eta\,k_r\,k_t}, \qquad
    v_a = R_a\,i + L_a\,\frac{di}{dt} + k_v\,k_r\,\dot q, \qquad
    E = \sum_j \int_0^T \max(v_a\,i,\ 0)\,dt

where ``tau`` is the joint-side torque from :meth:`Robot.inverse_dynamics`
(rotors included). Braking power (``v_a i < 0``) is dissipated in each
motor's own resistor, as in the paper.

Integration. The integrand is smooth between consecutive breakpoints of the
laws (where accelerations jump), except where a motor's power changes sign.
On each piece the power is sampled at ``nodes`` Gauss-Legendre nodes and
replaced by its interpolating polynomial; the integral of that polynomial's
positive part is computed exactly, with its sign changes located by a fine
grid and Newton steps. Where the power does not change sign this is plain
Gauss-Legendre quadrature. With the default of :data:`DEFAULT_NODES` nodes
per piece the energy is within 1e-6 relative of a very fine reference on the
paper's cases (``tests/test_energy.py``; ``scripts/bench.py`` prints the
error against the node count).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.polynomial import legendre as L

from .exceptions import InvalidInputError
from .motion_laws import Trajectory
from .robot import Robot

DEFAULT_NODES = 8
"""Gauss-Legendre nodes per piece used by :func:`energy` and the optimiser."""

MAX_SWEEP = 2.0
"""Largest angle in [rad] a joint at its speed limit sweeps within one piece.

Long pieces are split uniformly: the gravity torques vary like the sine of
the joint angles, and 8 nodes per piece keep 1e-6 only over a limited sweep
(measured: 7e-6 over a 4.4 rad cruise, 5e-9 when it is halved)."""

NEWTON_STEPS = 8
"""Safeguarded Newton steps that refine a sign change after linear interpolation on the grid."""

GRID = 33
"""Points per piece of the grid that brackets sign changes of the power."""


BUSES = ("per-motor", "shared")
GEARBOXES = ("paper", "physical")


@dataclass(frozen=True)
class EnergyModel:
    """How the drives' power becomes energy drawn from the supply.

    Attributes:
        bus: ``"per-motor"`` (the paper): each motor's braking power is lost
            in its own resistor, ``E = sum_j ∫ max(P_j, 0)``. ``"shared"``: the
            motors share one DC bus and exchange power in the same instant;
            only the net positive bus power is drawn, ``E = ∫ max(sum_j P_j, 0)``.
        recovery: Fraction in [0, 1] of the braking energy (of each motor, or
            of the bus) that storage returns to the supply; 0 = none (paper).
            With ``gearbox="paper"`` the braking current is also divided by
            ``eta``, which over-credits what is recovered when ``eta < 1``;
            combine recovery with ``gearbox="physical"`` for a physical figure.
        gearbox: ``"paper"``: ``tau_mot = tau / (eta kr)`` always (eq. 10).
            ``"physical"``: divide by ``eta`` when the motor drives the load
            (``tau qdot >= 0``), multiply when the load drives the motor back.
            The current then jumps where a joint's speed changes sign; those
            instants are piece edges in :func:`energy`, not in the
            optimiser's batched search (its final energies use :func:`energy`).
    """

    bus: str = "per-motor"
    recovery: float = 0.0
    gearbox: str = "paper"

    def __post_init__(self) -> None:
        """Validate the options."""
        if self.bus not in BUSES:
            raise InvalidInputError(f"bus must be one of {', '.join(BUSES)}, got {self.bus!r}")
        if self.gearbox not in GEARBOXES:
            raise InvalidInputError(
                f"gearbox must be one of {', '.join(GEARBOXES)}, got {self.gearbox!r}"
            )
        if isinstance(self.recovery, bool) or not isinstance(self.recovery, (int, float)):
            raise InvalidInputError(f"recovery must be a number in [0, 1], got {self.recovery!r}")
        if not 0.0 <= self.recovery <= 1.0:
            raise InvalidInputError(f"recovery must be in [0, 1], got {self.recovery!r}")

    @property
    def is_paper(self) -> bool:
        """True for the paper's model (per-motor resistors, eq. 10)."""
        return self.bus == "per-motor" and self.recovery == 0.0 and self.gearbox == "paper"


PAPER_MODEL = EnergyModel()
"""The paper's energy model (the default everywhere)."""


@dataclass(frozen=True)
class JointEnergy:
    """Energy drawn by one joint's motor over the motion, in [J].

    ``total = copper + electromechanical + inductive + braking``.

    Attributes:
        joint: Joint name.
        total: Energy drawn from the supply, ``∫ max(P, 0) dt`` [J].
        copper: Copper loss ``∫ Ra i^2 dt`` [J].
        electromechanical: ``∫ kv kr qdot i dt`` [J]: the mechanical work
            delivered at the joint divided by ``eta`` (when ``kv = kt``).
        inductive: Net energy stored in the inductance [J] (0 when La = 0).
        braking: Energy returned by the motor while braking and dissipated
            in its resistor, ``∫ max(-P, 0) dt`` [J].
        peak_torque: Peak motor-side torque ``max |tau / (eta kr)|`` [N m].
        peak_current: Peak armature current ``max |i|`` [A].
        peak_voltage: Peak armature voltage ``max |v_a|`` [V].
    """

    joint: str
    total: float
    copper: float
    electromechanical: float
    inductive: float
    braking: float
    peak_torque: float
    peak_current: float
    peak_voltage: float


@dataclass(frozen=True)
class EnergyBreakdown:
    """Energy per joint of one motion.

    Attributes:
        joints: One :class:`JointEnergy` per joint, in the robot's order
            (each motor's own ``∫ max(P, 0)``, whatever the model).
        drawn: Energy drawn from the supply under ``model`` in [J]; for the
            paper's model the sum of the joints' totals.
        model: The :class:`EnergyModel` used.
    """

    joints: tuple[JointEnergy, ...]
    drawn: float | None = None
    model: EnergyModel = PAPER_MODEL

    @property
    def total(self) -> float:
        """Energy drawn from the supply in [J] (see :attr:`drawn`)."""
        if self.drawn is not None:
            return float(self.drawn)
        return float(sum(j.total for j in self.joints))

    def __getitem__(self, joint: str) -> JointEnergy:
        """The breakdown of one joint, by name."""
        for j in self.joints:
            if j.joint == joint:
                return j
        raise KeyError(joint)

    def as_dict(self) -> dict[str, dict[str, float]]:
        """Plain-dict form (for JSON)."""
        return {j.joint: {k: v for k, v in j.__dict__.items() if k != "joint"} for j in self.joints}


@dataclass(frozen=True)
class _Quadrature:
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
def quadrature(m: int) -> _Quadrature:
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
    return _Quadrature(x, w, grid, to_coef.T.copy(), to_grid, to_grid_int, deriv, integ, der)


@dataclass(frozen=True)
class DriveArrays:
    """Drive constants as arrays over joints (for vectorised evaluation)."""

    current_per_torque: np.ndarray  # 1 / (eta kr kt)  [A / (N m)]
    resistance: np.ndarray  # Ra [ohm]
    inductance: np.ndarray  # La [H]
    emf_per_speed: np.ndarray  # kv kr [V s/rad] (joint side)
    torque_constant: np.ndarray  # kt [N m/A]
    gear_ratio_kt: np.ndarray  # kr kt [N m/A] (joint side per ampere, lossless)

    @classmethod
    def of(cls, robot: Robot) -> DriveArrays:
        """Collect the drive constants of ``robot``."""
        ds = [robot.drives[n] for n in robot.joint_names]
        return cls(
            np.array([1.0 / (d.efficiency * d.gear_ratio * d.torque_constant) for d in ds]),
            np.array([d.resistance for d in ds]),
            np.array([d.inductance for d in ds]),
            np.array([d.kv * d.gear_ratio for d in ds]),
            np.array([d.torque_constant for d in ds]),
            np.array([d.gear_ratio * d.torque_constant for d in ds]),
        )


StateFn = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


def piecewise_energy(
    robot: Robot,
    edges: np.ndarray,
    state: StateFn,
    nodes: int = DEFAULT_NODES,
    peaks: bool | str = False,
    drives: DriveArrays | None = None,
    model: EnergyModel = PAPER_MODEL,
) -> dict[str, np.ndarray]:
    """Energy of a batch of motions, integrated piece by piece.

    The inner loop of the optimiser: one batched RNEA call for every node of
    every piece of every motion, and numpy around it.

    Args:
        robot: The robot.
        edges: Piece boundaries in [s], shape ``(K, P + 1)``, sorted along the
            last axis (zero-length pieces are allowed), for ``K`` motions.
        state: ``state(t) -> (q, v, a)``: for times of shape ``(K, P, m)``,
            arrays of shape ``(K, P, m, n_joints)``. Accelerations are only
            asked for inside pieces.
        nodes: Gauss-Legendre nodes per piece.
        peaks: Also return peak motor torque, current and voltage: ``True``
            for the maxima on the bracketing grid, ``"refined"`` to refine
            each piece's grid maximum 32-fold (what :func:`energy` does).
        drives: Precomputed :class:`DriveArrays` (optional).
        model: The :class:`EnergyModel` (default: the paper's).

    Returns:
        Arrays of shape ``(K, n_joints)`` in [J]: ``total``, ``copper``,
        ``electromechanical``, ``inductive``, ``braking`` (per motor); with
        ``peaks`` also ``peak_torque`` [N m], ``peak_current`` [A],
        ``peak_voltage`` [V]; and ``drawn`` of shape ``(K,)``: the energy
        drawn from the supply under ``model``.
    """
    Q = quadrature(nodes)
    drv = drives or DriveArrays.of(robot)
    K, P1 = edges.shape
    P = P1 - 1
    nj = robot.n_joints
    lo, hi = edges[:, :-1], edges[:, 1:]
    half = 0.5 * (hi - lo)  # (K, P)
    t = (lo + hi)[..., None] * 0.5 + half[..., None] * Q.x  # (K, P, m)
    q, v, a = state(t)
    S = K * P * nodes
    tau = robot.rnea_columns(q.reshape(S, nj).T, v.reshape(S, nj).T, a.reshape(S, nj).T)  # (nj, S)
    # work in (K, P, nj, m): the quadrature axis last
    tau = np.ascontiguousarray(tau.T.reshape(K, P, nodes, nj).transpose(0, 1, 3, 2))
    vel = np.ascontiguousarray(v.transpose(0, 1, 3, 2))
    if model.gearbox == "physical":
        eff = 1.0 / (drv.current_per_torque * drv.gear_ratio_kt)  # eta
        per = np.where(
            tau * vel >= 0, drv.current_per_torque[:, None], (eff / drv.gear_ratio_kt)[:, None]
        )
        cur = tau * per
    else:
        cur = tau * drv.current_per_torque[:, None]
    emf = vel * drv.emf_per_speed[:, None]
    volt = drv.resistance[:, None] * cur + emf
    hw = half[..., None, None]  # (K, P, 1, 1)
    has_l = bool(np.any(drv.inductance > 0))
    if has_l:
        didt = (cur @ Q.deriv) / np.where(half > 0, half, np.inf)[..., None, None]
        volt = volt + drv.inductance[:, None] * didt
    power = volt * cur
    wq = Q.w * hw  # (K, P, 1, m)
    copper = ((cur * cur) @ Q.w * half[..., None]).sum(axis=1) * drv.resistance
    electromech = ((emf * cur) @ Q.w * half[..., None]).sum(axis=1)
    if has_l:
        inductive = np.sum(wq * drv.inductance[:, None] * didt * cur, axis=-1).sum(axis=1)
    else:
        inductive = np.zeros((K, nj))
    pos = _positive_part(power, Q, hw[..., 0])  # (K, P, nj)
    total = pos.sum(axis=1)
    bus_power = power.sum(axis=2) if model.bus == "shared" else None
    jumps = None
    if has_l:
        # current jumps at breakpoints: 1/2 La (i+^2 - i-^2), drawn if > 0
        ends = cur @ Q.to_grid[:, [0, -1]]  # (K, P, nj, 2): start, end of each piece
        q0, _, _ = state(edges[:, :1, None])
        q1, _, _ = state(edges[:, -1:, None])
        rest0 = (
            robot.rnea_columns(
                q0.reshape(K, nj).T, 0 * q0.reshape(K, nj).T, 0 * q0.reshape(K, nj).T
            ).T
            * drv.current_per_torque
        )
        rest1 = (
            robot.rnea_columns(
                q1.reshape(K, nj).T, 0 * q1.reshape(K, nj).T, 0 * q1.reshape(K, nj).T
            ).T
            * drv.current_per_torque
        )
        before = np.concatenate([rest0[:, None, :], ends[:, :, :, 1]], axis=1)
        after = np.concatenate([ends[:, :, :, 0], rest1[:, None, :]], axis=1)
        jumps = 0.5 * drv.inductance * (after**2 - before**2)  # (K, P + 1, nj)
        total = total + np.maximum(jumps, 0).sum(axis=1)
        inductive = inductive + jumps.sum(axis=1)
    net = copper + electromech + inductive  # ∫ P dt per motor
    if bus_power is None:
        drawn_pos, drawn_net = total.sum(axis=1), net.sum(axis=1)
    else:
        drawn_pos = _positive_part(bus_power, Q, half).sum(axis=1)
        if jumps is not None:
            drawn_pos = drawn_pos + np.maximum(jumps.sum(axis=2), 0).sum(axis=1)
        drawn_net = net.sum(axis=1)
    out = {
        "total": total,
        "copper": copper,
        "electromechanical": electromech,
        "inductive": inductive,
        "braking": total - net,
        # storage returns a fraction r of what braking gives back
        "drawn": drawn_pos - model.recovery * (drawn_pos - drawn_net),
    }
    if peaks:
        peak = _refined_peak if peaks == "refined" else _grid_peak
        out["peak_current"] = peak(cur, Q)
        out["peak_torque"] = out["peak_current"] * drv.torque_constant
        out["peak_voltage"] = peak(volt, Q)
    return out


def _grid_peak(f: np.ndarray, Q: _Quadrature) -> np.ndarray:
    """``max |p|`` of the node interpolants on the grid, per motion and joint."""
    return np.abs(f @ Q.to_grid).max(axis=(1, 3))


def _refined_peak(f: np.ndarray, Q: _Quadrature) -> np.ndarray:
    """``max |p|`` with the grid maximum of every piece refined 32-fold."""
    K, P, nj, m = f.shape
    g = np.abs(f @ Q.to_grid)  # (K, P, nj, G)
    k = np.argmax(g, axis=-1)
    lo = Q.grid[np.maximum(k - 1, 0)]
    hi = Q.grid[np.minimum(k + 1, len(Q.grid) - 1)]
    x = lo[..., None] + (hi - lo)[..., None] * np.linspace(0.0, 1.0, 65)
    coef = f @ Q.to_coef  # (K, P, nj, m)
    vals = np.einsum("kpjxm,kpjm->kpjx", L.legvander(x, m - 1), coef)
    best = np.maximum(np.abs(vals).max(axis=-1), g.max(axis=-1))
    return best.max(axis=1)


def _positive_part(f: np.ndarray, Q: _Quadrature, half: np.ndarray) -> np.ndarray:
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
    # classify on the bracketing grid (ends included), not on the nodes alone:
    # the interpolant can rise above zero between two negative nodes, and the
    # optimiser then finds motions whose positive power falls between nodes
    fg = f @ Q.to_grid
    lo = np.minimum(f.min(axis=-1), fg.min(axis=-1))
    hi = np.maximum(f.max(axis=-1), fg.max(axis=-1))
    out = np.where(lo >= 0, f @ Q.w, 0.0)
    mixed = (lo < 0) & (hi > 0)
    if np.any(mixed):
        idx = np.nonzero(mixed)
        out[idx] = _positive_part_mixed(f[idx], Q)
    return out * half


def _positive_part_mixed(f: np.ndarray, Q: _Quadrature) -> np.ndarray:
    """``∫_{-1}^{1} max(p, 0) dx`` for rows of node values ``f`` (M, m)."""
    fg = f @ Q.to_grid  # (M, G)
    Fg = f @ Q.to_grid_int
    f0, f1 = fg[:, :-1], fg[:, 1:]
    F0, F1 = Fg[:, :-1], Fg[:, 1:]
    p0, p1 = f0 >= 0, f1 >= 0
    contrib = np.where(p0 & p1, F1 - F0, 0.0)
    cross = p0 != p1
    row, col = np.nonzero(cross)
    coef = f[row] @ Q.to_coef  # (C, m) Legendre coefficients
    s0, s1 = Q.grid[col], Q.grid[col + 1]
    a0, a1 = f0[row, col], f1[row, col]
    r = s0 + (s1 - s0) * a0 / (a0 - a1)
    dc = coef @ Q.der_coef
    # Newton on the interpolant, safeguarded: the bracket shrinks around the sign
    # change and a step that leaves it bisects instead (a cell can hold a bump
    # whose root is far from the linear estimate; clipping then lost the bump)
    b0, b1 = s0.copy(), s1.copy()
    for _ in range(NEWTON_STEPS):
        val = _legval_rows(r, coef)
        der = _legval_rows(r, dc)
        same = (val >= 0) == (a0 >= 0)  # r on the side of s0: the root is above r
        b0, b1 = np.where(same, r, b0), np.where(same, b1, r)
        with np.errstate(divide="ignore", invalid="ignore"):
            rn = r - val / der
        r = np.where((rn > b0) & (rn < b1), rn, 0.5 * (b0 + b1))
    Fr = _legval_rows(r, coef @ Q.integ)
    contrib[row, col] = np.where(a0 >= 0, Fr - F0[row, col], F1[row, col] - Fr)
    return contrib.sum(axis=-1)


def _legval_rows(x: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """Evaluate row ``k`` of Legendre coefficients at ``x[k]``."""
    return np.einsum("kj,kj->k", L.legvander(x, coef.shape[1] - 1), coef)


def subdivision(robot: Robot, duration: float) -> np.ndarray:
    """Uniform interior times that cap each piece's sweep at :data:`MAX_SWEEP`."""
    n = max(1, int(np.ceil(duration * float(np.max(robot.velocity_limit)) / MAX_SWEEP)))
    return np.linspace(0.0, duration, n + 1)[1:-1]


def energy(
    robot: Robot,
    trajectory: Trajectory,
    *,
    nodes: int = DEFAULT_NODES,
    model: EnergyModel = PAPER_MODEL,
) -> EnergyBreakdown:
    """Electrical energy drawn by each motor along ``trajectory``.

    Args:
        robot: The robot (its drives and dynamics).
        trajectory: One law per joint of ``robot``, in the same order.
        nodes: Gauss-Legendre nodes per piece between breakpoints.
        model: The :class:`EnergyModel` (default: the paper's).

    Returns:
        The :class:`EnergyBreakdown` (energies in [J]).

    Raises:
        InvalidInputError: The trajectory's joints are not the robot's.
    """
    if tuple(trajectory.joint_names) != tuple(robot.joint_names):
        raise InvalidInputError(
            f"trajectory joints {trajectory.joint_names} are not the robot's {robot.joint_names}"
        )
    edges = np.unique(
        np.concatenate([trajectory.breakpoints, subdivision(robot, trajectory.duration)])
    )
    if model.gearbox == "physical":
        # the current jumps where a joint's (piecewise-linear) speed changes sign
        _, vb, _ = trajectory.at_time(edges)
        v0, v1 = vb[:-1], vb[1:]
        cross = v0 * v1 < 0
        with np.errstate(divide="ignore", invalid="ignore"):
            tz = edges[:-1, None] + np.where(cross, v0 / (v0 - v1), 0) * np.diff(edges)[:, None]
        edges = np.unique(np.concatenate([edges, tz[cross]]))
    edges = edges[None, :]

    def state(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return trajectory.at_time(t)

    res = piecewise_energy(robot, edges, state, nodes=nodes, peaks="refined", model=model)
    return breakdown_from_arrays(robot, {k: v[0] for k, v in res.items()}, model)


def breakdown_from_arrays(
    robot: Robot, res: Mapping[str, Any], model: EnergyModel = PAPER_MODEL
) -> EnergyBreakdown:
    """Build an :class:`EnergyBreakdown` from per-joint arrays of one motion."""
    fields = [f for f in JointEnergy.__dataclass_fields__ if f != "joint"]
    return EnergyBreakdown(
        tuple(
            JointEnergy(name, **{f: float(res[f][k]) for f in fields})
            for k, name in enumerate(robot.joint_names)
        ),
        drawn=float(res["drawn"]),
        model=model,
    )
