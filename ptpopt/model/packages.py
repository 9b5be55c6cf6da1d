"""ROS packages by name, as ROS finds them: for ``package://PKG/...`` and ``$(find PKG)``.

A ROS package is the folder that holds a ``package.xml``; its name is that
file's ``<name>``, not the folder's (a ``git clone`` of
``Universal_Robots_ROS2_Description`` is the package ``ur_description``).
Package PKG is searched, in this order:

1. in the folders of ``package_path=`` (CLI ``--package-path DIR``), then
   of ``ROS_PACKAGE_PATH`` (``os.pathsep``-separated), each of which is
   PKG when its ``package.xml`` names PKG (or, without a ``package.xml``,
   when the folder is called PKG), or holds PKG: its subfolder ``PKG``, or
   a folder below it whose ``package.xml`` names PKG (found like rospkg,
   which does not look inside packages);
2. in ament's prefixes (ROS 2): ``PREFIX/share/PKG`` for each ``PREFIX``
   of ``AMENT_PREFIX_PATH``;
3. for meshes (``package://``): the folders above the robot file, the
   first whose ``package.xml`` names PKG (or, without one, called PKG).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from lxml import etree

from ..exceptions import InvalidInputError

PACKAGE_PATH_ENV = "ROS_PACKAGE_PATH"
"""Environment variable with more package search folders (``os.pathsep``-separated)."""

AMENT_PREFIX_ENV = "AMENT_PREFIX_PATH"
"""Environment variable with ROS 2 install prefixes; package PKG is ``PREFIX/share/PKG``."""


def search_folders(package_path: Sequence[str | os.PathLike[str]] = ()) -> list[Path]:
    """The package search folders: ``package_path``, then ``ROS_PACKAGE_PATH``'s.

    Raises:
        InvalidInputError: A ``package_path`` entry that is not a folder.
    """
    folders = []
    for entry in package_path:
        folder = Path(entry).expanduser().resolve()
        if not folder.is_dir():
            raise InvalidInputError(
                f"package_path / --package-path: {os.fspath(entry)!r} is not a folder"
            )
        folders.append(folder)
    env = os.environ.get(PACKAGE_PATH_ENV, "")
    folders += [Path(p).resolve() for p in env.split(os.pathsep) if p and Path(p).is_dir()]
    return folders


def manifest_name(folder: Path) -> str | None:
    """The ``<name>`` of ``folder/package.xml``; ``None`` without one (or unreadable)."""
    manifest = folder / "package.xml"
    if not manifest.is_file():
        return None
    try:
        name = etree.parse(str(manifest)).getroot().findtext("name")
    except (OSError, etree.XMLSyntaxError):
        return None
    return name.strip() if name else None


def is_package(folder: Path, name: str) -> bool:
    """Whether ``folder`` is package ``name``: its ``package.xml`` says so, or,
    without one, the folder is called ``name``."""
    own = manifest_name(folder)
    return own == name or (own is None and folder.name == name)


def _crawl(folder: Path, name: str) -> Path | None:
    for here, dirs, files in os.walk(folder):
        if "package.xml" in files:
            if manifest_name(Path(here)) == name:
                return Path(here)
            dirs[:] = []  # not inside another package
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
    return None


def ament_package(name: str) -> Path | None:
    """``PREFIX/share/name`` for the first ``PREFIX`` of ``AMENT_PREFIX_PATH`` that has it."""
    for prefix in os.environ.get(AMENT_PREFIX_ENV, "").split(os.pathsep):
        share = Path(prefix) / "share" / name
        if prefix and share.is_dir():
            return share
    return None


def find_package(name: str, folders: Sequence[Path]) -> Path | None:
    """The folder of package ``name`` in ``folders`` or ament's prefixes, or ``None``.

    Rules 1 and 2 of the module doc, in that order.
    """
    for folder in folders:
        if is_package(folder, name):
            return folder
        if (folder / name).is_dir():
            return folder / name
    for folder in folders:
        found = _crawl(folder, name)
        if found is not None:
            return found
    return ament_package(name)


def package_above(name: str, path: Path) -> Path | None:
    """The first folder above ``path`` that is package ``name`` (rule 3), or ``None``."""
    for parent in Path(path).resolve().parents:
        if is_package(parent, name):
            return parent
    return None
