"""Running move tasks through a :class:`concurrent.futures.Executor`, nothing lost.

* :func:`local_pool`: the default, a process pool whose workers are started
  with ``spawn`` (they cannot inherit the parent's OpenMP thread pool, the
  cause of the fork hang), one BLAS/RNEA thread each, the robot loaded once
  by the initializer;
* :func:`dask_executor`: ``distributed.Client(address).get_executor()``;
* :class:`InlineExecutor`: in this process, one move after another;
* :func:`run_tasks`: submits, records each finished move at once, retries a
  move whose worker died (a new pool when the local one broke), records a
  move that keeps failing with its message and goes on.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Executor, Future, as_completed
from concurrent.futures.process import BrokenProcessPool, ProcessPoolExecutor
from typing import Any

from .worker import MoveTask, RobotSpec, init_worker, record_of, single_thread_env, solve_move

START_METHOD = "spawn"
"""How local workers start (``fork`` can hang once an optimisation has started threads here)."""

RETRIES = 2
"""Times a move whose worker died is tried again."""


def usable_cores() -> int:
    """CPU cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def local_pool(spec: RobotSpec | None, workers: int | None = None) -> ProcessPoolExecutor:
    """A spawn-started process pool, one thread per worker, the robot loaded once each."""
    n = usable_cores() if workers is None else int(workers)
    if n < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    init, args = (init_worker, (spec,)) if spec is not None else (None, ())
    return ProcessPoolExecutor(
        n, mp_context=multiprocessing.get_context(START_METHOD), initializer=init, initargs=args
    )


def stop_workers(executor: Executor) -> None:
    """Terminate a local pool's worker processes (after an interrupt: no move is waited for)."""
    procs = getattr(executor, "_processes", None) or {}
    for proc in list(procs.values()):
        with contextlib.suppress(Exception):
            proc.terminate()


def dask_executor(address: str) -> tuple[Executor, Any]:
    """``(executor, client)`` of the running Dask scheduler at ``address``."""
    from distributed import Client

    client = Client(address)
    return client.get_executor(), client


class InlineExecutor(Executor):
    """Runs each submitted call at once, in this process (deterministic, no pool)."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        fut: Future = Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except KeyboardInterrupt:  # Ctrl-C stops the run, it is no move's failure
            raise
        except BaseException as err:  # noqa: BLE001 - delivered through the future
            fut.set_exception(err)
        return fut


def run_tasks(
    tasks: Sequence[MoveTask],
    executor: Executor,
    on_done: Callable[[dict[str, Any], Any], None],
    *,
    remake: Callable[[], Executor] | None = None,
) -> Executor:
    """Run ``tasks``; ``on_done(record, result)`` in the caller's thread as each finishes.

    Args:
        tasks: The moves.
        executor: Where they run.
        on_done: Called once per task (``result`` is ``None`` for a failure).
        remake: Builds a fresh executor when ``executor`` is a broken local
            pool (a worker died); without it, the moves in flight are retried
            on the same executor.

    Returns:
        The executor in use at the end (a new one if the pool was remade).
    """
    tries = dict.fromkeys(range(len(tasks)), 0)
    pending = list(range(len(tasks)))
    while pending:
        todo, pending = pending, []
        broken = False
        for fut, i in _finished(executor, tasks, todo):
            try:
                rec, res = fut.result()
            except Exception as err:  # noqa: BLE001 - a dead worker, a lost scheduler
                broken = broken or isinstance(err, BrokenProcessPool)
                tries[i] += 1
                if tries[i] <= RETRIES:
                    pending.append(i)
                else:
                    on_done(record_of(tasks[i], error=err, kind="crash"), None)
                continue
            on_done(rec, res)
        if broken and remake is not None and pending:
            executor.shutdown(wait=False, cancel_futures=True)
            executor = remake()
        pending.sort()
    return executor


def _finished(executor: Executor, tasks: Sequence[MoveTask], idx: list[int]) -> Iterator:
    """``(future, index)`` of the tasks ``idx`` as they finish.

    In this process (:class:`InlineExecutor`) one task is run at a time, so
    that each is recorded before the next starts (a Ctrl-C keeps them).
    """
    if isinstance(executor, InlineExecutor):
        for i in idx:
            yield from _submit(executor, tasks, [i]).items()
        return
    futures = _submit(executor, tasks, idx)
    for fut in as_completed(futures):
        yield fut, futures[fut]


def _submit(executor: Executor, tasks: Sequence[MoveTask], idx: list[int]) -> dict:
    out: dict[Future, int] = {}
    with single_thread_env():  # spawned workers start with one thread
        for i in idx:
            try:
                fut = executor.submit(solve_move, tasks[i])
            except Exception as err:  # noqa: BLE001 - e.g. a broken pool: retried or recorded
                fut = Future()
                fut.set_exception(err)
            out[fut] = i
    return out
