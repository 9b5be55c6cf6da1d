"""``duration=T``: moves longer than their minimum (issue 12, item 2)."""

from __future__ import annotations

import numpy as np
import pytest

import ptpopt
from ptpopt.exceptions import InvalidInputError
from ptpopt.problem import build_problem, min_duration

Q0, Q1 = [0.2, 0.5], [1.0, 1.2]


@pytest.fixture(scope="module")
def robot() -> ptpopt.Robot:
    return ptpopt.load_robot("planar_2r")


def test_duration_at_the_minimum_is_the_default(robot) -> None:  # type: ignore[no-untyped-def]
    a = build_problem(robot, Q0, Q1)
    b = build_problem(robot, Q0, Q1, duration=a.duration)
    assert (b.duration, b.accel_time, b.bottleneck, b.free) == (
        a.duration, a.accel_time, a.bottleneck, a.free,
    )  # fmt: skip
    assert min_duration(robot, Q0, Q1) == a.duration


def test_stretched_reference_is_a_speed_override(robot) -> None:  # type: ignore[no-untyped-def]
    a = build_problem(robot, Q0, Q1)
    b = build_problem(robot, Q0, Q1, duration=1.5 * a.duration)
    assert b.duration == 1.5 * a.duration
    assert b.accel_time / b.duration == pytest.approx(a.accel_time / a.duration, rel=1e-15)
    assert b.bottleneck == () and b.free == (0, 1)  # the former bottleneck has margin
    np.testing.assert_allclose(b.reference.peak_speed(), a.reference.peak_speed() / 1.5, rtol=1e-12)
    q, _, _ = b.reference.at_time(np.array([b.duration]))
    np.testing.assert_allclose(q[0], Q1, atol=1e-12)
    # with accel_time given, Ta is stretched by the same factor
    c = build_problem(robot, Q0, Q1, accel_time=0.05)
    d = build_problem(robot, Q0, Q1, accel_time=0.05, duration=2 * c.duration)
    assert d.accel_time == pytest.approx(0.1, rel=1e-12)


def test_duration_below_the_minimum_states_it(robot) -> None:  # type: ignore[no-untyped-def]
    t_min = build_problem(robot, Q0, Q1).duration
    with pytest.raises(InvalidInputError, match=f"minimum {t_min:.9g} s"):
        ptpopt.optimize(robot, Q0, Q1, duration=0.9 * t_min)
    for bad in ("x", float("nan")):
        with pytest.raises(InvalidInputError, match="duration"):
            build_problem(robot, Q0, Q1, duration=bad)


def test_longer_move_optimises_every_joint(robot) -> None:  # type: ignore[no-untyped-def]
    a = ptpopt.optimize(robot, Q0, Q1, collision=False)
    b = ptpopt.optimize(robot, Q0, Q1, collision=False, duration=a.duration)
    assert b.energy_opt == a.energy_opt  # bit-identical at the minimum
    c = ptpopt.optimize(robot, Q0, Q1, collision=False, duration=1.5 * a.duration)
    assert c.success and c.duration == 1.5 * a.duration
    assert c.bottleneck == () and set(c.free) == {"joint1", "joint2"}
    assert c.energy_opt < c.energy_ref < a.energy_ref  # slower is cheaper here
    assert np.all(c.optimal.peak_speed() <= robot.velocity_limit)
