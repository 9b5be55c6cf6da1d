"""Shared fixtures: the paper's arm, its cases, and random serial chains."""

from __future__ import annotations

import contextlib
import importlib
import os
import shutil
import signal

import numpy as np
import pytest
from hypothesis import settings

import ptpopt
from ptpopt.model.chains import random_chain_urdf as chain_urdf
from ptpopt.paper import GOAL_XY, START_XY

# CI draws the same property-test examples every run (reproducible); local
# runs draw new ones, which is how the subdivision and CSV-bound issues were found.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):  # (any value: derandomised examples never hurt)
    settings.load_profile("ci")

# A suite started as a background job of a non-interactive shell (`pytest &`)
# inherits SIGINT ignored: Python then installs no KeyboardInterrupt handler,
# and the processes the tests start ignore Ctrl-C too, which the interrupt
# tests (tests/test_interrupt.py) send. Python's own default is what a
# terminal run has.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


def in_ci() -> bool:
    """True under CI (env ``CI`` set and not empty/``0``/``false``)."""
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


def require(what: str, *alternatives: str, binary: bool = False):
    """A module (or, with ``binary=True``, an executable on PATH) the test needs.

    Returns the imported module or the executable's path. When none of
    ``what, *alternatives`` is available the test is skipped locally but
    FAILS under CI, where ``.ci/run`` installs everything: a missing
    dependency must not turn a test run green by skipping it. Works at
    module level too (the whole file is skipped, or fails to collect).
    """
    names = (what, *alternatives)
    for name in names:
        if binary:
            found = shutil.which(name)
            if found:
                return found
        else:
            try:
                return importlib.import_module(name)
            except ImportError:
                continue
    kind = "executable on PATH" if binary else "module"
    why = f"missing {kind}: none of {', '.join(names)}"
    if in_ci():
        pytest.fail(f"{why} (CI is set: required, not skipped)", pytrace=False)
    pytest.skip(why, allow_module_level=True)


# The paper's Table 1, written out independently of robots/planar_2r.urdf.
L1, L2 = 0.300, 0.200  # [m]
LC1, LC2 = 0.150, 0.100  # [m]
M1, M2 = 10.0, 10.0  # [kg]
IZZ1, IZZ2 = 0.1, 0.1  # [kg m^2]
IM = 6e-7  # [kg m^2]
KR = 120.0
KT = KV = 1.5
RA = 1.5
VLIM = 4000 * 2 * np.pi / 60 / KR  # [rad/s] joint side
G = 9.81


@pytest.fixture(scope="session")
def arm() -> ptpopt.Robot:
    """The paper's arm in the vertical plane (gravity on)."""
    return ptpopt.load_robot("planar_2r", gravity=True)


@pytest.fixture(scope="session")
def arm_flat() -> ptpopt.Robot:
    """The paper's arm in the horizontal plane (gravity off)."""
    return ptpopt.load_robot("planar_2r", gravity=False)


def paper_move(robot: ptpopt.Robot, elbow: str) -> tuple[np.ndarray, np.ndarray]:
    """Start and goal of the paper's task (Table 2) for an elbow choice."""
    return ptpopt.planar_ik(robot, START_XY, elbow), ptpopt.planar_ik(robot, GOAL_XY, elbow)


@pytest.fixture(scope="session", params=["a", "b", "c", "d"])
def paper_case(request, arm, arm_flat):
    """(label, robot, q_start, q_goal) of the paper's four cases."""
    label = request.param
    robot = arm if label in "ac" else arm_flat
    elbow = "righty" if label in "ab" else "lefty"
    q0, q1 = paper_move(robot, elbow)
    return label, robot, q0, q1


@pytest.fixture(scope="session")
def chain_factory(tmp_path_factory):
    """``make(n, seed, **load_kwargs) -> Robot`` for random serial chains."""
    cache: dict = {}
    folder = tmp_path_factory.mktemp("chains")

    def make(n: int, seed: int, **kwargs) -> ptpopt.Robot:
        key = (n, seed, tuple(sorted(kwargs.items())))
        if key not in cache:
            path = folder / f"chain_{n}_{seed}.urdf"
            path.write_text(chain_urdf(n, seed))
            cache[key] = ptpopt.load_robot(path, **kwargs)
        return cache[key]

    return make


def pytest_sessionfinish(session, exitstatus):  # noqa: ARG001
    """Report (and stop) what the tests left running: child processes, threads.

    A worker or browser a test leaves behind can keep the interpreter from
    exiting (``concurrent.futures`` joins its pools at exit) or CI's output
    pipe open; named here, it is found in the log instead of as a CI timeout.
    multiprocessing's resource tracker is expected: it ends with this process.
    """
    import sys
    import threading

    try:
        import psutil
    except ImportError:  # pragma: no cover - psutil comes with distributed
        return
    kids = [
        p
        for p in psutil.Process().children(recursive=True)
        if "resource_tracker" not in " ".join(_cmdline(p))
    ]
    threads = [t.name for t in threading.enumerate() if t.is_alive() and not t.daemon]
    threads = [t for t in threads if t != threading.main_thread().name]
    for p in kids:
        print(f"\nconftest: a test left process {p.pid} running: "
              f"{' '.join(_cmdline(p))[:200]} (killed)", file=sys.stderr)  # fmt: skip
        with contextlib.suppress(psutil.Error):
            p.kill()
    if threads:
        print(f"\nconftest: non-daemon threads still alive: {threads}", file=sys.stderr)


def _cmdline(p) -> list[str]:
    try:
        return p.cmdline()
    except Exception:  # noqa: BLE001 - it may have just exited
        return ["?"]
