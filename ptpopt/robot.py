"""The robot model: a URDF serial arm with its drives, dynamics by Pinocchio.

:func:`load_robot` reads a URDF (a path or a bundled name), reads the drive
data (see :mod:`ptpopt.drives`), and builds a Pinocchio model in which every
motor rotor is a body of its own:

* the rotor of joint ``j`` sits on the *parent* link of ``j``, coaxial with
  ``j``, and turns at ``kr`` times the joint speed (a URDF mimic joint with
  multiplier ``kr``, built with ``mimic=True``);
* it has only its axial inertia ``Im`` (motor data sheets give no other).

This reproduces the paper's inertia matrix (eqs. 4-6) exactly, including the
terms ``Im2`` in ``m11`` and ``kr2 Im2`` in ``m12`` that come from motor 2
riding on link 1. ``rotor_model="armature"`` instead adds only the reflected
inertia ``kr^2 Im`` to the diagonal (Pinocchio's ``model.armature``), the
usual approximation; it misses exactly those coupling terms, which for the
paper's arm is ``Im2 = 6e-7`` kg m^2 in ``m11`` and ``kr2 Im2 = 7.2e-5``
kg m^2 in ``m12`` (about 0.02 % of ``m12``).

Rotor links and mimic joints are generated from the drive data; the user
never writes them. Continuous joints are treated as revolute joints without
position limits, so that ``q`` has one coordinate per joint.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import math
import os
import sys
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import pinocchio as pin
from lxml import etree

from .drives import NAMESPACE, Drive, drive_from_mapping, read_sidecar
from .exceptions import (
    DriveError,
    InvalidInputError,
    JointLimitViolation,
    UnknownJointError,
    URDFError,
)

STANDARD_GRAVITY = 9.81
"""Magnitude of gravity in [m/s^2] used by ``gravity=True``."""

ROTOR_SUFFIX = "__ptpopt_rotor"
PARALLEL_MIN_BATCH = 4096
"""Batches smaller than this run RNEA on one thread (waking a team costs more)."""
ACTUATED_TYPES = ("revolute", "continuous", "prismatic")


def robots_dir() -> Path:
    """Folder of the bundled robot files (URDFs and drive sidecars)."""
    here = Path(__file__).resolve().parent
    for candidate in (here / "_robots", here.parent / "robots"):
        if candidate.is_dir():
            return candidate
    raise URDFError("the bundled robots folder is missing from this install")


def bundled_robots() -> dict[str, Path]:
    """Names of the bundled robots and their URDF files.

    Robots whose URDF is in ptpopt's ``robots/`` folder (``planar_2r``), then
    the example-robot-data arms of :mod:`ptpopt.arms` (``ur5``, ``panda``...).
    """
    from .arms import _REGISTRY, example_robot_data_dir

    out = {p.stem: p for p in sorted(robots_dir().glob("*.urdf"))}
    try:
        erd = example_robot_data_dir()
    except URDFError:  # pragma: no cover - example-robot-data is a dependency
        return out
    for name, entry in _REGISTRY.items():
        out[name] = erd / entry[0]
    return out


@dataclass(frozen=True, eq=False)
class Robot:
    """A serial arm with drives; dynamics by Pinocchio.

    Do not build directly; use :func:`load_robot`.

    Attributes:
        name: Robot name (URDF ``<robot name>``).
        joint_names: The actuated joints, base to tip (Pinocchio order).
        drives: Drive of each actuated joint, by joint name.
        velocity_limit: Joint-side speed limits in [rad/s] ([m/s] for
            prismatic joints), read-only, shape ``(n_joints,)``.
        lower: Lower position limits in [rad] (``-inf`` for continuous joints).
        upper: Upper position limits in [rad] (``+inf`` for continuous joints).
        gravity: Gravity vector in the base frame in [m/s^2].
        rotor_model: ``"exact"`` (rotor bodies) or ``"armature"``.
        model: The Pinocchio model (rotors included).
        source: Path of the URDF, or ``None`` when loaded from a string.
        end_effector: Name of the link whose path is reported.
        locked: Joints locked at a fixed value, with that value.
        plane: For planar arms, the two base-frame axes (0=x, 1=y, 2=z) of
            the arm's plane; ``None`` otherwise.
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
        return pin.ModelPool(self.model, _n_threads())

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
        C++ (``rneaInParallel``) for all samples. No validation.
        """
        n = q.shape[1]
        out = np.empty((self.n_joints, n), order="F")
        if n == 0:
            return out
        pin.rneaInParallel(
            _n_threads() if n >= PARALLEL_MIN_BATCH else 1,
            self._pool,
            np.asfortranarray(q),
            np.asfortranarray(v),
            np.asfortranarray(a),
            out,
        )
        return out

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
        if self.locked:
            locked = ", ".join(f"{k}={v:g}" for k, v in self.locked.items())
            lines.append(f"locked joints: {locked}")
        return "\n".join(lines)


def _n_threads() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _num(x: Any) -> str:
    return repr(float(x))


@contextlib.contextmanager
def _captured_stderr() -> Iterator[list[str]]:
    """Capture what C++ code writes to file descriptor 2 (urdfdom's errors)."""
    out: list[str] = []
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, ValueError, OSError):  # pragma: no cover
        yield out
        return
    sys.stderr.flush()
    saved = os.dup(fd)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), fd)
        try:
            yield out
        finally:
            os.dup2(saved, fd)
            os.close(saved)
            tmp.seek(0)
            out.append(tmp.read().decode("utf-8", "replace"))


def _readonly(x: Any) -> np.ndarray:
    arr = np.array(x, dtype=float)
    arr.setflags(write=False)
    return arr


def load_robot(
    name_or_path: str | os.PathLike[str],
    *,
    gravity: bool | Sequence[float] = True,
    drives: str | os.PathLike[str] | Mapping[str, Drive | Mapping[str, Any]] | None = None,
    default_drive: Drive | Mapping[str, Any] | None = None,
    rotor_model: str = "exact",
    lock: Mapping[str, float] | None = None,
) -> Robot:
    """Load a serial arm from a URDF file or a bundled name.

    Args:
        name_or_path: A bundled robot name (see :func:`bundled_robots`, e.g.
            ``"planar_2r"``) or the path of a URDF file.
        gravity: ``True`` for ``[0, 0, -9.81]`` m/s^2 in the base frame,
            ``False`` for none, or an explicit 3-vector in [m/s^2] for arms
            mounted other ways.
        drives: Drive data that overrides what the URDF holds: the path of a
            TOML sidecar file (see :mod:`ptpopt.drives`) or a mapping from
            joint name to :class:`Drive` or to a mapping of drive fields.
            For a bundled name, its bundled sidecar is used when this is
            ``None``.
        default_drive: Opt-in fallback for actuated joints with no drive data.
            Without it (and without a ``[defaults]`` table in the sidecar) a
            joint with no drive data is an error.
        rotor_model: ``"exact"`` (rotor bodies, the paper's model) or
            ``"armature"`` (reflected inertia on the diagonal only).
        lock: Actuated joints to lock at a fixed position in [rad], e.g.
            grippers. Locked joints become fixed joints, are not part of
            ``joint_names``, and carry no rotor model.

    Returns:
        The :class:`Robot`.

    Raises:
        URDFError: File not found, malformed XML, not a serial chain, a
            Pinocchio failure.
        DriveError: Missing or non-physical drive data.
        UnknownJointError: ``drives`` or ``lock`` names a joint the URDF
            does not have.
        InvalidInputError: Bad ``gravity`` or ``rotor_model``.
    """
    if rotor_model not in ("exact", "armature"):
        raise InvalidInputError(f"rotor_model must be 'exact' or 'armature', got {rotor_model!r}")
    path, sidecar, default_lock, name = _resolve(name_or_path)
    if drives is None:
        drives = sidecar
    if lock is None:
        lock = default_lock
    try:
        tree = etree.parse(str(path), etree.XMLParser(remove_comments=True))
    except OSError as err:
        raise URDFError(f"cannot read file: {err}", str(path)) from None
    except etree.XMLSyntaxError as err:
        raise URDFError(f"malformed XML: {err}", str(path)) from None
    root = tree.getroot()
    if root.tag != "robot":
        raise URDFError(f"root element is <{root.tag}>, expected <robot>", str(path))
    robot = _build(root, str(path), path, gravity, drives, default_drive, rotor_model, lock)
    if name is not None:
        robot = dataclasses.replace(robot, name=name)
    return robot


def _resolve(
    name_or_path: str | os.PathLike[str],
) -> tuple[Path, Path | None, Mapping[str, float] | None, str | None]:
    """URDF path, default sidecar, default locks and name of a robot argument."""
    from .arms import arm_spec

    text = os.fspath(name_or_path)
    local = robots_dir() / f"{text}.urdf"
    if os.sep not in text and local.is_file():
        sidecar = local.with_suffix("").with_suffix(".drives.toml")
        return local, sidecar if sidecar.is_file() else None, None, None
    spec = arm_spec(text) if os.sep not in text else None
    if spec is not None:
        return spec.urdf, spec.sidecar, dict(spec.lock), spec.name
    path = Path(text)
    bundled = bundled_robots()
    if path.is_file():
        return path, None, None, None
    if path.suffix.lower() in (".urdf", ".xml") or os.sep in text:
        raise URDFError("file not found", text)
    raise URDFError(
        f"{text!r} is neither a URDF file nor a bundled robot; bundled: {', '.join(bundled)}"
    )


def _float_attr(el: Any, attr: str, default: float, where: str) -> float:
    raw = el.get(attr)
    if raw is None:
        return default
    try:
        return float(raw)
    except ValueError:
        raise URDFError(f"{where}: attribute {attr}={raw!r} is not a number") from None


def _vec(el: Any, attr: str, default: str, where: str) -> np.ndarray:
    raw = el.get(attr, default) if el is not None else default
    try:
        out = np.array([float(x) for x in raw.split()])
    except ValueError:
        raise URDFError(f"{where}: {attr}={raw!r} is not a vector of 3 numbers") from None
    if out.shape != (3,):
        raise URDFError(f"{where}: {attr}={raw!r} is not a vector of 3 numbers")
    return out


def _build(
    root: Any,
    where: str,
    path: Path | None,
    gravity: Any,
    drives: Any,
    default_drive: Any,
    rotor_model: str,
    lock: Mapping[str, float] | None,
) -> Robot:
    root = copy.deepcopy(root)
    joints = {j.get("name"): j for j in root.findall("joint")}
    links = [link.get("name") for link in root.findall("link")]
    if not links:
        raise URDFError("no <link> elements", where)
    for kind, names in (("joint", [j.get("name") for j in root.findall("joint")]), ("link", links)):
        dup = sorted({n for n in names if names.count(n) > 1 and n is not None})
        if dup:
            raise URDFError(f"{kind} name(s) used twice: {', '.join(dup)}", where)
    for link in root.findall("link"):
        mass = link.find("inertial/mass")
        if mass is not None and _float_attr(mass, "value", 0.0, f"link {link.get('name')!r}") < 0:
            raise URDFError(f"link {link.get('name')!r} has a negative mass", where)
    parent_of: dict[str, str] = {}
    joint_of_child: dict[str, str] = {}
    for name, j in joints.items():
        if name is None:
            raise URDFError("a <joint> has no name", where)
        p, c = j.find("parent"), j.find("child")
        if p is None or c is None or p.get("link") is None or c.get("link") is None:
            raise URDFError(f"joint {name!r} lacks <parent link> or <child link>", where)
        child = c.get("link")
        if child in parent_of:
            raise URDFError(f"link {child!r} has two parent joints", where)
        for link in (p.get("link"), child):
            if link not in links:
                raise URDFError(f"joint {name!r} refers to unknown link {link!r}", where)
        parent_of[child] = p.get("link")
        joint_of_child[child] = name
    roots = [link for link in links if link not in parent_of]
    if len(roots) != 1:
        raise URDFError(f"expected one root link, found {roots}", where)

    def depth(link: str) -> int:
        d = 0
        while link in parent_of:
            link = parent_of[link]
            d += 1
            if d > len(links):
                raise URDFError("the kinematic tree has a loop", where)
        return d

    def ancestors(link: str) -> set[str]:
        out = set()
        while link in parent_of:
            out.add(joint_of_child[link])
            link = parent_of[link]
        return out

    lock = dict(lock or {})
    for name, value in lock.items():
        try:
            lock[name] = float(value)
        except (TypeError, ValueError):
            raise InvalidInputError(
                f"lock value of joint {name!r} is not a number: {value!r}"
            ) from None
        if not math.isfinite(lock[name]):
            raise InvalidInputError(f"lock value of joint {name!r} is not finite: {value!r}")
    all_actuated = [
        n for n, j in joints.items() if j.get("type") in ACTUATED_TYPES and j.find("mimic") is None
    ]
    for name in lock:
        if name not in all_actuated:
            raise UnknownJointError(name, all_actuated)
        lim = joints[name].find("limit")
        if joints[name].get("type") != "continuous" and lim is not None:
            lo = _float_attr(lim, "lower", -math.inf, f"joint {name!r}")
            hi = _float_attr(lim, "upper", math.inf, f"joint {name!r}")
            if not lo <= lock[name] <= hi:
                raise JointLimitViolation(name, lock[name], lo, hi, "lock")
    for name, j in joints.items():
        if j.get("type") not in ACTUATED_TYPES + ("fixed", "floating", "planar"):
            raise URDFError(f"joint {name!r} has unknown type {j.get('type')!r}", where)
        if j.get("type") in ("floating", "planar"):
            raise URDFError(
                f"joint {name!r} is {j.get('type')}: ptpopt handles fixed-base arms", where
            )
    actuated = [n for n in all_actuated if n not in lock]
    if not actuated:
        raise URDFError("no actuated (revolute, continuous, prismatic) joints", where)
    child_link = {n: joints[n].find("child").get("link") for n in actuated}
    actuated.sort(key=lambda n: depth(child_link[n]))
    for prev, nxt in zip(actuated, actuated[1:]):
        if prev not in ancestors(child_link[nxt]):
            raise URDFError(
                f"not a serial chain: actuated joints {prev!r} and {nxt!r} are on "
                "different branches (lock one of them with lock={...})",
                where,
            )

    # --- lock joints: turn them into fixed joints at the given position,
    # together with the joints that mimic them (e.g. a second finger)
    for name, value in lock.items():
        _freeze_joint(joints[name], float(value), where)
    for j in joints.values():
        m = j.find("mimic")
        if m is not None and m.get("joint") in lock:
            value = _float_attr(m, "multiplier", 1.0, where) * float(lock[m.get("joint")])
            value += _float_attr(m, "offset", 0.0, where)
            j.remove(m)
            _freeze_joint(j, value, where)

    # --- drive data: transmission < URDF extension < sidecar / mapping
    raw: dict[str, dict[str, Any]] = {n: {} for n in actuated}
    for tr in root.findall("transmission"):
        for tj in tr.findall("joint"):
            jname = tj.get("name")
            reds = tr.findall(".//mechanicalReduction")
            if jname in raw and reds:
                try:
                    raw[jname]["gear_ratio"] = float(reds[0].text)
                except (TypeError, ValueError):
                    raise URDFError(
                        f"transmission of joint {jname!r}: mechanicalReduction "
                        f"{reds[0].text!r} is not a number",
                        where,
                    ) from None
        root.remove(tr)
    for el in root.findall(f"{{{NAMESPACE}}}drive"):
        jname = el.get("joint")
        if jname is None:
            raise URDFError("a <ptpopt:drive> element has no joint attribute", where)
        if jname not in raw:
            if jname in lock:
                continue
            raise UnknownJointError(jname, actuated)
        raw[jname].update({k: v for k, v in el.attrib.items() if k != "joint"})
    for el in root:
        if isinstance(el.tag, str) and el.tag.startswith(f"{{{NAMESPACE}}}"):
            root.remove(el)

    defaults: dict[str, Any] = {}
    source = "the URDF"
    if isinstance(drives, (str, os.PathLike)):
        per_joint, defaults = read_sidecar(drives)
        source = f"{os.fspath(drives)}"
        for jname, values in per_joint.items():
            if jname not in raw:
                if jname in lock:
                    continue
                raise UnknownJointError(jname, actuated)
            raw[jname].update(values)
    elif drives is not None:
        source = "the drives mapping"
        for jname, value in drives.items():
            if jname not in raw:
                raise UnknownJointError(jname, actuated)
            if isinstance(value, Drive):
                raw[jname] = {
                    k: getattr(value, k)
                    for k in value.__dataclass_fields__
                    if getattr(value, k) is not None
                }
            else:
                raw[jname].update(value)
    if isinstance(default_drive, Drive):
        default_drive = {
            k: getattr(default_drive, k)
            for k in default_drive.__dataclass_fields__
            if getattr(default_drive, k) is not None
        }
    if default_drive is not None:
        defaults = {**defaults, **default_drive}

    drive_objs: dict[str, Drive] = {}
    for jname in actuated:
        values = raw[jname]
        if not values and not defaults:
            raise DriveError(
                "no drive data (add a <ptpopt:drive> element or a <transmission>, "
                "pass drives=<sidecar.toml>, or opt into default_drive=...)",
                jname,
            )
        drive_objs[jname] = drive_from_mapping(jname, {**defaults, **values}, source)

    # --- limits
    vlim, lower, upper = [], [], []
    for jname in actuated:
        j = joints[jname]
        lim = j.find("limit")
        d = drive_objs[jname]
        urdf_v = math.inf
        if lim is not None and lim.get("velocity") is not None:
            urdf_v = _float_attr(lim, "velocity", math.inf, f"joint {jname!r}")
            if urdf_v <= 0:  # some URDFs write 0 for "not specified"
                urdf_v = math.inf
        motor_v = d.motor_speed_limit / d.gear_ratio if d.motor_speed_limit else math.inf
        v = min(urdf_v, motor_v)
        if not (math.isfinite(v) and v > 0):
            raise DriveError(
                "no usable speed limit: give motor_speed_limit in the drive or "
                "<limit velocity> in the URDF",
                jname,
            )
        vlim.append(v)
        if j.get("type") == "continuous":
            lower.append(-math.inf)
            upper.append(math.inf)
        else:
            if lim is None or lim.get("lower") is None or lim.get("upper") is None:
                raise URDFError(f"joint {jname!r} has no <limit lower upper>", where)
            lo = _float_attr(lim, "lower", -math.inf, f"joint {jname!r}")
            hi = _float_attr(lim, "upper", math.inf, f"joint {jname!r}")
            if not lo <= hi:
                raise URDFError(f"joint {jname!r}: lower limit {lo} > upper {hi}", where)
            lower.append(lo)
            upper.append(hi)

    # --- continuous -> unlimited revolute; rotors as mimic bodies
    for jname in actuated:
        j = joints[jname]
        if j.get("type") == "continuous":
            j.set("type", "revolute")
            lim = j.find("limit")
            if lim is None:
                lim = etree.SubElement(j, "limit")
            lim.set("lower", "-1e10")
            lim.set("upper", "1e10")
            lim.set("effort", lim.get("effort", "1e10"))
            lim.set("velocity", lim.get("velocity", "1e10"))
    if rotor_model == "exact":
        for jname in actuated:
            if joints[jname].get("type") == "revolute":
                _add_rotor(root, joints[jname], drive_objs[jname], where)

    xml = etree.tostring(root, encoding="unicode")
    with _captured_stderr() as log:
        try:
            model = pin.buildModelFromXML(xml, mimic=True)
        except (RuntimeError, ValueError) as err:
            model, error = None, err
    if model is None:
        detail = (
            " ".join(
                line.strip() for line in log[0].splitlines() if line.strip().startswith("Error:")
            )
            .replace("Error:", "")
            .strip()
        )
        raise URDFError(f"Pinocchio cannot build a model: {detail or error}", where) from None
    names = [
        model.names[i]
        for i in range(1, model.njoints)
        if model.joints[i].nv == 1 and not model.names[i].endswith(ROTOR_SUFFIX)
    ]
    if sorted(names) != sorted(actuated) or model.nv != len(actuated):
        raise URDFError(
            f"Pinocchio built joints {names} (nv={model.nv}), expected {actuated}", where
        )
    order = [model.joints[model.getJointId(n)].idx_v for n in actuated]
    if order != list(range(len(actuated))):
        raise URDFError(f"unexpected joint ordering in Pinocchio: {order}", where)
    for k, jname in enumerate(actuated):
        d = drive_objs[jname]
        if rotor_model == "armature" or joints[jname].get("type") == "prismatic":
            model.armature[k] = d.reflected_inertia

    model.gravity.linear = _gravity_vector(gravity)
    ee = child_link[actuated[-1]]
    while True:
        kids = [joint_of_child[c] for c, p in parent_of.items() if p == ee]
        fixed = [k for k in kids if joints[k].get("type") == "fixed"]
        if len(kids) != 1 or len(fixed) != 1:
            break
        ee = joints[fixed[0]].find("child").get("link")

    return Robot(
        name=root.get("name", "robot"),
        joint_names=tuple(actuated),
        drives=MappingProxyType(drive_objs),
        velocity_limit=_readonly(vlim),
        lower=_readonly(lower),
        upper=_readonly(upper),
        gravity=_readonly(model.gravity.linear),
        rotor_model=rotor_model,
        model=model,
        source=path,
        end_effector=ee,
        locked=MappingProxyType({k: float(v) for k, v in lock.items()}),
        plane=_detect_plane(joints, actuated),
        urdf_xml=xml,
    )


def _gravity_vector(gravity: Any) -> np.ndarray:
    if gravity is True:
        return np.array([0.0, 0.0, -STANDARD_GRAVITY])
    if gravity is False or gravity is None:
        return np.zeros(3)
    try:
        g = np.asarray(gravity, dtype=float)
    except (TypeError, ValueError):
        g = np.zeros(0)
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise InvalidInputError(
            f"gravity must be True, False or a finite 3-vector, got {gravity!r}"
        )
    return g


def _detect_plane(joints: Mapping[str, Any], actuated: Sequence[str]) -> tuple[int, int] | None:
    """Axes of the plane of a planar arm: all revolute axes along one base axis.

    Only arms whose joints have no rotation in their origins and share one
    axis along x, y or z are recognised.
    """
    axes = set()
    for jname in actuated:
        j = joints[jname]
        if j.get("type") not in ("revolute", "continuous"):
            return None
        origin = j.find("origin")
        if origin is not None and np.any(_vec(origin, "rpy", "0 0 0", jname) != 0):
            return None
        axis = _vec(j.find("axis"), "xyz", "1 0 0", jname)
        nz = np.flatnonzero(np.abs(axis) > 1e-12)
        if len(nz) != 1:
            return None
        axes.add(int(nz[0]))
    if len(axes) != 1:
        return None
    normal = axes.pop()
    rest = [k for k in range(3) if k != normal]
    return (rest[0], rest[1])


def _add_rotor(root: Any, joint: Any, drive: Drive, where: str) -> None:
    """Append a rotor link on the joint's parent, coaxial, mimic x kr."""
    name = joint.get("name") + ROTOR_SUFFIX
    axis = _vec(joint.find("axis"), "xyz", "1 0 0", where)
    norm = float(np.linalg.norm(axis))
    if norm == 0:
        raise URDFError(f"joint {joint.get('name')!r} has a zero axis", where)
    axis = axis / norm
    inertia = drive.rotor_inertia * np.outer(axis, axis)
    link = etree.SubElement(root, "link", name=name)
    inertial = etree.SubElement(link, "inertial")
    etree.SubElement(inertial, "mass", value="0")
    etree.SubElement(
        inertial,
        "inertia",
        ixx=_num(inertia[0, 0]),
        iyy=_num(inertia[1, 1]),
        izz=_num(inertia[2, 2]),
        ixy=_num(inertia[0, 1]),
        ixz=_num(inertia[0, 2]),
        iyz=_num(inertia[1, 2]),
    )
    rj = etree.SubElement(root, "joint", name=name, type="revolute")
    etree.SubElement(rj, "parent", link=joint.find("parent").get("link"))
    etree.SubElement(rj, "child", link=name)
    origin = joint.find("origin")
    if origin is not None:
        rj.append(copy.deepcopy(origin))
    etree.SubElement(rj, "axis", xyz=" ".join(_num(x) for x in axis))
    etree.SubElement(rj, "limit", lower="-1e30", upper="1e30", effort="1e30", velocity="1e30")
    etree.SubElement(
        rj, "mimic", joint=joint.get("name"), multiplier=_num(drive.gear_ratio), offset="0"
    )


def _freeze_joint(joint: Any, value: float, where: str) -> None:
    """Turn a joint into a fixed joint at position ``value``."""
    origin = joint.find("origin")
    if origin is None:
        origin = etree.SubElement(joint, "origin")
    xyz = _vec(origin, "xyz", "0 0 0", where)
    rpy = _vec(origin, "rpy", "0 0 0", where)
    axis = _vec(joint.find("axis"), "xyz", "1 0 0", where)
    axis = axis / np.linalg.norm(axis)
    R0 = pin.rpy.rpyToMatrix(*rpy)
    if joint.get("type") == "prismatic":
        xyz = xyz + R0 @ axis * value
        R = R0
    else:
        R = R0 @ pin.AngleAxis(value, axis).matrix()
    origin.set("xyz", " ".join(_num(x) for x in xyz))
    origin.set("rpy", " ".join(_num(x) for x in pin.rpy.matrixToRpy(R)))
    joint.set("type", "fixed")
    for tag in ("limit", "axis", "dynamics", "safety_controller", "calibration"):
        for el in joint.findall(tag):
            joint.remove(el)
