"""File and object names derived from case labels (one rule for every output)."""

from __future__ import annotations

import re


def case_slug(text: str, k: int, numbered: bool = False) -> str:
    """A file-safe name for case ``k`` labelled ``text``.

    Runs of characters other than letters, digits, ``_`` and ``-`` become
    ``_``. With ``numbered`` the case index leads (``case0_a``, unique even
    for equal labels, as the replay's scene paths need); without it the
    label alone (``a``), ``case<k>`` when nothing is left.
    """
    s = re.sub(r"[^A-Za-z0-9_-]+", "_", text).strip("_")
    if numbered:
        return f"case{k}_{s}" if s else f"case{k}"
    return s or f"case{k}"
