"""Threads of the heavy calls (ptpopt._threads): BLAS held to one, the RNEA's by measurement."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading

import numpy as np
import pinocchio as pin
import pytest

import ptpopt
from ptpopt import _threads
from ptpopt._threads import (
    EXPLORE,
    EXPLORE_MAX,
    SMALL_BATCH,
    WARM,
    MeasuredThreads,
    single_threaded_blas,
)


def _blas_threads() -> list[int]:
    return [int(get()) for _, get, _ in _threads._openblas()]


@pytest.fixture
def two_blas_threads():  # type: ignore[no-untyped-def]
    """Every loaded OpenBLAS on two threads for the test (whatever the environment set)."""
    libs = _threads._openblas()
    if not libs:
        pytest.skip("no OpenBLAS found in this process (not Linux?)")
    before = [int(get()) for _, get, _ in libs]
    for _, _, put in libs:
        put(2)
    yield
    for (_, _, put), n in zip(libs, before, strict=True):
        put(n)


def test_blas_is_held_to_one_thread_inside_and_restored_after(two_blas_threads) -> None:
    with single_threaded_blas():
        assert set(_blas_threads()) == {1}
        with single_threaded_blas():  # nested: the inner end restores nothing
            assert set(_blas_threads()) == {1}
        assert set(_blas_threads()) == {1}
    assert set(_blas_threads()) == {2}


def test_a_failure_on_entry_leaves_nothing_held(two_blas_threads, monkeypatch) -> None:
    """A Ctrl-C while the libraries are being held (e.g. reading the maps) holds nothing."""
    real = _threads._pin

    def failing() -> None:
        real()
        raise KeyboardInterrupt

    monkeypatch.setattr(_threads, "_pin", failing)
    with pytest.raises(KeyboardInterrupt), single_threaded_blas():
        pass
    monkeypatch.undo()
    assert set(_blas_threads()) == {2} and _threads._DEPTH[0] == 0
    with single_threaded_blas():
        assert set(_blas_threads()) == {1}
    assert set(_blas_threads()) == {2}


def test_blas_is_restored_when_the_last_of_several_threads_ends(two_blas_threads) -> None:
    inside, release, seen = threading.Event(), threading.Event(), []

    def other() -> None:
        with single_threaded_blas():
            inside.set()
            release.wait(10)
            seen.append(_blas_threads())

    t = threading.Thread(target=other)
    t.start()
    inside.wait(10)
    with single_threaded_blas():
        pass  # ends while the other thread's block is still open
    assert set(_blas_threads()) == {1}
    release.set()
    t.join(10)
    assert set(seen[0]) == {1} and set(_blas_threads()) == {2}


def test_optimize_runs_every_rnea_with_blas_on_one_thread(two_blas_threads, monkeypatch) -> None:
    """Inside the search too (SLSQP and L-BFGS-B run under scipy's own OpenBLAS)."""
    robot = ptpopt.load_robot("ur5")
    rnea = type(robot).rnea_columns
    seen: list[int] = []

    def spy(self, q, v, a):  # type: ignore[no-untyped-def]
        seen.extend(_blas_threads())
        return rnea(self, q, v, a)

    monkeypatch.setattr(type(robot), "rnea_columns", spy)
    q0 = np.array([0, -1.57, 1.57, -1.57, -1.57, 0])
    q1 = np.array([1.2, -1.05, 1.22, -1.75, -1.57, 0.52])
    res = ptpopt.optimize(robot, q0, q1, collision=False)
    assert res.nfev > 100 and seen and set(seen) == {1}
    assert set(_blas_threads()) == {2}


def test_results_do_not_depend_on_the_blas_thread_count() -> None:
    """The README's UR5 move in two processes, OpenBLAS on one and on two threads. Before
    BLAS was held, these gave 0x1.241ab691504fep+4 J (2360 evaluations) and
    0x1.241ab69150c1dp+4 J (2398); the 2R's products are too small to tell."""
    code = (
        "import json, ptpopt; "
        "r = ptpopt.optimize(ptpopt.load_robot('ur5'), [0, -1.57, 1.57, -1.57, -1.57, 0], "
        "[1.2, -1.05, 1.22, -1.75, -1.57, 0.52], collision=False); "
        "print(json.dumps([r.energy_opt.hex(), r.nfev]))"
    )
    out = []
    for n in ("1", "2"):
        env = {**os.environ, "OPENBLAS_NUM_THREADS": n}
        proc = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
        )
        assert proc.returncode == 0, proc.stderr
        out.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    assert out[0] == out[1]


class _Clock:
    """A fake timer: each call of ``run`` takes ``n * cost[threads]`` seconds."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _drive(
    chooser: MeasuredThreads, clock: _Clock, cost: dict[int, float], calls: int
) -> list[int]:
    used = []
    for _ in range(calls):

        def call(k: int) -> None:
            clock.t += 500 * cost[k]
            used.append(k)

        chooser.run(500, 2, call)
    return used


def test_the_faster_choice_wins_and_the_slower_is_timed_ever_more_rarely() -> None:
    clock = _Clock()
    ch = MeasuredThreads(clock)
    used = _drive(ch, clock, {1: 1.0, 2: 0.6}, 3000)
    assert used[: 2 * WARM] == [1, 2] * WARM
    rest = used[2 * WARM :]
    assert rest.count(2) > 0.99 * len(rest)
    # the explorations: after EXPLORE calls, then twice as many, ... up to EXPLORE_MAX,
    # two calls each (the first, which wakes the team, does not count)
    runs = _runs(rest, 1)
    assert 3 <= len(runs) <= 10 and set(runs) == {2}
    assert ch.cost(500, 2) == pytest.approx(0.6) and ch.cost(500, 1) == pytest.approx(1.0)


def _runs(used: list[int], k: int) -> list[int]:
    """Lengths of the runs of ``k`` in ``used``."""
    out, n = [], 0
    for x in [*used, None]:
        if x == k:
            n += 1
        elif n:
            out.append(n)
            n = 0
    return out


def test_the_team_wins_back_although_it_wakes_slowly() -> None:
    """After a busy phase the team is timed two calls in a row: the first after a sleep is
    slow (its threads wake up), the second shows it awake, and it wins again."""
    clock = _Clock()
    ch = MeasuredThreads(clock)
    _drive(ch, clock, {1: 1.0, 2: 30.0}, 200)  # busy: one thread wins
    used: list[int] = []
    for _ in range(4 * EXPLORE_MAX):  # calm, but a team idle for two calls wakes slowly
        cold = len(used) >= 2 and used[-1] == 1 and used[-2] == 1
        cost = {1: 1.0, 2: 3.0 if cold else 0.6}

        def call(k: int, cost=cost) -> None:  # type: ignore[no-untyped-def]
            clock.t += 500 * cost[k]
            used.append(k)

        ch.run(500, 2, call)
    assert used[-500:].count(2) > 0.99 * 500


def test_the_choice_follows_the_load_both_ways() -> None:
    clock = _Clock()
    ch = MeasuredThreads(clock)
    _drive(ch, clock, {1: 1.0, 2: 0.6}, 200)
    busy = _drive(ch, clock, {1: 1.1, 2: 30.0}, 3000)  # another process takes the cores
    first_one = busy.index(1)
    assert first_one == 3  # the median of the team's last 5 timings turns after 3 slow ones
    tail = busy[first_one:]
    assert set(_runs(tail, 2)) == {2} and len(_runs(tail, 2)) <= 10  # rarely, at a bounded cost
    calm = _drive(ch, clock, {1: 1.0, 2: 0.6}, 3 * EXPLORE_MAX)
    back = calm.index(2)
    assert back <= EXPLORE_MAX + 1
    # timed again at once while it clearly beats the other: three counted timings turn the
    # median of the last five, each the second of two calls
    assert calm[back : back + 6] == [2] * 6
    assert len(_runs(calm[back + 6 :], 1)) <= 10


def test_small_batches_and_a_team_of_one_are_never_timed() -> None:
    ticks = []

    def clock() -> float:
        ticks.append(1)
        return 0.0

    ch = MeasuredThreads(clock)
    used = []
    for n, team in ((SMALL_BATCH - 1, 2), (10_000, 1), (1, 8)):
        ch.run(n, team, used.append)
    assert used == [1, 1, 1] and not ticks
    assert EXPLORE < EXPLORE_MAX


def test_rnea_columns_gives_the_same_torques_on_one_thread_and_on_two() -> None:
    robot = ptpopt.load_robot("panda")
    rng = np.random.default_rng(3)
    n = 700
    q, v, a = (np.asfortranarray(rng.uniform(-1, 1, (robot.n_joints, n))) for _ in range(3))
    one, two = (np.empty((robot.n_joints, n), order="F") for _ in range(2))
    pool = pin.ModelPool(robot.model, 2)
    pin.rneaInParallel(1, pool, q, v, a, one)
    pin.rneaInParallel(2, pool, q, v, a, two)
    assert np.array_equal(one, two)
    for _ in range(2 * WARM + 2):  # the chooser's both choices (where there are two cores)
        assert np.array_equal(robot.rnea_columns(q, v, a), one)


def test_a_pool_made_for_fewer_threads_than_asked_is_not_overrun(monkeypatch) -> None:
    """The pool is sized when first used; ``PTPOPT_THREADS`` may ask for more later."""
    robot = ptpopt.load_robot("planar_2r")
    monkeypatch.setenv("PTPOPT_THREADS", "1")
    rng = np.random.default_rng(4)
    q, v, a = (rng.uniform(-1, 1, (2, 500)) for _ in range(3))
    first = robot.rnea_columns(q, v, a)
    assert robot._pool.size() == 1
    monkeypatch.setenv("PTPOPT_THREADS", "4")
    for _ in range(2 * WARM + 2):
        assert np.array_equal(robot.rnea_columns(q, v, a), first)


def test_a_moves_override_is_its_threads_alone_and_does_not_size_the_pool(monkeypatch) -> None:
    """A program's move in this process runs under ``team_override(1)``: that thread sees 1,
    others the process's size, and a pool first made under it is still the process's size."""
    from ptpopt._threads import process_team_size, team_override, team_size

    monkeypatch.setenv("PTPOPT_THREADS", "3")
    robot = ptpopt.load_robot("planar_2r")
    rng = np.random.default_rng(5)
    q, v, a = (rng.uniform(-1, 1, (2, 500)) for _ in range(3))
    other: list[int] = []
    with team_override(1):
        assert team_size() == 1 and process_team_size() == 3
        t = threading.Thread(target=lambda: other.append(team_size()))
        t.start()
        t.join()
        with team_override(2):  # nested: the inner value, then the outer again
            assert team_size() == 2
        assert team_size() == 1
        first = robot.rnea_columns(q, v, a)
    assert other == [3] and team_size() == 3
    assert robot._pool.size() == 3  # sized for the process, not for the move's override
    assert np.array_equal(robot.rnea_columns(q, v, a), first)
    with pytest.raises(ValueError, match="threads must be an integer"), team_override(0):
        pass


def _split_ranges():
    seen = []
    _threads.split(4, 2, lambda lo, hi: seen.append((lo, hi)))
    return sorted(seen)


def test_split_runs_in_a_forked_child():
    """A forked child has no helper threads: it starts its own (none wait on a dead queue)."""
    import multiprocessing

    assert _split_ranges() == [(0, 2), (2, 4)]  # the parent's helpers are running
    with multiprocessing.get_context("fork").Pool(1) as pool:
        assert pool.apply_async(_split_ranges).get(timeout=60) == [(0, 2), (2, 4)]
