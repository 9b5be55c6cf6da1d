"""The certified trajectory check (issue 13, defect 1): clearance at every instant.

- the per-pair bound on ``|d'|`` really bounds the distance change (dense samples);
- a dip into contact between two coarse samples is caught;
- the margin is strict (touching fails with ``margin=0``), a gap the bound
  cannot certify fails safe;
- ``optimize`` keeps the default 1 mm clearance, records it, and refuses a
  reference closer than it (status 3);
- regression on the reproduction of issue 13: the result keeps the clearance
  when sampled every 10 us by an independent loop over Pinocchio/coal.
"""

from __future__ import annotations

import math
import threading

import numpy as np
import pinocchio as pin
import pytest

import ptpopt
from ptpopt import load_robot
from ptpopt.collision import DEFAULT_CLEARANCE, DISTANCE_TOLERANCE, CollisionChecker, Obstacle
from ptpopt.problem import build_problem

UR5_HOME = np.array((0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0))

# issue 13's reproduction: status 0 with clearance 0.0, -1.4e-8 m at 20 us sampling
Q_START = [
    -2.0903477201919722,
    -1.4434298701235253,
    -0.6617997283575137,
    0.5655203786698815,
    -1.2608844397791454,
    -1.3054361089611675,
]
Q_GOAL = [
    2.497824589916581,
    -3.67835487525447,
    -1.8651270535072755,
    -3.339261910580475,
    2.7561459072999774,
    1.0083762391827475,
]


@pytest.fixture(scope="module")
def ur5():
    return load_robot("ur5")


class Still:
    """A trajectory that stays at one configuration (duration 1 s)."""

    def __init__(self, q):
        self.q = np.asarray(q, dtype=float)
        self.breakpoints = np.array([0.0, 1.0])

    def sample(self, dt):
        return np.linspace(0.0, 1.0, int(round(1.0 / dt)) + 1)

    def at_time(self, t):
        t = np.atleast_1d(t)
        q = np.broadcast_to(self.q, (len(t), len(self.q))).copy()
        return q, np.zeros_like(q), np.zeros_like(q)


def _perturbed(problem):
    alpha = np.full(len(problem.free), 0.5 * problem.duration)
    lb, ub = problem.h1_bounds(list(problem.free), alpha)
    return problem.trajectory(alpha, 0.9 * np.where(np.arange(len(ub)) % 2, lb, ub))


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_pair_rates_bound_the_distance_change(name) -> None:
    """|d(t + h) - d(t)| <= rate . max|v| h (+ coal's tolerance) on dense samples."""
    robot = load_robot(name)
    checker = CollisionChecker(robot)
    assert np.all(np.isfinite(checker.pair_rates)) and np.all(checker.pair_rates >= 0)
    rng = np.random.default_rng(5)
    lo, hi = robot.lower, robot.upper
    trajs = []
    for _ in range(2):
        q0 = rng.uniform(lo + 0.2 * (hi - lo), lo + 0.8 * (hi - lo))
        q1 = rng.uniform(lo + 0.2 * (hi - lo), lo + 0.8 * (hi - lo))
        problem = build_problem(robot, q0, q1)
        trajs += [problem.reference, _perturbed(problem)]
    h = 1e-3
    for traj in trajs:
        t = np.arange(0.0, traj.duration, h)
        q, v, _ = traj.at_time(t)
        D = checker.pair_distances(q)
        speed = np.maximum(np.abs(v[:-1]), np.abs(v[1:]))  # exact: v is linear within 1 ms
        bound = speed @ checker.pair_rates * h
        excess = np.abs(np.diff(D, axis=0)) - bound
        assert excess.max() <= 2 * DISTANCE_TOLERANCE, excess.max()
        # and the bound is not vacuous: within a factor ~20 of the fastest change
        assert np.abs(np.diff(D, axis=0)).max() > bound.max() / 20


def test_dip_between_coarse_samples_is_caught(ur5) -> None:
    """A 4 mm pin where the tool passes between two samples 50 ms apart."""
    q1 = UR5_HOME + np.array([1.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    traj = build_problem(ur5, UR5_HOME, q1).reference
    dt = 0.05
    t = traj.sample(dt)
    k = len(t) // 2
    t_mid = 0.5 * (t[k] + t[k + 1])
    tip = ur5.link_positions(traj.at_time(t_mid)[0], "ee_link")
    pin_ = Obstacle("pin", "sphere", (0.004,), tuple(float(x) for x in tip))
    checker = CollisionChecker(ur5, obstacles=[pin_])
    coarse = checker.min_distance(traj.at_time(t)[0])
    assert coarse.min() > DEFAULT_CLEARANCE  # premise: every coarse sample is clear
    assert checker.min_distance(traj.at_time(t_mid)[0])[0] < 0  # but the tool goes through
    check = checker.check_trajectory(traj, dt=dt, margin=DEFAULT_CLEARANCE)
    assert not check.collision_free and check.certified
    assert t[k] < check.first_collision_time < t[k + 1]
    assert "pin" in check.first_collision_pair
    assert check.min_distance < 0
    assert "collision or clearance" in check.describe() and "pin" in check.describe()
    # far fewer samples than a uniform grid that would have found it
    assert len(check.times) < 100
    # without the pin: certified collision-free with the same coarse step
    free = CollisionChecker(ur5).check_trajectory(traj, dt=dt, margin=DEFAULT_CLEARANCE)
    assert free.collision_free and free.min_distance > DEFAULT_CLEARANCE


def test_margin_is_strict_and_uncertifiable_gaps_fail_safe(ur5) -> None:
    checker = CollisionChecker(ur5)
    d = float(checker.min_distance(UR5_HOME)[0])
    still = Still(UR5_HOME)
    assert checker.check_trajectory(still, dt=0.1, margin=d - 1e-4).collision_free
    at = checker.check_trajectory(still, dt=0.1, margin=d)  # distance == margin: fails
    assert not at.collision_free and at.first_collision_time == 0.0
    # a moving arm whose clearance is 1e-7 m above the margin: the bound cannot
    # certify it with samples 10 ms apart, so the check errs on the safe side
    traj = build_problem(ur5, UR5_HOME, UR5_HOME + np.array([1.5, 0, 0, 0, 0, 0])).reference
    d_min = checker.check_trajectory(traj, margin=0.0).min_distance
    tight = checker.check_trajectory(traj, margin=d_min - 1e-7, min_step=0.01)
    assert not tight.collision_free and not tight.certified
    assert tight.min_distance > d_min - 1e-7
    assert "not certified" in tight.describe()


def test_checker_cached_per_robot_and_obstacles(ur5) -> None:
    a = CollisionChecker.for_robot(ur5)
    assert CollisionChecker.for_robot(ur5) is a
    ball = Obstacle("ball", "sphere", (0.05,), (0.5, 0.0, 0.5))
    b = CollisionChecker.for_robot(ur5, [ball])
    assert b is not a and CollisionChecker.for_robot(ur5, (ball,)) is b
    assert b.obstacles == (ball,)
    # a checker keeps scratch data: another thread gets its own
    other = []
    worker = threading.Thread(target=lambda: other.append(CollisionChecker.for_robot(ur5)))
    worker.start()
    worker.join()
    assert other[0] is not a and other[0].pairs == a.pairs


def test_default_clearance_recorded_and_zero_means_no_contact() -> None:
    robot = load_robot("planar_2r")
    res = ptpopt.optimize(robot, [0.0, 0.5], [1.0, 1.5])
    assert DEFAULT_CLEARANCE == 1e-3
    assert res.options["min_clearance"] == DEFAULT_CLEARANCE
    assert res.min_distance_opt is not None and res.min_distance_opt > DEFAULT_CLEARANCE
    zero = ptpopt.optimize(robot, [0.0, 0.5], [1.0, 1.5], min_clearance=0)
    assert zero.options["min_clearance"] == 0
    assert zero.min_distance_opt is not None and zero.min_distance_opt > 0


def test_reference_closer_than_the_clearance_is_status_3() -> None:
    robot = load_robot("planar_2r")
    ref = ptpopt.optimize(robot, [0.0, 0.5], [1.0, 1.5])
    clearance = round(ref.min_distance_ref + 0.01, 3)  # just above the reference's
    res = ptpopt.optimize(robot, [0.0, 0.5], [1.0, 1.5], min_clearance=clearance)
    assert not res.success and res.status == 3
    assert "reference" in res.message and f"{clearance:g} m" in res.message


def _dense_min_distance(robot, traj, step: float, coarse: float = 1e-3) -> tuple[float, float]:
    """Smallest distance over samples ``step`` apart: a loop of our own over Pinocchio/coal.

    Sampled every ``coarse`` first; then every ``step`` inside each coarse
    interval that could hold the minimum: one whose lower end value is within
    twice the largest change between coarse neighbours of the coarse minimum
    (a dip inside an interval falls at most about half that change below its
    ends, at the rates seen on the coarse grid). Every other interval lies
    higher than that margin, so skipping it cannot hide the minimum.
    """
    checker = CollisionChecker(robot)  # a fresh one: its pairs, not the cached checker
    model, geom = robot.model, checker._geom
    data, gdata = model.createData(), geom.createData()
    for req in gdata.distanceRequests:
        req.enable_signed_distance = True
    results = gdata.distanceResults

    def distances(t: np.ndarray) -> np.ndarray:
        out = np.empty(t.size)
        for i, q in enumerate(traj.at_time(t)[0]):
            out[i] = results[pin.computeDistances(model, data, geom, gdata, q)].min_distance
        return out

    tc = np.linspace(0.0, traj.duration, max(2, math.ceil(traj.duration / coarse) + 1))
    dc = distances(tc)
    margin = 2.0 * float(np.max(np.abs(np.diff(dc))))
    k = int(np.argmin(dc))
    worst, t_worst = float(dc[k]), float(tc[k])
    low = np.minimum(dc[:-1], dc[1:])
    windows = np.flatnonzero(low <= worst + margin)
    for i in windows:
        t = np.arange(tc[i], tc[i + 1], step)
        d = distances(t)
        j = int(np.argmin(d))
        if d[j] < worst:
            worst, t_worst = float(d[j]), float(t[j])
    return worst, t_worst


def test_issue13_success_keeps_the_clearance_at_10_us(ur5) -> None:
    res = ptpopt.optimize(ur5, Q_START, Q_GOAL)
    assert res.options["min_clearance"] == DEFAULT_CLEARANCE
    if not res.success:  # nothing to check: only a success makes the promise
        return
    assert res.min_distance_opt is not None and res.min_distance_opt > DEFAULT_CLEARANCE
    worst, at = _dense_min_distance(ur5, res.optimal, 1e-5)
    assert worst >= DEFAULT_CLEARANCE, (worst, at)
