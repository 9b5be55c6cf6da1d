"""Mesh-file conventions: glTF files are y-up, robot models are z-up.

glTF 2.0 defines +Y as up; URDF (and Drake's SDFormat) models are z-up.
Drake turns a glTF file's frame F into the geometry's frame G with the
rotation ``R_GF`` = +90 deg about x (``geometry/render_gl``: "glTF is y-up,
Drake's models are z-up"), then applies the mesh's scale in G. trimesh and
coal (Pinocchio's geometry) read a glTF's vertices as they are stored, so
ptpopt applies the same rotation: in the replay to the vertices, in the
collision geometry to the element's ``<origin>`` (with the scale's y and z
swapped, since Pinocchio scales in the file's frame).
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

Y_UP_SUFFIXES = (".gltf", ".glb")
"""Mesh files whose frame is y-up (glTF 2.0)."""

R_Z_UP_FROM_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
"""``R_GF``: +90 deg about x, a y-up file's +y becomes +z (Drake's rotation)."""
R_Z_UP_FROM_Y_UP.setflags(write=False)


def is_y_up(path: str | os.PathLike[str]) -> bool:
    """Whether a mesh file is y-up (glTF: ``.gltf``, ``.glb``)."""
    return os.fspath(path).lower().endswith(Y_UP_SUFFIXES)


def z_up_vertices(path: str | os.PathLike[str], vertices: np.ndarray) -> np.ndarray:
    """``vertices`` ``(n, 3)`` of the file ``path`` in the z-up geometry frame (unscaled)."""
    if not is_y_up(path):
        return vertices
    return np.asarray(vertices, dtype=float) @ R_Z_UP_FROM_Y_UP.T


def file_frame_scale(scale: Sequence[float]) -> tuple[float, float, float]:
    """A z-up scale ``(sx, sy, sz)`` as the scale of a y-up file's own axes: ``(sx, sz, sy)``.

    ``S R_GF = R_GF S'`` with ``S' = diag(sx, sz, sy)``: scaling after the
    rotation (Drake) equals scaling the file's vertices by ``S'`` before it.
    """
    sx, sy, sz = (float(x) for x in scale)
    return sx, sz, sy
