"""Progress on stderr: a tqdm bar on a terminal, a plain line per move otherwise.

:class:`Progress` counts finished moves of a program (``ptpopt program``) or
the steps of any long command (``ptpopt bound``, ``ptpopt paper --law ...``
with ``mode="tty"``: a bar on a terminal, nothing otherwise); :class:`Busy`
shows the elapsed time of one long call that has no steps to count
(``ptpopt optimize`` on a real arm).
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any, TextIO


class Progress:
    """Reports finished moves: ``update(record)`` once per move, ``close()`` at the end.

    Args:
        total: Moves (or steps) to run.
        mode: ``None``/``False`` (nothing), ``True``/``"auto"`` (tqdm when
            ``stream`` is a terminal, else plain lines), ``"tty"`` (tqdm when
            ``stream`` is a terminal, else nothing), ``"plain"``,
            ``"tqdm"``, or a callable ``f(done, total, record)``.
        stream: Where to write (default ``sys.stderr``).
        label: What is being counted.
        unit: The unit tqdm shows (``"move"``, ``"step"``).
        leave: Leave the finished bar on the terminal (``False``: erase it).
    """

    def __init__(self, total: int, mode: Any = None, stream: TextIO | None = None,
                 label: str = "moves", unit: str = "move", leave: bool = True) -> None:  # fmt: skip
        self.total, self.done, self.label = total, 0, label
        self.stream = sys.stderr if stream is None else stream
        self.t0 = time.perf_counter()
        self._bar: Any = None
        self._fn: Callable[[int, int, dict], Any] | None = mode if callable(mode) else None
        self.mode = "call" if self._fn else _mode(mode, self.stream)
        if self.mode == "tqdm":
            from tqdm import tqdm

            self._bar = tqdm(total=total, unit=unit, file=self.stream, desc=label, leave=leave)

    @property
    def shown(self) -> bool:
        """Whether a bar is on the terminal."""
        return self._bar is not None

    def step(self, now: str = "") -> None:
        """Say what runs now (in the bar's text), without counting a step."""
        if self._bar is not None:
            self._bar.set_postfix_str(now)

    def advance(self, done: str = "") -> None:
        """One step finished (``done`` says which); for the steps of a command."""
        self.done += 1
        if self._bar is not None:
            if done:
                self._bar.set_postfix_str(done, refresh=False)
            self._bar.update(1)

    @contextlib.contextmanager
    def paused(self) -> Iterator[None]:
        """Clear the bar while the caller prints, then draw it again."""
        if self._bar is None:
            yield
            return
        self._bar.clear()
        try:
            yield
        finally:
            self._bar.refresh()

    def update(self, rec: dict[str, Any]) -> None:
        """One move finished."""
        self.done += 1
        if self._fn is not None:
            self._fn(self.done, self.total, rec)
        elif self._bar is not None:
            self._bar.update(1)
        elif self.mode == "plain":
            rate = self.done / max(time.perf_counter() - self.t0, 1e-9)
            eta = (self.total - self.done) / rate if rate > 0 else float("nan")
            e = rec.get("energy_opt")
            what = f"E_opt {e:.6g} J" if isinstance(e, float) else rec.get("message", "")
            print(
                f"{self.label} {self.done}/{self.total}: move {rec['index']} "
                f"T {rec['duration']:.4g} s, {what} [{rate:.2f}/s, ETA {eta:.0f} s]",
                file=self.stream,
                flush=True,
            )

    def close(self) -> None:
        """Finish the bar."""
        if self._bar is not None:
            self._bar.close()


def is_terminal(stream: Any) -> bool:
    """Whether ``stream`` is a terminal (``False`` for a closed or odd stream)."""
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


def _mode(mode: Any, stream: TextIO) -> str:
    if mode is None or mode is False:
        return "none"
    if mode in ("plain", "tqdm"):
        return str(mode)
    if is_terminal(stream):
        try:
            import tqdm  # noqa: F401
        except ImportError:  # pragma: no cover - tqdm is a dependency
            return "none" if mode == "tty" else "plain"
        return "tqdm"
    return "none" if mode == "tty" else "plain"


class Busy:
    """Elapsed time of one long call, on a terminal: ``with Busy("optimizing"): ...``.

    A tqdm line ``optimizing: 3.5 s`` refreshed twice a second by a daemon
    thread, erased when the block ends; nothing at all when ``enabled`` is
    false or ``stream`` (default ``sys.stderr``) is not a terminal.
    """

    INTERVAL = 0.5
    """Seconds between two refreshes of the line."""

    def __init__(self, label: str, enabled: bool = True, stream: TextIO | None = None) -> None:
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled and is_terminal(self.stream)
        self._bar: Any = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def __enter__(self) -> Busy:
        if self.enabled:
            from tqdm import tqdm

            self._bar = tqdm(total=None, file=self.stream, leave=False,
                             bar_format=f"{self.label}: {{elapsed}}")  # fmt: skip
            self._thread = threading.Thread(target=self._tick, daemon=True)
            self._thread.start()
        return self

    def _tick(self) -> None:
        while not self._stop.wait(self.INTERVAL):
            self._bar.refresh()

    def __exit__(self, *exc: Any) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        if self._bar is not None:
            self._bar.close()
