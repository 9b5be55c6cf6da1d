"""What a command tells its user: the report on stdout, failures on stderr.

* a closed stdout (``ptpopt paper | head -1``) ends printing quietly;
* an output written to stdout (``--json -``) sends the report to stderr;
* errors name the flags the user typed, never the API's argument names
  (:func:`cli_message`).
"""

from __future__ import annotations

import argparse
import os
import re
import sys
from collections.abc import Sequence
from typing import Any

from ..exceptions import InvalidInputError

_FLAG_NAMES: tuple[tuple[str, str], ...] = (
    (r"\block=\{\.\.\.\}", "--lock JOINT=VALUE[,...]"),
    (r"\bdefault_drive=\.\.\.", "--default-drive FILE.toml"),
    (r"\bdefault_drive=", "--default-drive FILE.toml"),
    (r"\bdrives=<sidecar\.toml>", "--drives FILE.toml"),
    (r"\blaw='([\w-]+)'", r"--law \1"),
    (r"\bmeshes='(\w+)'", r"--meshes \1"),
    (r"\bnodes=(\d+)", r"--nodes \1"),
    (r"\baccel_fraction\b", "--accel-fraction"),
    (r"\baccel_time\b", "--accel-time"),
    (r"\bmin_clearance\b", "--min-clearance"),
    (r"\breshape_bottleneck\b", "--reshape-bottleneck"),
    (r"\brotor_model\b", "--rotor-model"),
    (r"^knots\b", "--knots"),
    (r"^recovery\b", "--recovery"),
    (r"^dt = ", "--dt "),
    (r"^dt\b", "--dt"),
    (r"; use a larger dt$", "; use a larger --dt"),
)


def cli_message(message: str) -> str:
    """An API error message with its argument names replaced by the CLI's flags."""
    for pattern, flag in _FLAG_NAMES:
        message = re.sub(pattern, flag, message)
    return message


_stdout_open = True
_report_to_stderr = False
"""An output goes to stdout (``--json -``): the report goes to stderr instead."""


def reset() -> None:
    """A new command: stdout is open and the report goes to it."""
    global _stdout_open, _report_to_stderr
    _stdout_open, _report_to_stderr = True, False


def route(args: argparse.Namespace) -> None:
    """Send the report where :func:`report_stream` says for ``args``."""
    global _report_to_stderr
    _report_to_stderr = report_stream(args) is sys.stderr


STREAM_OUTPUTS = ("json", "csv", "ros_yaml")
"""Output flags whose value may be ``-`` (standard output)."""


def report_stream(args: argparse.Namespace) -> Any:
    """Where the human-readable report goes: stderr when an output is ``-``, else stdout.

    Raises:
        InvalidInputError: Two outputs are ``-``.
    """
    dashes = [f for f in STREAM_OUTPUTS if getattr(args, f, None) == "-"]
    if len(dashes) > 1:
        flags = " and ".join("--" + f.replace("_", "-") for f in dashes)
        raise InvalidInputError(f"{flags} are both '-': only one output can go to stdout")
    return sys.stderr if dashes else sys.stdout


def say(*lines: str) -> None:
    """Print to stdout; once the reader has gone, print nothing more."""
    global _stdout_open
    if _report_to_stderr:
        for line in lines:
            print(line, file=sys.stderr)
        return
    if not _stdout_open:
        return
    try:
        for line in lines:
            print(line)
        sys.stdout.flush()
    except BrokenPipeError:
        _stdout_open = False
        silence_stdout()


def silence_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's last flush is quiet."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):
        pass


def fail(message: str) -> None:
    """A failure's reason, one line on stderr."""
    print(f"ptpopt: {message}", file=sys.stderr)


def progress_bar(args: argparse.Namespace, total: int, label: str) -> Any:
    """A progress bar of ``total`` steps on stderr when it is a terminal (not with --quiet)."""
    from ..program.progress import Progress

    mode = None if args.quiet else "tty"
    return Progress(total, mode, sys.stderr, label=label, unit="step", leave=False)


def verdict(results: Sequence[Any]) -> int:
    """Exit status of optimisation results: 1, with each reason on stderr, unless all succeed."""
    code = 0
    for r in results:
        if not r.success:
            fail(f"not a success (status {int(r.status)}): {r.message}")
            code = 1
    return code
