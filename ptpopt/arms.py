"""Arms from example-robot-data, found offline in the installed distribution.

example-robot-data (6.x) ships only data: its ``robots/`` folder is located
through the installed distribution's file list (``importlib.metadata``), and
``package://<pkg>/...`` URIs are resolved against it. No network access.
"""

from __future__ import annotations

import importlib.metadata as md
from functools import lru_cache
from pathlib import Path

from .exceptions import URDFError


@lru_cache(maxsize=1)
def example_robot_data_dir() -> Path:
    """The ``robots/`` folder of the installed example-robot-data.

    Raises:
        URDFError: example-robot-data is not installed.
    """
    try:
        files = md.files("example-robot-data") or []
    except md.PackageNotFoundError:
        raise URDFError("example-robot-data is not installed (pip install example-robot-data)") from None
    for f in files:
        parts = Path(str(f)).parts
        if "robots" in parts and str(f).endswith((".urdf", ".srdf")):
            i = parts.index("robots")
            return Path(f.locate()).parents[len(parts) - i - 2]
    raise URDFError("example-robot-data is installed but holds no robots folder")


def resolve_package_uri(uri: str, urdf_path: Path | None = None) -> Path:
    """Resolve ``package://pkg/rel``, ``file://`` or a relative mesh path.

    ``package://pkg/...`` is looked up in example-robot-data's ``robots/``
    folder, then next to ``urdf_path``'s ancestors (a ROS-style layout).

    Raises:
        URDFError: The file does not exist.
    """
    if uri.startswith("package://"):
        rel = uri[len("package://"):]
        candidates = []
        try:
            erd = example_robot_data_dir()
            candidates.append(erd / rel)
            candidates.append(erd.parent.parent / rel)  # package://example-robot-data/robots/...
        except URDFError:
            pass
        if urdf_path is not None:
            pkg, _, rest = rel.partition("/")
            for parent in Path(urdf_path).resolve().parents:
                if parent.name == pkg:
                    candidates.append(parent / rest)
                candidates.append(parent / rel)
    elif uri.startswith("file://"):
        candidates = [Path(uri[len("file://"):])]
    else:
        base = Path(urdf_path).parent if urdf_path is not None else Path.cwd()
        candidates = [base / uri]
    for c in candidates:
        if c.is_file():
            return c
    raise URDFError(f"mesh file not found: {uri}")
