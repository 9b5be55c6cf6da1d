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
generated rotor links, which have no geometry, are ignored); glTF meshes,
which are y-up, are turned z-up as Drake does (:mod:`ptpopt.model.meshes`). A link with no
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

**Trajectories are checked between samples too, by a bound.** At
construction the checker computes, for every checked pair, how fast the
distance between its two geometries can change per unit joint speed: each
joint between the pair's bodies (those upstream of one body and not of the
other) moves every point of a geometry at most ``|q'| * reach``, where the
*reach* is the geometry's largest distance from that joint's axis origin,
bounded from the model's joint placements and the geometry's bounding
sphere (triangle inequality along the chain; prismatic joints add their
travel). :meth:`CollisionChecker.check_trajectory` samples coarsely
(``dt``, 20 ms by default), bounds each joint's speed on each sample
interval exactly (the laws' velocities are piecewise linear: the largest
``|q'|`` is at an end of the interval or at a breakpoint inside it) and
so bounds how fast each pair's distance ``d`` can change, ``|d'| <= L``.
A sample at ``t_i`` with distance ``d_i`` then keeps the pair clear of the
margin on ``|t - t_i| < (d_i - margin - tol) / L``; the intervals these
balls do not cover are sampled again where they are uncovered, until they
are covered or a sample comes closer than the margin. The guarantee of a
``collision_free`` result: **no contact, and a clearance of at least the
margin, at every instant of the motion** (not only at the samples), for
the geometry checked (convex hulls contain their meshes, so this holds for
the meshes too), up to coal's distance tolerance ``tol`` (1e-6 m), which
the bound subtracts. A gap that the bound cannot certify with samples
``min_step`` apart (0.1 ms by default: a clearance within about
``L * min_step / 2``, a fraction of a millimetre, of the margin) is
reported as not collision-free: the check errs on the safe side.

Configurations given as samples (:meth:`CollisionChecker.min_distance`,
:meth:`CollisionChecker.first_collision`) are checked at those samples only.
"""

from __future__ import annotations

import copy
import math
import os
import threading
import warnings
import weakref
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import coal
import numpy as np
import pinocchio as pin
from lxml import etree

from .._toml import read_toml
from ..exceptions import InvalidInputError, URDFError
from ..model.library import arm_spec_for_urdf, robot_mesh
from ..model.meshes import R_Z_UP_FROM_Y_UP, file_frame_scale, is_y_up
from ..model.robot import Robot

DEFAULT_DT = 0.02
"""Coarse sample step of :meth:`CollisionChecker.check_trajectory` in [s]."""

DEFAULT_MIN_STEP = 1e-4
"""Shortest interval [s] the trajectory check refines to before it gives up
certifying a gap (and reports the trajectory as not collision-free)."""

DISTANCE_TOLERANCE = 1e-6
"""Accuracy of coal's distances in [m] (its GJK tolerance), subtracted by the bound."""

_REVOLUTE = frozenset(
    ["JointModelR" + a for a in "XYZ"]
    + ["JointModelRUB" + a for a in "XYZ"]
    + ["JointModelRevoluteUnaligned", "JointModelRevoluteUnboundedUnaligned"]
)
_PRISMATIC = frozenset(["JointModelP" + a for a in "XYZ"] + ["JointModelPrismaticUnaligned"])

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
        collision_free: Certified by the bound between samples: no contact
            and a distance above ``margin`` at every instant of the motion.
        min_distance: Smallest signed distance over all samples in [m].
        time_of_min: Time of that sample in [s].
        closest_pair: The two bodies (link or obstacle names) at that time.
        first_collision_time: Time of the first sample not farther than the
            margin, or of the first gap the bound could not certify, in [s];
            ``None`` when collision-free.
        first_collision_pair: The bodies concerned then, or ``None``.
        times: Sample times in [s] (coarse and refined), sorted, read-only.
        distances: Signed distance at each sample in [m], read-only: the
            smallest over all pairs at the coarse samples, the distance of
            the one pair refined at a refined sample.
        margin: The clearance checked in [m].
        certified: ``False`` when some gap could not be certified although
            no sample came closer than the margin (then ``collision_free``
            is ``False`` too: the check errs on the safe side).
    """

    collision_free: bool
    min_distance: float
    time_of_min: float
    closest_pair: tuple[str, str]
    first_collision_time: float | None
    first_collision_pair: tuple[str, str] | None
    times: np.ndarray = field(repr=False)
    distances: np.ndarray = field(repr=False)
    margin: float = 0.0
    certified: bool = True

    def describe(self) -> str:
        """One line: why the check failed (or the clearance kept)."""
        pair = " and ".join(self.closest_pair)
        if self.collision_free:
            return f"clearance {self.min_distance:.4g} m > {self.margin:g} m ({pair})"
        if self.certified or self.min_distance <= self.margin:
            return (
                f"collision or clearance {self.min_distance:.4g} m <= {self.margin:g} m "
                f"({pair} at t = {self.time_of_min:.4g} s)"
            )
        where = " and ".join(self.first_collision_pair or ("", ""))
        return (
            f"clearance > {self.margin:g} m not certified between samples "
            f"({where} near t = {self.first_collision_time:.4g} s; smallest sampled "
            f"{self.min_distance:.4g} m)"
        )


_CHECKERS = threading.local()
"""Checkers built by :meth:`CollisionChecker.for_robot`: per thread (a checker
keeps scratch data), per robot (weakly) and per obstacle set."""


class CollisionChecker:
    """Distances between an arm's bodies, and to static obstacles.

    Args:
        robot: The robot (see :func:`ptpopt.load_robot`); its
            ``urdf_xml`` must be set.
        obstacles: A TOML file path (see :func:`load_obstacles`) or a
            sequence of :class:`Obstacle`; ``None`` for none.
        srdf: An SRDF path whose ``<disable_collisions>`` pairs are skipped;
            ``"auto"`` (default) uses the robot's ``collision_srdf`` (of
            :func:`ptpopt.load_robot`, CLI ``--srdf``) when it has one, else
            the bundled arm's SRDF when the robot is one (see
            :func:`ptpopt.model.library.arm_spec_for_urdf`), else
            the SRDF beside the URDF in the ROS layout (:func:`sibling_srdf`);
            ``None`` for none.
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
        if isinstance(srdf, str) and srdf == "auto":
            srdf = robot.load_options.get("collision_srdf", "auto")
        spec = arm_spec_for_urdf(robot.source) if srdf == "auto" else None
        srdf_path = (spec.srdf if spec else None) if srdf == "auto" else srdf
        if srdf == "auto" and srdf_path is None and robot.source is not None:
            srdf_path = sibling_srdf(Path(robot.source))
        disabled = _srdf_disabled_pairs(srdf_path) if srdf_path is not None else set()
        self.srdf = Path(srdf_path) if srdf_path is not None else None
        pairs = _candidate_pairs(
            model, joint_of, names, n_robot, len(obs), disabled, self_collision
        )
        for i, j in pairs:
            geom.addCollisionPair(pin.CollisionPair(i, j))
        self._names = names
        self._gdata = self._new_data()
        self._gdata_near: Any = None  # see _near_data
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
        self.pair_rates = _pair_rates(model, self._geom, robot.urdf_xml)
        """``(n_joints, n_pairs)``: a bound on ``|d'|`` of each pair per rad/s
        (or m/s) of each joint [m/rad], see the module docstring."""

    @classmethod
    def for_robot(
        cls,
        robot: Robot,
        obstacles: str | os.PathLike[str] | Sequence[Obstacle] | None = None,
    ) -> CollisionChecker:
        """A checker with default options, built once per robot and obstacle set.

        :func:`ptpopt.optimize` checks through this: the geometry (meshes
        read, convex hulls and pair bounds computed) is built on the first
        call for a robot and reused while the robot lives. A checker keeps
        scratch data, so each thread gets its own.

        Args:
            robot: The robot.
            obstacles: As for the constructor; a TOML file is read on every
                call (and the checker reused when its obstacles are the same).
        """
        obs = _obstacle_tuple(obstacles)
        cache = getattr(_CHECKERS, "by_robot", None)
        if cache is None:
            cache = _CHECKERS.by_robot = weakref.WeakKeyDictionary()
        per_robot = cache.setdefault(robot, {})
        checker = per_robot.get(obs)
        if checker is None:
            checker = per_robot[obs] = cls(robot, obstacles=obs)
        return checker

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

    def _near_data(self) -> Any:
        """Scratch data of :meth:`min_distance_near`: coal without its cached GJK guess.

        With the cache (coal's default) a penetration depth depends on the
        query before it, by up to 5e-7 m on the UR5's hulls: noise that a
        difference quotient with a 1e-4 rad step turns into 5e-3 m/rad, and
        a second difference into 50 m/rad^2. Without it a distance is a
        function of the configuration alone, at 10-30 % more time per query.
        """
        if self._gdata_near is None:
            gdata = self._new_data()
            with warnings.catch_warnings():  # deprecated in coal 3, still the switch
                warnings.simplefilter("ignore", DeprecationWarning)
                for req in gdata.distanceRequests:
                    req.enable_cached_gjk_guess = False
            self._gdata_near = gdata
        return self._gdata_near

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

    def min_distance_near(self, q_base: Any, q_near: Any) -> np.ndarray:
        """:meth:`min_distance` at configurations close to given ones, cheaper.

        For finite differences: at each base configuration every pair is
        computed once; at its neighbours only the pairs that can be the
        closest there. Pair ``p`` is left out where its distance at the base
        minus its largest change, ``|dq| @`` :attr:`pair_rates` (``|dq|`` the
        largest displacement of each joint over the neighbours), stays above
        the closest pair's plus its own largest change plus twice coal's
        tolerance. The values are those of :meth:`min_distance` to coal's
        accuracy: within 3e-17 m on 2400 seeded Panda and UR5 neighbours,
        within :data:`DISTANCE_TOLERANCE` for penetration depths, which
        :meth:`min_distance` computes with coal's cached guess (the same query
        twice can differ by 5e-7 m) and this method without it: its values
        depend on the configuration alone (see :meth:`_near_data`). On the
        Panda's 44 pairs, 30 bases with 40 neighbours each at steps up to
        1e-4 rad: 5-6 ms against 21 ms.

        Args:
            q_base: Joint positions in [rad], ``(K, n_joints)``.
            q_near: Their neighbours in [rad], ``(K, M, n_joints)``.

        Returns:
            Distances in [m], ``(K, M)``: ``min_distance(q_near[k])`` in row ``k``.

        Raises:
            InvalidInputError: Wrong shapes or non-finite values.
        """
        B = self._check_q(q_base, "q_base")
        near = np.asarray(q_near, dtype=float)
        if near.ndim != 3 or near.shape[0] != len(B) or near.shape[2] != B.shape[1]:
            raise InvalidInputError(
                f"q_near must have shape ({len(B)}, n_near, {B.shape[1]}), got {near.shape}"
            )
        self._check_q(near.reshape(-1, B.shape[1]), "q_near")
        out = np.full(near.shape[:2], math.inf)
        if self.n_pairs == 0:
            return out
        model, data, geom, gdata = self._model, self._data, self._geom, self._near_data()
        results = gdata.distanceResults
        for s, q in enumerate(B):
            k = pin.computeDistances(model, data, geom, gdata, q)
            d = np.array([r.min_distance for r in results])
            with np.errstate(invalid="ignore"):
                change = np.abs(near[s] - q).max(axis=0, initial=0.0) @ self.pair_rates
            change[np.isnan(change)] = math.inf  # 0 x inf: a joint kind without a bound
            ceiling = d[k] + change[k] + 2 * DISTANCE_TOLERANCE
            candidates = sorted({int(k), *(int(p) for p in np.flatnonzero(d - change <= ceiling))})
            for m, x in enumerate(near[s]):
                pin.updateGeometryPlacements(model, data, geom, gdata, x)
                out[s, m] = min(
                    pin.computeDistance(geom, gdata, p).min_distance for p in candidates
                )
        return out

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
        self,
        trajectory: Any,
        dt: float = DEFAULT_DT,
        *,
        margin: float | None = None,
        min_step: float = DEFAULT_MIN_STEP,
    ) -> TrajectoryCheck:
        """Check a trajectory at every instant: coarse samples, refined where the bound needs it.

        Samples ``0, dt, ..., T``; on each sample interval every pair's
        distance changes at most at the rate :attr:`pair_rates` times the
        joints' largest speeds there (exact for piecewise-linear
        velocities). Where the balls ``|t - t_i| < (d_i - margin - tol) / L``
        around the samples do not cover an interval, the uncovered middle is
        sampled again, until it is covered (certified) or a sample is not
        farther than the margin. See the module docstring for the guarantee.

        Args:
            trajectory: Anything with ``sample(dt)``, ``at_time(t)`` returning
                ``(q, v, a)``, and ``breakpoints`` (the times where the
                piecewise-linear velocities kink), such as
                :class:`ptpopt.laws.Trajectory` or ``result.optimal``.
                Without ``breakpoints``, the speed bound is the larger of the
                robot's speed limits and the sampled speeds.
            dt: Coarse sample step in [s].
            margin: Clearance in [m] to certify; default the checker's
                ``margin``. A distance must be *greater* than it: with 0,
                touching is a collision.
            min_step: Shortest interval in [s] refined to; a gap the bound
                still cannot certify there is reported as not collision-free.

        Returns:
            The :class:`TrajectoryCheck`.

        Raises:
            InvalidInputError: ``dt <= 0``, bad margin or joint count mismatch.
        """
        margin = self.margin if margin is None else margin
        if not (isinstance(margin, (int, float)) and math.isfinite(margin) and margin >= 0):
            raise InvalidInputError(f"margin must be a finite number >= 0, got {margin!r}")
        if not (isinstance(min_step, (int, float)) and min_step > 0):
            raise InvalidInputError(f"min_step must be a time > 0 s, got {min_step!r}")
        t = np.asarray(trajectory.sample(dt), dtype=float)
        q, v, _ = trajectory.at_time(t)
        Q = self._check_q(np.asarray(q, dtype=float), "trajectory positions")
        if self.n_pairs == 0:
            return self._report(t, np.full(len(t), math.inf), np.full(len(t), -1), margin, None)
        rate = np.zeros((0, self.n_pairs))
        if len(t) > 1:
            speed = self._speed_bound(trajectory, t, np.asarray(v, dtype=float))
            with np.errstate(invalid="ignore"):
                rate = speed @ self.pair_rates
            rate[np.isnan(rate)] = math.inf  # 0 x inf: a joint kind without a bound
        D, dist, idx = self._sample_distances(Q, t, rate, margin)
        bad: tuple[float, int] | None = None  # (time, pair) of the first failure
        hit = np.flatnonzero(dist <= margin)
        if hit.size:
            bad = (float(t[hit[0]]), int(idx[hit[0]]))
        extra_t: list[float] = []
        extra_d: list[float] = []
        extra_i: list[int] = []
        if len(t) > 1:
            bad = self._refine(
                trajectory, t, D, rate, margin, min_step, bad, (extra_t, extra_d, extra_i)
            )
        if extra_t:
            t = np.concatenate([t, extra_t])
            dist = np.concatenate([dist, extra_d])
            idx = np.concatenate([idx, extra_i])
            order = np.argsort(t, kind="stable")
            t, dist, idx = t[order], dist[order], idx[order]
        return self._report(t, dist, idx, margin, bad)

    def _report(
        self,
        t: np.ndarray,
        dist: np.ndarray,
        idx: np.ndarray,
        margin: float,
        bad: tuple[float, int] | None,
    ) -> TrajectoryCheck:
        if self.n_pairs == 0:
            k_min, pair_min = 0, ("", "")
        else:
            k_min = int(np.argmin(dist))
            pair_min = self._pair_names(int(idx[k_min]))
        min_d = float(dist[k_min]) if len(dist) else math.inf
        certified = bad is None or min_d <= margin
        times = t.copy()
        times.setflags(write=False)
        dist = np.array(dist, dtype=float)
        dist.setflags(write=False)
        return TrajectoryCheck(
            collision_free=bad is None,
            min_distance=min_d,
            time_of_min=float(t[k_min]),
            closest_pair=pair_min,
            first_collision_time=None if bad is None else bad[0],
            first_collision_pair=None if bad is None else self._pair_names(bad[1]),
            times=times,
            distances=dist,
            margin=float(margin),
            certified=certified,
        )

    def _sample_distances(
        self, Q: np.ndarray, t: np.ndarray, rate: np.ndarray, margin: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pair distances (or a lower bound), min distance and closest pair per sample.

        Every pair's distance is read only at samples close enough for it to
        matter: where the smallest distance alone certifies both neighbouring
        intervals for every pair, that smallest distance (a lower bound of
        every pair's) stands in for all of them, which keeps the bound valid.
        """
        n, P = len(Q), self.n_pairs
        D = np.empty((n, P))
        dist = np.empty(n)
        idx = np.empty(n, dtype=int)
        reach = np.zeros(n)  # gap above which a sample certifies both intervals alone
        if n > 1:
            step = rate.max(axis=1) * np.diff(t)
            reach[:-1] = step
            reach[1:] = np.maximum(reach[1:], step)
        model, data, geom, gdata = self._model, self._data, self._geom, self._gdata
        results = gdata.distanceResults
        floor = margin + DISTANCE_TOLERANCE
        for s, q in enumerate(Q):
            k = pin.computeDistances(model, data, geom, gdata, q)
            d = results[k].min_distance
            dist[s], idx[s] = d, k
            if d - floor > reach[s]:
                D[s] = d
            else:
                D[s] = [r.min_distance for r in results]
        return D, dist, idx

    def _speed_bound(self, trajectory: Any, t: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Largest ``|q'|`` of each joint on each sample interval, ``(n - 1, n_joints)``."""
        w = np.maximum(np.abs(v[:-1]), np.abs(v[1:]))
        tb = getattr(trajectory, "breakpoints", None)
        if tb is None:
            return np.maximum(w, np.maximum(self.robot.velocity_limit, np.abs(v).max(axis=0)))
        tb = np.asarray(tb, dtype=float)
        tb = tb[(tb > t[0]) & (tb < t[-1])]
        if tb.size:
            vb = np.abs(np.asarray(trajectory.at_time(tb)[1], dtype=float)).reshape(len(tb), -1)
            k = np.clip(np.searchsorted(t, tb, side="right") - 1, 0, len(t) - 2)
            np.maximum.at(w, k, vb)
        return w

    def _refine(
        self,
        trajectory: Any,
        t: np.ndarray,
        D: np.ndarray,
        rate: np.ndarray,
        margin: float,
        min_step: float,
        bad: tuple[float, int] | None,
        out: tuple[list[float], list[float], list[int]],
    ) -> tuple[float, int] | None:
        """Sample, pair by pair, the parts of intervals the bound does not certify.

        ``D``: pair distances (or lower bounds) at ``t``; ``rate``: ``|d'|``
        bound per interval and pair. A sample with gap ``g`` above the margin
        certifies ``|t - t_s| < g / rate`` for its pair; an uncovered segment
        is sampled in its middle and what the new ball leaves is split off,
        until nothing is left, a sample is not farther than the margin (a
        collision), or a segment shorter than ``min_step`` stays uncovered
        (not certified). Appends the new samples (time, distance, pair) to
        ``out`` and returns the first failure ``(time, pair)``.
        """
        gap = D - margin - DISTANCE_TOLERANCE
        with np.errstate(divide="ignore", invalid="ignore"):
            left = np.where(gap[:-1] > 0, gap[:-1] / rate, 0.0)
            right = np.where(gap[1:] > 0, gap[1:] / rate, 0.0)
        iv, pv = np.nonzero(left + right <= np.diff(t)[:, None])  # (interval, pair) open
        a = t[iv] + left[iv, pv]
        b = t[iv + 1] - right[iv, pv]
        r_seg = rate[iv, pv]
        model, data, geom, gdata = self._model, self._data, self._geom, self._gdata
        while a.size:
            if bad is not None:
                keep = a < bad[0]
                a, b, pv, r_seg = a[keep], b[keep], pv[keep], r_seg[keep]
                if not a.size:
                    break
            mid = 0.5 * (a + b)
            Qm = self._check_q(
                np.asarray(trajectory.at_time(mid)[0], dtype=float), "trajectory positions"
            )
            d = np.empty(len(mid))
            for s, (q, pair) in enumerate(zip(Qm, pv.tolist())):
                pin.updateGeometryPlacements(model, data, geom, gdata, q)
                d[s] = pin.computeDistance(geom, gdata, pair).min_distance
            out[0].extend(mid.tolist())
            out[1].extend(d.tolist())
            out[2].extend(pv.tolist())
            hit = d <= margin
            g = d - margin - DISTANCE_TOLERANCE
            with np.errstate(divide="ignore", invalid="ignore"):
                radius = np.where(g > 0, g / r_seg, 0.0)
            stuck = ~hit & (b - a < min_step) & (2 * radius <= b - a)
            for when, which in ((mid, hit), (a, stuck)):
                if which.any():
                    k = int(np.argmin(np.where(which, when, np.inf)))
                    if bad is None or when[k] < bad[0]:
                        bad = (float(when[k]), int(pv[k]))
            go = ~hit & ~stuck
            lo, hi = mid - radius, mid + radius
            first = go & (lo > a)
            second = go & (hi < b)
            a = np.concatenate([a[first], hi[second]])
            b = np.concatenate([lo[first], b[second]])
            pv = np.concatenate([pv[first], pv[second]])
            r_seg = np.concatenate([r_seg[first], r_seg[second]])
        return bad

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


def _pair_rates(model: Any, geom: Any, urdf_xml: str) -> np.ndarray:
    """Bound on each pair's ``|d'|`` per unit speed of each joint, ``(nv, n_pairs)`` [m/rad].

    A revolute joint ``k`` turning at ``w`` moves a point ``p`` at
    ``|w| |axis x (p - o_k)| <= |w| |p - o_k|``, and ``|p - o_k|`` is at most
    the sum of the joint placements' lengths from ``k`` to the geometry's
    joint (prismatic joints add their travel) plus the distance from that
    joint to the centre of the geometry's bounding sphere plus its radius
    (rotations keep lengths). A prismatic joint moves every point at ``|w|``.
    Distance is unchanged by a rigid motion of both geometries, so only the
    joints upstream of one geometry and not of the other count; each moves
    the distance at most at its own rate. Joints of other kinds, and mimic
    joints not found in the URDF, get an infinite rate (nothing certified).
    """
    nv = model.nv
    mimic = _urdf_mimics(urdf_xml)
    step = np.zeros(model.njoints)  # |o_k - o_parent(k)| bound
    kind: list[tuple[str, int, float]] = [("fixed", 0, 0.0)]  # (kind, velocity index, scale)
    for k in range(1, model.njoints):
        jm, name = model.joints[k], model.names[k]
        short, scale = jm.shortname(), 1.0
        if short == "JointModelMimic" and name in mimic:
            short, scale = mimic[name]
        step[k] = np.linalg.norm(model.jointPlacements[k].translation)
        if short in _REVOLUTE:
            kind.append(("revolute", jm.idx_v, abs(scale)))
        elif short in _PRISMATIC:
            lo, hi = model.lowerPositionLimit[jm.idx_q], model.upperPositionLimit[jm.idx_q]
            step[k] += abs(scale) * max(abs(lo), abs(hi))
            kind.append(("prismatic", jm.idx_v, abs(scale)))
        else:
            kind.append(("other", jm.idx_v if 0 <= jm.idx_v < nv else -1, math.inf))
    per_geom = []
    for g in geom.geometryObjects:
        shape = g.geometry
        shape.computeLocalAABB()
        centre = g.placement.translation + g.placement.rotation @ np.asarray(shape.aabb_center)
        lever = float(np.linalg.norm(centre)) + float(shape.aabb_radius)
        coef: dict[int, tuple[int, float]] = {}
        chain = list(model.supports[g.parentJoint])
        for k in reversed(chain[1:]):  # from the geometry's joint towards the base
            what, iv, scale = kind[k]
            if what == "revolute":
                coef[k] = (iv, scale * lever)
            elif what == "prismatic":
                coef[k] = (iv, scale)
            else:
                coef[k] = (iv, math.inf)
            lever += step[k]
        per_geom.append(coef)
    rates = np.zeros((nv, len(geom.collisionPairs)))
    for p, cp in enumerate(geom.collisionPairs):
        ca, cb = per_geom[cp.first], per_geom[cp.second]
        for mine, other in ((ca, cb), (cb, ca)):
            for k, (iv, c) in mine.items():
                if k in other:
                    continue  # moves both geometries together
                if iv < 0:
                    rates[:, p] = math.inf
                else:
                    rates[iv, p] += c
    return rates


def _urdf_mimics(urdf_xml: str) -> dict[str, tuple[str, float]]:
    """Mimic joints of the URDF: name -> (Pinocchio kind of the joint, multiplier)."""
    try:
        root = etree.fromstring(urdf_xml.encode())
    except etree.XMLSyntaxError:  # pragma: no cover - load_robot wrote it
        return {}
    out = {}
    for j in root.iter("joint"):
        m = j.find("mimic")
        if m is None:
            continue
        kind = {"revolute": "JointModelRX", "continuous": "JointModelRX"}.get(
            j.get("type", ""), "JointModelPX" if j.get("type") == "prismatic" else "other"
        )
        out[j.get("name")] = (kind, float(m.get("multiplier", 1.0)))
    return out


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
    for col in root.iter("collision"):
        for mesh in col.iter("mesh"):
            uri = mesh.get("filename")
            if uri:
                path = robot_mesh(robot, uri)
                mesh.set("filename", str(path))
                if is_y_up(path):
                    _turn_z_up(col, mesh)
    return etree.tostring(root, encoding="unicode"), tuple(fallback)


def _turn_z_up(col: Any, mesh: Any) -> None:
    """Make a y-up (glTF) mesh z-up, as Drake does: ``<origin>`` times ``R_GF``,
    the scale in the file's axes (:mod:`ptpopt.model.meshes`)."""
    origin = col.find("origin")
    if origin is None:
        origin = etree.SubElement(col, "origin")
    rpy = [float(x) for x in origin.get("rpy", "0 0 0").split()]
    R = pin.rpy.rpyToMatrix(*rpy) @ R_Z_UP_FROM_Y_UP
    origin.set("rpy", " ".join(repr(float(x)) for x in pin.rpy.matrixToRpy(R)))
    scale = [float(x) for x in mesh.get("scale", "1 1 1").split()]
    mesh.set("scale", " ".join(repr(x) for x in file_frame_scale(scale)))


def sibling_srdf(urdf: Path) -> Path | None:
    """The SRDF of a URDF in the ROS package layout, or ``None``.

    ``pkg/urdf/NAME.urdf`` (or ``pkg/robots/``) and ``pkg/srdf/*.srdf``: the
    SRDF whose name is the longest prefix of the URDF's (``talos.srdf`` for
    ``talos_reduced.urdf``), or the only one there.
    """
    folder = urdf.parent.parent / "srdf"
    if not folder.is_dir():
        return None
    found = sorted(folder.glob("*.srdf"))
    named = [p for p in found if urdf.stem.startswith(p.stem)]
    if named:
        return max(named, key=lambda p: len(p.stem))
    return found[0] if len(found) == 1 else None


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


def distance_gradient(checker: Any, q: np.ndarray, step: float) -> np.ndarray:
    """``d min_distance / d q`` by central differences of ``checker.min_distance_near``.

    Args:
        checker: A :class:`CollisionChecker` (or anything with its
            ``min_distance_near``).
        q: Joint positions in [rad], ``(K, n_joints)``, finite.
        step: Difference step in [rad].

    Returns:
        ``(K, n_joints)`` in [m/rad] (where the closest pair changes between
        the two sides, the average of both sides' slopes).
    """
    q = np.asarray(q, dtype=float)
    n = q.shape[1]
    steps = np.eye(n) * step
    D = np.asarray(checker.min_distance_near(q, q[:, None, :] + np.concatenate([steps, -steps])))
    return (D[:, :n] - D[:, n:]) / (2 * step)
