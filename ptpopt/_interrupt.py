"""Ctrl-C through native solvers that swallow it.

CasADi checks for a pending SIGINT while IPOPT runs; Python's default
handler then raises :class:`KeyboardInterrupt` inside CasADi, which stops
IPOPT, prints a warning and returns normally (status
``NonIpopt_Exception_Thrown``): the interrupt is lost, and the caller goes
on with a half-solved problem as if it were a result. :func:`interruptible`
remembers the SIGINT and raises :class:`KeyboardInterrupt` once the solver
has returned.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable
from typing import Any, TypeVar

T = TypeVar("T")


def interruptible(call: Callable[[], T]) -> T:
    """``call()``; a SIGINT while it runs raises :class:`KeyboardInterrupt` after it returns.

    Only in the main thread and only where SIGINT has Python's default
    handler (a process that ignores SIGINT, e.g. a program worker, keeps
    ignoring it; another handler is left alone).
    """
    if threading.current_thread() is not threading.main_thread():
        return call()
    if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        return call()
    hit: list[int] = []

    def handler(signum: int, frame: Any) -> None:
        hit.append(signum)
        raise KeyboardInterrupt  # stops the solver at its next check, as before

    signal.signal(signal.SIGINT, handler)
    try:
        out = call()
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if hit:
        raise KeyboardInterrupt
    return out
