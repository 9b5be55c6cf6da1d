"""``ptpopt robots``: the bundled robots."""

from __future__ import annotations

import argparse
from typing import Any

from .report import say


def add_parser(sub: Any) -> None:
    """Add the ``robots`` subcommand to ``sub``."""
    p = sub.add_parser("robots", help="list the bundled robots")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..model.library import arm_spec, bundled_robots

    for name, path in bundled_robots().items():
        spec = arm_spec(name)
        what = spec.description if spec else "bundled with ptpopt"
        say(f"{name:<10}{what:<80}{path.name}")
    return 0
