r"""Offline 3D replay of the reference and the optimal motion (meshcat).

:func:`replay_html` writes **one self-contained HTML file** that shows the
robot moving along the reference motion (translucent blue "ghost") and along
the optimal motion (solid) on one timeline, with the end-effector path of
each drawn as a tube (reference blue, optimal red, as in the paper's
Fig. 4). :func:`replay_html_cases` puts several cases on one page, laid out
on a grid (row-major, ``ceil(sqrt(n))`` columns: the paper's four cases (a),
(b), (c), (d) land where they are in its Fig. 4) and sharing one timeline.

How it works. No meshcat server is started. A small in-process recorder
builds meshcat's own commands (:class:`meshcat.commands.SetObject`,
:class:`~meshcat.commands.SetTransform`, :class:`~meshcat.commands.SetProperty`
and :class:`~meshcat.commands.SetAnimation` with a
:class:`meshcat.animation.Animation`), packs each with msgpack exactly as
meshcat's ZMQ bridge does, and writes them base64-encoded into the page next
to meshcat's viewer bundle ``main.min.js`` (inlined). The page decodes them
with ``atob`` and hands them to ``viewer.handle_command_bytearray``: no
``fetch``, no websocket (``viewer.connect()`` is never called), no server.
meshcat's usual play / pause / reset / time-scrubber controls are in the
panel ("Open Controls" at the top right, folder "Animations").

Offline. Nothing in the page refers to the network: there is no ``src=`` or
``href=`` attribute at all, and the part written by ptpopt holds no
``http://`` or ``https://``. The inlined meshcat bundle (three.js, dat.gui,
msgpack, CCapture) contains exactly one URL, ``http://www.w3.org/1999/xhtml``:
the XHTML namespace name passed to ``document.createElementNS``, a string
that is never fetched. Its only network code paths (``WebSocket`` in
``viewer.connect``, texture and file loaders) are never reached by the
scene written here: meshes are sent as raw triangle arrays
(``BufferGeometry``), not as files that a loader would resolve.

Meshes. URDF ``<box>``, ``<cylinder>`` and ``<sphere>`` visuals become meshcat
primitives (no data). ``<mesh>`` files (``.dae``, ``.stl``, ``.obj``,
``.gltf``/``.glb``, which are y-up and turned z-up as Drake does, see
:mod:`ptpopt.model.meshes`; paths and ``package://`` URIs resolved by
:func:`ptpopt.model.library.resolve_package_uri`) are loaded with trimesh
and embedded as float32 vertices and uint32 faces (24 bytes per vertex-face
pair, 4/3 more in base64), with the colour of the mesh file's material, else
the URDF ``<material>``. ``meshes=`` chooses:

* ``"visual"``: the ``<visual>`` meshes as they are;
* ``"collision"``: the ``<collision>`` geometry instead (usually coarse;
  ``"auto"`` when the URDF has no ``<collision>`` at all);
* ``"decimated"``: visual meshes simplified by vertex clustering until all
  copies of them fit in :data:`MESH_BUDGET` bytes;
* ``"auto"`` (default): ``"visual"`` if that fits in :data:`MESH_BUDGET`,
  else ``"decimated"``.

File size (measured with ptpopt 0.1.0, meshcat 0.3.2): the inlined viewer
bundle is 0.85 MB, so a planar 2R replay (primitives only, one case) is
1.0 MB (the two end-effector tubes are most of the rest) and the paper's
four cases on one page 1.4 MB. A UR5 from example-robot-data is 6.3 MB with
``meshes="visual"``, 2.7 MB with ``"auto"`` (decimated) and 1.3 MB with
``"collision"``. Writing takes 0.1-0.7 s.

The package, in the order a page is made: :mod:`.meshes` (the robot's
geometry), :mod:`.cases` (each case's motions sampled, placed on the grid,
and the camera), :mod:`.scene` (meshcat's commands), :mod:`.page` (the HTML
file and its metadata) and :mod:`.browser` (screenshots).
"""

from .browser import BROWSER_FLAGS, BROWSERS, find_browser, screenshot
from .meshes import MESH_BUDGET, MESH_MODES, check_meshes
from .page import (
    CONTROLS_WIDTH,
    LEGEND_CLEAR,
    LEGEND_LEFT,
    read_replay_meta,
    replay_html,
    replay_html_cases,
)
from .scene import (
    END_HOLD,
    OBSTACLE_COLOR,
    OBSTACLE_OPACITY,
    OPTIMAL_COLOR,
    REFERENCE_COLOR,
    REFERENCE_OPACITY,
)

__all__ = [
    "BROWSERS",
    "BROWSER_FLAGS",
    "CONTROLS_WIDTH",
    "END_HOLD",
    "LEGEND_CLEAR",
    "LEGEND_LEFT",
    "MESH_BUDGET",
    "MESH_MODES",
    "OBSTACLE_COLOR",
    "OBSTACLE_OPACITY",
    "OPTIMAL_COLOR",
    "REFERENCE_COLOR",
    "REFERENCE_OPACITY",
    "check_meshes",
    "find_browser",
    "read_replay_meta",
    "replay_html",
    "replay_html_cases",
    "screenshot",
]
