"""``package://PKG/...`` meshes found as ROS finds packages: by ``package.xml``'s ``<name>``.

The failing case: a plain ``git clone`` of Universal_Robots_ROS2_Description
(folder ``Universal_Robots_ROS2_Description``, package ``ur_description``) or
of moveit_resources (folder ``panda_description``, package
``moveit_resources_panda_description``) failed with "mesh file not found"
unless the folder was renamed after the package, and ``--package-path`` was
refused for a plain ``.urdf``. The stand-in: the bundled 2R arm with a mesh
collision box on ``link2``, in a package whose folder is named otherwise.
"""

from __future__ import annotations

from pathlib import Path

import pytest

import ptpopt
from ptpopt.collision import CollisionChecker
from ptpopt.exceptions import URDFError
from ptpopt.model.library import resolve_package_uri
from ptpopt.model.packages import find_package

from ..cli_run import ptpopt as run_cli

ROBOTS = Path(__file__).resolve().parents[2] / "robots"
PKG = "arm_description"
URI = f"package://{PKG}/meshes/link2.stl"


def make_package(folder: Path) -> Path:
    """A description package named :data:`PKG` in ``folder`` (whatever its name)."""
    import trimesh

    (folder / "meshes").mkdir(parents=True)
    (folder / "package.xml").write_text(
        f'<?xml version="1.0"?><package format="3"><name>{PKG}</name></package>'
    )
    trimesh.creation.box((0.2, 0.03, 0.03)).export(folder / "meshes" / "link2.stl")
    return folder


def arm_urdf(path: Path) -> Path:
    """The bundled 2R arm with a ``package://`` mesh as ``link2``'s collision."""
    text = (ROBOTS / "planar_2r.urdf").read_text()
    mesh = (
        f'<collision><origin xyz="0.1 0 0"/><geometry><mesh filename="{URI}"/></geometry>'
        "</collision>"
    )
    text = text.replace('<link name="link2">', f'<link name="link2">{mesh}', 1)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


@pytest.fixture(autouse=True)
def no_ros_env(monkeypatch):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)


def test_a_clone_whose_folder_is_not_the_package_name_finds_its_meshes(tmp_path):
    clone = make_package(tmp_path / "Arm_ROS2_Description")
    robot = ptpopt.load_robot(arm_urdf(clone / "urdf" / "arm.urdf"))
    assert resolve_package_uri(URI, robot.source) == clone / "meshes" / "link2.stl"
    checker = CollisionChecker(robot)  # reads the mesh
    assert checker.n_pairs >= 0


def test_package_path_applies_to_a_plain_urdf(tmp_path):
    clone = make_package(tmp_path / "src" / "checkout")
    urdf = arm_urdf(tmp_path / "elsewhere" / "arm.urdf")
    robot = ptpopt.load_robot(urdf)
    with pytest.raises(URDFError, match=rf"mesh file not found: {URI}.*'{PKG}' not found"):
        CollisionChecker(robot)
    robot = ptpopt.load_robot(urdf, package_path=[tmp_path / "src"])
    assert robot.load_options["package_path"] == (tmp_path / "src",)
    CollisionChecker(robot)
    assert find_package(PKG, [tmp_path / "src"]) == clone


def test_ros_package_path_and_ament_prefixes(tmp_path, monkeypatch):
    urdf = arm_urdf(tmp_path / "elsewhere" / "arm.urdf")
    clone = make_package(tmp_path / "ws" / "renamed")
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "ws"))
    assert resolve_package_uri(URI, urdf) == clone / "meshes" / "link2.stl"
    monkeypatch.delenv("ROS_PACKAGE_PATH")
    share = make_package(tmp_path / "install" / "share" / PKG)
    monkeypatch.setenv("AMENT_PREFIX_PATH", f"/no/such/prefix:{tmp_path / 'install'}")
    assert resolve_package_uri(URI, urdf) == share / "meshes" / "link2.stl"


def test_cli_takes_package_path_for_a_plain_urdf(tmp_path):
    make_package(tmp_path / "src" / "checkout")
    urdf = arm_urdf(tmp_path / "elsewhere" / "arm.urdf")
    p = run_cli("info", str(urdf), "--package-path", str(tmp_path / "src"))
    assert p.returncode == 0, p.stderr


def test_a_plain_clone_runs_end_to_end_and_its_replay_carries_the_meshes(tmp_path):
    """The case to show: a clone named Universal_Robots_ROS2_Description holding the package
    ur_description, a URDF elsewhere that refers to its meshes by ``package://``: with
    ``--package-path`` it optimises and writes a replay that carries the meshes."""
    import trimesh

    clone = tmp_path / "src" / "Universal_Robots_ROS2_Description"
    (clone / "meshes").mkdir(parents=True)
    (clone / "package.xml").write_text(
        '<?xml version="1.0"?><package format="3"><name>ur_description</name></package>'
    )
    trimesh.creation.icosphere(subdivisions=4, radius=0.03).export(clone / "meshes" / "link2.stl")
    text = (ROBOTS / "planar_2r.urdf").read_text()
    mesh = '<geometry><mesh filename="package://ur_description/meshes/link2.stl"/></geometry>'
    text = text.replace(
        '<link name="link2">',
        f'<link name="link2"><visual><origin xyz="0.2 0 0"/>{mesh}</visual>'
        f'<collision><origin xyz="0.2 0 0"/>{mesh}</collision>',
        1,
    )
    urdf = tmp_path / "ws" / "arm.urdf"
    urdf.parent.mkdir()
    urdf.write_text(text)
    move = ("--start", "-0.68,1.91", "--goal", "1.07,1.32")
    lost = run_cli("optimize", str(urdf), *move, "--html", str(tmp_path / "x.html"))
    assert lost.returncode == 2 and "ur_description" in lost.stderr  # not found without it
    page = tmp_path / "replay.html"
    p = run_cli("optimize", str(urdf), *move, "--package-path", str(tmp_path / "src"),
                "--html", str(page), "--meshes", "visual")  # fmt: skip
    assert p.returncode == 0, p.stderr
    plain = tmp_path / "plain.html"
    q = run_cli("optimize", "planar_2r", *move, "--html", str(plain), "--meshes", "visual")
    assert q.returncode == 0, q.stderr
    # 2562 vertices and 5120 faces, two copies (reference and optimum), base64: > 100 kB
    assert page.stat().st_size > plain.stat().st_size + 100_000
