"""Threads of the heavy calls: BLAS held to one, the batched RNEA's chosen by their speed.

Two thread teams meet in a search: OpenBLAS's, behind numpy's and scipy's
small matrix products, and OpenMP's, behind Pinocchio's batched RNEA
(``pin.rneaInParallel``). Both busy-wait for a while after each call. On a
2-core machine an RNEA on two threads that follows a numpy product then
waits for a core the BLAS team is spinning on: measured 66 000 ns a sample
instead of 560 (``dev/bench/rnea_threads.py``). So:

- :func:`single_threaded_blas` holds every loaded OpenBLAS to one thread
  while :func:`ptpopt.optimize` and :func:`ptpopt.energy` run (the search's
  products are small: one thread is as fast). It also makes their numbers
  independent of the machine's core count: OpenBLAS splits a product's sums
  by its thread count, and the search is sensitive to that rounding.
- :class:`MeasuredThreads` picks one thread or the team for each RNEA
  batch by the speed it measures: two threads take about
  0.6x the time on an idle 2-core machine, and about 2x when another
  process keeps the cores busy (two searches side by side), which no
  setting known in advance gets right for both. The torques are the same
  to the bit on any number of threads (each sample is computed alone), so
  the choice moves the time only, never a result.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import os
import queue
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import Future
from typing import Any

_BLAS_SYMBOLS = (
    ("scipy_openblas_get_num_threads", "scipy_openblas_set_num_threads"),
    ("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
    ("openblas_get_num_threads", "openblas_set_num_threads"),
    ("openblas_get_num_threads64_", "openblas_set_num_threads64_"),
)

_LIBS: dict[str, tuple[Any, Any] | None] = {}
"""Loaded OpenBLAS libraries by path: their ``(get, set)`` thread functions (``None``: none)."""

_FOUND: list[Any] = [-1, []]
"""``len(sys.modules)`` at the last scan of the loaded libraries, and what it found."""

_LOCK = threading.Lock()
_PINNED: dict[str, tuple[Any, int]] = {}
"""OpenBLAS libraries held to one thread: their ``set`` function and the threads to restore."""

_DEPTH = [0]


def _openblas() -> list[tuple[str, Any, Any]]:
    """``(path, get, set)`` of every OpenBLAS loaded in this process (Linux; elsewhere none).

    Reading ``/proc/self/maps`` costs about 2 ms, so it is read again only
    when a module was imported since (numpy and scipy each bring their own
    OpenBLAS, and scipy's comes with ``scipy.optimize``, imported lazily).
    """
    if _FOUND[0] == len(sys.modules):
        return _FOUND[1]
    try:
        with open("/proc/self/maps") as fh:
            paths = {line.split()[-1] for line in fh if "openblas" in line.lower()}
    except OSError:
        paths = set()
    found = []
    for path in sorted(paths):
        if path not in _LIBS:
            _LIBS[path] = None
            try:
                lib = ctypes.CDLL(path)
            except OSError:
                continue
            for get, put in _BLAS_SYMBOLS:
                if hasattr(lib, get) and hasattr(lib, put):
                    _LIBS[path] = (getattr(lib, get), getattr(lib, put))
                    break
        if _LIBS[path] is not None:
            found.append((path, *_LIBS[path]))
    _FOUND[:] = [len(sys.modules), found]
    return found


@contextlib.contextmanager
def single_threaded_blas() -> Iterator[None]:
    """Run the block with every loaded OpenBLAS on one thread (restored after).

    SLSQP's subproblems and the search's products are tiny; with a
    multi-threaded OpenBLAS each call pays a thread wake-up (SLSQP's LAPACK
    calls: measured 75x slower on 2 cores), and its spinning team slows the
    RNEA's own (above). This is what ``threadpoolctl`` does, for OpenBLAS
    only and without the dependency; where the libraries cannot be found
    (not Linux) it does nothing. Blocks nest, in one thread or several: a
    nested block also holds the libraries loaded since the outer one began
    (call it around code that imports scipy.optimize), and the threads are
    restored when the last block ends.
    """
    with _LOCK:
        try:
            _pin()
        except BaseException:  # e.g. a Ctrl-C while the maps are read: nothing stays held
            if _DEPTH[0] == 0:
                _restore()
            raise
        _DEPTH[0] += 1
    try:
        yield
    finally:
        with _LOCK:
            _DEPTH[0] -= 1
            if _DEPTH[0] == 0:
                _restore()


def _restore() -> None:
    for put, n in _PINNED.values():
        put(n)
    _PINNED.clear()


def hold_loaded() -> None:
    """Hold to one thread the OpenBLAS libraries loaded since the open blocks began.

    For code that imports a module bringing its own OpenBLAS inside a
    :func:`single_threaded_blas` block (numba imports scipy). Outside any
    block it does nothing.
    """
    with _LOCK:
        if _DEPTH[0]:
            _pin()


def _pin() -> None:
    for path, get, put in _openblas():
        if path not in _PINNED:
            n = int(get())
            _PINNED[path] = (put, n)
            if n != 1:
                put(1)


THREADS_ENV = "PTPOPT_THREADS"
"""Environment variable: the team's size (default the usable cores; a program's workers set 1)."""


_LOCAL = threading.local()


@contextlib.contextmanager
def thread_value(local: threading.local, name: str, value: Any) -> Iterator[None]:
    """``local.name = value`` within this block (``None``: left as it is), restored after."""
    if value is None:
        yield
        return
    prev = getattr(local, name, None)
    setattr(local, name, value)
    try:
        yield
    finally:
        setattr(local, name, prev)


def team_override(n: int | None) -> contextlib.AbstractContextManager[None]:
    """Within this block, in this thread only, :func:`team_size` is ``n`` (``None``: as set).

    A program's move in the caller's own process (an inline or thread-pool
    executor) runs on its task's threads without touching the process's
    environment: the value ends with the block and no other thread sees it.
    """
    if n is not None and (isinstance(n, bool) or not isinstance(n, int) or n < 1):
        raise ValueError(f"threads must be an integer >= 1, got {n!r}")
    return thread_value(_LOCAL, "team", n)


def team_size() -> int:
    """The team's threads: :func:`team_override`'s value, else :func:`process_team_size`."""
    n = getattr(_LOCAL, "team", None)
    return int(n) if n is not None else process_team_size()


def process_team_size() -> int:
    """:data:`THREADS_ENV` if a positive integer, else the usable cores (no override)."""
    env = os.environ.get(THREADS_ENV, "").strip()
    if env.isdigit() and int(env) >= 1:
        return int(env)
    return _usable_cores()


@functools.lru_cache(maxsize=1)
def _usable_cores() -> int:
    # read once: a system call on every RNEA call cost 5 % of a small batch's time
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


SMALL_BATCH = 64
"""RNEA batches below this many samples run on one thread (a team's wake-up costs more)."""

EXPLORE = 16
"""Calls of a size class after which the choice that looks slower is timed again; the interval
doubles at each such call (up to :data:`EXPLORE_MAX`) while the choice stays the same."""

EXPLORE_MAX = 1024
"""The longest interval between timings of the slower choice (on a machine that another
process keeps busy, a team's call can take 30x one thread's: timing it again then costs about
3 % of the calls' time)."""

KEPT = 5
"""Timings kept per size class and thread count; their median is the estimate (an outlier,
such as the team's first call, which starts its threads, does not count)."""

REEXPLORE = 0.8
"""A timing of the slower-looking choice below this fraction of the other's median has it
timed again at once (a single timing near the other's is noise)."""

WARM = 3
"""Timings of each choice taken, alternately, before either is preferred."""


class _Helpers:
    """Daemon threads that run :func:`split`'s ranges, fed by one queue."""

    def __init__(self, n: int) -> None:
        self.jobs: queue.SimpleQueue[Any] = queue.SimpleQueue()
        for k in range(n):
            threading.Thread(target=self._work, name=f"ptpopt-split-{k}", daemon=True).start()

    def _work(self) -> None:
        while True:
            fill, lo, hi, done = self.jobs.get()
            try:
                fill(lo, hi)
            except BaseException as exc:  # noqa: BLE001 - handed to the caller
                done.set_exception(exc)
            else:
                done.set_result(None)

    def submit(self, fill: Callable[[int, int], None], lo: int, hi: int) -> Future[None]:
        done: Future[None] = Future()
        self.jobs.put((fill, lo, hi, done))
        return done


_HELPERS: dict[int, _Helpers] = {}
""":func:`split`'s helper threads, by their number, started on first use."""

# a forked child has none of its parent's threads: it starts its own
if hasattr(os, "register_at_fork"):  # not on Windows (which does not fork)
    os.register_at_fork(after_in_child=_HELPERS.clear)


def split(n: int, threads: int, fill: Callable[[int, int], None]) -> None:
    """``fill(lo, hi)`` over ``threads`` contiguous ranges of ``range(n)``, at the same time.

    The first range runs on the calling thread, the others on daemon helper
    threads (started on first use and kept). They overlap only if ``fill``
    releases the GIL (a numba ``nogil`` loop does). Returns when all are
    done; an exception of any range is raised.
    """
    if threads <= 1 or n < 2:
        fill(0, n)
        return
    with _LOCK:
        helpers = _HELPERS.get(threads - 1)
        if helpers is None:
            helpers = _HELPERS[threads - 1] = _Helpers(threads - 1)
    cuts = [n * k // threads for k in range(threads + 1)]
    futures = [helpers.submit(fill, cuts[k], cuts[k + 1]) for k in range(1, threads)]
    try:
        fill(cuts[0], cuts[1])
    finally:
        for f in futures:
            f.result()


class MeasuredThreads:
    """Threads for each batched RNEA call: one or the team, whichever is measured faster.

    Below :data:`SMALL_BATCH` samples: one. From there, per size class
    (powers of two), whichever of one thread and the team (``team``
    threads) has the lower median time per sample over its last
    :data:`KEPT` calls. Both are timed alternately on the first calls
    (:data:`WARM` each); then the one that looks slower is timed again after
    :data:`EXPLORE` calls, then after twice as many, and so on up to
    :data:`EXPLORE_MAX`; when the choice changes the interval starts again.
    Such a timing takes two calls in a row (the first wakes a team that has
    slept since long; the second shows it awake). A timing of the slower-looking
    choice well below the other's median (:data:`REEXPLORE`) has it timed
    again at once. So the choice follows the machine's load both ways at a
    bounded cost. A team of one is never timed.

    Args:
        clock: The timer (``time.perf_counter``; a test passes its own).
    """

    def __init__(self, clock: Callable[[], float] = time.perf_counter) -> None:
        self.clock = clock
        self.times: dict[tuple[int, int], deque[float]] = {}  # (size, threads) -> s per sample
        self.calls: dict[int, int] = {}
        self.state: dict[int, tuple[int, int, int]] = {}  # size -> (best, interval, next call)
        self.second: dict[int, int] = {}  # size -> threads of an exploration's second call

    def cost(self, n: int, threads: int) -> float | None:
        """Median time per sample [s] of the last calls of ``n``'s size class on ``threads``."""
        kept = self.times.get((n.bit_length(), threads))
        if not kept:
            return None
        s = sorted(kept)
        h = len(s) // 2
        return s[h] if len(s) % 2 else 0.5 * (s[h - 1] + s[h])

    def choose(self, n: int, team: int) -> int:
        """Threads for a batch of ``n`` samples (and counts the call)."""
        if team <= 1 or n < SMALL_BATCH:
            return 1
        size = n.bit_length()
        k = self.calls.get(size, 0)
        self.calls[size] = k + 1
        if k < 2 * WARM:
            return 1 if k % 2 == 0 else team
        one, many = self.cost(n, 1), self.cost(n, team)
        if one is None or many is None:  # the team changed size (THREADS_ENV)
            return 1 if one is None else team
        best, other = (1, team) if one <= many else (team, 1)
        was, every, due = self.state.get(size, (0, EXPLORE, k + EXPLORE))
        if best != was:
            every, due = EXPLORE, k + EXPLORE
        second = self.second.pop(size, None)  # not a test-then-pop: threads share this
        if second is not None:  # an exploration's second call: the one that counts
            return second
        if k >= due:
            self.state[size] = (best, min(2 * every, EXPLORE_MAX), k + min(2 * every, EXPLORE_MAX))
            self.second[size] = other
            return other
        self.state[size] = (best, every, due)
        return best

    def run(self, n: int, team: int, call: Callable[[int], None]) -> int:
        """``call(threads)`` with the threads :meth:`choose` picks, timed where it chooses.

        Returns:
            The threads used.
        """
        threads = self.choose(n, team)
        if team <= 1 or n < SMALL_BATCH:
            call(threads)
            return threads
        t0 = self.clock()
        call(threads)
        per = (self.clock() - t0) / n
        size = n.bit_length()
        self.times.setdefault((size, threads), deque(maxlen=KEPT)).append(per)
        best, _, _ = self.state.get(size, (threads, 0, 0))
        if threads != best and per < REEXPLORE * (self.cost(n, best) or 0.0):
            # the slower-looking choice was clearly faster this time: time it again at
            # once, so its median turns within a few calls when the load has gone
            self.state[size] = (best, EXPLORE, self.calls[size])
        return threads
