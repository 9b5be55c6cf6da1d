"""Trajectories checked between samples: the bound on each pair's rate, the refinement.

See the package docstring (:mod:`ptpopt.collision`) for the bound and its guarantee.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin
from lxml import etree

from ..exceptions import InvalidInputError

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


class TrajectoryChecks:
    """:meth:`check_trajectory`: a motion checked at every instant, by a bound between samples.

    Part of :class:`~ptpopt.collision.checker.CollisionChecker`, which holds the
    geometry (``_model``, ``_data``, ``_geom``, ``_gdata``), the pair queries
    (``_check_q``, ``_pair_names``, ``n_pairs``, ``_results``) and :attr:`pair_rates`.
    """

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
        results = self._results(gdata)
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


def pair_rates(model: Any, geom: Any, urdf_xml: str) -> np.ndarray:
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
