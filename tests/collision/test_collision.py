"""Collision checker: self-collision, obstacles, speed, planar fallback."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ptpopt import InvalidInputError, load_robot
from ptpopt.collision import DISTANCE_TOLERANCE, CollisionChecker, Obstacle, load_obstacles
from ptpopt.model.library import arm_spec, robots_dir
from ptpopt.problem import build_problem

UR5_HOME = (0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0)
UR5_FOLDED = (0.0, -math.pi / 2, 3.1, 0.0, 0.0, 0.0)  # elbow folded: forearm into shoulder
UR5_WRIST_IN_BASE = (0.0, -0.86, 2.93, -1.19, -3.13, 0.0)


@pytest.fixture(scope="module")
def ur5():
    spec = arm_spec("ur5")
    assert spec is not None
    return load_robot(spec.urdf, drives=spec.sidecar, lock=spec.lock)


@pytest.fixture(scope="module")
def checker(ur5):
    return CollisionChecker(ur5)


def test_home_is_free_and_distance_plausible(checker) -> None:
    d = checker.min_distance(UR5_HOME)
    assert d.shape == (1,)
    assert 0.02 < d[0] < 0.2  # wrist_1 to ee_link, about 5 cm
    assert checker.first_collision(UR5_HOME) is None
    assert not checker.in_collision(UR5_HOME)[0]


def test_srdf_pairs_are_dropped(checker) -> None:
    assert checker.srdf is not None and checker.srdf.name == "ur5.srdf"
    pairs = {frozenset(p) for p in checker.pairs}
    assert frozenset(("base_link", "upper_arm_link")) not in pairs  # SRDF "never"
    assert frozenset(("upper_arm_link", "forearm_link")) not in pairs  # adjacent
    assert frozenset(("shoulder_link", "forearm_link")) in pairs


def test_folded_arm_collides(ur5, checker) -> None:
    assert checker.first_collision(UR5_FOLDED) == (0, ("shoulder_link", "forearm_link"))
    assert checker.min_distance(UR5_FOLDED)[0] < -0.01  # cm-deep penetration
    index, pair = checker.first_collision([UR5_HOME, UR5_HOME, UR5_WRIST_IN_BASE])
    assert index == 2 and pair[0] == "base_link" and pair[1].startswith("wrist")
    # the meshes themselves collide too, not only their convex hulls
    meshes = CollisionChecker(ur5, convex=False)
    assert meshes.in_collision([UR5_HOME, UR5_FOLDED, UR5_WRIST_IN_BASE]).tolist() == [
        False,
        True,
        True,
    ]


def test_convex_hull_distance_is_conservative(ur5, checker) -> None:
    meshes = CollisionChecker(ur5, convex=False)
    rng = np.random.default_rng(3)
    Q = rng.uniform(ur5.lower / 2, ur5.upper / 2, (60, 6))
    hull, mesh = checker.pair_distances(Q), meshes.pair_distances(Q)
    assert np.all(hull <= mesh + 1e-6)
    free = mesh.min(axis=1) > 0.05
    assert free.any()
    np.testing.assert_allclose(hull.min(axis=1)[free], mesh.min(axis=1)[free], atol=0.05)


def test_margin(ur5) -> None:
    d = CollisionChecker(ur5).min_distance(UR5_HOME)[0]
    assert CollisionChecker(ur5, margin=d + 0.01).in_collision(UR5_HOME)[0]
    assert not CollisionChecker(ur5, margin=d - 0.01).in_collision(UR5_HOME)[0]
    with pytest.raises(InvalidInputError):
        CollisionChecker(ur5, margin=-1.0)


def test_allowed_at_drops_touching_pairs(ur5) -> None:
    c = CollisionChecker(ur5, srdf=None, allowed_at=UR5_FOLDED)
    assert ("shoulder_link", "forearm_link") in c.allowed_pairs
    assert ("shoulder_link", "forearm_link") not in c.pairs
    assert c.first_collision(UR5_FOLDED) is None
    assert c.first_collision(UR5_WRIST_IN_BASE) is not None


def _box_on_path(ur5, t_frac: float = 0.5):
    q0 = np.array(UR5_HOME)
    q1 = q0 + np.array([1.2, 0.3, -0.3, 0.0, 0.0, 0.0])
    traj = build_problem(ur5, q0, q1).reference
    q_mid = traj.at_time(t_frac * traj.duration)[0]
    p = ur5.link_positions(q_mid, "wrist_2_link")
    return traj, Obstacle("crate", "box", (0.12, 0.12, 0.12), tuple(p))


def test_obstacle_on_path_is_detected(ur5, checker) -> None:
    traj, box = _box_on_path(ur5)
    free = checker.check_trajectory(traj, dt=0.01)
    assert free.collision_free and free.first_collision_time is None
    assert free.min_distance > 0.02
    blocked = CollisionChecker(ur5, obstacles=[box]).check_trajectory(traj, dt=0.01)
    assert not blocked.collision_free
    assert 0.0 < blocked.first_collision_time < 0.5 * traj.duration + 0.01
    assert "crate" in blocked.first_collision_pair
    assert blocked.min_distance < 0
    assert blocked.times[0] == 0.0 and blocked.times[-1] == pytest.approx(traj.duration)
    assert blocked.distances.shape == blocked.times.shape
    assert not blocked.distances.flags.writeable


def test_obstacle_file(ur5) -> None:
    path = robots_dir() / "obstacles_example.toml"
    obs = load_obstacles(path)
    assert [o.name for o in obs] == ["table", "wall", "ball", "post"]
    assert obs[0].size == (1.6, 1.2, 0.04) and obs[2].size == (0.08,)
    c = CollisionChecker(ur5, obstacles=path)
    assert c.first_collision(UR5_HOME) is None
    # the base link sits on the table: never paired with an obstacle
    assert not any("base_link" in p and "table" in p for p in c.pairs)
    down = (0.0, 0.0, 1.5, 0.0, 0.0, 0.0)  # upper arm horizontal, forearm down
    assert c.first_collision(down) == (0, ("forearm_link", "table"))
    assert c.min_distance(down)[0] < -0.1  # the forearm reaches 0.3 m into the table


def test_bad_obstacles(tmp_path) -> None:
    f = tmp_path / "bad.toml"
    f.write_text('[[obstacle]]\ntype = "cone"\nradius = 1\n')
    with pytest.raises(InvalidInputError, match="box, sphere, cylinder"):
        load_obstacles(f)
    f.write_text('[[obstacle]]\ntype = "sphere"\nposition = [0, 0, 0]\n')
    with pytest.raises(InvalidInputError, match="lacks radius"):
        load_obstacles(f)
    with pytest.raises(InvalidInputError, match="> 0"):
        Obstacle("x", "box", (0.1, 0.0, 0.1))
    with pytest.raises(InvalidInputError, match="not found"):
        load_obstacles(tmp_path / "missing.toml")


def test_bad_configurations(checker) -> None:
    with pytest.raises(InvalidInputError, match="shape"):
        checker.min_distance(np.zeros(5))
    with pytest.raises(InvalidInputError, match="NaN"):
        checker.first_collision([np.nan] * 6)


@pytest.mark.parametrize("step", [1e-5, 1e-4, 0.05, 0.5])
def test_min_distance_near_equals_min_distance(checker, step) -> None:
    """The difference quotients' distances: the closest pair only where it must be.

    Around configurations near contact (UR5_WRIST_IN_BASE), at steps from
    the bound's difference steps to half a radian, where the closest pair
    changes among the neighbours and the pair filter must keep the new one.
    """
    rng = np.random.default_rng(7)
    base = np.array(UR5_WRIST_IN_BASE) + rng.normal(scale=0.05, size=(6, 6))
    near = base[:, None, :] + rng.normal(scale=step, size=(6, 25, 6))
    want = checker.min_distance(near.reshape(-1, 6)).reshape(6, 25)
    got = checker.min_distance_near(base, near)
    # coal's penetration depths (these bases are 4 cm deep) move with its warm
    # start by up to its tolerance: the same query twice differs by 5e-7 m here
    np.testing.assert_allclose(got, want, rtol=0, atol=DISTANCE_TOLERANCE)
    # and, unlike min_distance, they do not depend on the queries before them
    assert np.array_equal(checker.min_distance_near(base[::-1], near[::-1])[::-1], got)
    if step == 0.5:  # the test reaches the case it is for: several closest pairs per base
        pairs = checker.pair_distances(near.reshape(-1, 6)).argmin(axis=1).reshape(6, 25)
        assert max(len(set(row)) for row in pairs.tolist()) > 1
    with pytest.raises(InvalidInputError, match="q_near must have shape"):
        checker.min_distance_near(base, near[:, 0])
    near[0, 0, 0] = np.nan
    with pytest.raises(InvalidInputError, match="NaN"):
        checker.min_distance_near(base, near)


def test_pair_distances_read_through_the_kept_proxies_are_each_querys_own(ur5) -> None:
    """The checker reads pair distances through boost.python proxies made once per scratch
    data: they give what the last query wrote, the same as the vector read afresh, query
    after query, on the checker's own data and on the difference quotients' data."""
    import pinocchio as pin

    checker = CollisionChecker(ur5)
    rng = np.random.default_rng(3)
    Q = np.array(UR5_HOME) + rng.normal(scale=0.8, size=(12, 6))
    for gdata in (checker._gdata, checker._near_data()):
        kept = checker._results(gdata)
        assert checker._results(gdata) is kept and len(kept) == checker.n_pairs
        rows = []
        for q in Q:
            pin.computeDistances(checker._model, checker._data, checker._geom, gdata, q)
            fresh = [r.min_distance for r in gdata.distanceResults]
            assert [r.min_distance for r in kept] == fresh
            rows.append(fresh)
        assert len({tuple(r) for r in rows}) == len(Q)  # the queries did differ
    # and what the public queries return, row by row, is each configuration's own (to coal's
    # warm start: a fresh checker's first query of a configuration differs in the last bits)
    D = checker.pair_distances(Q)
    for q, row in zip(Q, D, strict=True):
        np.testing.assert_allclose(
            CollisionChecker(ur5).pair_distances(q)[0], row, rtol=0, atol=DISTANCE_TOLERANCE
        )


def test_planar_2r_uses_visual_geometry() -> None:
    robot = load_robot("planar_2r")
    c = CollisionChecker(robot)
    assert c.fallback_links == ("base_link", "link1", "link2")
    assert {frozenset(p) for p in c.pairs} == {frozenset(("base_link", "link2"))}
    # at q = 0: base box corner (0.06, -0.04) to the joint-2 cylinder (x = 0.3, r = 0.03)
    expected = math.hypot(0.3 - 0.06, 0.04) - 0.03
    assert c.min_distance([0.0, 0.0])[0] == pytest.approx(expected, abs=1e-6)
    assert CollisionChecker(robot, visual_fallback=False).n_pairs == 0
    assert CollisionChecker(robot, visual_fallback=False).min_distance([0.0, 0.0])[0] == math.inf


@pytest.mark.parametrize("name", ["ur3", "ur10", "xarm7", "kinova", "z1"])
def test_every_arm_home_is_collision_free(name: str) -> None:
    spec = arm_spec(name)
    assert spec is not None
    robot = load_robot(spec.urdf, drives=spec.sidecar, lock=spec.lock)
    c = CollisionChecker(robot)
    assert c.n_pairs > 5
    assert c.first_collision(spec.home) is None
    assert 0.0 < c.min_distance(spec.home)[0] < 0.5
