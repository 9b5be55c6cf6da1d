"""Obstacles and drive limits (torque, current, voltage) hold on real arms.

Every check of a returned motion is made twice: with what ``optimize``
reports (``Result.breakdown_opt``, ``Result.min_distance_opt``) and
independently, by sampling the motion on a fine time grid and evaluating
the dynamics (:meth:`Robot.inverse_dynamics`) and a separately built
:class:`CollisionChecker` at the samples.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
from pathlib import Path

import numpy as np
import pytest

import ptpopt
from ptpopt.collision import CollisionChecker, Obstacle
from ptpopt.energy import energy
from ptpopt.model.drives import FIELDS
from ptpopt.model.library import robots_dir
from ptpopt.problem import build_problem, constraints

from ..independent import friction
from ..optimize.test_optimize import check_contract

DEG = math.pi / 180
UR5_MOVE = (
    (0.0, -90 * DEG, 90 * DEG, -90 * DEG, -90 * DEG, 0.0),
    (70 * DEG, -60 * DEG, 70 * DEG, -100 * DEG, -90 * DEG, 30 * DEG),
)
PANDA_MOVE = (
    (0.0, -45 * DEG, 0.0, -135 * DEG, 0.0, 90 * DEG, 45 * DEG),
    (45 * DEG, -10 * DEG, 15 * DEG, -115 * DEG, 0.0, 110 * DEG, 45 * DEG),
)
MOVES = {"ur5": UR5_MOVE, "panda": PANDA_MOVE}  # as in examples/03_arms_savings.py
R2_MOVE = ((-0.68, 1.91), (1.07, 1.32))  # planar_2r, as in tests/optimize/test_optimize.py

DYN_DT = 1e-4
"""Sample step [s] of the independent drive-limit and speed checks (~5800 samples)."""

COLLISION_DT = 5e-4
"""Sample step [s] of the independent collision checks (10x finer than optimize's)."""

PEAK_RTOL = 1e-4
"""Relative tolerance of sampled peaks against a drive limit.

``optimize`` holds the limits exactly on ``breakdown.peak_*``: the maxima of
each piece's 8-node Gauss-Legendre interpolant on a 33-point grid. On a long
piece (the reference's cruise and deceleration, T/3) the grid points are
5.6 ms apart and can miss an interior maximum: an exact RNEA sample there is
up to 1.8e-5 relative above the reported peak (panda reference,
panda_joint2; ``test_reported_peak_is_not_below_the_sampled_peak``). The
samples themselves (0.1 ms apart) miss a smooth maximum by far less. 1e-4
covers that, and is 1000 times smaller than the gaps between the limits set
below and the peaks they must stop (10 % or more)."""

SPEED_RTOL = 1e-12
"""Relative tolerance on speed limits (the planner keeps a 1e-10 margin)."""

LIMITS = {
    "peak_torque": "peak_torque",
    "max_current": "peak_current",
    "bus_voltage": "peak_voltage",
}
"""Drive limit field -> the breakdown peak it bounds."""

BALL = Obstacle("ball", "sphere", (0.03,), (0.30, 0.415, 0.545))
"""A ball of 3 cm radius beside the UR5's reference path, on its unconstrained optimum.

Found by sampling the wrist links' origins of both motions
(:meth:`Robot.link_positions`) near t = 0.33 s, where the optimum's wrist 3
is 8.5 cm from the reference's, and moving a ball out along that offset
until the reference clears it by 2 cm while the optimum still passes 2.5 cm or more
deep into it; ``test_ball_blocks_only_the_unconstrained_optimum`` checks
that premise on the current optimiser."""

CLEARANCE = 0.002
"""``min_clearance`` [m] for the obstacle test: optimize checks collisions
only at its 5 ms samples, so the fine-grid check needs a small margin (see
``test_obstacle_avoided_between_samples_without_clearance``)."""


# --------------------------------------------------------------- helpers
def with_drives(
    name: str, base: ptpopt.Robot, joint: str, sidecar: Path | None = None, **fields: float
) -> ptpopt.Robot:
    """``base``'s robot again, with ``fields`` overridden on one joint's drive.

    The drives go in as a ``drives=`` mapping of :class:`Drive`, or, with
    ``sidecar``, as a TOML sidecar file written there.
    """
    drives = {
        n: dataclasses.replace(base.drives[n], **(fields if n == joint else {}))
        for n in base.joint_names
    }
    if sidecar is None:
        return ptpopt.load_robot(name, drives=drives)
    lines = []
    for n, d in drives.items():
        lines.append(f"[drives.{n}]")
        lines += [f"{k} = {getattr(d, k)!r}" for k in FIELDS if getattr(d, k) is not None]
    sidecar.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return ptpopt.load_robot(name, drives=sidecar)


def samples(traj, dt: float = DYN_DT):
    """``(t, q, v, a)`` of a trajectory at ``0, dt, ..., T``."""
    t = np.asarray(traj.sample(dt), dtype=float)
    q, v, a = traj.at_time(t)
    return t, np.asarray(q), np.asarray(v), np.asarray(a)


def sampled_drive_state(robot: ptpopt.Robot, traj, dt: float = DYN_DT):
    """Motor torque [N m], current [A], voltage [V] and power [W] at the samples.

    Independent of :mod:`ptpopt.energy`: ``tau`` from RNEA plus the joint
    friction (:func:`tests.independent.friction`, from the drive fields),
    then ``tau_mot = tau / (eta kr)``, ``i = tau_mot / kt``,
    ``v_a = Ra i + kv kr qdot`` (every bundled drive has ``La = 0``).
    """
    t, q, v, a = samples(traj, dt)
    tau = robot.inverse_dynamics(q, v, a) + friction(robot, v)
    d = [robot.drives[n] for n in robot.joint_names]
    assert all(x.inductance == 0 for x in d)
    eta_kr = np.array([x.efficiency * x.gear_ratio for x in d])
    kt = np.array([x.torque_constant for x in d])
    tau_mot = tau / eta_kr
    cur = tau_mot / kt
    ra = np.array([x.resistance for x in d])
    volt = ra * cur + np.array([x.kv * x.gear_ratio for x in d]) * v
    return t, {
        "peak_torque": tau_mot,
        "peak_current": cur,
        "peak_voltage": volt,
        "power": volt * cur,
    }


def sampled_peaks(robot: ptpopt.Robot, traj) -> dict[str, np.ndarray]:
    """Per-joint ``max |.|`` of motor torque, current and voltage at the samples."""
    _, s = sampled_drive_state(robot, traj)
    return {k: np.abs(s[k]).max(axis=0) for k in ("peak_torque", "peak_current", "peak_voltage")}


def assert_drive_limits(robot: ptpopt.Robot, res) -> None:
    """Every drive limit holds: reported peaks exactly, sampled ones within PEAK_RTOL."""
    peaks = sampled_peaks(robot, res.optimal)
    for k, name in enumerate(robot.joint_names):
        for lim_field, peak_field in LIMITS.items():
            limit = getattr(robot.drives[name], lim_field)
            if limit is None:
                continue
            reported = getattr(res.breakdown_opt[name], peak_field)
            assert reported <= limit, (name, lim_field, reported, limit)
            assert peaks[peak_field][k] <= limit * (1 + PEAK_RTOL), (
                name,
                lim_field,
                peaks[peak_field][k],
                limit,
            )


# --------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def ur5() -> ptpopt.Robot:
    return ptpopt.load_robot("ur5")


@pytest.fixture(scope="module")
def ur5_free(ur5):
    """The UR5 move's optimum with no collision check; no bundled drive limit binds."""
    res = ptpopt.optimize(ur5, *UR5_MOVE, collision=False)
    assert res.success and res.saving_percent > 5
    assert_drive_limits(ur5, res)  # the sidecar's limits are far from binding
    return res


@pytest.fixture(scope="module")
def r2() -> ptpopt.Robot:
    return ptpopt.load_robot("planar_2r")


@pytest.fixture(scope="module")
def r2_free(r2):
    res = ptpopt.optimize(r2, *R2_MOVE)
    assert res.success and res.free == ("joint2",)
    return res


# --------------------------------------------------------------- 1. obstacles
def test_ball_blocks_only_the_unconstrained_optimum(ur5, ur5_free) -> None:
    """Premise of the obstacle tests, on the link paths and on the collision geometry."""
    _, q_ref, _, _ = samples(ur5_free.reference, COLLISION_DT)
    _, q_opt, _, _ = samples(ur5_free.optimal, COLLISION_DT)
    centre = np.array(BALL.position)
    # the wrist links' origins (on the joint axes, inside the ~5 cm thick wrist
    # geometry) pass the ball's centre 2.5 cm or more closer on the optimum
    for link in ("wrist_1_link", "wrist_2_link", "wrist_3_link"):
        d_ref = np.linalg.norm(ur5.link_positions(q_ref, link) - centre, axis=1).min()
        d_opt = np.linalg.norm(ur5.link_positions(q_opt, link) - centre, axis=1).min()
        assert d_opt + 0.025 < d_ref, (link, d_opt, d_ref)
    checker = CollisionChecker(ur5, obstacles=[BALL])
    ref = checker.check_trajectory(ur5_free.reference, dt=COLLISION_DT)
    opt = checker.check_trajectory(ur5_free.optimal, dt=COLLISION_DT)
    assert ref.collision_free and ref.min_distance > 0.01
    assert not opt.collision_free and opt.min_distance < -0.01
    assert "ball" in opt.first_collision_pair


def test_obstacle_on_the_optimum_is_avoided(ur5, ur5_free) -> None:
    res = ptpopt.optimize(ur5, *UR5_MOVE, obstacles=[BALL], min_clearance=CLEARANCE)
    check_contract(ur5, res)
    assert res.status in (0, 2)
    # what optimize reports: sampled every 5 ms, the clearance is kept
    assert res.min_distance_opt is not None and res.min_distance_opt >= CLEARANCE
    assert res.min_distance_ref is not None and res.min_distance_ref > 0.01
    # independently: 10x finer samples, a checker built here, self-collision included
    fine = CollisionChecker(ur5, obstacles=[BALL]).check_trajectory(res.optimal, dt=COLLISION_DT)
    assert fine.collision_free and fine.min_distance >= 0, (fine.min_distance, fine.closest_pair)
    # still saves energy, but less than the optimum that goes through the ball
    assert ur5_free.energy_opt < res.energy_opt < res.energy_ref
    assert res.energy_opt == pytest.approx(energy(ur5, res.optimal).total, rel=1e-12)
    # the message says what happened: the ball was hit, then the clearance was
    # a constraint of the search (or, failing that, the laws were scaled back)
    assert "collision" in res.message and "ball" in res.message
    assert "clearance was then a constraint" in res.message or "scaled by" in res.message
    assert_drive_limits(ur5, res)


def assert_keeps_the_clearance(ur5: ptpopt.Robot, r: ptpopt.Result) -> None:
    """The contract, and the clearance from the ball as reported and on a 10x finer check."""
    check_contract(ur5, r)
    assert r.min_distance_opt is not None and r.min_distance_opt >= CLEARANCE
    fine = CollisionChecker(ur5, obstacles=[BALL]).check_trajectory(
        r.optimal, dt=COLLISION_DT, margin=CLEARANCE
    )
    assert fine.collision_free, (fine.min_distance, fine.closest_pair)


def test_clearance_constraint_beats_the_scale_back(ur5, ur5_free, monkeypatch) -> None:
    """Imposing the clearance in the search keeps more saving than scaling all laws back."""
    dt_mod = importlib.import_module("ptpopt.optimize.double_trapezoid.solver")
    res = ptpopt.optimize(ur5, *UR5_MOVE, obstacles=[BALL], min_clearance=CLEARANCE)
    assert "clearance was then a constraint" in res.message, res.message
    monkeypatch.setattr(dt_mod, "_clearance_constrained", lambda *a, **k: None)
    scaled = ptpopt.optimize(ur5, *UR5_MOVE, obstacles=[BALL], min_clearance=CLEARANCE)
    assert "scaled by" in scaled.message and "constraint" not in scaled.message
    for r in (res, scaled):
        assert_keeps_the_clearance(ur5, r)
    # measured: 18.84 J against 20.90 J, 8.8 % of E_ref (23.32 J) lower; the
    # optimum through the ball is lower still
    assert res.energy_opt < scaled.energy_opt - 0.02 * res.energy_ref
    assert ur5_free.energy_opt < res.energy_opt


def test_only_later_candidates_scale_back_against_the_motion_held(ur5, monkeypatch) -> None:
    """The first candidate's scale-back runs to its end (it has nothing to beat); a later one
    gets the energy of the motion already held and a positive slope bound (SCALE_SLOPE times
    the reference's sum_j ∫|P_j|), and what it returns after stopping early does not win."""
    calls = []
    validate = constraints.CandidateValidator.validate

    def spy(self, candidate, scaled, beat=None, slope=0.0):
        found = validate(self, candidate, scaled, beat, slope)
        calls.append((beat, slope, found))
        return found

    monkeypatch.setattr(constraints.CandidateValidator, "validate", spy)
    res = ptpopt.optimize(ur5, *UR5_MOVE, obstacles=[BALL], min_clearance=CLEARANCE)
    assert "clearance was then a constraint" in res.message, res.message
    assert calls[0][0] is None and calls[0][2].scale < 1  # rank 0, scaled back
    ref = res.breakdown_ref
    want = constraints.SCALE_SLOPE * sum(j.total + j.braking for j in ref.joints)
    held = [c for c in calls if c[0] is not None]
    assert held, "no later candidate was scaled back: the test misses its case"
    seen = [c[2].breakdown.total for c in calls if c[2].breakdown is not None]
    for beat, slope, found in held:
        assert slope == pytest.approx(want, rel=1e-6) and slope > 0
        assert any(abs(beat - e) <= 1e-12 * abs(e) for e in seen)  # a motion held
        assert found.breakdown.total > beat  # stopped early, and lost
    assert res.energy_opt == pytest.approx(min(seen), rel=1e-12)


# Regression: collisions were once checked only at 5 ms samples, so the
# returned motion dipped into the ball between them (-8.5e-5 m at t = 0.322 s).
def test_obstacle_avoided_between_samples_without_clearance(ur5) -> None:
    res = ptpopt.optimize(ur5, *UR5_MOVE, obstacles=[BALL])
    assert res.success and res.min_distance_opt is not None and res.min_distance_opt >= 0
    assert "clearance was then a constraint" in res.message or "scaled by" in res.message
    fine = CollisionChecker(ur5, obstacles=[BALL]).check_trajectory(res.optimal, dt=COLLISION_DT)
    assert fine.min_distance >= 0, (fine.min_distance, fine.closest_pair, fine.time_of_min)


def test_reference_that_collides_is_reported_not_optimised(ur5, ur5_free) -> None:
    # a 6 cm cube around the reference's wrist 2 at mid-move
    ref = ur5_free.reference
    q_mid = ref.at_time(np.array([0.5 * ref.duration]))[0][0]
    centre = ur5.link_positions(q_mid, "wrist_2_link")
    block = Obstacle("block", "box", (0.06, 0.06, 0.06), tuple(float(x) for x in centre))
    res = ptpopt.optimize(ur5, *UR5_MOVE, obstacles=[block])
    assert not res.success and res.status == 3
    assert res.optimal is res.reference and res.energy_opt == res.energy_ref
    assert res.min_distance_ref is not None and res.min_distance_ref < 0
    assert "reference" in res.message and "collides" in res.message
    # the message names the pair: the block and a link that does penetrate it
    checker = CollisionChecker(ur5, obstacles=[block])
    links = [g for g in checker.robot_geometries if g in res.message]
    assert "block" in res.message and len(links) == 1, res.message
    dist = checker.pair_distances(samples(res.reference, COLLISION_DT)[1])
    k = checker.pairs.index((links[0], "block"))
    assert dist[:, k].min() < 0


# --------------------------------------------------------------- 2. drive limits bind
BINDING = [
    # (robot, joint, drive limit): the unconstrained optimum exceeds the reference's peak
    ("ur5", "shoulder_lift_joint", "peak_torque"),
    ("ur5", "elbow_joint", "max_current"),
    ("planar_2r", "joint2", "bus_voltage"),
]


@pytest.mark.parametrize(("name", "joint", "lim_field"), BINDING)
def test_drive_limit_binds_and_holds(request, name, joint, lim_field) -> None:
    base = request.getfixturevalue("ur5" if name == "ur5" else "r2")
    free = request.getfixturevalue("ur5_free" if name == "ur5" else "r2_free")
    move = UR5_MOVE if name == "ur5" else R2_MOVE
    peak_field = LIMITS[lim_field]
    k = base.joint_names.index(joint)
    # peaks of both motions, reported and sampled; the limit goes half-way between
    p_ref = max(
        getattr(free.breakdown_ref[joint], peak_field),
        sampled_peaks(base, free.reference)[peak_field][k],
    )
    p_free = min(
        getattr(free.breakdown_opt[joint], peak_field),
        sampled_peaks(base, free.optimal)[peak_field][k],
    )
    assert p_free > 1.2 * p_ref, (p_ref, p_free)
    limit = p_ref + 0.5 * (p_free - p_ref)
    robot = with_drives(name, base, joint, **{lim_field: limit})
    assert getattr(robot.drives[joint], lim_field) == limit

    res = ptpopt.optimize(robot, *move, collision=False)
    check_contract(robot, res)
    assert res.status in (0, 2)
    reported = getattr(res.breakdown_opt[joint], peak_field)
    sampled = sampled_peaks(robot, res.optimal)[peak_field][k]
    assert reported <= limit
    assert sampled <= limit * (1 + PEAK_RTOL), (sampled, limit)
    # the limit is active: the penalised optimum goes up to it, not back to the reference
    assert reported >= 0.9 * limit and sampled >= 0.9 * limit
    assert_drive_limits(robot, res)  # and every other joint's limits still hold
    # the constraint costs energy, but the move still saves some
    assert free.energy_opt * (1 - 1e-9) <= res.energy_opt < res.energy_ref
    assert res.energy_opt > free.energy_opt
    assert res.energy_ref == free.energy_ref  # same reference, same drives otherwise


# --------------------------------------------------------------- 3. reference violates
VIOLATED = [
    # (robot, joint, drive limit, its words in the message, unit, via a TOML sidecar)
    ("ur5", "shoulder_lift_joint", "peak_torque", "peak torque", "N m", True),
    ("ur5", "wrist_3_joint", "bus_voltage", "bus voltage", "V", False),
    ("planar_2r", "joint1", "peak_torque", "peak torque", "N m", False),
    ("planar_2r", "joint2", "max_current", "max current", "A", True),
]


@pytest.mark.parametrize(("name", "joint", "lim_field", "words", "unit", "toml"), VIOLATED)
def test_reference_violating_a_drive_limit_is_reported(
    request, tmp_path, name, joint, lim_field, words, unit, toml
) -> None:
    base = request.getfixturevalue("ur5" if name == "ur5" else "r2")
    free = request.getfixturevalue("ur5_free" if name == "ur5" else "r2_free")
    move = UR5_MOVE if name == "ur5" else R2_MOVE
    ref_peak = getattr(free.breakdown_ref[joint], LIMITS[lim_field])
    limit = 0.9 * ref_peak
    sidecar = tmp_path / f"{name}.drives.toml" if toml else None
    robot = with_drives(name, base, joint, sidecar, **{lim_field: limit})
    assert getattr(robot.drives[joint], lim_field) == limit
    res = ptpopt.optimize(robot, *move)
    assert not res.success and res.status == 3
    assert res.optimal is res.reference and res.energy_opt == res.energy_ref
    assert res.parameters == () and res.x.size == 0
    msg = res.message
    assert "reference" in msg and "violates" in msg, msg
    assert joint in msg and words in msg and f"{limit:.6g} {unit}" in msg, msg
    # only the overridden joint is named
    others = [n for n in robot.joint_names if n != joint and f"{n}:" in msg]
    assert others == [], msg


# Regression: peaks were once the maxima on 33 grid points per piece, 1.8e-5
# relative below the true peak of panda_joint2 (0.4011300 N m at t = 0.37517 s).
def test_reported_peak_is_not_below_the_sampled_peak() -> None:
    robot = ptpopt.load_robot("panda")
    ref = build_problem(robot, *PANDA_MOVE).reference
    reported = energy(robot, ref)["panda_joint2"].peak_torque
    k = robot.joint_names.index("panda_joint2")
    _, s = sampled_drive_state(robot, ref, dt=1e-5)
    sampled = np.abs(s["peak_torque"][:, k]).max()
    assert sampled <= reported * (1 + 1e-9), (sampled, reported, sampled / reported - 1)


# --------------------------------------------------------------- 4. end to end
ENERGY_RTOL = 1e-4
"""Energy from 10 us samples (trapezoid rule on max(P, 0)) vs the reported one.

The power jumps at the laws' breakpoints, which the samples do not resolve,
so the trapezoid rule is off by about ``dt`` times the jumps: about 1e-5
relative on these moves."""


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_every_limit_holds_at_every_sample(name) -> None:
    robot = ptpopt.load_robot(name)  # bundled drive sidecar, with its drive limits
    assert any(robot.drives[n].peak_torque is not None for n in robot.joint_names)
    obstacles = robots_dir() / "obstacles_example.toml"
    res = ptpopt.optimize(robot, *MOVES[name], obstacles=obstacles)
    check_contract(robot, res)
    assert res.status in (0, 2) and res.saving_percent > 1
    for traj in (res.reference, res.optimal):
        # speed and position limits, every 0.1 ms
        _, q, v, _ = samples(traj)
        assert np.all(np.abs(v) <= robot.velocity_limit * (1 + SPEED_RTOL))
        assert np.all(q >= robot.lower) and np.all(q <= robot.upper)
        # collision-free: self-collision and the example cell, every 0.5 ms
        fine = CollisionChecker(robot, obstacles=obstacles).check_trajectory(traj, dt=COLLISION_DT)
        assert fine.collision_free and fine.min_distance >= 0, (
            fine.min_distance,
            fine.closest_pair,
        )
    assert res.min_distance_opt is not None and res.min_distance_opt >= 0
    # drive limits from the sidecar, reported and sampled
    assert_drive_limits(robot, res)
    # energy does not increase; the reported energies are those of the motions
    assert res.energy_opt <= res.energy_ref
    assert res.energy_opt == pytest.approx(energy(robot, res.optimal).total, rel=1e-12)
    assert res.energy_ref == pytest.approx(energy(robot, res.reference).total, rel=1e-12)
    for traj, e in ((res.reference, res.energy_ref), (res.optimal, res.energy_opt)):
        t, s = sampled_drive_state(robot, traj, dt=1e-5)
        sampled_e = np.trapezoid(np.maximum(s["power"], 0.0), t, axis=0).sum()
        assert sampled_e == pytest.approx(e, rel=ENERGY_RTOL)


def test_clearance_distances_of_a_non_finite_point_count_as_contact(ur5) -> None:
    """A NaN SLSQP iterate gets a finite, failing distance, not an error from the checker."""
    from types import SimpleNamespace

    from ptpopt.optimize.double_trapezoid.active_set import Constraints
    from ptpopt.optimize.double_trapezoid.clearance import Distances

    problem = build_problem(ur5, *UR5_MOVE)
    run = SimpleNamespace(problem=problem, checker=CollisionChecker(ur5))
    dist = Distances(run, Constraints.of(problem))
    nf = len(problem.free)
    Z = np.zeros((2, 2 * nf))
    Z[:, :nf] = 0.5
    Z[1, nf] = np.nan
    out = dist(Z)
    assert out.shape == (2, len(dist.t))
    assert np.all(np.isfinite(out[0])) and out[0].min() > 0  # h1 = 0: the reference, clear
    assert np.all(out[1] == -1.0)


def test_messages_show_a_tiny_excess_and_a_tiny_scale_back(ur5) -> None:
    """A search that ends on a limit exceeds it by 1e-7 or so; six digits would hide it."""
    from types import SimpleNamespace

    from ptpopt.problem.constraints import drive_violations, scale_text

    assert scale_text(0.5) == "0.5" and scale_text(1.0) == "1"
    assert scale_text(1.0 - 3.1e-6) == "1 - 3.1e-06"  # not "1", which says nothing was scaled
    name = ur5.joint_names[1]
    limit = ur5.drives[name].peak_torque
    joint = SimpleNamespace(joint=name, peak_torque=limit * (1 + 2e-7), peak_current=0.0,
                            peak_voltage=0.0)  # fmt: skip
    (msg,) = drive_violations(ur5, SimpleNamespace(joints=[joint]))
    want = f"peak torque {limit:.6g} N m > peak torque {limit:.6g} N m (by 2e-07 of it)"
    assert msg == f"{name}: {want}"


def test_piecewise_linear_law_imposes_the_clearance(ur5, monkeypatch) -> None:
    """The richer law's search sees the clearance too: better than scaling it back."""
    pl = importlib.import_module("ptpopt.optimize.piecewise_linear.slsqp")
    kw = {
        "obstacles": [BALL],
        "min_clearance": CLEARANCE,
        "law": "piecewise-linear",
    }
    res = ptpopt.optimize(ur5, *UR5_MOVE, **kw)
    assert "the clearance was a constraint of the search" in res.message, res.message
    monkeypatch.setattr(pl._Phase, "keep_clearance", lambda *a, **k: None)
    scaled = ptpopt.optimize(ur5, *UR5_MOVE, **kw)
    assert "of the way to it" in scaled.message and "constraint" not in scaled.message
    for r in (res, scaled):
        assert_keeps_the_clearance(ur5, r)
    # measured: 16.56 J against 18.79 J, 9.6 % of E_ref (23.32 J) lower
    assert res.energy_opt < scaled.energy_opt - 0.05 * res.energy_ref, (
        res.energy_opt, scaled.energy_opt)  # fmt: skip
