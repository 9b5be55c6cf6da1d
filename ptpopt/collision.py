r"""Self-collision and obstacle checks along a motion (Pinocchio + coal).

A :class:`CollisionChecker` is built once from a loaded :class:`~ptpopt.Robot`
and then answers, for many configurations at a time, how far the arm is from
touching itself or a static obstacle:

.. code-block:: python

    checker = CollisionChecker(robot, obstacles="robots/obstacles_example.toml")
    checker.min_distance(q_samples)          # [m], shape (n_samples,)
    checker.first_collision(q_samples)       # (index, (link, link)) or None
    checker.check_trajectory(result.optimal, dt=0.005)

**Geometry.** The ``<collision>`` elements of the robot's URDF (the XML that
:func:`~ptpopt.load_robot` built, so locked joints are already fixed and the
generated rotor links, which have no geometry, are ignored). A link with no
``<collision>`` element but with ``<visual>`` elements is checked with its
visual geometry instead (``visual_fallback=True``, the default); this is how
the bundled ``planar_2r`` arm, which has only visual boxes and cylinders, is
supported. Meshes are replaced by their convex hulls (``convex=True``, the
default): distances are then *signed* (negative: penetration depth) and
conservative (a hull contains its mesh, so the true clearance is never
smaller than reported), and about 200 times faster to compute than
mesh-to-mesh distances.

**Self-collision pairs.** Every pair of geometries on different bodies,
except

* pairs on the same or on adjacent bodies (parent and child of one joint,
  which always touch at the joint),
* pairs that the SRDF's ``<disable_collisions>`` elements list, when an
  SRDF with such elements is given or known for a bundled arm,
* when no SRDF pair is available: pairs already in contact at an *allowed*
  configuration (the bundled arm's home pose by default), treated as
  modelling artefacts of overlapping meshes near the joints (MoveIt's
  "default collision" rule).

**Obstacles** are static boxes, spheres and cylinders in the base frame,
read from a small TOML file (:func:`load_obstacles`)::

    [[obstacle]]
    name = "table"
    type = "box"
    size = [1.2, 0.8, 0.04]       # full edge lengths [m]
    position = [0.5, 0.0, -0.03]  # centre [m]
    rpy = [0.0, 0.0, 0.0]         # optional [rad]

    [[obstacle]]
    type = "sphere"
    radius = 0.1
    position = [0.4, 0.3, 0.5]

Every obstacle is checked against every robot geometry except those fixed
to the base (which cannot move relative to it).

Configurations are checked one sample at a time: a trajectory check is
exact only at its samples, so use a small ``dt`` or a ``margin`` [m].
"""

from __future__ import annotations

import copy
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import coal
import numpy as np
import pinocchio as pin
from lxml import etree

from ._toml import read_toml
from .exceptions import InvalidInputError, URDFError
from .model.library import arm_spec_for_urdf, resolve_package_uri
from .model.robot import Robot

SHAPES = {"box": "size = [x, y, z]", "sphere": "radius", "cylinder": "radius, length"}
"""Obstacle shapes and the keys that size them (all in [m])."""


@dataclass(frozen=True)
class Obstacle:
    """A static obstacle in the robot's base frame.

    Attributes:
        name: Name used in collision reports.
        shape: ``"box"``, ``"sphere"`` or ``"cylinder"`` (axis along local z).
        size: Box: full edge lengths ``(x, y, z)`` in [m]; sphere:
            ``(radius,)``; cylinder: ``(radius, length)`` in [m].
        position: Centre in the base frame in [m].
        rpy: Orientation as roll, pitch, yaw in [rad].
    """

    name: str
    shape: str
    size: tuple[float, ...]
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        """Validate shape and dimensions; raise :class:`InvalidInputError`."""
        n = {"box": 3, "sphere": 1, "cylinder": 2}.get(self.shape)
        if n is None:
            raise InvalidInputError(
                f"obstacle {self.name!r}: unknown type {self.shape!r}; "
                f"valid types: {', '.join(SHAPES)}"
            )
        for what, values, count in (
            ("size", self.size, n),
            ("position", self.position, 3),
            ("rpy", self.rpy, 3),
        ):
            if len(values) != count or not all(math.isfinite(x) for x in values):
                raise InvalidInputError(
                    f"obstacle {self.name!r}: {what} must be {count} finite numbers, got {values!r}"
                )
        if not all(x > 0 for x in self.size):
            raise InvalidInputError(f"obstacle {self.name!r}: dimensions must be > 0")

    def geometry(self) -> Any:
        """The coal collision geometry (centred at the origin)."""
        if self.shape == "box":
            return coal.Box(*self.size)
        if self.shape == "sphere":
            return coal.Sphere(self.size[0])
        return coal.Cylinder(self.size[0], self.size[1])

    def placement(self) -> Any:
        """Pose in the base frame as a ``pin.SE3``."""
        return pin.SE3(pin.rpy.rpyToMatrix(*self.rpy), np.array(self.position, dtype=float))


def load_obstacles(path: str | os.PathLike[str]) -> tuple[Obstacle, ...]:
    """Read static obstacles from a TOML file (see the module docstring).

    Args:
        path: Path of the TOML file with ``[[obstacle]]`` tables.

    Returns:
        The obstacles, in file order. Unnamed ones are called ``obstacle_<k>``.

    Raises:
        InvalidInputError: Missing file, bad TOML, unknown keys or types, bad
            dimensions.
    """
    path = Path(path)
    data = read_toml(path, "obstacle file", InvalidInputError)
    extra = sorted(set(data) - {"obstacle", "meta"})
    if extra:
        raise InvalidInputError(
            f"obstacle file {path}: unexpected key(s) {', '.join(extra)}; "
            "expected [[obstacle]] tables and optionally [meta]"
        )
    tables = data.get("obstacle", [])
    if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
        raise InvalidInputError(f"obstacle file {path}: use [[obstacle]] tables")
    out = []
    for k, table in enumerate(tables):
        out.append(_obstacle_from_table(table, f"obstacle_{k}", f"{path}"))
    return tuple(out)


def _obstacle_from_table(table: dict[str, Any], default_name: str, where: str) -> Obstacle:
    table = dict(table)
    name = str(table.pop("name", default_name))
    shape = table.pop("type", None)
    keys = {"box": ("size",), "sphere": ("radius",), "cylinder": ("radius", "length")}
    if shape not in keys:
        raise InvalidInputError(
            f"{where}: obstacle {name!r} has type {shape!r}; valid types: {', '.join(SHAPES)}"
        )
    allowed = set(keys[shape]) | {"position", "rpy"}
    unknown = sorted(set(table) - allowed)
    missing = [key for key in keys[shape] if key not in table]
    if unknown or missing:
        raise InvalidInputError(
            f"{where}: obstacle {name!r} ({shape}) "
            + (f"has unknown key(s) {', '.join(unknown)} " if unknown else "")
            + (f"lacks {', '.join(missing)} " if missing else "")
            + f"(a {shape} takes {SHAPES[shape]}, position and optionally rpy)"
        )
    try:
        if shape == "box":
            size = tuple(float(x) for x in table["size"])
        else:
            size = tuple(float(table[key]) for key in keys[shape])
        position = tuple(float(x) for x in table.get("position", (0.0, 0.0, 0.0)))
        rpy = tuple(float(x) for x in table.get("rpy", (0.0, 0.0, 0.0)))
    except (TypeError, ValueError):
        raise InvalidInputError(f"{where}: obstacle {name!r} has a non-numeric value") from None
    return Obstacle(name, shape, size, position, rpy)  # type: ignore[arg-type]


@dataclass(frozen=True)
class TrajectoryCheck:
    """Outcome of :meth:`CollisionChecker.check_trajectory`.

    Attributes:
        collision_free: No sample is closer than the checker's margin.
        min_distance: Smallest signed distance over all samples in [m].
        time_of_min: Time of that sample in [s].
        closest_pair: The two bodies (link or obstacle names) at that time.
        first_collision_time: Time of the first sample closer than the
            margin in [s], or ``None``.
        first_collision_pair: The closest bodies then, or ``None``.
        times: Sample times in [s], read-only.
        distances: Signed minimum distance at each sample in [m], read-only.
    """

    collision_free: bool
    min_distance: float
    time_of_min: float
    closest_pair: tuple[str, str]
    first_collision_time: float | None
    first_collision_pair: tuple[str, str] | None
    times: np.ndarray = field(repr=False)
    distances: np.ndarray = field(repr=False)


class CollisionChecker:
    """Distances between an arm's bodies, and to static obstacles.

    Args:
        robot: The robot (see :func:`ptpopt.load_robot`); its
            ``urdf_xml`` must be set.
        obstacles: A TOML file path (see :func:`load_obstacles`) or a
            sequence of :class:`Obstacle`; ``None`` for none.
        srdf: An SRDF path whose ``<disable_collisions>`` pairs are skipped;
            ``"auto"`` (default) uses the bundled arm's SRDF when the robot
            is one (see :func:`ptpopt.model.library.arm_spec_for_urdf`); ``None``
            for none.
        allowed_at: Configurations in [rad], shape ``(n_joints,)`` or
            ``(n, n_joints)``, at which touching self-collision pairs are
            dropped. ``"auto"`` (default): the bundled arm's home pose, and
            only when no SRDF pair is available. ``None``: drop nothing.
        self_collision: Check the arm against itself (default ``True``).
        convex: Replace meshes by their convex hulls (signed, conservative
            and fast distances). ``False`` keeps the meshes; distances of
            touching mesh pairs are then not signed.
        visual_fallback: Use a link's ``<visual>`` geometry when it has no
            ``<collision>`` element.
        margin: Safety distance in [m]: a configuration collides when some
            pair is closer than this.

    Raises:
        URDFError: Missing mesh files or a Pinocchio failure on the geometry.
        InvalidInputError: Bad obstacles, ``allowed_at`` or ``margin``.
    """

    def __init__(
        self,
        robot: Robot,
        *,
        obstacles: str | os.PathLike[str] | Sequence[Obstacle] | None = None,
        srdf: str | os.PathLike[str] | None = "auto",
        allowed_at: Any = "auto",
        self_collision: bool = True,
        convex: bool = True,
        visual_fallback: bool = True,
        margin: float = 0.0,
    ) -> None:
        """Build the geometry model and the list of pairs to check."""
        if not robot.urdf_xml:
            raise InvalidInputError("the robot has no URDF XML; load it with load_robot()")
        if not (math.isfinite(margin) and margin >= 0):
            raise InvalidInputError(f"margin must be a finite number >= 0, got {margin!r}")
        self.robot = robot
        self.margin = float(margin)
        self.convex = bool(convex)
        model = robot.model
        self._model = model
        self._data = model.createData()
        geom, self.fallback_links = _robot_geometry(robot, visual_fallback, convex)
        n_robot = geom.ngeoms
        self.robot_geometries = tuple(
            model.frames[g.parentFrame].name for g in geom.geometryObjects
        )
        obs = _obstacle_tuple(obstacles)
        self.obstacles = obs
        for o in obs:
            go = pin.GeometryObject(f"obstacle:{o.name}", 0, 0, o.placement(), o.geometry())
            geom.addGeometryObject(go)
        self._geom = geom
        names = [*self.robot_geometries, *(o.name for o in obs)]
        joint_of = [g.parentJoint for g in geom.geometryObjects]
        spec = arm_spec_for_urdf(robot.source) if srdf == "auto" else None
        srdf_path = (spec.srdf if spec else None) if srdf == "auto" else srdf
        disabled = _srdf_disabled_pairs(srdf_path) if srdf_path is not None else set()
        self.srdf = Path(srdf_path) if srdf_path is not None else None
        pairs = _candidate_pairs(
            model, joint_of, names, n_robot, len(obs), disabled, self_collision
        )
        for i, j in pairs:
            geom.addCollisionPair(pin.CollisionPair(i, j))
        self._names = names
        self._gdata = self._new_data()
        if isinstance(allowed_at, str) and allowed_at == "auto":
            use_home = spec is not None and bool(spec.home) and not disabled
            allowed = list(self._check_q(spec.home, "home")) if use_home else []
        elif allowed_at is None:
            allowed = []
        else:
            allowed = list(self._check_q(allowed_at, "allowed_at"))
        self.allowed_pairs: tuple[tuple[str, str], ...] = ()
        if allowed:
            self._drop_touching(allowed, n_robot)
        self.pairs: tuple[tuple[str, str], ...] = tuple(
            self._pair_names(k) for k in range(len(geom.collisionPairs))
        )

    def _drop_touching(self, allowed: list[np.ndarray], n_robot: int) -> None:
        """Drop the self-collision pairs that touch at any of the ``allowed`` configurations."""
        model, geom = self._model, self._geom
        drop = set()
        for q in allowed:
            pin.computeCollisions(model, self._data, geom, self._gdata, q, False)
            for k, res in enumerate(self._gdata.collisionResults):
                cp = geom.collisionPairs[k]
                if res.isCollision() and cp.second < n_robot:
                    drop.add(k)
        if drop:
            self.allowed_pairs = tuple(self._pair_names(k) for k in sorted(drop))
            kept = [p for k, p in enumerate(geom.collisionPairs) if k not in drop]
            geom.removeAllCollisionPairs()
            for cp in kept:
                geom.addCollisionPair(pin.CollisionPair(cp.first, cp.second))
            self._gdata = self._new_data()

    # ------------------------------------------------------------------ helpers
    def _new_data(self) -> Any:
        gdata = self._geom.createData()
        for req in gdata.collisionRequests:
            req.security_margin = self.margin
        for req in gdata.distanceRequests:
            req.enable_signed_distance = True
        return gdata

    def _pair_names(self, k: int) -> tuple[str, str]:
        cp = self._geom.collisionPairs[k]
        return (self._names[cp.first], self._names[cp.second])

    def _check_q(self, q: Any, what: str = "q_samples") -> np.ndarray:
        n = self.robot.n_joints
        try:
            arr = np.asarray(q, dtype=float)
        except (TypeError, ValueError):
            raise InvalidInputError(f"{what} must be an array of numbers") from None
        if arr.ndim == 1:
            arr = arr[None, :]
        if arr.ndim != 2 or arr.shape[1] != n:
            raise InvalidInputError(
                f"{what} must have shape (n_samples, {n}) or ({n},), got {np.shape(q)}"
            )
        if not np.all(np.isfinite(arr)):
            raise InvalidInputError(f"{what} contains NaN or infinite values")
        return arr

    @property
    def n_pairs(self) -> int:
        """Number of pairs checked (self-collision plus obstacle pairs)."""
        return len(self.pairs)

    # ------------------------------------------------------------------ queries
    def pair_distances(self, q_samples: Any) -> np.ndarray:
        """Signed distance of every checked pair, see :attr:`pairs`.

        Args:
            q_samples: Joint positions in [rad], ``(n_samples, n_joints)`` or
                ``(n_joints,)``.

        Returns:
            Distances in [m], shape ``(n_samples, n_pairs)``; negative values
            are penetration depths (with ``convex=True``).
        """
        Q = self._check_q(q_samples)
        out = np.empty((len(Q), self.n_pairs))
        model, data, geom, gdata = self._model, self._data, self._geom, self._gdata
        for s, q in enumerate(Q):
            pin.computeDistances(model, data, geom, gdata, q)
            out[s] = [r.min_distance for r in gdata.distanceResults]
        return out

    def min_distance(self, q_samples: Any) -> np.ndarray:
        """Smallest signed distance over all checked pairs, per sample.

        Args:
            q_samples: Joint positions in [rad], ``(n_samples, n_joints)`` or
                ``(n_joints,)``.

        Returns:
            Distances in [m], shape ``(n_samples,)``; ``+inf`` when no pair is
            checked. Negative values are penetration depths (``convex=True``).

        Raises:
            InvalidInputError: Wrong shape or non-finite values.
        """
        return self._closest(self._check_q(q_samples))[0]

    def _closest(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out = np.full(len(Q), math.inf)
        idx = np.full(len(Q), -1, dtype=int)
        if self.n_pairs == 0:
            return out, idx
        model, data, geom, gdata = self._model, self._data, self._geom, self._gdata
        results = gdata.distanceResults
        for s, q in enumerate(Q):
            k = pin.computeDistances(model, data, geom, gdata, q)
            idx[s] = k
            out[s] = results[k].min_distance
        return out, idx

    def in_collision(self, q_samples: Any) -> np.ndarray:
        """Whether each sample collides (some pair closer than ``margin``).

        Returns:
            Booleans, shape ``(n_samples,)``.
        """
        Q = self._check_q(q_samples)
        model, data, geom, gdata = self._model, self._data, self._geom, self._gdata
        return np.array(
            [pin.computeCollisions(model, data, geom, gdata, q, True) for q in Q], dtype=bool
        )

    def first_collision(self, q_samples: Any) -> tuple[int, tuple[str, str]] | None:
        """The first colliding sample and the two bodies in contact.

        Args:
            q_samples: Joint positions in [rad], ``(n_samples, n_joints)`` or
                ``(n_joints,)``.

        Returns:
            ``(sample index, (body, body))`` with link or obstacle names, or
            ``None`` if no sample collides.
        """
        Q = self._check_q(q_samples)
        model, data, geom, gdata = self._model, self._data, self._geom, self._gdata
        for s, q in enumerate(Q):
            if pin.computeCollisions(model, data, geom, gdata, q, True):
                for k, res in enumerate(gdata.collisionResults):
                    if res.isCollision():
                        return s, self._pair_names(k)
        return None

    def check_trajectory(
        self, trajectory: Any, dt: float = 0.005, refine: float = 2.5e-4, near: float = 0.02
    ) -> TrajectoryCheck:
        """Check a trajectory at the sample times ``0, dt, ..., T``, refined near contact.

        Every sample interval next to a sample within ``near`` of the
        smallest distance (or of the margin) is sampled again every
        ``refine`` seconds, so that a dip between coarse samples is found:
        the distance is smooth in time, so what a refined interval can still
        hide is of order ``|d''| refine^2 / 8``, below a micron for arm
        speeds.

        Args:
            trajectory: Anything with ``sample(dt)`` and ``at_time(t)``, such
                as :class:`ptpopt.laws.Trajectory` or
                ``result.optimal``.
            dt: Coarse sample step in [s].
            refine: Fine sample step in [s] near the closest approaches.
            near: Distance band in [m] above the minimum (or the margin) whose
                intervals are refined.

        Returns:
            The :class:`TrajectoryCheck`.

        Raises:
            InvalidInputError: ``dt <= 0`` or joint count mismatch.
        """
        t = np.asarray(trajectory.sample(dt), dtype=float)
        q = np.asarray(trajectory.at_time(t)[0], dtype=float)
        Q = self._check_q(q, "trajectory positions")
        dist, idx = self._closest(Q)
        if self.n_pairs and refine and refine < dt and len(t) > 1:
            band = max(float(dist.min()), self.margin) + near
            close = np.flatnonzero(dist < band)
            if close.size:
                lo = t[np.maximum(close - 1, 0)]
                hi = t[np.minimum(close + 1, len(t) - 1)]
                n = max(2, int(np.ceil(2 * dt / refine)) + 1)
                fine = np.unique((lo[:, None] + (hi - lo)[:, None] * np.linspace(0, 1, n)).ravel())
                fine = np.setdiff1d(fine, t)
                if fine.size:
                    qf = np.asarray(trajectory.at_time(fine)[0], dtype=float)
                    df, jf = self._closest(self._check_q(qf, "trajectory positions"))
                    order = np.argsort(np.concatenate([t, fine]), kind="stable")
                    t = np.concatenate([t, fine])[order]
                    dist = np.concatenate([dist, df])[order]
                    idx = np.concatenate([idx, jf])[order]
        if self.n_pairs == 0:
            k_min, pair_min = 0, ("", "")
        else:
            k_min = int(np.argmin(dist))
            pair_min = self._pair_names(int(idx[k_min]))
        hit = np.flatnonzero(dist < self.margin)
        first_t, first_pair = None, None
        if hit.size:
            first_t, first_pair = float(t[hit[0]]), self._pair_names(int(idx[hit[0]]))
        times = t.copy()
        times.setflags(write=False)
        dist.setflags(write=False)
        return TrajectoryCheck(
            collision_free=first_t is None,
            min_distance=float(dist[k_min]) if len(dist) else math.inf,
            time_of_min=float(t[k_min]),
            closest_pair=pair_min,
            first_collision_time=first_t,
            first_collision_pair=first_pair,
            times=times,
            distances=dist,
        )

    def summary(self) -> str:
        """A short description: geometries, pairs and what was dropped."""
        lines = [
            f"collision checker for {self.robot.name!r}: {len(self.robot_geometries)} robot "
            f"geometries, {len(self.obstacles)} obstacles, {self.n_pairs} pairs "
            f"({'convex hulls' if self.convex else 'meshes'}, margin {self.margin:g} m)",
        ]
        if self.srdf is not None:
            lines.append(f"SRDF: {self.srdf}")
        if self.fallback_links:
            lines.append(f"visual geometry used for: {', '.join(self.fallback_links)}")
        if self.allowed_pairs:
            lines.append(
                "pairs in contact at the allowed configuration(s), not checked: "
                + ", ".join(f"{a}-{b}" for a, b in self.allowed_pairs)
            )
        return "\n".join(lines)


def _robot_geometry(robot: Robot, visual_fallback: bool, convex: bool) -> tuple[Any, Any]:
    """Pinocchio's collision geometry of ``robot`` (meshes as convex hulls if asked)."""
    xml, fallback_links = _collision_xml(robot, visual_fallback)
    try:
        geom = pin.buildGeomFromUrdfString(robot.model, xml, pin.COLLISION)
    except (RuntimeError, ValueError) as err:
        raise URDFError(
            f"Pinocchio cannot build the collision geometry: {err}",
            str(robot.source) if robot.source else None,
        ) from None
    if convex:
        for g in geom.geometryObjects:
            if isinstance(g.geometry, coal.BVHModelBase):
                g.geometry.buildConvexHull(True, "Qt")
                g.geometry = g.geometry.convex
    return geom, fallback_links


def _obstacle_tuple(obstacles: Any) -> tuple[Obstacle, ...]:
    """Obstacles from a TOML path or a sequence of :class:`Obstacle` (``None``: none)."""
    if obstacles is None:
        return ()
    if isinstance(obstacles, (str, os.PathLike)):
        return load_obstacles(obstacles)
    obs = tuple(obstacles)
    if not all(isinstance(o, Obstacle) for o in obs):
        raise InvalidInputError("obstacles must be a TOML path or Obstacle objects")
    return obs


def _candidate_pairs(
    model: Any,
    joint_of: list[int],
    names: list[str],
    n_robot: int,
    n_obs: int,
    disabled: set[frozenset[str]],
    self_collision: bool,
) -> list[tuple[int, int]]:
    """Geometry pairs to check: non-adjacent robot bodies not disabled, robot vs obstacles."""
    pairs: list[tuple[int, int]] = []
    if self_collision:
        for i in range(n_robot):
            for j in range(i + 1, n_robot):
                ji, jj = joint_of[i], joint_of[j]
                if ji == jj or model.parents[ji] == jj or model.parents[jj] == ji:
                    continue
                if frozenset((names[i], names[j])) in disabled:
                    continue
                pairs.append((i, j))
    for k in range(n_obs):
        for i in range(n_robot):
            if joint_of[i] != 0:
                pairs.append((i, n_robot + k))
    return pairs


def _collision_xml(robot: Robot, visual_fallback: bool) -> tuple[str, tuple[str, ...]]:
    """The robot's XML with absolute mesh paths and visual fallbacks."""
    try:
        root = etree.fromstring(robot.urdf_xml.encode())
    except etree.XMLSyntaxError as err:  # pragma: no cover - load_robot wrote it
        raise URDFError(f"malformed robot XML: {err}") from None
    fallback = []
    for link in root.findall("link"):
        if visual_fallback and link.find("collision") is None and link.findall("visual"):
            for vis in link.findall("visual"):
                col = etree.SubElement(link, "collision")
                for tag in ("origin", "geometry"):
                    el = vis.find(tag)
                    if el is not None:
                        col.append(copy.deepcopy(el))
            fallback.append(link.get("name"))
        for el in link.findall("visual"):
            link.remove(el)  # not needed; avoids resolving their meshes
    for mesh in root.iter("mesh"):
        uri = mesh.get("filename")
        if uri:
            mesh.set("filename", str(resolve_package_uri(uri, robot.source)))
    return etree.tostring(root, encoding="unicode"), tuple(fallback)


def _srdf_disabled_pairs(path: str | os.PathLike[str]) -> set[frozenset[str]]:
    """The link pairs of an SRDF's ``<disable_collisions>`` elements."""
    try:
        root = etree.parse(str(path)).getroot()
    except OSError as err:
        raise URDFError(f"cannot read SRDF: {err}", str(path)) from None
    except etree.XMLSyntaxError as err:
        raise URDFError(f"malformed SRDF: {err}", str(path)) from None
    return {
        frozenset((el.get("link1"), el.get("link2")))
        for el in root.iter("disable_collisions")
        if el.get("link1") and el.get("link2")
    }
