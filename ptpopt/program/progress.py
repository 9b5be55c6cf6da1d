"""Progress of a program: a tqdm bar on a terminal, a plain line per move otherwise."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import Any, TextIO


class Progress:
    """Reports finished moves: ``update(record)`` once per move, ``close()`` at the end.

    Args:
        total: Moves to run.
        mode: ``None``/``False`` (nothing), ``True``/``"auto"`` (tqdm when
            ``stream`` is a terminal, else plain lines), ``"plain"``,
            ``"tqdm"``, or a callable ``f(done, total, record)``.
        stream: Where to write (default ``sys.stderr``).
        label: What is being counted.
    """

    def __init__(self, total: int, mode: Any = None, stream: TextIO | None = None,
                 label: str = "moves") -> None:  # fmt: skip
        self.total, self.done, self.label = total, 0, label
        self.stream = sys.stderr if stream is None else stream
        self.t0 = time.perf_counter()
        self._bar: Any = None
        self._fn: Callable[[int, int, dict], Any] | None = mode if callable(mode) else None
        self.mode = "call" if self._fn else _mode(mode, self.stream)
        if self.mode == "tqdm":
            from tqdm import tqdm

            self._bar = tqdm(total=total, unit="move", file=self.stream, desc=label)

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


def _mode(mode: Any, stream: TextIO) -> str:
    if mode is None or mode is False:
        return "none"
    if mode in ("plain", "tqdm"):
        return str(mode)
    try:
        tty = stream.isatty()
    except (AttributeError, ValueError):
        tty = False
    if tty:
        try:
            import tqdm  # noqa: F401
        except ImportError:  # pragma: no cover - tqdm is a dependency
            return "plain"
        return "tqdm"
    return "plain"
