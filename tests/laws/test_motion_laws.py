"""Motion laws: closed forms and properties (Hypothesis)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ptpopt import InvalidInputError, Trajectory
from ptpopt.laws import DoubleTrapezoid, SumLaw, Trapezoid

EPS = 1e-12
"""Relative tolerance of exact kinematic identities."""

durations = st.floats(0.05, 20.0)
fractions = st.floats(0.01, 0.5)


def test_trapezoid_closed_form():
    law = Trapezoid(start=0.2, displacement=1.5, duration=0.75, accel_time=0.25)
    assert law.peak_velocity == pytest.approx(1.5 / 0.5)
    np.testing.assert_allclose(law.breakpoints, [0, 0.25, 0.5, 0.75])
    q, v, a = law.at_time(np.array([0.0, 0.125, 0.25, 0.375, 0.5, 0.625, 0.75]))
    np.testing.assert_allclose(v, [0, 1.5, 3, 3, 3, 1.5, 0], atol=1e-15)
    np.testing.assert_allclose(a[:6], [12, 12, 0, 0, -12, -12])
    np.testing.assert_allclose(q, 0.2 + np.array([0, 0.09375, 0.375, 0.75, 1.125, 1.40625, 1.5]))


@settings(max_examples=200, deadline=None)
@given(q0=st.floats(-3, 3), dq=st.floats(-5, 5, allow_subnormal=False), T=durations, f=fractions)
def test_trapezoid_boundary_conditions(q0, dq, T, f):
    law = Trapezoid(q0, dq, T, f * T)
    q, v, a = law.at_time(np.array([0.0, T]))
    assert q[0] == q0 and abs(q[1] - (q0 + dq)) <= EPS * max(1, abs(q0) + abs(dq))
    assert v[0] == 0 and abs(v[1]) <= EPS * abs(law.peak_velocity) + 1e-300
    t = np.linspace(0, T, 2001)
    _, v, _ = law.at_time(t)
    assert np.max(np.abs(v)) <= abs(law.peak_velocity) * (1 + EPS)


@settings(max_examples=200, deadline=None)
@given(T=durations, s=st.floats(0.02, 0.98), h1=st.floats(-10, 10), r=fractions)
def test_double_trapezoid_has_zero_displacement(T, s, h1, r):
    law = DoubleTrapezoid(T, s * T, h1, r)
    d, v, _ = law.at_time(np.array([0.0, s * T, T]))
    assert d[0] == 0 and abs(d[2]) <= 1e-12 * max(1.0, abs(h1) * T)
    assert abs(v[0]) == 0 and abs(v[2]) <= 1e-12 * max(1.0, abs(h1))
    # lobe heights: h1 on the first lobe, -h2 on the second (eq. 16)
    assert law.h2 == pytest.approx(h1 * s / (1 - s), rel=1e-9, abs=1e-12)
    _, vb, _ = law.at_time(law.breakpoints)
    assert np.max(vb) == pytest.approx(max(h1, -law.h2, 0), abs=1e-9 * (1 + abs(h1) + abs(law.h2)))


@settings(max_examples=100, deadline=None)
@given(
    T=durations,
    s=st.floats(0.05, 0.95),
    h1=st.floats(-5, 5),
    r=fractions,
    q0=st.floats(-2, 2),
    dq=st.floats(-3, 3),
    f=fractions,
)
def test_integral_of_acceleration_is_velocity_change(T, s, h1, r, q0, dq, f):
    law = SumLaw(Trapezoid(q0, dq, T, f * T), DoubleTrapezoid(T, s * T, h1, r))
    t = law.breakpoints
    q, v, _ = law.at_time(t)
    # a is constant on each piece (sampled at the middle): exact integration
    _, _, a = law.at_time(0.5 * (t[1:] + t[:-1]))
    dv = np.cumsum(a * np.diff(t))
    np.testing.assert_allclose(v[1:], dv, atol=1e-9 * (1 + abs(h1) / r + abs(dq) / (f * T)) * T)
    # v is piecewise linear: trapezoid rule is exact for q
    dq_num = np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))
    np.testing.assert_allclose(q[1:] - q0, dq_num, atol=1e-9 * (1 + abs(h1) + abs(dq)) * T)
    assert abs(q[-1] - (q0 + dq)) <= 1e-9 * (1 + abs(q0) + abs(dq))


def test_trajectory_sampling_includes_both_ends():
    traj = Trajectory(("a", "b"), (Trapezoid(0, 1, 0.7505, 0.25), Trapezoid(1, -1, 0.7505, 0.25)))
    t = traj.sample(1e-3)
    assert t[0] == 0 and t[-1] == traj.duration and np.all(np.diff(t) > 0)
    assert np.all(np.diff(t) <= 1e-3 + 1e-15)
    q, v, a = traj.at_time(t)
    assert q.shape == v.shape == a.shape == (len(t), 2)
    np.testing.assert_allclose(traj.peak_speed(), [1 / 0.5005, 1 / 0.5005])


def test_law_validation():
    with pytest.raises(InvalidInputError):
        Trapezoid(0, 1, 1.0, 0.6)
    with pytest.raises(InvalidInputError):
        Trapezoid(0, float("nan"), 1.0, 0.3)
    with pytest.raises(InvalidInputError):
        DoubleTrapezoid(1.0, 1.0, 1.0, 0.3)
    with pytest.raises(InvalidInputError):
        DoubleTrapezoid(1.0, 0.5, 1.0, 0.6)
    with pytest.raises(InvalidInputError):
        SumLaw(Trapezoid(0, 1, 1.0, 0.3), DoubleTrapezoid(2.0, 0.5, 1.0, 0.3))


def _bits(x: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=float).view(np.int64)


@settings(max_examples=100, deadline=None)
@given(
    T=durations,
    f=fractions,
    r=fractions,
    rows=st.lists(
        st.tuples(
            st.floats(-3, 3),
            st.floats(-4, 4),
            st.floats(0.02, 0.98),
            st.floats(-6, 6),
            st.booleans(),
        ),
        min_size=1,
        max_size=7,
    ),  # fmt: skip
)
def test_trajectory_at_time_in_one_lobe_call_is_law_by_law_to_the_bit(T, f, r, rows):
    laws = []
    for q0, dq, s, h1, free in rows:
        base = Trapezoid(q0, dq, T, f * T)
        laws.append(SumLaw(base, DoubleTrapezoid(T, s * T, h1, r)) if free else base)
    traj = Trajectory(tuple(f"j{k}" for k in range(len(laws))), tuple(laws))
    assert traj._lobe_table is not None  # the one-call path is the one tested
    # every breakpoint (where the branches of a lobe meet), a grid, and one scalar time
    t = np.concatenate([traj.breakpoints, np.linspace(0, T, 97), [-0.0, T * (1 + 1e-16)]])
    for tt in (t, float(t[len(t) // 2]), 0.0):
        fast, slow = traj.at_time(tt), traj.at_time_by_law(tt)
        for x, y in zip(fast, slow):
            assert x.shape == y.shape
            np.testing.assert_array_equal(_bits(x), _bits(y))


def test_trajectory_with_another_law_is_evaluated_law_by_law():
    from ptpopt.laws.piecewise_linear import PiecewiseLinearLaw

    base = Trapezoid(0.1, 0.8, 1.0, 0.25)
    knots = np.array([0.25, 0.5, 0.75])
    pl = PiecewiseLinearLaw.from_values(1.0, knots, np.array([0.3, -0.6, 0.3]))
    traj = Trajectory(("a", "b"), (base, SumLaw(base, pl)))
    assert traj._lobe_table is None
    q, v, _ = traj.at_time(np.array([0.0, 0.5, 1.0]))
    np.testing.assert_array_equal(q, traj.at_time_by_law(np.array([0.0, 0.5, 1.0]))[0])
    assert v[1, 1] == pytest.approx(base.at_time(0.5)[1] + pl.at_time(0.5)[1], rel=1e-15)
