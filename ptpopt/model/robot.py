"""The robot: a serial arm with its drives, its dynamics by Pinocchio.

A :class:`Robot` is made by :func:`ptpopt.model.loader.load_robot` (see that
module for how a URDF, its drive data and the rotors become one). It answers
the questions the optimiser asks: inverse dynamics in batches (RNEA on one
thread or a pool, whichever :mod:`ptpopt._threads` measures faster), the
mass matrix, gravity and Coriolis terms, link positions, joint limits; and
its variants: without friction (:func:`without_friction`), with acceleration
limits (:func:`with_acceleration_limits`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from .._jit import enabled as compiled_loops
from .._threads import SMALL_BATCH, MeasuredThreads, process_team_size, split, team_size
from ..exceptions import (
    InvalidInputError,
    JointLimitViolation,
    UnknownJointError,
    URDFError,
)
from .adjoint import ModelArrays, rnea_rows, rnea_vjp
from .adjoint import arrays as adjoint_arrays
from .drives import FRICTION_FIELDS, Drive


@dataclass(frozen=True, eq=False)
class Robot:
    """A serial arm with drives; dynamics by Pinocchio.

    Do not build directly; use :func:`~ptpopt.model.loader.load_robot`.

    Attributes:
        name: Robot name (URDF ``<robot name>``).
        joint_names: The actuated joints, base to tip (Pinocchio order).
        drives: Drive of each actuated joint, by joint name.
        velocity_limit: Joint-side speed limits in [rad/s] ([m/s] for
            prismatic joints), read-only, shape ``(n_joints,)``.
        lower: Lower position limits in [rad] (``-inf`` for continuous joints).
        upper: Upper position limits in [rad] (``+inf`` for continuous joints).
        gravity: Gravity vector in the base frame in [m/s^2].
        rotor_model: ``"exact"`` (rotors folded exactly into the links) or
            ``"armature"``.
        model: The Pinocchio model (rotors included, as body inertias and
            armatures: no rotor joints).
        source: Path of the URDF, or ``None`` when loaded from a string.
        end_effector: Name of the link whose path is reported.
        locked: Joints locked at a fixed value, with that value.
        plane: For planar arms, the two base-frame axes (0=x, 1=y, 2=z) of
            the arm's plane; ``None`` otherwise.
        chain: ``(BASE, TIP)`` when the arm was picked out of a larger URDF
            with ``chain=``; ``None`` otherwise.
        gripper_locked: Joints of :attr:`locked` locked by the gripper rule
            (gripper-like joints at the end of the chain; keep them with
            ``free=``).
        load_links: Links that move with the arm without being on the path
            BASE -> TIP (side branches, what hangs below the tip): rigid load.
        world_links: With ``chain=``: links fixed to the world (upstream of
            BASE, branches off it).
        base_pose: With ``chain=``: the 4x4 placement of BASE in the URDF's
            root (world) frame, the other joints at their locked values.
            Positions of :meth:`link_positions` are in BASE's frame.
        load_options: The :func:`load_robot` arguments beyond the drives,
            gravity, rotor model and locks that shaped this robot (``chain``,
            ``free``, ``srdf``, ``joint_limits``, ``acceleration_limits``,
            ``xacro_args``, ``package_path``, ``allow_massless``,
            ``effort_limits``; only those given), so that a worker process can
            load the same robot again.
        notes: What loading skipped, one sentence each (e.g. entries of a
            joint limits file for joints the URDF does not have).
        acceleration_limit: Joint-side acceleration limits in [rad/s^2]
            ([m/s^2] prismatic), shape ``(n_joints,)``, ``inf`` where none is
            given; ``None`` when no joint has one (the paper's reference).
            Independent of the drives: from ``load_robot(acceleration_limits=)``
            and a joint limits file's ``max_acceleration``.
        effort_limit: The joint-side torque limits that are enforced [N m]
            ([N] prismatic): :attr:`urdf_effort` with
            ``load_robot(effort_limits=True)`` (the default), else ``None``.
        urdf_effort: The URDF's ``<limit effort>`` [N m] ([N] prismatic),
            ``inf`` where none is given (absent, or ``effort="0"``, which
            URDFs write for "not given"); ``None`` when no joint has one.
        jerk_limited: Joints whose joint limits file sets a jerk limit, which
            ptpopt cannot honour (its accelerations are piecewise constant).
    """

    name: str
    joint_names: tuple[str, ...]
    drives: Mapping[str, Drive]
    velocity_limit: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    gravity: np.ndarray
    rotor_model: str
    model: Any = field(repr=False)
    source: Path | None = None
    end_effector: str = ""
    locked: Mapping[str, float] = field(default_factory=dict)
    plane: tuple[int, int] | None = None
    urdf_xml: str = field(default="", repr=False)
    chain: tuple[str, str] | None = None
    gripper_locked: tuple[str, ...] = ()
    load_links: tuple[str, ...] = field(default=(), repr=False)
    world_links: tuple[str, ...] = field(default=(), repr=False)
    base_pose: np.ndarray | None = field(default=None, repr=False)
    load_options: Mapping[str, Any] = field(default_factory=dict, repr=False)
    notes: tuple[str, ...] = field(default=(), repr=False)
    acceleration_limit: np.ndarray | None = None
    effort_limit: np.ndarray | None = None
    jerk_limited: tuple[str, ...] = ()
    urdf_effort: np.ndarray | None = None

    @property
    def n_joints(self) -> int:
        """Number of actuated (optimisable) joints."""
        return len(self.joint_names)

    def joint_index(self, joint: str) -> int:
        """Index of ``joint`` in :attr:`joint_names`.

        Raises:
            UnknownJointError: If the robot has no such actuated joint.
        """
        try:
            return self.joint_names.index(joint)
        except ValueError:
            raise UnknownJointError(joint, self.joint_names) from None

    @cached_property
    def _pool(self) -> Any:
        # sized for the process, not for a move's override that happens to come first
        return pin.ModelPool(self.model, max(team_size(), process_team_size()))

    @cached_property
    def _threads(self) -> MeasuredThreads:
        return MeasuredThreads()

    @cached_property
    def _data(self) -> Any:
        return self.model.createData()

    def _check_state(self, name: str, x: Any) -> np.ndarray:
        raw = np.asarray(x)
        if raw.dtype.kind not in "biuf":
            raise InvalidInputError(f"{name} must be real numbers, got {x!r}")
        arr = raw.astype(float, copy=False)
        if arr.ndim not in (1, 2) or arr.shape[-1] != self.n_joints:
            raise InvalidInputError(
                f"{name} must have shape (n_samples, {self.n_joints}) or "
                f"({self.n_joints},), got {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            raise InvalidInputError(f"{name} contains NaN or infinite values")
        return arr

    def inverse_dynamics(self, q: Any, v: Any, a: Any) -> np.ndarray:
        r"""Joint torques, rotors and gravity included (batched RNEA).

        .. math:: \tau = M(q)\,a + C(q, v)\,v + g(q)

        Args:
            q: Joint positions in [rad], shape ``(n_samples, n_joints)`` or
                ``(n_joints,)``.
            v: Joint velocities in [rad/s], same shape.
            a: Joint accelerations in [rad/s^2], same shape.

        Returns:
            Joint-side torques in [N m], same shape as ``q``.

        Raises:
            InvalidInputError: Wrong shapes or non-finite values.
        """
        q = self._check_state("q", q)
        v = self._check_state("v", v)
        a = self._check_state("a", a)
        if not q.shape == v.shape == a.shape:
            raise InvalidInputError(
                f"q, v and a must have the same shape, got {q.shape}, {v.shape}, {a.shape}"
            )
        single = q.ndim == 1
        tau = self.rnea_columns(np.atleast_2d(q).T, np.atleast_2d(v).T, np.atleast_2d(a).T).T
        return tau[0] if single else tau

    def rnea_columns(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Unchecked batched RNEA on column-major arrays ``(n_joints, n)``.

        The inner loop of the energy evaluation: one call into Pinocchio's
        C++ (``rneaInParallel``) for all samples, on the threads that
        :class:`ptpopt._threads.MeasuredThreads` picks (the torques do not depend
        on them). No validation.
        """
        n = q.shape[1]
        out = np.empty((self.n_joints, n), order="F")
        if n == 0:
            return out
        q, v, a = (np.asfortranarray(x) for x in (q, v, a))
        team = min(team_size(), self._pool.size()) if n >= SMALL_BATCH else 1
        # the same torques on any number of threads: the choice moves the time only
        self._threads.run(n, team, lambda k: pin.rneaInParallel(k, self._pool, q, v, a, out))
        return out

    def torques(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Unchecked batched torques of row-major samples ``(n, n_joints)``: the search's sample.

        The compiled Newton-Euler recursion
        (:func:`ptpopt.model.adjoint.rnea_rows`) where it applies (every joint
        revolute, compiled loops on: :func:`ptpopt._jit.enabled`), on one
        thread or split over the team, whichever
        :class:`~ptpopt._threads.MeasuredThreads` measures faster: about half
        Pinocchio's batched sample at the search's batches of 1,000 and more
        on two cores (``dev/bench/compiled_sample.py``). Elsewhere
        Pinocchio's :meth:`rnea_columns`. The two agree to rounding
        (``tests/model/test_adjoint.py``: 1e-13 of the torques' scale on every
        bundled arm). The energies ptpopt reports are Pinocchio's: the search
        uses this one for its candidates only.
        """
        A = self._adjoint
        if A is None or not compiled_loops(self.n_joints):
            return self.rnea_columns(np.asarray(q).T, np.asarray(v).T, np.asarray(a).T).T
        q, v, a = (np.ascontiguousarray(x, dtype=float) for x in (q, v, a))
        n = q.shape[0]
        out = np.empty((n, self.n_joints))
        if n == 0:
            return out
        team = team_size() if n >= SMALL_BATCH else 1

        def fill(lo: int, hi: int) -> None:
            rnea_rows(A, q, v, a, out, lo, hi)

        # each sample computed alone: the same torques on any number of threads
        self._compiled_threads.run(n, team, lambda k: split(n, k, fill))
        return out

    @cached_property
    def _compiled_threads(self) -> MeasuredThreads:
        return MeasuredThreads()

    @cached_property
    def _adjoint(self) -> ModelArrays | None:
        return adjoint_arrays(self.model)

    @property
    def has_rnea_vjp(self) -> bool:
        """Whether :meth:`rnea_vjp` applies (every joint revolute)."""
        return self._adjoint is not None

    def rnea_vjp(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray, lam: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Unchecked torques and exact gradient of ``lam . tau``, row-major ``(n, n_joints)``.

        ``(tau, d/dq, d/dqdot, d/dqddot)`` of ``sum_j lam_j tau_j`` per sample
        (:func:`ptpopt.model.adjoint.rnea_vjp`), rotors and gravity included,
        at about one RNEA sample's cost. Only where :attr:`has_rnea_vjp`.
        """
        assert self._adjoint is not None, "rnea_vjp: a joint is not revolute (has_rnea_vjp)"
        return rnea_vjp(self._adjoint, q, v, a, lam)

    def mass_matrix(self, q: Any) -> np.ndarray:
        """Joint-space inertia matrix ``M(q)`` in [kg m^2], rotors included."""
        q = self._check_state("q", q)
        M = pin.crba(self.model, self._data, q)
        return np.triu(M) + np.triu(M, 1).T

    def gravity_torque(self, q: Any) -> np.ndarray:
        """Gravity torques ``g(q)`` in [N m]."""
        q = self._check_state("q", q)
        return np.array(pin.computeGeneralizedGravity(self.model, self._data, q))

    def coriolis_matrix(self, q: Any, v: Any) -> np.ndarray:
        """Coriolis matrix ``C(q, v)`` (Christoffel form) in [kg m^2/s]."""
        q = self._check_state("q", q)
        v = self._check_state("v", v)
        return np.array(pin.computeCoriolisMatrix(self.model, self._data, q, v))

    def link_positions(self, q: Any, link: str | None = None) -> np.ndarray:
        """Base-frame position of a link's origin in [m] along samples of ``q``.

        Args:
            q: Joint positions, ``(n_samples, n_joints)`` or ``(n_joints,)``.
            link: Link name; default :attr:`end_effector`.

        Returns:
            Positions, shape ``(n_samples, 3)`` or ``(3,)``.
        """
        q = self._check_state("q", q)
        link = link or self.end_effector
        if not self.model.existFrame(link):
            names = [f.name for f in self.model.frames if f.type == pin.BODY]
            raise URDFError(f"unknown link {link!r}; links: {', '.join(names)}")
        fid = self.model.getFrameId(link)
        qs = np.atleast_2d(q)
        out = np.empty((len(qs), 3))
        for k, qk in enumerate(qs):
            pin.framesForwardKinematics(self.model, self._data, qk)
            out[k] = self._data.oMf[fid].translation
        return out[0] if q.ndim == 1 else out

    def check_within_limits(self, q: Any, what: str = "configuration") -> np.ndarray:
        """Validate a configuration: shape, finite values, position limits.

        Raises:
            InvalidInputError: Wrong shape or non-finite values.
            JointLimitViolation: A joint outside its position limits.
        """
        q = self._check_state(what, q)
        if q.ndim != 1:
            raise InvalidInputError(f"{what} must have shape ({self.n_joints},)")
        for k, name in enumerate(self.joint_names):
            if not self.lower[k] - 1e-12 <= q[k] <= self.upper[k] + 1e-12:
                raise JointLimitViolation(name, q[k], self.lower[k], self.upper[k], what)
        return q

    def summary(self) -> str:
        """A short human-readable description of the model and its drives."""
        g = ", ".join(f"{x:g}" for x in self.gravity)
        lines = [
            f"robot {self.name!r}: {self.n_joints} actuated joints, "
            f"rotor model {self.rotor_model!r}, gravity [{g}] m/s^2",
            f"{'joint':<18}{'kr':>8}{'eta':>6}{'Im [kg m2]':>12}{'kt':>7}"
            f"{'Ra [ohm]':>10}{'v_lim [rad/s]':>15}{'limits [rad]':>22}",
        ]
        for k, name in enumerate(self.joint_names):
            d = self.drives[name]
            lim = f"[{self.lower[k]:.3g}, {self.upper[k]:.3g}]"
            lines.append(
                f"{name:<18}{d.gear_ratio:>8g}{d.efficiency:>6g}{d.rotor_inertia:>12.3g}"
                f"{d.torque_constant:>7g}{d.resistance:>10g}"
                f"{self.velocity_limit[k]:>15.4g}{lim:>22}"
            )
        if self.chain is not None:
            lines.insert(
                1, f"chain {self.chain[0]} -> {self.chain[1]}: {', '.join(self.joint_names)}"
            )
        if self.locked:
            locked = ", ".join(f"{k}={v:g}" for k, v in self.locked.items())
            lines.append(f"locked joints: {locked}")
        if self.gripper_locked:
            lines.append(
                f"locked by the gripper rule (keep with free= / --free): "
                f"{', '.join(self.gripper_locked)}"
            )
        if self.chain is not None:
            load = ", ".join(self.load_links) or "none"
            lines.append(f"carried as load: {load}")
            lines.append(f"fixed to the world: {len(self.world_links)} links")
        lines += [f"note: {note}" for note in self.notes]
        return "\n".join(lines)

    def chain_record(self) -> dict[str, Any] | None:
        """The chain selection as JSON-ready data (``None`` without ``chain=``)."""
        if self.chain is None:
            return None
        return {
            "base": self.chain[0],
            "tip": self.chain[1],
            "joints": list(self.joint_names),
            "locked": dict(self.locked),
            "gripper_locked": list(self.gripper_locked),
            "load_links": list(self.load_links),
            "base_pose": None if self.base_pose is None else self.base_pose.tolist(),
            "gravity": self.gravity.tolist(),
        }


def readonly(x: Any) -> np.ndarray:
    arr = np.array(x, dtype=float)
    arr.setflags(write=False)
    return arr


FRICTION_OFF = "turned off (load_robot(friction=False), --no-friction)"
"""The source of a friction field zeroed by ``friction=False``."""


def without_friction(drives: Mapping[str, Drive]) -> dict[str, Drive]:
    """``drives`` with every friction field 0, sourced :data:`FRICTION_OFF`."""
    out = {}
    for name, d in drives.items():
        zero = dict.fromkeys(FRICTION_FIELDS, 0.0)
        out[name] = dataclasses.replace(
            d, **zero, sources={**d.sources, **dict.fromkeys(zero, FRICTION_OFF)}
        )
    return out


def with_acceleration_limits(robot: Robot, limits: Any) -> Robot:
    """``robot`` with acceleration limits [rad/s^2] added (the stricter of old and new wins).

    Args:
        robot: The robot.
        limits: ``None`` (unchanged), one number for every joint, a sequence
            of ``n_joints`` numbers, or a mapping joint -> number; ``inf`` or
            ``nan`` means no limit; others must be > 0.

    Raises:
        InvalidInputError: A value that is not a number > 0, a wrong length.
        UnknownJointError: A mapping names a joint the robot does not have.
    """
    if limits is None:
        return robot
    n = robot.n_joints
    if isinstance(limits, Mapping):
        new = np.full(n, math.inf)
        for name, value in limits.items():
            new[robot.joint_index(str(name))] = _accel_value(value, str(name))
    elif isinstance(limits, (int, float, np.number)) and not isinstance(limits, bool):
        new = np.full(n, _accel_value(limits, "every joint"))
    else:
        try:
            if isinstance(limits, (str, bytes)):
                raise TypeError
            values = list(limits)
        except TypeError:
            raise InvalidInputError(
                "acceleration_limits must be a number, one number per joint or a mapping "
                f"joint -> number, got {limits!r}"
            ) from None
        if len(values) != n:
            raise InvalidInputError(
                f"acceleration_limits must have {n} values (one per joint: "
                f"{', '.join(robot.joint_names)}), got {len(values)}"
            )
        new = np.array([_accel_value(v, robot.joint_names[k]) for k, v in enumerate(values)])
    old = robot.acceleration_limit if robot.acceleration_limit is not None else np.full(n, np.inf)
    acc = np.minimum(old, new)
    if not np.isfinite(acc).any():
        return robot
    # a worker process reloads the robot with these (the file's again: min is idempotent)
    options = {**robot.load_options, "acceleration_limits": [float(x) for x in acc]}
    return dataclasses.replace(robot, acceleration_limit=readonly(acc), load_options=options)


def _accel_value(value: Any, where: str) -> float:
    """One acceleration limit: a number > 0 (``inf``, ``nan``: none)."""
    ok = isinstance(value, (int, float, np.number)) and not isinstance(value, bool)
    x = float(value) if ok else math.nan
    if ok and math.isnan(x):
        return math.inf
    if not (ok and x > 0):
        raise InvalidInputError(
            f"acceleration limit of {where} must be a number > 0 [rad/s^2] (inf: none), "
            f"got {value!r}"
        )
    return x
