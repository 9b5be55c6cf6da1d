r"""Identify the current-to-torque constant and joint friction from a measured log.

The drive model (paper eq. 10 with joint friction) is, per joint,

.. math::

    \eta\,k_r\,k_t\,i = \tau + b\,\dot q + c\,\operatorname{sgn}(\dot q)

with ``tau`` the rigid-body torque (rotors included) from the URDF through
:meth:`ptpopt.model.robot.Robot.inverse_dynamics`. With the gear ratio
``kr`` and the efficiency ``eta`` kept from the drive data, the model is
linear in ``p = (1/(eta kr kt), b/(eta kr kt), c/(eta kr kt))``:

.. math::

    i = p_1\,\tau + p_2\,\dot q + p_3\,\operatorname{sgn}(\dot q) \;[+\;i_0]

and each joint is fitted alone by linear least squares, the measured
current being the response: the current is the noisy measurement, so it
belongs on the left (in the torque form ``tau = (eta kr i) kt - b qdot -
c sgn(qdot)`` the noisy current would sit in the regressor and bias ``kt``
low), and the residual is in amperes, the unit the fit is judged in. Then
``kt = 1/(eta kr p1)``, ``b = p2/p1``, ``c = p3/p1``.

Choices, stated once:

* ``qddot`` comes from the logged ``qdot``: a zero-phase 4th-order
  Butterworth low-pass (``scipy.signal.sosfiltfilt``, cut-off
  ``cutoff_hz``, default 10 Hz) on ``qdot``, then central differences
  (``numpy.gradient``). A log with uneven time stamps (a recorder off the
  controller's clock) is first interpolated linearly onto an even grid of
  its mean rate, filtered and differenced there, and interpolated back. The
  filtered ``qdot`` is used everywhere (RNEA, friction terms).
* Samples of a joint with ``|qdot| < min_speed`` (default 0.01 rad/s) are
  left out of that joint's fit: at rest the static friction holds any
  current between ``-c`` and ``c``, so ``sgn(qdot)`` says nothing there. The
  first and last cut-off period of each log is left out too (filter edges).
* The offset ``i0`` is not fitted by default, because the drive model has
  no offset: the fitted ``kt``, ``b``, ``c`` are then exactly the numbers
  the energy model uses. ``offset=True`` fits it (a current sensor offset,
  an unmodelled constant torque); it is reported and written to the
  sidecar's ``[meta]`` table, never into the drive.

Log formats (:func:`read_log`), delimiter auto-detected (comma, semicolon,
tab or spaces):

* a UR RTDE recorder CSV: ``timestamp``, ``actual_q_<k>``,
  ``actual_qd_<k>``, ``actual_current_<k>`` (and optionally
  ``target_current_<k>``), ``k = 0, 1, ...`` mapped to the robot's joints in
  order;
* a generic CSV: ``t``, ``q_<joint>``, ``v_<joint>``, ``i_<joint>`` (and
  optionally ``i_target_<joint>``), mapped by joint name.
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..exceptions import InvalidInputError
from ..model.drives import FIELDS, Drive
from .electrical import DriveArrays, motor_current

if TYPE_CHECKING:
    from ..model.robot import Robot

MIN_SAMPLES = 30
"""Fewest rows a log may have."""
MIN_MOVING = 20
"""Fewest samples, per joint, faster than ``min_speed`` (the fit has 3 or 4 unknowns)."""
MIN_SPEED = 0.01
"""Default speed [rad/s] below which a sample is left out of the joint's fit."""
CUTOFF_HZ = 10.0
"""Default cut-off [Hz] of the zero-phase low-pass on ``qdot``."""
FILTER_ORDER = 4
"""Order of the Butterworth low-pass (applied forward and backward)."""
WEAK_TORQUE_SHARE = 0.3
"""Below this :attr:`JointFit.torque_share`, ``kt`` is reported as weakly determined."""
IDENTIFIED = ("torque_constant", "viscous_friction", "coulomb_friction")
"""The drive fields that :func:`identify_drives` fits."""
_RTDE_TIME = "timestamp"


class LogError(InvalidInputError):
    """A motion log cannot be used: a missing column, bad numbers, too short..."""


@dataclass(frozen=True)
class MotionLog:
    """Measured joint positions, speeds and motor currents of a robot.

    Attributes:
        name: Where the log came from (its path as given), for messages.
        format: ``"rtde"``, ``"generic"`` or ``"arrays"``.
        joint_names: The robot joints of the columns, in order.
        t: Time stamps in [s], strictly increasing, shape ``(n,)``.
        q: Joint positions in [rad], shape ``(n, n_joints)``.
        v: Joint speeds in [rad/s], same shape.
        current: Measured motor currents in [A], same shape.
        target_current: The controller's own current set-point in [A] where
            the log has it, else ``None``.
    """

    name: str
    format: str
    joint_names: tuple[str, ...]
    t: np.ndarray = field(repr=False)
    q: np.ndarray = field(repr=False)
    v: np.ndarray = field(repr=False)
    current: np.ndarray = field(repr=False)
    target_current: np.ndarray | None = field(default=None, repr=False)

    @property
    def n_samples(self) -> int:
        """Number of rows."""
        return len(self.t)


def log_from_arrays(
    t: Any,
    q: Any,
    v: Any,
    current: Any,
    joint_names: Sequence[str],
    target_current: Any = None,
    name: str = "arrays",
    fmt: str = "arrays",
) -> MotionLog:
    """A :class:`MotionLog` from arrays, checked.

    Raises:
        LogError: Wrong shapes, NaN or infinite values, fewer than
            :data:`MIN_SAMPLES` rows, time stamps not strictly increasing.
    """
    names = tuple(joint_names)
    arr = {}
    for what, x in (("t", t), ("q", q), ("v", v), ("current", current)):
        try:
            arr[what] = np.asarray(x, dtype=float)
        except (TypeError, ValueError):
            raise LogError(f"{name}: {what} must be an array of numbers") from None
    n = arr["t"].shape[0] if arr["t"].ndim == 1 else -1
    if n < 0:
        raise LogError(f"{name}: the time column must be one-dimensional")
    for what in ("q", "v", "current"):
        if arr[what].shape != (n, len(names)):
            raise LogError(
                f"{name}: {what} must have shape ({n}, {len(names)}), got {arr[what].shape}"
            )
    try:
        tc = None if target_current is None else np.asarray(target_current, dtype=float)
    except (TypeError, ValueError):
        raise LogError(f"{name}: target_current must be an array of numbers") from None
    if tc is not None and tc.shape != (n, len(names)):
        raise LogError(f"{name}: target_current must have shape ({n}, {len(names)})")
    if n < MIN_SAMPLES:
        raise LogError(
            f"{name}: too few samples ({n}); identification needs at least {MIN_SAMPLES}"
        )
    for what, x in (*arr.items(), ("target_current", tc)):
        if x is None:
            continue
        bad = ~np.isfinite(x)
        if bad.any():
            row = int(np.nonzero(bad.any(axis=-1) if x.ndim == 2 else bad)[0][0])
            col = f" of joint {names[int(np.nonzero(bad[row])[0][0])]!r}" if x.ndim == 2 else ""
            raise LogError(f"{name}: {what}{col} is NaN or infinite in sample {row}")
    steps = np.diff(arr["t"])
    if np.any(steps <= 0):
        k = int(np.nonzero(steps <= 0)[0][0])
        raise LogError(
            f"{name}: time is not strictly increasing at sample {k + 1} "
            f"({arr['t'][k]:.6g} s, then {arr['t'][k + 1]:.6g} s)"
        )
    return MotionLog(name, fmt, names, arr["t"], arr["q"], arr["v"], arr["current"], tc)


def _read_rows(path: Path, name: str) -> tuple[list[str], list[list[str]]]:
    """Header and rows of a delimited text file (comma, semicolon, tab or spaces)."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise LogError(f"log not found: {name}") from None
    except (OSError, UnicodeDecodeError) as err:
        raise LogError(f"cannot read log {name}: {err}") from None
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise LogError(f"{name}: the log is empty")
    first = lines[0]
    delim = next((d for d in (",", ";", "\t") if d in first), None)
    if delim is None:
        rows = [ln.split() for ln in lines]
    else:
        rows = [[c.strip() for c in r] for r in csv.reader(lines, delimiter=delim)]
    return rows[0], rows[1:]


def _numbers(rows: list[list[str]], width: int, name: str) -> np.ndarray:
    """The rows as a float array; :class:`LogError` naming a short row or a bad number."""
    out = np.empty((len(rows), width))
    for k, row in enumerate(rows):
        if len(row) != width:
            raise LogError(f"{name}: row {k + 2} has {len(row)} values, the header {width}")
        try:
            out[k] = [float(c) for c in row]
        except ValueError:
            bad = next(c for c in row if not _is_float(c))
            raise LogError(f"{name}: row {k + 2}: {bad!r} is not a number") from None
    return out


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_log(path: str | os.PathLike[str], robot: Robot) -> MotionLog:
    """Read a UR RTDE recorder CSV or a generic CSV for ``robot`` (see the module doc).

    Raises:
        LogError: Missing file or columns (named), a row of the wrong
            length, a value that is not a number, NaN, too few samples, time
            not strictly increasing.
    """
    name = os.fspath(path)
    header, rows = _read_rows(Path(path), name)
    if all(_is_float(h) for h in header):
        raise LogError(
            f"{name}: the first line is numbers, not a header; the log needs a header line "
            "(timestamp actual_q_0 ... for a UR RTDE log, or t,q_<joint>,v_<joint>,i_<joint>)"
        )
    col = {h: k for k, h in enumerate(header)}
    joints = robot.joint_names
    if _RTDE_TIME in col or any(h.startswith("actual_q_") for h in header):
        fmt = "rtde"
        time_col = _RTDE_TIME
        keys = {"q": "actual_q_{}", "v": "actual_qd_{}", "current": "actual_current_{}"}
        target = "target_current_{}"
        labels = [str(k) for k in range(len(joints))]
        extra = sorted(
            {int(m.group(1)) for h in header if (m := re.fullmatch(r"actual_q_(\d+)", h))}
            - set(range(len(joints)))
        )
        if extra:
            raise LogError(
                f"{name}: the log has joints up to actual_q_{max(extra)}, "
                f"the robot {len(joints)} ({', '.join(joints)})"
            )
    else:
        fmt = "generic"
        time_col = "t"
        keys = {"q": "q_{}", "v": "v_{}", "current": "i_{}"}
        target = "i_target_{}"
        labels = list(joints)
    needed = [time_col] + [k.format(j) for k in keys.values() for j in labels]
    missing = [c for c in needed if c not in col]
    if missing:
        shown = ", ".join(missing[:8]) + (
            f" (and {len(missing) - 8} more)" if len(missing) > 8 else ""
        )
        how = (
            "a UR RTDE log needs timestamp, actual_q_<k>, actual_qd_<k>, actual_current_<k>"
            if fmt == "rtde"
            else "a generic log needs t, q_<joint>, v_<joint>, i_<joint> for each robot joint"
        )
        raise LogError(f"{name}: missing column(s) {shown}; {how}")
    data = _numbers(rows, len(header), name)

    def cols(pattern: str) -> np.ndarray:
        return data[:, [col[pattern.format(j)] for j in labels]]

    has_target = all(target.format(j) in col for j in labels)
    return log_from_arrays(
        data[:, col[time_col]], cols(keys["q"]), cols(keys["v"]), cols(keys["current"]),
        joints, cols(target) if has_target else None, name, fmt,
    )  # fmt: skip


def as_logs(robot: Robot, log: Any) -> tuple[MotionLog, ...]:
    """One or several logs (paths or :class:`MotionLog`) as a tuple of logs."""
    items = [log] if isinstance(log, (str, os.PathLike, MotionLog)) else list(log)
    if not items:
        raise LogError("no log given")
    out = []
    for item in items:
        lg = item if isinstance(item, MotionLog) else read_log(item, robot)
        if lg.joint_names != tuple(robot.joint_names):
            raise LogError(
                f"{lg.name}: its joints {', '.join(lg.joint_names)} are not the robot's "
                f"{', '.join(robot.joint_names)}"
            )
        out.append(lg)
    return tuple(out)


@dataclass(frozen=True)
class JointStates:
    """Filtered speeds, estimated accelerations and rigid-body torques of one log."""

    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray
    edge: np.ndarray  # bool (n,): within one cut-off period of either end


def joint_states(robot: Robot, log: MotionLog, cutoff_hz: float = CUTOFF_HZ) -> JointStates:
    """``qdot`` low-passed (zero phase), ``qddot`` from its differences, and RNEA torques.

    Raises:
        LogError: ``cutoff_hz`` not below the log's Nyquist frequency.
    """
    from scipy.signal import butter, sosfiltfilt

    if not (isinstance(cutoff_hz, (int, float)) and math.isfinite(cutoff_hz) and cutoff_hz > 0):
        raise InvalidInputError(f"cutoff_hz must be a finite frequency > 0 Hz, got {cutoff_hz!r}")
    n = log.n_samples
    fs = (n - 1) / float(log.t[-1] - log.t[0])  # the mean rate, of the even grid below
    if cutoff_hz >= 0.5 * fs:
        raise LogError(
            f"{log.name}: the cut-off {cutoff_hz:g} Hz is not below the log's Nyquist "
            f"frequency {0.5 * fs:.4g} Hz (median sample rate {fs:.4g} Hz)"
        )
    sos = butter(FILTER_ORDER, cutoff_hz / (0.5 * fs), output="sos")
    grid = np.linspace(log.t[0], log.t[-1], n)
    even = np.allclose(log.t, grid, rtol=0.0, atol=1e-9 / fs)
    v_even = log.v if even else _resample(log.t, log.v, grid)
    v_even = sosfiltfilt(sos, v_even, axis=0)
    a_even = np.gradient(v_even, grid, axis=0)
    v, a = (v_even, a_even) if even else (_resample(grid, x, log.t) for x in (v_even, a_even))
    tau = robot.inverse_dynamics(log.q, v, a)
    n_edge = max(2, int(math.ceil(fs / cutoff_hz)))
    edge = np.zeros(n, dtype=bool)
    edge[:n_edge] = True
    edge[-n_edge:] = True
    return JointStates(v, a, tau, edge)


def _resample(t: np.ndarray, x: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Columns of ``x`` sampled at ``t``, linearly interpolated at ``at``."""
    return np.column_stack([np.interp(at, t, x[:, j]) for j in range(x.shape[1])])


@dataclass(frozen=True)
class JointFit:
    """The identified drive constants of one joint.

    Attributes:
        joint: Joint name.
        torque_constant: ``kt`` in [N m/A] (with the drive's ``kr`` and ``eta``).
        viscous_friction: ``b`` in [N m s/rad], joint side.
        coulomb_friction: ``c`` in [N m], joint side.
        offset: Fitted current offset ``i0`` in [A]; ``None`` when not fitted.
        n_samples: Samples the fit used (``|qdot| >= min_speed``, off the edges).
        rms_residual: RMS of measured minus fitted current over those, in [A].
        r2: Coefficient of determination of the fit over those samples.
        torque_share: RMS of the rigid-body part of the fitted current
            (``tau / (eta kr kt)``) over the RMS of the fitted current. Where
            it is small (below :data:`WEAK_TORQUE_SHARE`), friction explains
            the current and ``kt`` rests on little: the current predictions
            hold, but ``kt`` (and ``b``, ``c`` in N m, which scale with it)
            follow whatever the URDF's and rotors' inertias are.
    """

    joint: str
    torque_constant: float
    viscous_friction: float
    coulomb_friction: float
    offset: float | None
    n_samples: int
    rms_residual: float
    r2: float
    torque_share: float

    @property
    def weak_torque_constant(self) -> bool:
        """Whether ``kt`` rests on little (``torque_share < WEAK_TORQUE_SHARE``)."""
        return self.torque_share < WEAK_TORQUE_SHARE


@dataclass(frozen=True)
class Identification:
    """The result of :func:`identify_drives`.

    Attributes:
        fits: The :class:`JointFit` of each identified joint, by name.
        logs: The logs it was fitted on.
        time: Concatenated time in [s], each log starting where the
            previous ended, shape ``(n,)`` (for plots).
        current: Measured currents, shape ``(n, n_joints)``.
        predicted: Fitted currents (offset included), same shape; columns
            of joints not identified are NaN.
        used: Which samples each joint's fit used, same shape (bool).
        options: ``min_speed``, ``cutoff_hz``, ``offset``.
    """

    fits: Mapping[str, JointFit]
    logs: tuple[MotionLog, ...]
    time: np.ndarray = field(repr=False)
    current: np.ndarray = field(repr=False)
    predicted: np.ndarray = field(repr=False)
    used: np.ndarray = field(repr=False)
    options: Mapping[str, Any] = field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        """Rows of all logs together."""
        return len(self.time)

    def source(self, joint: str) -> str:
        """The ``sources`` text of an identified value of ``joint``."""
        fit = self.fits[joint]
        names = ", ".join(lg.name for lg in self.logs)
        return (
            f"identified from {names} ({fit.n_samples} samples, "
            f"RMS residual {fit.rms_residual:.3g} A)"
        )

    def drives(self, robot: Robot) -> dict[str, Drive]:
        """``robot``'s drives with the identified fields replaced (sources included).

        Where the drive's back-EMF constant was left to equal ``kt``, it is
        kept at the old ``kt``: a current log does not measure it. A
        sigmoid friction term (the fit has none) is set to 0.
        """
        out = dict(robot.drives)
        for joint, fit in self.fits.items():
            old = robot.drives[joint]
            values = {k: getattr(old, k) for k in FIELDS}
            sources = dict(old.sources)
            if old.back_emf_constant is None:
                values["back_emf_constant"] = old.torque_constant
                sources["back_emf_constant"] = (
                    "torque_constant before identification "
                    f"({old.source('torque_constant') or 'not recorded'}); "
                    "a current log does not measure the back-EMF"
                )
            for name in IDENTIFIED:
                values[name] = getattr(fit, name)
                sources[name] = self.source(joint)
            if old.sigmoid_friction:  # the fit has no sigmoid term: it would count twice
                values["sigmoid_friction"] = 0.0
                sources["sigmoid_friction"] = f"{self.source(joint)}; the fit has no sigmoid term"
            out[joint] = Drive(**values, sources=sources)
        return out


def _fit_joint(
    joint: str, cur: np.ndarray, tau: np.ndarray, v: np.ndarray, kr_eta: float, offset: bool
) -> tuple[JointFit, np.ndarray]:
    """Least squares of one joint; the fit and its coefficients ``(p1, p2, p3[, i0])``."""
    cols = [tau, v, np.sign(v)] + ([np.ones_like(v)] if offset else [])
    A = np.column_stack(cols)
    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0] = 1.0
    sv = np.linalg.svd(A / scale, compute_uv=False)
    what = "torque, speed, direction" + (" and offset" if offset else "")
    if sv[-1] < 1e-8 * sv[0]:
        raise LogError(
            f"joint {joint!r}: the log does not tell the {what} terms apart "
            "(e.g. it moves in one direction only, or its torque does not vary); "
            "use a log where it moves both ways at varying speed"
        )
    p, *_ = np.linalg.lstsq(A / scale, cur, rcond=None)
    p = p / scale
    if not p[0] > 0:
        raise LogError(
            f"joint {joint!r}: the fitted current per torque is {p[0]:.3g} A/(N m), not > 0 "
            "(does the current's sign follow the torque's? is the joint order right?)"
        )
    fitted = A @ p
    res = cur - fitted
    ss_tot = float(np.sum((cur - cur.mean()) ** 2))
    rms = float(np.sqrt(np.mean(res**2)))
    r2 = 1.0 - float(np.sum(res**2)) / ss_tot if ss_tot > 0 else float("nan")
    share = float(np.sqrt(np.mean((p[0] * tau) ** 2) / max(np.mean(fitted**2), 1e-300)))
    fit = JointFit(
        joint, 1.0 / (kr_eta * p[0]), p[1] / p[0], p[2] / p[0],
        float(p[3]) if offset else None, len(cur), rms, r2, share,
    )  # fmt: skip
    return fit, p


def identify_drives(
    robot: Robot,
    log: Any,
    *,
    joints: Sequence[str] | None = None,
    min_speed: float = MIN_SPEED,
    cutoff_hz: float = CUTOFF_HZ,
    offset: bool = False,
) -> Identification:
    """Fit ``torque_constant``, ``viscous_friction`` and ``coulomb_friction`` per joint.

    See the module docstring for the model, the filter and the choices.

    Args:
        robot: The robot, with drives giving each joint's ``gear_ratio`` and
            ``efficiency`` (kept) and rotor inertia (in the RNEA).
        log: A log path, a :class:`MotionLog`, or a sequence of them (fitted
            together; each is filtered on its own).
        joints: The joints to identify (default all); the others keep their drives.
        min_speed: Samples slower than this [rad/s] are left out of a joint's fit.
        cutoff_hz: Cut-off [Hz] of the zero-phase low-pass on ``qdot``.
        offset: Also fit a constant current offset (reported, not in the drive).

    Returns:
        The :class:`Identification` (its :meth:`Identification.drives` are
        the new drives).

    Raises:
        LogError: A bad log (see :func:`read_log`), a joint that never moves
            faster than ``min_speed``, a log that does not excite the terms
            apart, a fit whose current per torque is not positive.
        UnknownJointError: A name in ``joints`` the robot does not have.
    """
    if not (isinstance(min_speed, (int, float)) and math.isfinite(min_speed) and min_speed >= 0):
        raise InvalidInputError(f"min_speed must be a finite speed >= 0 rad/s, got {min_speed!r}")
    logs = as_logs(robot, log)
    names = list(robot.joint_names)
    chosen = names if joints is None else [names[robot.joint_index(j)] for j in joints]
    if not chosen:
        raise InvalidInputError("no joint to identify")
    states = [joint_states(robot, lg, cutoff_hz) for lg in logs]
    t_parts, start = [], 0.0
    for lg in logs:
        t_parts.append(lg.t - lg.t[0] + start)
        start = t_parts[-1][-1] + float(np.median(np.diff(lg.t)))
    cur = np.concatenate([lg.current for lg in logs])
    tau = np.concatenate([s.tau for s in states])
    v = np.concatenate([s.v for s in states])
    edge = np.concatenate([s.edge for s in states])
    predicted = np.full(cur.shape, np.nan)
    used = np.zeros(cur.shape, dtype=bool)
    fits: dict[str, JointFit] = {}
    for joint in chosen:
        j = names.index(joint)
        mask = (np.abs(v[:, j]) >= min_speed) & ~edge
        if mask.sum() < MIN_MOVING:
            where = ", ".join(lg.name for lg in logs)
            raise LogError(
                f"{where}: joint {joint!r} never moves (faster than {min_speed:g} rad/s in "
                f"{int(mask.sum())} samples, {MIN_MOVING} needed; largest |qdot| "
                f"{float(np.max(np.abs(v[:, j]))):.3g} rad/s); identify it from a log where "
                "it moves, or leave it out of the joints to identify"
            )
        d = robot.drives[joint]
        fit, p = _fit_joint(
            joint, cur[mask, j], tau[mask, j], v[mask, j], d.gear_ratio * d.efficiency, offset
        )
        fits[joint] = fit
        vj = at_rest_zero(v[:, j], min_speed)
        cols = [tau[:, j], vj, np.sign(vj)] + ([np.ones(len(v))] if offset else [])
        predicted[:, j] = np.column_stack(cols) @ p
        used[:, j] = mask
    options = {"min_speed": float(min_speed), "cutoff_hz": float(cutoff_hz), "offset": offset}
    return Identification(fits, logs, np.concatenate(t_parts), cur, predicted, used, options)


def predict_currents(
    robot: Robot, log: Any, cutoff_hz: float = CUTOFF_HZ, min_speed: float = MIN_SPEED
) -> np.ndarray:
    """Motor currents [A] the drive model predicts for a log, shape ``(n, n_joints)``.

    ``i = (tau + b qdot + c sgn(qdot)) / (eta kr kt)`` with ``robot``'s
    drives, ``tau`` by RNEA from the log's ``q``, filtered ``qdot`` and
    ``qddot`` as in :func:`identify_drives` (several logs: rows concatenated).
    A speed below ``min_speed`` counts as rest in the friction terms (no
    friction): a logged speed at rest is noise, and its sign would switch
    the whole Coulomb current on.
    """
    parts = []
    for lg in as_logs(robot, log):
        s = joint_states(robot, lg, cutoff_hz)
        parts.append(drive_current(robot, s.tau, at_rest_zero(s.v, min_speed)))
    return np.concatenate(parts)


def at_rest_zero(v: np.ndarray, min_speed: float) -> np.ndarray:
    """``v`` with the speeds below ``min_speed`` set to 0 (rest, for the friction terms)."""
    return np.where(np.abs(v) < min_speed, 0.0, v)


def drive_current(robot: Robot, tau: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The drive model's current [A] for rigid-body ``tau`` at speed ``v``, joints on the last axis.

    :func:`ptpopt.energy.electrical.motor_current` (the paper's gearbox,
    friction included) with ``robot``'s drives.
    """
    return motor_current(tau.T, v.T, DriveArrays.of(robot)).T


# --------------------------------------------------------------------------
# sidecar output

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _key(name: str) -> str:
    return name if _BARE_KEY.fullmatch(name) else json.dumps(name)


def _value(x: Any) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, (int, float)):
        return repr(float(x))
    if isinstance(x, (list, tuple)):
        return "[" + ", ".join(_value(e) for e in x) + "]"
    return json.dumps(str(x), ensure_ascii=False)


def sidecar_text(robot: Robot, ident: Identification) -> str:
    """The TOML drive sidecar of ``robot`` with the identified drives.

    Every drive of the robot is written in full (each value with its
    source), so the file alone describes the drives; the fit of each
    identified joint is kept in ``[meta.identify.fit.<joint>]``.
    """
    drives = ident.drives(robot)
    lines = [
        f"# Drive data of {robot.name}: {', '.join(IDENTIFIED)} identified by",
        "# `ptpopt identify` (least squares on measured currents, see docs/guide/identify.md).",
        "",
        "[meta]",
        f"robot = {_value(robot.name)}",
        f"identified_from = {_value([lg.name for lg in ident.logs])}",
        "",
        "[meta.identify]",
        *(f"{k} = {_value(v)}" for k, v in ident.options.items()),
    ]
    for joint, fit in ident.fits.items():
        lines += ["", f"[meta.identify.fit.{_key(joint)}]"]
        lines += [f"n_samples = {fit.n_samples}", f"rms_residual = {_value(fit.rms_residual)}"]
        lines += [f"r2 = {_value(fit.r2)}", f"torque_share = {_value(fit.torque_share)}"]
        if fit.offset is not None:
            lines.append(f"offset_current = {_value(fit.offset)}  # [A], not part of the drive")
    for joint in robot.joint_names:
        d = drives[joint]
        table = {
            k: getattr(d, k)
            for k in FIELDS
            if getattr(d, k) is not None
            and not (k.startswith("sigmoid_") and not d.sigmoid_friction)  # unused, as drive_rows
        }
        lines += ["", f"[drives.{_key(joint)}]"]
        lines += [f"{k} = {_value(v)}" for k, v in table.items()]
        lines += ["", f"[drives.{_key(joint)}.sources]"]
        lines += [f"{k} = {_value(d.source(k))}" for k in table if d.source(k)]
    return "\n".join(lines) + "\n"
