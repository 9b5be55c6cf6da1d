"""Static obstacles: boxes, spheres and cylinders in the base frame, read from TOML.

The file format is in the package docstring (:mod:`ptpopt.collision`).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from .._toml import read_toml
from ..exceptions import InvalidInputError

SHAPES = {"box": "size = [x, y, z]", "sphere": "radius", "cylinder": "radius, length"}
"""Obstacle shapes and the keys that size them (all in [m])."""


@dataclass(frozen=True)
class Obstacle:
    """A static obstacle in the robot's base frame.

    Attributes:
        name: Name used in collision reports.
        shape: ``"box"``, ``"sphere"`` or ``"cylinder"`` (axis along local z).
        size: Box: full edge lengths ``(x, y, z)`` in [m]; sphere:
            ``(radius,)``; cylinder: ``(radius, length)`` in [m].
        position: Centre in the base frame in [m].
        rpy: Orientation as roll, pitch, yaw in [rad].
    """

    name: str
    shape: str
    size: tuple[float, ...]
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        """Validate shape and dimensions; raise :class:`InvalidInputError`."""
        n = {"box": 3, "sphere": 1, "cylinder": 2}.get(self.shape)
        if n is None:
            raise InvalidInputError(
                f"obstacle {self.name!r}: unknown type {self.shape!r}; "
                f"valid types: {', '.join(SHAPES)}"
            )
        for what, values, count in (
            ("size", self.size, n),
            ("position", self.position, 3),
            ("rpy", self.rpy, 3),
        ):
            if len(values) != count or not all(math.isfinite(x) for x in values):
                raise InvalidInputError(
                    f"obstacle {self.name!r}: {what} must be {count} finite numbers, got {values!r}"
                )
        if not all(x > 0 for x in self.size):
            raise InvalidInputError(f"obstacle {self.name!r}: dimensions must be > 0")

    def geometry(self) -> Any:
        """The coal collision geometry (centred at the origin)."""
        if self.shape == "box":
            return coal.Box(*self.size)
        if self.shape == "sphere":
            return coal.Sphere(self.size[0])
        return coal.Cylinder(self.size[0], self.size[1])

    def placement(self) -> Any:
        """Pose in the base frame as a ``pin.SE3``."""
        return pin.SE3(pin.rpy.rpyToMatrix(*self.rpy), np.array(self.position, dtype=float))


def load_obstacles(path: str | os.PathLike[str]) -> tuple[Obstacle, ...]:
    """Read static obstacles from a TOML file (see the module docstring).

    Args:
        path: Path of the TOML file with ``[[obstacle]]`` tables.

    Returns:
        The obstacles, in file order. Unnamed ones are called ``obstacle_<k>``.

    Raises:
        InvalidInputError: Missing file, bad TOML, unknown keys or types, bad
            dimensions.
    """
    path = Path(path)
    data = read_toml(path, "obstacle file", InvalidInputError)
    extra = sorted(set(data) - {"obstacle", "meta"})
    if extra:
        raise InvalidInputError(
            f"obstacle file {path}: unexpected key(s) {', '.join(extra)}; "
            "expected [[obstacle]] tables and optionally [meta]"
        )
    tables = data.get("obstacle", [])
    if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
        raise InvalidInputError(f"obstacle file {path}: use [[obstacle]] tables")
    out = []
    for k, table in enumerate(tables):
        out.append(_obstacle_from_table(table, f"obstacle_{k}", f"{path}"))
    return tuple(out)


def _obstacle_from_table(table: dict[str, Any], default_name: str, where: str) -> Obstacle:
    table = dict(table)
    name = str(table.pop("name", default_name))
    shape = table.pop("type", None)
    keys = {"box": ("size",), "sphere": ("radius",), "cylinder": ("radius", "length")}
    if shape not in keys:
        raise InvalidInputError(
            f"{where}: obstacle {name!r} has type {shape!r}; valid types: {', '.join(SHAPES)}"
        )
    allowed = set(keys[shape]) | {"position", "rpy"}
    unknown = sorted(set(table) - allowed)
    missing = [key for key in keys[shape] if key not in table]
    if unknown or missing:
        raise InvalidInputError(
            f"{where}: obstacle {name!r} ({shape}) "
            + (f"has unknown key(s) {', '.join(unknown)} " if unknown else "")
            + (f"lacks {', '.join(missing)} " if missing else "")
            + f"(a {shape} takes {SHAPES[shape]}, position and optionally rpy)"
        )
    try:
        if shape == "box":
            size = tuple(float(x) for x in table["size"])
        else:
            size = tuple(float(table[key]) for key in keys[shape])
        position = tuple(float(x) for x in table.get("position", (0.0, 0.0, 0.0)))
        rpy = tuple(float(x) for x in table.get("rpy", (0.0, 0.0, 0.0)))
    except (TypeError, ValueError):
        raise InvalidInputError(f"{where}: obstacle {name!r} has a non-numeric value") from None
    return Obstacle(name, shape, size, position, rpy)  # type: ignore[arg-type]


def obstacle_tuple(obstacles: Any) -> tuple[Obstacle, ...]:
    """Obstacles from a TOML path or a sequence of :class:`Obstacle` (``None``: none)."""
    if obstacles is None:
        return ()
    if isinstance(obstacles, (str, os.PathLike)):
        return load_obstacles(obstacles)
    obs = tuple(obstacles)
    if not all(isinstance(o, Obstacle) for o in obs):
        raise InvalidInputError("obstacles must be a TOML path or Obstacle objects")
    return obs


def obstacle_list(obstacles: Any) -> tuple[Any, ...]:
    """Obstacles from a TOML path, a sequence of :class:`~ptpopt.collision.Obstacle`, or ``None``.

    Raises:
        InvalidInputError: A bad file, or items that are not obstacles.
    """
    if obstacles is None:
        return ()
    if isinstance(obstacles, (str, os.PathLike)):
        return load_obstacles(obstacles)
    try:
        out = tuple(obstacles)
    except TypeError:
        out = (obstacles,)
    if not all(isinstance(o, Obstacle) for o in out):
        raise InvalidInputError(
            "obstacles must be a TOML path or ptpopt.collision.Obstacle objects"
        )
    return out
