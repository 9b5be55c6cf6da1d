"""glTF meshes are y-up: turned z-up as Drake does, in the replay and the collision geometry.

The failing case: Drake's iiwa (RobotLocomotion/models) draws with glTF
meshes; the replay showed disjoint, rotated pieces and the collision check's
distances came from misoriented meshes. The stand-in: a box exported by
trimesh to ``.glb`` whose stored extents (0.1, 0.2, 0.4) m tell the
orientation: read z-up (+90 deg about x) they are (0.1, 0.4, 0.2) m.
"""

from __future__ import annotations

import base64
import json
import re

import numpy as np
import pytest

import ptpopt
from ptpopt.collision import CollisionChecker, Obstacle
from ptpopt.model.meshes import R_Z_UP_FROM_Y_UP, file_frame_scale
from ptpopt.optimize import optimize
from ptpopt.outputs.replay import replay_html

from ..cli_run import MOVE
from ..cli_run import ptpopt as run_cli

STORED = (0.1, 0.2, 0.4)  # [m], the box's extents as the .glb stores them (y-up)
Z_UP = (0.1, 0.4, 0.2)  # [m], the same box in the link's z-up frame
DRIVE = {"gear_ratio": 100.0, "rotor_inertia": 1e-5, "torque_constant": 0.1, "resistance": 1.0}

URDF = """<robot name="gltf_arm">
  <link name="base"/>
  <link name="link1">
    <inertial><mass value="1"/>
      <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><mesh filename="{mesh}"/></geometry></visual>
    <collision><geometry><mesh filename="{mesh}" scale="1 2 1"/></geometry></collision>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="link1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="100" velocity="2"/>
  </joint>
</robot>
"""


@pytest.fixture(params=["box.glb", "box.gltf"])
def arm(request, tmp_path):
    import trimesh

    trimesh.creation.box(STORED).export(tmp_path / request.param)
    path = tmp_path / "arm.urdf"
    path.write_text(URDF.format(mesh=request.param))
    return ptpopt.load_robot(path, default_drive=DRIVE)


def test_the_rotation_is_drake_s():
    # columns (1,0,0), (0,0,1), (0,-1,0): the file's +y is +z, its +z is -y
    np.testing.assert_array_equal(R_Z_UP_FROM_Y_UP @ [0, 1, 0], [0, 0, 1])
    np.testing.assert_array_equal(R_Z_UP_FROM_Y_UP @ [0, 0, 1], [0, -1, 0])
    assert file_frame_scale((1, 2, 3)) == (1, 3, 2)


def test_replay_draws_the_gltf_box_z_up(arm, tmp_path):
    import umsgpack

    res = optimize(arm, [0.0], [1.0], collision=False)
    text = replay_html(arm, res, tmp_path / "r.html", meshes="visual").read_text()
    scene = re.search(r'id="ptpopt-scene">(.*?)</script>', text, re.S)
    assert scene is not None
    commands = [umsgpack.unpackb(base64.b64decode(c)) for c in json.loads(scene.group(1))]
    boxes = [
        c["object"]["geometries"][0]["data"]["attributes"]["position"]["array"]
        for c in commands
        if c["type"] == "set_object" and c["path"].endswith("/link1/v0")
    ]
    assert len(boxes) == 2  # the reference and the optimal motion
    for array in boxes:
        v = np.frombuffer(array.data, dtype=np.float32).reshape(-1, 3)
        np.testing.assert_allclose(v.max(axis=0) - v.min(axis=0), Z_UP, atol=1e-6)


def test_collision_geometry_is_z_up_and_scaled_in_the_link_frame(arm):
    # the collision box is scaled by 2 along the link's y: 0.8 m, half 0.4 m;
    # a ball of radius 0.01 m at y = 0.5 m is then 0.09 m away (read y-up, 0.29 m)
    ball = Obstacle(name="ball", shape="sphere", size=(0.01,), position=(0.0, 0.5, 0.0))
    checker = CollisionChecker(arm, obstacles=[ball])
    assert checker.min_distance(np.array([[0.0]]))[0] == pytest.approx(0.09, abs=1e-5)


def test_visual_fallback_is_said_in_the_output_and_the_json(tmp_path):
    out = tmp_path / "r.json"
    p = run_cli("optimize", "planar_2r", *MOVE, "--json", str(out))
    assert p.returncode == 0, p.stderr
    line = "collision check: no <collision> geometry, visual geometry used for "
    assert line + "base_link, link1, link2" in p.stdout
    record = json.loads(out.read_text())["collision_geometry"]
    assert record["visual_fallback_links"] == ["base_link", "link1", "link2"]
    p = run_cli("optimize", "planar_2r", *MOVE, "--no-collision", "--json", str(out))
    assert "visual geometry used" not in p.stdout
    assert json.loads(out.read_text())["collision_geometry"] is None


def test_stl_meshes_are_not_turned(tmp_path):
    import trimesh

    trimesh.creation.box(STORED).export(tmp_path / "box.stl")
    path = tmp_path / "arm.urdf"
    path.write_text(URDF.format(mesh="box.stl"))
    robot = ptpopt.load_robot(path, default_drive=DRIVE)
    ball = Obstacle(name="ball", shape="sphere", size=(0.01,), position=(0.0, 0.5, 0.0))
    distance = CollisionChecker(robot, obstacles=[ball]).min_distance(np.array([[0.0]]))[0]
    assert distance == pytest.approx(0.5 - 0.2 - 0.01, abs=1e-5)
