"""``.xacro`` robot descriptions, expanded to URDF with the ``xacro`` package (``ptpopt[xacro]``).

``load_robot("arm.urdf.xacro", xacro_args={"name": "value"})`` runs xacro
on the file as ``xacro arm.urdf.xacro name:=value`` would. ``$(find PKG)``
(also ``$(eval find('PKG'))``) resolves to the folder of package PKG,
searched in ``package_path=`` (CLI ``--package-path DIR``), then in the
folders of ``ROS_PACKAGE_PATH``, then, if a ROS 2 install provides it,
through ament's index as xacro itself does. In each search folder, PKG is:

1. the folder itself, when its ``package.xml`` names PKG (or, without a
   ``package.xml``, when the folder is called PKG);
2. its subfolder ``PKG``;
3. a folder below it whose ``package.xml`` names PKG (found like rospkg,
   which does not look inside packages).

xacro resolves ``$(find)`` through ament (ROS 2) only; ptpopt substitutes
its resolver (``xacro.substitution_args._eval_find``) while it expands a
file, under a lock, since xacro keeps its state in module globals.
"""

from __future__ import annotations

import contextlib
import os
import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from lxml import etree

from ..exceptions import InvalidInputError, PtpoptError, URDFError

XACRO_SUFFIX = ".xacro"
"""File names ending in this are expanded with xacro."""

PACKAGE_PATH_ENV = "ROS_PACKAGE_PATH"
"""Environment variable with more package search folders (``os.pathsep``-separated)."""

_LOCK = threading.Lock()


def is_xacro(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` names a xacro file (``*.xacro``)."""
    return os.fspath(path).lower().endswith(XACRO_SUFFIX)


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


def _manifest_name(folder: Path) -> str | None:
    """The ``<name>`` of ``folder/package.xml``; ``None`` without one (or unreadable)."""
    manifest = folder / "package.xml"
    if not manifest.is_file():
        return None
    try:
        name = etree.parse(str(manifest)).getroot().findtext("name")
    except (OSError, etree.XMLSyntaxError):
        return None
    return name.strip() if name else None


def _crawl(folder: Path, name: str) -> Path | None:
    for here, dirs, files in os.walk(folder):
        if "package.xml" in files:
            if _manifest_name(Path(here)) == name:
                return Path(here)
            dirs[:] = []  # not inside another package
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
    return None


def find_package(name: str, folders: Sequence[Path]) -> Path | None:
    """The folder of package ``name`` in ``folders`` (rules in the module doc), or ``None``."""
    for folder in folders:
        own = _manifest_name(folder)
        if own == name or (own is None and folder.name == name):
            return folder
        if (folder / name).is_dir():
            return folder / name
    for folder in folders:
        found = _crawl(folder, name)
        if found is not None:
            return found
    return None


def _resolver(folders: Sequence[Path], ament: Callable[[str], str], where: str) -> Callable:
    def find(pkg: str) -> str:
        found = find_package(pkg, folders)
        if found is not None:
            return str(found)
        with contextlib.suppress(Exception):  # no ROS 2 here, or not in its index either
            return str(ament(pkg))
        searched = ", ".join(str(f) for f in folders) or (
            f"nothing: no package_path given and {PACKAGE_PATH_ENV} empty"
        )
        raise URDFError(
            f"xacro: $(find {pkg}): package {pkg!r} not found (searched: {searched}); "
            f"add the folder that holds it with package_path=[...] / --package-path DIR "
            f"or {PACKAGE_PATH_ENV}",
            where,
        )

    return find


@contextlib.contextmanager
def _patched_find(make: Callable[[Callable[[str], str]], Callable[[str], str]]) -> Iterator[Any]:
    """xacro with ``make(xacro's own resolver)`` resolving ``$(find)`` and ``find()``."""
    import xacro
    from xacro import substitution_args as sa

    saved = sa._eval_find, sa._eval_dict.get("find")
    find = make(saved[0])
    sa._eval_find = find
    sa._eval_dict["find"] = find
    try:
        yield xacro
    finally:
        sa._eval_find, sa._eval_dict["find"] = saved


def _cause(err: BaseException) -> PtpoptError | None:
    """The ptpopt error wrapped inside ``err`` (xacro's ``exc``, ``__cause__``, ``__context__``)."""
    seen: set[int] = set()
    todo: list[Any] = [err]
    while todo:
        e = todo.pop()
        if e is None or id(e) in seen:
            continue
        seen.add(id(e))
        if isinstance(e, PtpoptError):
            return e
        todo += [getattr(e, "exc", None), e.__cause__, e.__context__]
    return None


def _message(err: BaseException) -> str:
    text = " ".join(str(err).split()) or type(err).__name__
    if type(err).__name__ == "ExpatError":
        text = f"malformed XML: {text}"
    if "Undefined substitution argument" in text:
        text += " (set it with xacro_args={NAME: VALUE} / --xacro-arg NAME:=VALUE)"
    return text


def xacro_args_text(xacro_args: Mapping[str, Any] | None) -> dict[str, str]:
    """``xacro_args`` as xacro's mappings (names and values as text), checked.

    Raises:
        InvalidInputError: Not a mapping, or an empty or non-text name.
    """
    if xacro_args is None:
        return {}
    if not isinstance(xacro_args, Mapping):
        raise InvalidInputError(f"xacro_args must be a mapping NAME -> VALUE, got {xacro_args!r}")
    for key in xacro_args:
        if not isinstance(key, str) or not key.strip():
            raise InvalidInputError(f"xacro_args: argument names must be text, got {key!r}")
    return {k: str(v) for k, v in xacro_args.items()}


def expand_xacro(
    path: Path,
    xacro_args: Mapping[str, Any] | None = None,
    package_path: Sequence[str | os.PathLike[str]] = (),
) -> str:
    """The URDF text of a xacro file.

    Args:
        path: The ``.xacro`` file.
        xacro_args: Values of its ``$(arg NAME)`` arguments.
        package_path: Folders to search for ``$(find PKG)`` before
            ``ROS_PACKAGE_PATH``.

    Raises:
        URDFError: xacro is not installed, the file or an included one is
            not XML, a package is not found (named), an undefined argument,
            any other xacro error.
        InvalidInputError: Bad ``xacro_args`` or ``package_path``.
    """
    where = str(path)
    mappings = xacro_args_text(xacro_args)
    folders = search_folders(package_path)
    try:
        import xacro  # noqa: F401
    except ImportError:
        raise URDFError(
            "reading a .xacro file needs the xacro package: pip install 'ptpopt[xacro]'", where
        ) from None
    with _LOCK, _patched_find(lambda own: _resolver(folders, own, where)) as xacro:
        try:
            doc = xacro.process_file(str(Path(path).resolve()), mappings=mappings)
            return str(doc.toxml())
        except Exception as err:  # xacro raises anything; re-raised as ptpopt errors
            found = _cause(err)
            if found is not None:
                raise found from None
            raise URDFError(f"xacro: {_message(err)}{_in_file(xacro, path)}", where) from None


def _in_file(xacro: Any, path: Path) -> str:
    """`` (in FILE)`` when xacro failed in an included file."""
    stack = [f for f in (getattr(xacro, "filestack", None) or []) if f]
    if stack and os.path.abspath(str(stack[-1])) != str(path.resolve()):
        return f" (in {stack[-1]})"
    return ""
