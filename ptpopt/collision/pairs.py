"""Which geometry pairs are checked: not adjacent, not disabled by an SRDF, robot vs obstacles."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from lxml import etree

from ..exceptions import URDFError


def candidate_pairs(
    model: Any,
    joint_of: list[int],
    names: list[str],
    n_robot: int,
    n_obs: int,
    disabled: set[frozenset[str]],
    self_collision: bool,
) -> list[tuple[int, int]]:
    """Geometry pairs to check: non-adjacent robot bodies not disabled, robot vs obstacles."""
    pairs: list[tuple[int, int]] = []
    if self_collision:
        for i in range(n_robot):
            for j in range(i + 1, n_robot):
                ji, jj = joint_of[i], joint_of[j]
                if ji == jj or model.parents[ji] == jj or model.parents[jj] == ji:
                    continue
                if frozenset((names[i], names[j])) in disabled:
                    continue
                pairs.append((i, j))
    for k in range(n_obs):
        for i in range(n_robot):
            if joint_of[i] != 0:
                pairs.append((i, n_robot + k))
    return pairs


def sibling_srdf(urdf: Path) -> Path | None:
    """The SRDF of a URDF in the ROS package layout, or ``None``.

    ``pkg/urdf/NAME.urdf`` (or ``pkg/robots/``) and ``pkg/srdf/*.srdf``: the
    SRDF whose name is the longest prefix of the URDF's (``talos.srdf`` for
    ``talos_reduced.urdf``), or the only one there.
    """
    folder = urdf.parent.parent / "srdf"
    if not folder.is_dir():
        return None
    found = sorted(folder.glob("*.srdf"))
    named = [p for p in found if urdf.stem.startswith(p.stem)]
    if named:
        return max(named, key=lambda p: len(p.stem))
    return found[0] if len(found) == 1 else None


def srdf_disabled_pairs(path: str | os.PathLike[str]) -> set[frozenset[str]]:
    """The link pairs of an SRDF's ``<disable_collisions>`` elements."""
    try:
        root = etree.parse(str(path)).getroot()
    except OSError as err:
        raise URDFError(f"cannot read SRDF: {err}", str(path)) from None
    except etree.XMLSyntaxError as err:
        raise URDFError(f"malformed SRDF: {err}", str(path)) from None
    return {
        frozenset((el.get("link1"), el.get("link2")))
        for el in root.iter("disable_collisions")
        if el.get("link1") and el.get("link2")
    }
