"""Arms from example-robot-data, found offline in the installed distribution.

example-robot-data (6.x) ships only data: its ``robots/`` folder is located
through the installed distribution's file list (``importlib.metadata``), and
``package://<pkg>/...`` URIs are resolved against it. No network access.

The registry of bundled arms (:func:`bundled_arm_names`, :func:`arm_spec`)
pairs each example-robot-data URDF with its SRDF, the joints to lock
(grippers) and a TOML drive sidecar in ptpopt's ``robots/`` folder. The
sidecars hold mostly *illustrative* drive data, not manufacturer data; each
number names its source in the files' ``[sources]`` tables (published joint
torques for the UR arms and the Panda, URDF values, or ``illustrative``), kept
in :attr:`ptpopt.Drive.sources`. Pass your own with
``load_robot(spec.urdf, drives="mine.drives.toml", lock=spec.lock)``.
"""

from __future__ import annotations

import importlib.metadata as md
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from types import MappingProxyType
from typing import Any

from ..exceptions import URDFError
from .packages import find_package, package_above, search_folders


@lru_cache(maxsize=1)
def example_robot_data_dir() -> Path:
    """The ``robots/`` folder of the installed example-robot-data.

    Raises:
        URDFError: example-robot-data is not installed.
    """
    try:
        files = md.files("example-robot-data") or []
    except md.PackageNotFoundError:
        raise URDFError(
            "example-robot-data is not installed (pip install example-robot-data)"
        ) from None
    for f in files:
        parts = Path(str(f)).parts
        if "robots" in parts and str(f).endswith((".urdf", ".srdf")):
            i = parts.index("robots")
            return Path(f.locate()).parents[len(parts) - i - 2]
    raise URDFError("example-robot-data is installed but holds no robots folder")


def resolve_package_uri(
    uri: str,
    urdf_path: Path | None = None,
    package_path: Sequence[str | os.PathLike[str]] = (),
) -> Path:
    """Resolve ``package://PKG/rel``, ``file://`` or a relative mesh path.

    ``package://PKG/rel`` is ``rel`` in the folder of package PKG, found as
    ROS finds it (:mod:`ptpopt.model.packages`: by the ``<name>`` in its
    ``package.xml``, in ``package_path``, ``ROS_PACKAGE_PATH``,
    ``AMENT_PREFIX_PATH``, then above ``urdf_path``); then in
    example-robot-data's ``robots/`` folder; then as ``PKG/rel`` beside one
    of ``urdf_path``'s ancestors.

    Raises:
        URDFError: The file does not exist (the message says where PKG was
            looked for).
        InvalidInputError: A ``package_path`` entry that is not a folder.
    """
    hint = ""
    if uri.startswith("package://"):
        rel = uri[len("package://") :]
        pkg, _, rest = rel.partition("/")
        candidates = []
        found = find_package(pkg, search_folders(package_path))
        if found is None and urdf_path is not None:
            found = package_above(pkg, Path(urdf_path))
        if found is not None:
            candidates.append(found / rest)
        try:
            erd = example_robot_data_dir()
            candidates.append(erd / rel)
            candidates.append(erd.parent.parent / rel)  # package://example-robot-data/robots/...
        except URDFError:
            pass
        if urdf_path is not None:
            candidates += [parent / rel for parent in Path(urdf_path).resolve().parents]
        hint = (
            f" (package {pkg!r} is at {found})"
            if found is not None
            else f" (package {pkg!r} not found: give the folder that holds it, or the "
            "package itself, with package_path=[...] / --package-path DIR, or set "
            "ROS_PACKAGE_PATH or AMENT_PREFIX_PATH)"
        )
    elif uri.startswith("file://"):
        candidates = [Path(uri[len("file://") :])]
    else:
        base = Path(urdf_path).parent if urdf_path is not None else Path.cwd()
        candidates = [base / uri]
    for c in candidates:
        if c.is_file():
            return c
    raise URDFError(f"mesh file not found: {uri}{hint}")


def robot_mesh(robot: Any, uri: str) -> Path:
    """The file of a mesh ``uri`` of ``robot``'s URDF (:func:`resolve_package_uri`
    with the robot's source file and ``package_path``)."""
    package_path = robot.load_options.get("package_path", ())
    return resolve_package_uri(uri, robot.source, package_path)


@dataclass(frozen=True)
class ArmSpec:
    """A bundled arm: an example-robot-data URDF plus ptpopt's drive sidecar.

    Attributes:
        name: Short name, e.g. ``"ur5"``.
        urdf: Absolute path of the URDF inside example-robot-data.
        srdf: Absolute path of an SRDF whose ``<disable_collisions>`` pairs
            the collision checker uses, or ``None``.
        sidecar: Absolute path of the TOML drive sidecar in ptpopt's
            ``robots/`` folder (each value with its source, see the file header).
        lock: Joints locked for planning, with their position in [rad] ([m]
            for prismatic joints): grippers and fingers.
        home: A collision-free configuration within the joint limits in [rad],
            one value per actuated (unlocked) joint, base to tip.
        description: One line about the arm.
    """

    name: str
    urdf: Path
    srdf: Path | None
    sidecar: Path
    lock: Mapping[str, float] = field(default_factory=dict)
    home: tuple[float, ...] = ()
    description: str = ""

    def load_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of :func:`ptpopt.load_robot` besides the URDF path.

        ``load_robot(spec.urdf, **spec.load_kwargs())`` loads the arm.
        """
        return {"drives": self.sidecar, "lock": dict(self.lock)}


_HALF_PI = math.pi / 2
_UR_HOME = (0.0, -_HALF_PI, _HALF_PI, -_HALF_PI, -_HALF_PI, 0.0)

# name -> (urdf, srdf, lock, home, description); paths relative to the
# example-robot-data robots/ folder. Checked against example-robot-data 6.0.
_REGISTRY: dict[str, tuple[str, str | None, dict[str, float], tuple[float, ...], str]] = {
    "ur3": (
        "ur_description/urdf/ur3_robot.urdf",
        "ur_description/srdf/ur3_gripper.srdf",  # same links; adds ee_link/tool0 pairs
        {},
        _UR_HOME,
        "Universal Robots UR3, 6 revolute joints",
    ),
    "ur5": (
        "ur_description/urdf/ur5_robot.urdf",
        "ur_description/srdf/ur5.srdf",
        {},
        _UR_HOME,
        "Universal Robots UR5, 6 revolute joints",
    ),
    "ur10": (
        "ur_description/urdf/ur10_robot.urdf",
        "ur_description/srdf/ur5.srdf",  # no ur10 SRDF; same links and topology
        {},
        _UR_HOME,
        "Universal Robots UR10, 6 revolute joints",
    ),
    "panda": (
        "panda_description/urdf/panda.urdf",
        "panda_description/srdf/panda.srdf",
        # finger_joint2 mimics finger_joint1 and is frozen with it
        {"panda_finger_joint1": 0.0},
        (0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, _HALF_PI, math.pi / 4),
        "Franka Emika Panda, 7 revolute joints, fingers locked closed",
    ),
    "xarm7": (
        "xarm_description/urdf/xarm7.urdf",
        "xarm_description/srdf/xarm7.srdf",
        {},
        (0.0, 0.0, 0.0, 0.5, 0.0, 0.5, 0.0),
        "UFactory xArm7, 7 revolute joints",
    ),
    "kinova": (
        "kinova_description/robots/kinova.urdf",
        "kinova_description/srdf/kinova.srdf",  # no disabled pairs in it
        {},
        # Kinova's documented home position (275, 175, 78, 243, 83, 75) deg
        tuple(math.radians(d) for d in (275.0, 175.0, 78.0, 243.0, 83.0, 75.0)),
        "Kinova Jaco2 j2s6s200, 6 joints (1, 4 and 6 continuous), fingers are fixed",
    ),
    "z1": (
        "z1_description/urdf/z1.urdf",
        "z1_description/srdf/z1.srdf",  # no disabled pairs in it
        {"jointGripper": 0.0},
        (0.0, 0.8, -0.8, 0.0, 0.0, 0.0),
        "Unitree Z1, 6 revolute joints, gripper locked closed",
    ),
}


def bundled_arm_names() -> tuple[str, ...]:
    """Names of the bundled example-robot-data arms, e.g. ``"ur5"``."""
    return tuple(_REGISTRY)


def arm_spec(name: str) -> ArmSpec | None:
    """The registry entry of a bundled arm.

    Looks nothing up on the network: the URDF comes from the installed
    example-robot-data, the sidecar from ptpopt's ``robots/`` folder.

    Args:
        name: A name from :func:`bundled_arm_names` (case-sensitive).

    Returns:
        The :class:`ArmSpec`, or ``None`` if ``name`` is not a bundled arm
        (so that callers can fall back to treating it as a path).

    Raises:
        URDFError: ``name`` is bundled, but example-robot-data is missing or
            lacks the file, or the sidecar is missing from this install.
    """
    entry = _REGISTRY.get(name)
    if entry is None:
        return None
    urdf_rel, srdf_rel, lock, home, description = entry
    erd = example_robot_data_dir()
    urdf = erd / urdf_rel
    if not urdf.is_file():
        raise URDFError(
            f"bundled arm {name!r}: {urdf_rel} is missing from example-robot-data at {erd} "
            "(ptpopt was checked against example-robot-data 6.0)"
        )
    srdf = erd / srdf_rel if srdf_rel is not None else None
    if srdf is not None and not srdf.is_file():
        srdf = None
    sidecar = robots_dir() / f"{name}.drives.toml"
    if not sidecar.is_file():
        raise URDFError(f"bundled arm {name!r}: drive sidecar {sidecar} is missing")
    return ArmSpec(
        name=name,
        urdf=urdf,
        srdf=srdf,
        sidecar=sidecar,
        lock=MappingProxyType(dict(lock)),
        home=tuple(float(x) for x in home),
        description=description,
    )


def arm_spec_for_urdf(path: str | Path | None) -> ArmSpec | None:
    """The bundled arm whose URDF is ``path``, or ``None``.

    Lets tools that only hold a loaded robot (e.g. the collision checker)
    find the arm's SRDF and home pose.
    """
    if path is None:
        return None
    try:
        target = Path(path).resolve()
        erd = example_robot_data_dir()
    except (OSError, URDFError):
        return None
    for name, entry in _REGISTRY.items():
        if (erd / entry[0]).resolve() == target:
            return arm_spec(name)
    return None


def robots_dir() -> Path:
    """Folder of the bundled robot files (URDFs and drive sidecars)."""
    here = Path(__file__).resolve().parent.parent  # the ptpopt package
    for candidate in (here / "_robots", here.parent / "robots"):
        if candidate.is_dir():
            return candidate
    raise URDFError("the bundled robots folder is missing from this install")


def bundled_robots() -> dict[str, Path]:
    """Names of the bundled robots and their URDF files.

    Robots whose URDF is in ptpopt's ``robots/`` folder (``planar_2r``), then
    the example-robot-data arms of this module (``ur5``, ``panda``...).
    """
    out = {p.stem: p for p in sorted(robots_dir().glob("*.urdf"))}
    try:
        erd = example_robot_data_dir()
    except URDFError:  # pragma: no cover - example-robot-data is a dependency
        return out
    for name, entry in _REGISTRY.items():
        out[name] = erd / entry[0]
    return out
