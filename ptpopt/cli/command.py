"""The ``ptpopt`` command: its parser, and the dispatch to one module per subcommand.

Errors in the input print one line on stderr and exit with status 2
(argparse's convention for usage errors); a result that is not a success
(an optimisation with ``success`` False, a bound IPOPT did not converge on)
prints its reason on stderr and exits with status 1; Ctrl-C exits with 130.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Sequence
from typing import Any

from ..exceptions import JerkLimitWarning, PtpoptError
from ..version import __version__
from . import bound, identify, info, optimize, paper, program, report, robots
from .args import Parser, join_negative_values

COMMANDS = (optimize, bound, paper, program, identify, info, robots)
"""The subcommands' modules, in the order of ``ptpopt --help``."""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``ptpopt`` command."""
    parser = Parser(
        prog="ptpopt",
        description="Energy-saving point-to-point motions at unchanged cycle time.",
    )
    parser.add_argument("--version", action="version", version=f"ptpopt {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


INTERRUPTED = 130
"""Exit status after Ctrl-C (128 + SIGINT, as a shell reports it)."""


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ptpopt`` command; returns the exit status."""
    report.reset()
    try:
        code = _run(sys.argv[1:] if argv is None else argv)
        sys.stdout.flush()
        return code
    except BrokenPipeError:  # the reader of stdout has gone: nothing to tell it
        report.silence_stdout()
        return 0
    except KeyboardInterrupt:  # Ctrl-C: every output is staged, nothing is half-written
        print("ptpopt: interrupted", file=sys.stderr)
        return INTERRUPTED
    except SystemExit:  # --help, --version, usage errors: flush quietly too
        try:
            sys.stdout.flush()
        except BrokenPipeError:
            report.silence_stdout()
        raise


def _show_warning(message: Any, category: Any, *_: Any, **__: Any) -> None:
    """A warning as one line on stderr, without the source location."""
    print(f"ptpopt: warning: {message}", file=sys.stderr)


def _run(argv: Sequence[str]) -> int:
    parser = build_parser()
    args = parser.parse_args(join_negative_values(argv))
    try:
        report.route(args)
        with warnings.catch_warnings():
            warnings.simplefilter("once", JerkLimitWarning)
            warnings.showwarning = _show_warning
            return int(args.func(args))
    except BrokenPipeError:
        raise
    except (PtpoptError, OSError) as err:
        print(f"ptpopt: error: {report.cli_message(str(err))}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
