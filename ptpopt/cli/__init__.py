"""Command-line interface: ``ptpopt optimize|bound|paper|program|identify|info|robots``.

:func:`main` is the ``ptpopt`` console script's entry point (and
``python -m ptpopt``'s); :func:`build_parser` its argument parser.
"""

from .command import build_parser, main

__all__ = ["build_parser", "main"]
