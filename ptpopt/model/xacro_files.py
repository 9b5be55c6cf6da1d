"""``.xacro`` robot descriptions, expanded to URDF with the ``xacro`` package (``ptpopt[xacro]``).

``load_robot("arm.urdf.xacro", xacro_args={"name": "value"})`` runs xacro
on the file as ``xacro arm.urdf.xacro name:=value`` would. ``$(find PKG)``
(also ``$(eval find('PKG'))``) resolves to the folder of package PKG, found
by :func:`ptpopt.model.packages.find_package` (``package_path=`` / CLI
``--package-path DIR``, ``ROS_PACKAGE_PATH``, ``AMENT_PREFIX_PATH``), then
in the folders above the xacro file (a ``git clone`` of the description
package), then, if a ROS 2 install provides it, through ament's index as
xacro itself does.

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

from ..exceptions import InvalidInputError, PtpoptError, URDFError
from .packages import (
    AMENT_PREFIX_ENV,
    PACKAGE_PATH_ENV,
    find_package,
    package_above,
    search_folders,
)

__all__ = ["expand_xacro", "find_package", "is_xacro", "search_folders", "xacro_args_text"]

XACRO_SUFFIX = ".xacro"
"""File names ending in this are expanded with xacro."""

_LOCK = threading.Lock()


def is_xacro(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` names a xacro file (``*.xacro``)."""
    return os.fspath(path).lower().endswith(XACRO_SUFFIX)


def _resolver(folders: Sequence[Path], ament: Callable[[str], str], where: str) -> Callable:
    def find(pkg: str) -> str:
        found = find_package(pkg, folders) or package_above(pkg, Path(where))
        if found is not None:
            return str(found)
        with contextlib.suppress(Exception):  # no ROS 2 here, or not in its index either
            return str(ament(pkg))
        searched = ", ".join(str(f) for f in folders) or (
            f"nothing: no package_path given and {PACKAGE_PATH_ENV} empty"
        )
        raise URDFError(
            f"xacro: $(find {pkg}): package {pkg!r} not found (searched: {searched}); "
            f"add the folder that holds it with package_path=[...] / --package-path DIR, "
            f"{PACKAGE_PATH_ENV} or {AMENT_PREFIX_ENV}",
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
