"""The :class:`CollisionChecker`: distances between an arm's bodies and to obstacles."""

from __future__ import annotations

import math
import os
import threading
import warnings
import weakref
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..exceptions import InvalidInputError
from ..model.library import arm_spec_for_urdf
from ..model.robot import Robot
from .geometry import robot_geometry
from .obstacles import Obstacle, obstacle_tuple
from .pairs import candidate_pairs, sibling_srdf, srdf_disabled_pairs
from .trajectory import DISTANCE_TOLERANCE, TrajectoryChecks, pair_rates

_CHECKERS = threading.local()
"""Checkers built by :meth:`CollisionChecker.for_robot`: per thread (a checker
keeps scratch data), per robot (weakly) and per obstacle set."""


class CollisionChecker(TrajectoryChecks):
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
        geom, self.fallback_links = robot_geometry(robot, visual_fallback, convex)
        n_robot = geom.ngeoms
        self.robot_geometries = tuple(
            model.frames[g.parentFrame].name for g in geom.geometryObjects
        )
        obs = obstacle_tuple(obstacles)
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
        disabled = srdf_disabled_pairs(srdf_path) if srdf_path is not None else set()
        self.srdf = Path(srdf_path) if srdf_path is not None else None
        pairs = candidate_pairs(model, joint_of, names, n_robot, len(obs), disabled, self_collision)
        for i, j in pairs:
            geom.addCollisionPair(pin.CollisionPair(i, j))
        self._names = names
        self._result_lists: dict[int, tuple[Any, list[Any]]] = {}  # see _results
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
        self.pair_rates = pair_rates(model, self._geom, robot.urdf_xml)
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
        obs = obstacle_tuple(obstacles)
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
        self._result_lists = {}  # proxies into the old data's results (see _results)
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

    def _results(self, gdata: Any) -> list[Any]:
        """``gdata.distanceResults`` as a list, made once per scratch data.

        Each entry is boost.python's proxy to one element of the C++ vector,
        which ``computeDistances`` overwrites in place: a read gives what the
        last query wrote. Iterating the vector afresh made new proxies every
        time: reading the UR5's 16 pair distances took 12.6 µs so, and 2.2 µs
        from this list (measured). The list keeps ``gdata`` alive with it.
        New pairs need new scratch data (:meth:`_new_data`), which clears it.
        """
        cached = self._result_lists.get(id(gdata))  # kept alive here, so its id is its own
        if cached is None:
            cached = self._result_lists[id(gdata)] = (gdata, list(gdata.distanceResults))
        return cached[1]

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
        results = self._results(gdata)
        for s, q in enumerate(Q):
            pin.computeDistances(model, data, geom, gdata, q)
            out[s] = [r.min_distance for r in results]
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
        results = self._results(gdata)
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
        results = self._results(gdata)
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
