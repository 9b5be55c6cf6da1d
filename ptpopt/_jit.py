"""The optional numba compiler behind the search's compiled inner loops.

Seven inner loops are compiled when numba is installed: the
motor integrand of the fixed quadrature (:mod:`ptpopt.energy.fused`, which
the piecewise-linear law's objective uses too), the laws' states at the
nodes (:mod:`ptpopt.optimize.double_trapezoid.states`), the speed limits'
interval of ``h1`` within the speed and position limits
(:mod:`ptpopt.problem.speed_bounds`), the SQP's
limit rows (:mod:`ptpopt.optimize.double_trapezoid.limit_rows`), and the
RNEA's forward sweeps and its vector-Jacobian product
(:mod:`ptpopt.model.adjoint`; the forward sweeps' twin is Pinocchio's RNEA
itself, :meth:`ptpopt.model.robot.Robot.torques`), and the last pass of the
paper law's opt-in exact gradient (:mod:`ptpopt.optimize.double_trapezoid.gradient`).
Each is plain Python at module level, compiled on first use by
:func:`compiler` (numba is imported then, not with ptpopt), and cached on
disk by numba, so later processes load it. Each has a numpy twin that
computes the same numbers (to rounding, or to the bit where stated), which
runs without numba or with ``PTPOPT_JIT=0``, and which the tests compare it
with.
"""

from __future__ import annotations

import contextlib
import logging
import os
import threading
from collections.abc import Callable, Iterator
from functools import lru_cache
from typing import Any

from . import _threads
from .exceptions import InvalidInputError

JIT_ENV = "PTPOPT_JIT"
"""Environment variable: ``1`` (``true``, ``on``, ``yes``) always compiles, ``0`` (``false``,
``off``, ``no``) never (numpy only); unset or empty: by arm size (:data:`AUTO_MIN_JOINTS`)."""

_ON = ("1", "true", "on", "yes")
_OFF = ("0", "false", "off", "no")

AUTO_MIN_JOINTS = 3
"""Unless :data:`JIT_ENV` says otherwise, the loops are compiled for arms with this many joints.

numba costs each new process about 0.8 s and 100 MiB to start (measured:
``python3 -m ptpopt paper``, the 2R's four cases, 0.95 s without, 1.72 s
with); a 6-joint move saves about half its time (about 0.5 s), a 2R move
little. So the 2R keeps numpy (and its results to the bit); a 6-joint arm
about breaks even on its first move in a new process (measured: 1.82 s
against 1.75 s) and gains on every further one."""


def enabled(n_joints: int) -> bool:
    """Whether the compiled loops run for an arm of ``n_joints`` joints.

    ``PTPOPT_JIT=1``: always (if numba is installed); ``0``: never; unset:
    from :data:`AUTO_MIN_JOINTS` joints on. The choice depends on the arm
    only, so a move gets the same numbers in a program as alone.
    """
    value = getattr(_LOCAL, "value", None)
    return _decide(os.environ.get(JIT_ENV, "") if value is None else value, n_joints)


@lru_cache(maxsize=64)
def _decide(value: str, n_joints: int) -> bool:
    """:func:`enabled` for the raw setting ``value`` (a refused one raises, and is not cached).

    The search asks four or five times per objective call. Checking the
    setting and deciding each time took 4.7 µs a call on the project's 2-core
    VM; with this cache :func:`enabled` takes 2.9 µs, most of it reading the
    environment (which a test or a user may change between calls). A test that
    patches :func:`_numba` or :data:`AUTO_MIN_JOINTS` calls ``_decide.cache_clear()``.
    """
    env = _checked(value)
    if env in _OFF or (env not in _ON and n_joints < AUTO_MIN_JOINTS):
        return False
    return _numba() is not None


_LOCAL = threading.local()


def setting() -> str:
    """:data:`JIT_ENV` as set in this process, lower case; refuses an unknown value.

    Inside :func:`override`, that block's value (in its thread only).
    """
    value = getattr(_LOCAL, "value", None)
    if value is not None:
        return str(value)
    return _checked(os.environ.get(JIT_ENV, ""))


def _checked(value: str) -> str:
    env = value.strip().lower()
    if env and env not in _ON + _OFF:
        raise InvalidInputError(f"{JIT_ENV} must be 0 or 1 (or unset), got {env!r}")
    return env


def override(value: str | None) -> contextlib.AbstractContextManager[None]:
    """Within this block, in this thread only, :func:`setting` is ``value`` (``None``: as set).

    A program's move takes its client's choice of compiled loops this way,
    without writing it into the environment of the process it runs in (the
    caller's own, with an inline or thread-pool executor).
    """
    return _threads.thread_value(_LOCAL, "value", None if value is None else _checked(value))


@contextlib.contextmanager
def held() -> Iterator[None]:
    """Within this block, in this thread, :func:`setting` and the team's size as they are now.

    :func:`ptpopt.optimize` runs its search in such a block: the environment
    (:data:`JIT_ENV`, ``PTPOPT_THREADS``) is read once per call, not on each
    of the search's thousands of :func:`enabled` and team-size questions
    (each an ``os.environ`` look-up: with ``compiler``'s lock, 2-3 % of a ur5
    move's samples, ``dev/bench/sampled_profile.py``), and a setting changed while a search
    runs cannot switch it between the compiled loops and numpy halfway.
    A bad :data:`JIT_ENV` raises here, as :func:`enabled` would.
    """
    with override(setting()), _threads.team_override(_threads.team_size()):
        yield


COMPILE_NOTE = (
    "compiling the search's inner loops for this machine (numba): the first run after "
    "installing takes up to about a minute longer; later runs load them from numba's cache"
)
"""The ``ptpopt`` logger's note (INFO, printed by the CLI) when a compiled loop is compiled,
not loaded from the cache: once per process. ``dev/bench/first_compile.py`` measures it:
about 50 s for the README's ur5 move on the project's 2-core VM."""

_COMPILE_NOTED: list[bool] = []


def _note_compile(dispatcher: Any) -> None:
    """Log :data:`COMPILE_NOTE` once per process for a compile of one of ptpopt's loops."""
    module = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
    if _COMPILE_NOTED or not module.startswith("ptpopt."):
        return
    _COMPILE_NOTED.append(True)
    logging.getLogger("ptpopt").info(COMPILE_NOTE)


def _compile_listener(numba: Any) -> Any:
    """A listener of numba's ``numba:compile`` events (misses only) for :func:`_note_compile`."""

    class Listener(numba.core.event.Listener):  # type: ignore[misc, name-defined]
        def on_start(self, event: Any) -> None:
            _note_compile(event.data.get("dispatcher"))

        def on_end(self, event: Any) -> None:
            pass

    return Listener()


@lru_cache(maxsize=1)
def _numba() -> Any:
    try:
        import numba
        import numba.core.event
    except ImportError:
        return None
    # numba fires the event for a compile only, not for a load from its cache
    numba.core.event.register("numba:compile", _compile_listener(numba))
    # numba's first compile or cache load imports scipy.linalg.cython_blas
    # (numba.np.linalg.ensure_blas), and with it scipy's own OpenBLAS: load it
    # now, so that an open single_threaded_blas block holds it too
    with contextlib.suppress(ImportError):
        import scipy.linalg.cython_blas  # noqa: F401
    _threads.hold_loaded()
    return numba


@lru_cache(maxsize=1)
def vector_math() -> bool:
    """Whether numba vectorises math functions (``sin``, ``cos``, ``tanh``) with Intel's SVML.

    The blocked loops (:func:`ptpopt.model.adjoint.rnea_rows`,
    :func:`ptpopt.energy.fused.node_integrals`) call such functions in loops
    over a block; with SVML, LLVM would vectorise them with SVML's functions
    (within an ulp of libm's, not the same bits) in the vector lanes and
    libm's in the remainder, so a sample's numbers would depend on its place
    in its block, hence on the range and the threads' split. They then run
    their per-sample or per-row loops instead. Without SVML (numba's wheels,
    this project's machines) those loops call libm, one value at a time.
    """
    from numba.core import config

    return bool(config.USING_SVML)


def call(fn: Callable[..., Any], *args: Any) -> Any:
    """``fn(*args)`` for a compiled ``fn``, with a Ctrl-C kept a :class:`KeyboardInterrupt`.

    A SIGINT that arrives while numba's compiled code runs Python internally
    surfaces as a ``SystemError`` ("returned a result with an exception
    set") with the ``KeyboardInterrupt`` deep in its chain (seen with numba
    0.68): a program's journal then recorded a failed move instead of
    stopping. It is raised as the interrupt it is; other errors pass.
    """
    try:
        return fn(*args)
    except SystemError as exc:
        if _interrupted(exc):
            raise KeyboardInterrupt from None
        raise


def _interrupted(exc: BaseException) -> bool:
    seen: set[int] = set()
    stack: list[BaseException | None] = [exc]
    while stack:
        e = stack.pop()
        if e is None or id(e) in seen:
            continue
        if isinstance(e, KeyboardInterrupt):
            return True
        seen.add(id(e))
        stack += [e.__cause__, e.__context__]
    return False


def compiler(
    namespace: dict[str, Any], *names: str, inline: tuple[str, ...] = ()
) -> Callable[[], dict[str, Any]]:
    """A getter that compiles ``namespace[name]`` for each name, in place, on its first call.

    The functions are module-level (so numba can cache them); compiling
    rebinds each name to its compiled dispatcher before any of them runs, so
    a compiled function that calls another sees the compiled one. Call
    :func:`enabled` first: the getter needs numba.

    ``inline``: helpers compiled into their callers (numba's
    ``inline="always"``). A call of a compiled function that takes arrays
    counts references to each (atomic operations); for a helper called per
    row with a dozen arrays that cost more than its arithmetic (the fused
    integrand on the median UR5 move's 154 calls: 93 ms, 77 ms inlined).
    Inlining changes no operation, so no result.
    """

    lock = threading.Lock()
    done: list[bool] = []

    def get() -> dict[str, Any]:
        if done:  # compiled (the names rebound before ``done`` is set): no lock to take
            return namespace
        with lock:  # two threads' first calls must not compile twice
            if not done:
                # error_model="numpy": x / 0 gives inf or nan, as in the numpy twins
                nb = _numba()
                njit = nb.njit(cache=True, nogil=True, error_model="numpy")
                helper = nb.njit(inline="always", nogil=True, error_model="numpy")
                for name in names:
                    namespace[name] = (helper if name in inline else njit)(namespace[name])
                done.append(True)
        return namespace

    return get
