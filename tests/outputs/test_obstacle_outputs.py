"""Obstacles on screen (issue 14 item 6): in the HTML replay and in the planar path plot."""

from __future__ import annotations

import base64
import json
import math
import re

import numpy as np
import pytest

import ptpopt
from ptpopt.collision import Obstacle, load_obstacles
from ptpopt.collision.obstacles import obstacle_list
from ptpopt.exceptions import InvalidInputError
from ptpopt.optimize import optimize
from ptpopt.outputs.obstacles import obstacle_pose, plane_section
from ptpopt.outputs.plots import path_figure
from ptpopt.outputs.replay import (
    BROWSERS,
    OBSTACLE_COLOR,
    OBSTACLE_OPACITY,
    read_replay_meta,
    replay_html,
    screenshot,
)

from ..cli_run import MOVE
from ..cli_run import ptpopt as run_cli

# In the 2R arm's plane (base x-z, y = 0), clear of the paper task's motion.
CELL = """
[[obstacle]]
name = "ball"
type = "sphere"
radius = 0.06
position = [0.42, 0.0, 0.38]

[[obstacle]]
name = "block"
type = "box"
size = [0.12, 0.3, 0.08]
position = [0.25, 0.0, -0.36]
rpy = [0.0, 0.3, 0.0]

[[obstacle]]
name = "post"
type = "cylinder"
radius = 0.03
length = 0.4
position = [-0.3, 0.0, 0.2]
rpy = [1.5708, 0.0, 0.0]

[[obstacle]]
name = "aside"
type = "sphere"
radius = 0.05
position = [0.0, 0.3, 0.2]   # 0.3 m off the arm's plane: the plane misses it
"""
GEOMETRY = {"sphere": "SphereGeometry", "box": "BoxGeometry", "cylinder": "CylinderGeometry"}


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    path = tmp_path_factory.mktemp("cell") / "cell.toml"
    path.write_text(CELL)
    return path


def _scene(text: str) -> list[dict]:
    import umsgpack

    m = re.search(r'<script type="application/json" id="ptpopt-scene">(.*?)</script>', text, re.S)
    assert m is not None
    return [umsgpack.unpackb(base64.b64decode(c)) for c in json.loads(m.group(1))]


def _matrix(cmd: dict) -> np.ndarray:
    return np.array(cmd["matrix"], dtype=float).reshape(4, 4).T  # three.js: column-major


def test_replay_of_a_run_with_obstacles_embeds_them(cell, tmp_path) -> None:
    html = tmp_path / "run.html"
    p = run_cli("optimize", "planar_2r", *MOVE, "--obstacles", str(cell), "--html", str(html))
    assert p.returncode == 0, p.stdout + p.stderr  # a collision-free success
    text = html.read_text(encoding="utf-8")
    cmds = _scene(text)
    objects = {c["path"].rsplit("/", 1)[1]: c for c in cmds if c["type"] == "set_object"
               and "/obstacles/" in c["path"]}  # fmt: skip
    poses = {c["path"].rsplit("/", 1)[1]: _matrix(c) for c in cmds if c["type"] == "set_transform"
             and "/obstacles/" in c["path"]}  # fmt: skip
    obstacles = load_obstacles(cell)
    assert set(objects) == set(poses) == {o.name for o in obstacles}
    for o in obstacles:
        obj = objects[o.name]["object"]
        (geom,) = obj["geometries"]
        assert geom["type"] == GEOMETRY[o.shape]
        if o.shape == "box":
            assert [geom["width"], geom["height"], geom["depth"]] == pytest.approx(list(o.size))
        elif o.shape == "sphere":
            assert geom["radius"] == pytest.approx(o.size[0])
        else:
            assert (geom["radiusTop"], geom["height"]) == pytest.approx(o.size)
        (mat,) = obj["materials"]
        assert mat["transparent"] and mat["opacity"] == pytest.approx(OBSTACLE_OPACITY)
        assert mat["color"] == OBSTACLE_COLOR
        T = poses[o.name]
        np.testing.assert_allclose(T[:3, 3], o.position, atol=1e-12)
        R = o.placement().rotation
        if o.shape == "cylinder":  # three.js cylinders lie along y: the axis is R's z
            np.testing.assert_allclose(T[:3, 1], R[:, 2], atol=1e-12)
        else:
            np.testing.assert_allclose(T[:3, :3], R, atol=1e-12)
    meta = read_replay_meta(html)
    assert [m["name"] for m in meta["obstacles"]] == [o.name for o in obstacles]
    assert meta["obstacles"][1]["rpy"] == [0.0, 0.3, 0.0]
    assert "obstacles (ball, block, post, aside)" in text


def test_replay_without_obstacles_draws_none(tmp_path) -> None:
    robot = ptpopt.load_robot("planar_2r")
    res = optimize(robot, [-0.680, 1.911], [1.066, 1.318])
    html = replay_html(robot, res, tmp_path / "plain.html")
    text = html.read_text(encoding="utf-8")
    assert not [c for c in _scene(text) if "/obstacles/" in c.get("path", "")]
    assert read_replay_meta(html)["obstacles"] == []
    with pytest.raises(InvalidInputError, match="Obstacle objects"):
        replay_html(robot, res, tmp_path / "bad.html", obstacles=[1, 2])


def test_replay_with_an_obstacle_renders_it_in_a_browser(cell, tmp_path) -> None:
    from ..conftest import require

    require(*BROWSERS, binary=True)  # skips locally without one; fails under CI
    robot = ptpopt.load_robot("planar_2r")
    res = optimize(robot, [-0.680, 1.911], [1.066, 1.318])
    ball = Obstacle("ball", "sphere", (0.1,), (0.45, 0.0, 0.3))
    shots = {}
    for name, obstacles in (("with", [ball]), ("without", None)):
        html = replay_html(robot, res, tmp_path / f"{name}.html", obstacles=obstacles)
        png = screenshot(html, tmp_path / f"{name}.png", time=0.3, size=(800, 600), controls=False)
        from PIL import Image

        shots[name] = np.asarray(Image.open(png).convert("RGB")).astype(float)

    def warm(img: np.ndarray) -> int:  # the amber ball over the blue sky reads olive
        r, g, b = img[..., 0], img[..., 1], img[..., 2]
        return int(((r - b > 30) & (g - b > 20)).sum())

    assert warm(shots["with"]) > 2000 > 200 > warm(shots["without"]), {
        k: warm(v) for k, v in shots.items()
    }


def test_path_plot_draws_the_obstacle_sections(cell) -> None:
    robot = ptpopt.load_robot("planar_2r")
    res = optimize(robot, [-0.680, 1.911], [1.066, 1.318])
    fig = path_figure(robot, res, obstacles=cell)
    try:
        (ax,) = fig.axes
        patches = {p.get_gid(): p for p in ax.patches if str(p.get_gid()).startswith("obstacle:")}
        assert set(patches) == {"obstacle:ball", "obstacle:block", "obstacle:post"}  # not "aside"
        ball = patches["obstacle:ball"]
        assert type(ball).__name__ == "Circle"
        assert ball.center == pytest.approx((0.42, 0.38)) and ball.radius == pytest.approx(0.06)
        assert ball.get_alpha() < 1
        block = patches["obstacle:block"].get_xy()  # closed polygon in (x, z)
        c, s = math.cos(0.3), math.sin(0.3)  # rpy pitch 0.3 about y: x' = (c, -s) in (x, z)
        corners = [(0.25 + c * u * 0.06 + s * w * 0.04, -0.36 - s * u * 0.06 + c * w * 0.04)
                   for u in (-1, 1) for w in (-1, 1)]  # fmt: skip
        assert len(block) == 5
        for corner in corners:
            assert np.min(np.linalg.norm(block[:-1] - corner, axis=1)) < 1e-9
        post = patches["obstacle:post"].get_xy()[:-1]  # cylinder along y: a disc in x-z
        r = np.linalg.norm(post - [-0.3, 0.2], axis=1)
        assert r.min() >= 0.03 and r.max() < 0.03 / math.cos(math.pi / 64) + 1e-12
        assert ax.get_xlim()[0] < -0.33  # the axes take the obstacles in
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)


def test_plane_sections_by_hand() -> None:
    box = Obstacle("b", "box", (0.2, 0.4, 0.6), (1.0, 2.0, 3.0))
    kind, poly = plane_section(box, (0, 2), 2.1)
    assert kind == "polygon"
    assert sorted(map(tuple, np.round(poly, 12))) == [
        (0.9, 2.7),
        (0.9, 3.3),
        (1.1, 2.7),
        (1.1, 3.3),
    ]
    assert plane_section(box, (0, 2), 2.25) is None
    ball = Obstacle("s", "sphere", (0.5,), (0.0, 0.0, 1.0))
    kind, centre, radius = plane_section(ball, (0, 1), 1.3)
    assert centre == (0.0, 0.0) and radius == pytest.approx(0.4)
    upright = Obstacle("c", "cylinder", (0.1, 1.0), (0.0, 0.0, 0.0))
    _, rect = plane_section(upright, (0, 2), 0.0)  # through the axis: 2r x length
    assert rect[:, 0].min() == pytest.approx(-0.1 / math.cos(math.pi / 64))
    assert (rect[:, 1].min(), rect[:, 1].max()) == pytest.approx((-0.5, 0.5))


@pytest.mark.parametrize("rpy", [(0.3, -0.7, 1.9), (-2.0, 0.4, 0.1), (0.0, 0.0, 0.0)])
def test_obstacle_pose_is_the_collision_placement(rpy) -> None:
    o = Obstacle("b", "box", (0.1, 0.2, 0.3), (0.4, -0.5, 0.6), rpy)
    np.testing.assert_allclose(obstacle_pose(o), o.placement().homogeneous, atol=1e-14)


def test_obstacle_list_inputs(cell) -> None:
    assert obstacle_list(None) == ()
    assert [o.name for o in obstacle_list(str(cell))] == ["ball", "block", "post", "aside"]
    one = Obstacle("x", "sphere", (0.1,))
    assert obstacle_list(one) == (one,) and obstacle_list([one]) == (one,)
    with pytest.raises(InvalidInputError):
        obstacle_list(["ball"])
