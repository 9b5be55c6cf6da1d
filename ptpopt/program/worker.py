"""What runs in a worker: the robot loaded once, one thread, one move per task.

Workers get a :class:`RobotSpec` (the robot's source and load options), never
the :class:`~ptpopt.Robot` itself, and load it once (an executor's
initializer, or lazily on the first task in a Dask worker). Tasks and their
records are plain data, so any :class:`concurrent.futures.Executor` can run
them: a local process pool, Dask's ``Client.get_executor()``, Ray's pool.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import hashlib
import json
import os
import signal
import time
import traceback
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._jit import override as jit_override
from .._threads import THREADS_ENV, single_threaded_blas, team_override
from ..exceptions import PtpoptError
from ..model.loader import load_robot
from ..model.robot import Robot
from ..optimize import optimize
from ..version import __version__

THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", THREADS_ENV)
"""Environment variables a worker sets to 1 (BLAS, OpenMP, Pinocchio's RNEA)."""

FAILED = -1
"""``status`` of a move that raised (its ``message`` says why)."""

MMAP_THRESHOLD = 64 << 20
"""glibc ``M_MMAP_THRESHOLD`` [bytes] a worker sets: a search's arrays come from the heap."""

TRIM_THRESHOLD = 128 << 20
"""glibc ``M_TRIM_THRESHOLD`` [bytes] a worker sets (freed memory is trimmed after each move
instead, when the environment asks for trimming)."""

_ALLOCATOR: dict[str, Any] = {}


@dataclass(frozen=True)
class RobotSpec:
    """How a worker loads the robot: :func:`ptpopt.load_robot`'s arguments.

    Attributes:
        source: Bundled name or URDF path.
        gravity: Gravity vector in [m/s^2].
        drives: Drive data by joint (``None``: the robot's own), or a TOML path.
        rotor_model: ``"exact"`` or ``"armature"``.
        lock: Locked joints and their values (``None``: the robot's default).
        name: The robot's name after loading.
        options: The robot's :attr:`~ptpopt.Robot.load_options` (chain,
            free joints, SRDF, MoveIt limits, xacro arguments), as pairs.
    """

    source: str
    gravity: tuple[float, ...]
    drives: Any = None
    rotor_model: str = "exact"
    lock: Any = None
    name: str | None = None
    options: tuple[tuple[str, Any], ...] = ()

    @classmethod
    def of(cls, robot: Robot) -> RobotSpec | None:
        """The spec that reloads ``robot`` (``None`` when it has no source file)."""
        if robot.source is None:
            return None
        return cls(
            str(robot.source),
            tuple(float(g) for g in robot.gravity),
            dict(robot.drives),
            robot.rotor_model,
            dict(robot.locked),
            robot.name,
            tuple(sorted(robot.load_options.items())),
        )

    def load(self) -> Robot:
        """Load the robot (a process keeps one per spec)."""
        key = self.key
        if key not in _ROBOTS:
            robot = load_robot(
                self.source,
                gravity=list(self.gravity),
                drives=self.drives,
                rotor_model=self.rotor_model,
                lock=self.lock,
                **dict(self.options),
            )
            if self.name is not None and robot.name != self.name:
                robot = dataclasses.replace(robot, name=self.name)
            _ROBOTS[key] = robot
        return _ROBOTS[key]

    @property
    def key(self) -> str:
        """A digest of the spec (the cache key)."""
        return hashlib.sha256(repr(self).encode()).hexdigest()[:16]


_ROBOTS: dict[str, Robot] = {}


def same_robot(a: Robot, b: Robot) -> bool:
    """Whether two robots have the same joints, limits, drives and dynamics (bit for bit)."""
    if a.joint_names != b.joint_names or dict(a.drives) != dict(b.drives):
        return False
    for f in ("velocity_limit", "lower", "upper", "gravity"):
        if not np.array_equal(getattr(a, f), getattr(b, f)):
            return False
    for f in ("acceleration_limit", "effort_limit"):  # None: no joint has one
        x, y = getattr(a, f), getattr(b, f)
        if (x is None) != (y is None) or (x is not None and not np.array_equal(x, y)):
            return False
    rng = np.random.default_rng(0)
    q, v, acc = (rng.uniform(-1, 1, (3, a.n_joints)) for _ in range(3))
    return bool(np.array_equal(a.inverse_dynamics(q, v, acc), b.inverse_dynamics(q, v, acc)))


@contextlib.contextmanager
def single_thread_env() -> Iterator[None]:
    """Set :data:`THREAD_ENV` to 1 while worker processes are started (they inherit it)."""
    saved = {k: os.environ.get(k) for k in THREAD_ENV}
    os.environ.update({k: "1" for k in THREAD_ENV})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def tune_allocator() -> bool:
    """Keep a move's temporary arrays on the heap (glibc only; once per process).

    A search allocates and frees the same arrays of 0.1-1 MB thousands of
    times. glibc serves blocks above ``M_MMAP_THRESHOLD`` (128 KiB when
    ``MALLOC_TRIM_THRESHOLD_`` is set, as Dask's nanny does) with a fresh
    ``mmap`` each time, whose pages fault in again: measured 10 % more CPU
    per move (7.28 -> 8.04 s for 8 UR5 moves in one spawned process). The
    thresholds are raised here; :func:`release_memory` gives the freed
    memory back after each move where the environment asked for trimming.

    Returns:
        Whether the allocator was tuned (``False`` without glibc).
    """
    if "libc" in _ALLOCATOR:
        return _ALLOCATOR["libc"] is not None
    libc = None
    with contextlib.suppress(OSError, AttributeError):
        lib = ctypes.CDLL(None)
        if lib.mallopt(-3, MMAP_THRESHOLD) == 1 and lib.mallopt(-1, TRIM_THRESHOLD) == 1:
            libc = lib  # M_MMAP_THRESHOLD = -3, M_TRIM_THRESHOLD = -1
    _ALLOCATOR["libc"] = libc
    return libc is not None


def release_memory() -> None:
    """``malloc_trim(0)`` when the environment asks for trimming (Dask's workers do)."""
    libc = _ALLOCATOR.get("libc")
    if libc is not None and "MALLOC_TRIM_THRESHOLD_" in os.environ:
        libc.malloc_trim(0)


def init_worker(spec: RobotSpec) -> None:
    """A worker's initializer: one thread, the allocator tuned, the robot loaded once.

    A worker ignores SIGINT: Ctrl-C reaches the whole process group, and the
    parent, which owns the journal, stops the pool itself.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ.update({k: "1" for k in THREAD_ENV})
    tune_allocator()
    with contextlib.suppress(ImportError):
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    spec.load()


@dataclass(frozen=True)
class MoveTask:
    """One move to optimise: plain data, picklable.

    Attributes:
        index: Move ``k`` goes from waypoint ``k`` to ``k + 1``.
        q_start: Start in [rad].
        q_goal: Goal in [rad].
        duration: ``T`` in [s].
        min_duration: The move's minimum ``T`` in [s].
        options: Keyword arguments of :func:`ptpopt.optimize`.
        spec: How to load the robot.
        threads: RNEA threads in the worker (``None``: leave as is).
        tag: What the move is for (``"move"``, or a curve sample ``"curve:1.25"``).
        jit: The client's ``PTPOPT_JIT`` (:func:`ptpopt._jit.setting`), set in
            the worker so every move takes the path the client's would
            (``None``: leave the worker's own).
    """

    index: int
    q_start: tuple[float, ...]
    q_goal: tuple[float, ...]
    duration: float
    min_duration: float
    options: Mapping[str, Any]
    spec: RobotSpec | None
    threads: int | None = 1
    tag: str = "move"
    jit: str | None = None

    def _inputs(self) -> dict[str, Any]:
        """What :func:`ptpopt.optimize` is given for this move, as text (exact floats)."""
        return {
            "q_start": [repr(x) for x in self.q_start],
            "q_goal": [repr(x) for x in self.q_goal],
            "duration": repr(self.duration),
            "options": sorted((k, repr(v)) for k, v in self.options.items()),
            "robot": repr(self.spec),
            "version": __version__,
        }

    @property
    def key(self) -> str:
        """Hash of everything the move's result depends on, and its place (resume matches it)."""
        payload = {"index": self.index, **self._inputs(), "tag": self.tag}
        return hashlib.sha256(json.dumps(payload).encode()).hexdigest()[:24]

    @property
    def same_key(self) -> str:
        """Hash of the move's inputs alone: equal for the same move at another place.

        A cyclic program repeats its moves; :func:`ptpopt.optimize` is
        deterministic (to the bit, on any number of cores), so a repeat's
        result is its first occurrence's and is not computed again.
        """
        return hashlib.sha256(json.dumps(self._inputs()).encode()).hexdigest()[:24]


def repeat_record(rec: dict[str, Any], task: MoveTask) -> dict[str, Any]:
    """The record of ``task`` from the record ``rec`` of the same move at another place.

    Everything the optimisation returned is ``rec``'s; ``index``, ``tag``,
    ``key`` and ``duration`` are ``task``'s, ``same_as`` names the move it
    was copied from (``[index, tag]``) and ``wall_time`` is 0 (nothing ran).
    """
    out = {k: v for k, v in rec.items() if k not in ("worker", "same_as")}
    out.update(
        index=task.index,
        tag=task.tag,
        key=task.key,
        duration=task.duration,
        same_as=list(rec.get("same_as") or (rec["index"], rec["tag"])),
    )
    if "wall_time" in out:
        out["wall_time"] = 0.0
    return out


def record_of(task: MoveTask, result: Any = None, error: BaseException | None = None,
              kind: str = "") -> dict[str, Any]:  # fmt: skip
    """The JSON line of a finished (or failed) move."""
    rec: dict[str, Any] = {
        "index": task.index,
        "tag": task.tag,
        "key": task.key,
        "duration": task.duration,
        "min_duration": task.min_duration,
        "q_start": list(task.q_start),
        "q_goal": list(task.q_goal),
    }
    if result is not None:
        rec.update(
            energy_ref=result.energy_ref,
            energy_opt=result.energy_opt,
            status=int(result.status),
            success=bool(result.success),
            message=result.message,
            parameters={p.joint: [p.alpha, p.h1, p.h2] for p in result.parameters},
            wall_time=result.wall_time,
        )
    else:
        rec.update(
            energy_ref=None, energy_opt=None, status=FAILED, success=False,
            message=f"{type(error).__name__}: {error}", error=kind or "exception",
        )  # fmt: skip
    return rec


def solve_move(task: MoveTask, robot: Robot | None = None) -> tuple[dict[str, Any], Any]:
    """Optimise one move; returns its record and the :class:`~ptpopt.Result` (or ``None``).

    A move that raises is returned as a record with ``status = -1`` and the
    message (bad input: ``error = "invalid"``, anything else ``"exception"``).
    """
    # the task's RNEA threads and compiled loops, for this call in this thread only (the
    # process may be the user's own: an inline or thread-pool executor)
    # a worker that no initializer set up (Dask's) has a BLAS team per process:
    # two such workers on two cores oversubscribe them (measured 0.81x the pool)
    blas = single_threaded_blas() if task.threads == 1 else contextlib.nullcontext()
    if task.threads == 1:
        tune_allocator()
    t0 = time.perf_counter()
    try:
        rb = robot if robot is not None else task.spec.load()  # type: ignore[union-attr]
        with team_override(task.threads), jit_override(task.jit), blas:
            res = optimize(rb, np.array(task.q_start), np.array(task.q_goal),
                           duration=task.duration, **task.options)  # fmt: skip
    except PtpoptError as err:
        return record_of(task, error=err, kind="invalid"), None
    except Exception as err:  # noqa: BLE001 - recorded, the program goes on
        rec = record_of(task, error=err, kind="exception")
        rec["traceback"] = traceback.format_exc(limit=5)
        return rec, None
    finally:
        release_memory()
    rec = record_of(task, res)
    rec["worker"] = os.getpid()
    rec["wall_time"] = time.perf_counter() - t0
    return rec, res
