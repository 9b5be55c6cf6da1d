"""Tests of the offline HTML replay (ptpopt.outputs.replay)."""

from __future__ import annotations

import base64
import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

import ptpopt
from ptpopt.exceptions import InvalidInputError
from ptpopt.optimize import optimize
from ptpopt.outputs.replay import (
    BROWSER_FLAGS,
    BROWSERS,
    read_replay_meta,
    replay_html,
    replay_html_cases,
)

Q_START = [-0.680, 1.911]  # paper case (a), righty
Q_GOAL = [1.066, 1.318]
MAX_SIZE_2R = 1_200_000  # [bytes], documented as "about 1 MB"
BUNDLE_URLS = {"http://www.w3.org/1999/xhtml"}  # namespace string, never fetched


@pytest.fixture(scope="module")
def case_a():
    robot = ptpopt.load_robot("planar_2r", gravity=True)
    return robot, optimize(robot, Q_START, Q_GOAL)


@pytest.fixture(scope="module")
def page(case_a, tmp_path_factory):
    robot, res = case_a
    path = replay_html(robot, res, tmp_path_factory.mktemp("html") / "replay.html", fps=50)
    return path, path.read_text(encoding="utf-8")


def _bundle() -> str:
    import meshcat

    js = (Path(meshcat.viewer_assets_path()) / "dist" / "main.min.js").read_text(encoding="utf-8")
    return js.replace("</script", "<\\/script")


def _commands(text: str) -> list[dict]:
    import umsgpack

    m = re.search(r'<script type="application/json" id="ptpopt-scene">(.*?)</script>', text, re.S)
    assert m is not None
    return [umsgpack.unpackb(base64.b64decode(c)) for c in json.loads(m.group(1))]


def test_no_external_reference(page):
    _, text = page
    bundle = _bundle()
    assert text.count(bundle) == 1
    own = text.replace(bundle, "")
    assert re.search(r"https?://|wss?://|//cdn|fetch\(|XMLHttpRequest", own) is None
    assert re.search(r"<(script|img|iframe|link|source)[^>]*\b(src|href)\s*=", own, re.I) is None
    assert "@import" not in own and "url(" not in own
    # the inlined bundle holds only the XHTML namespace name, used by createElementNS
    assert set(re.findall(r"https?://[^\s\"'`)]+", bundle)) == BUNDLE_URLS


def test_size(page):
    path, _ = page
    assert path.stat().st_size < MAX_SIZE_2R


def test_both_motions_and_frames(case_a, page):
    robot, res = case_a
    _, text = page
    cmds = _commands(text)
    anims = [c for c in cmds if c["type"] == "set_animation"]
    assert len(anims) == 1
    clips = {a["path"]: a["clip"] for a in anims[0]["animations"]}
    n_frames = len(res.optimal.sample(1 / 50))
    assert n_frames == len(np.arange(0.0, res.duration - 1e-9, 1 / 50)) + 1  # 0, dt, ..., T
    for motion in ("reference", "optimal"):
        paths = [p for p in clips if f"/{motion}/" in p]
        assert {p.rsplit("/", 1)[1] for p in paths} >= {"base_link", "link1", "link2"}
        for p in paths:
            for track in clips[p]["tracks"]:
                assert len(track["keys"]) == n_frames + 1  # + the final hold key
    meta = read_replay_meta(page[0])
    assert meta["frames"] == [n_frames]
    assert meta["cases"][0]["motions"] == ["reference", "optimal"]
    assert meta["cases"][0]["energy_opt"] == pytest.approx(res.energy_opt)
    # the last key of link2 is the forward kinematics of the goal, for both motions
    base = next(p for p in clips if p.endswith("/optimal/link2")).rsplit("/optimal/", 1)[0]
    goal = robot.link_positions(np.asarray(Q_GOAL), link="link2")
    for motion in ("reference", "optimal"):
        pos = next(t for t in clips[f"{base}/{motion}/link2"]["tracks"] if t["name"] == ".position")
        np.testing.assert_allclose(pos["keys"][-2]["value"], goal, atol=1e-9)
        mid = pos["keys"][n_frames // 2]["value"]
        q_mid = getattr(res, motion).at_time(pos["keys"][n_frames // 2]["time"] / 50)[0]
        np.testing.assert_allclose(mid, robot.link_positions(q_mid, link="link2"), atol=1e-9)
    # the two motions differ (joint 2 is free), so do their end-effector tubes
    tubes = [c for c in cmds if c["type"] == "set_object" and "/path_" in c["path"]]
    assert sorted(c["path"].rsplit("/", 1)[1] for c in tubes) == ["path_optimal", "path_reference"]
    ghost = [c for c in cmds if c["type"] == "set_object" and "/reference/" in c["path"]]
    solid = [c for c in cmds if c["type"] == "set_object" and "/optimal/" in c["path"]]
    assert ghost and len(ghost) == len(solid)
    assert all(c["object"]["materials"][0]["transparent"] for c in ghost)
    assert not any(c["object"]["materials"][0]["transparent"] for c in solid)


def test_several_cases(case_a, tmp_path):
    robot, res = case_a
    robot_b = ptpopt.load_robot("planar_2r", gravity=False)
    res_b = optimize(robot_b, Q_START, Q_GOAL)
    path = replay_html_cases(
        [("(a) gravity", robot, res), ("(b) no gravity", robot_b, res_b)], tmp_path / "two.html"
    )
    meta = read_replay_meta(path)
    assert [c["label"] for c in meta["cases"]] == ["(a) gravity", "(b) no gravity"]
    assert [c["position"] for c in meta["cases"]] == ["left", "right"]
    anims = [c for c in _commands(path.read_text()) if c["type"] == "set_animation"]
    clip_paths = [a["path"] for a in anims[0]["animations"]]
    assert any(meta["cases"][0]["slug"] in p for p in clip_paths)
    assert any(meta["cases"][1]["slug"] in p for p in clip_paths)


def test_bad_input(case_a, tmp_path):
    robot, res = case_a
    with pytest.raises(InvalidInputError, match="meshes"):
        replay_html(robot, res, tmp_path / "x.html", meshes="fancy")
    with pytest.raises(InvalidInputError, match="fps"):
        replay_html(robot, res, tmp_path / "x.html", fps=0)
    with pytest.raises(InvalidInputError, match=".html"):
        replay_html(robot, res, tmp_path / "x.png")
    with pytest.raises(InvalidInputError, match="empty"):
        replay_html_cases([], tmp_path / "x.html")
    with pytest.raises(InvalidInputError, match="Result"):
        replay_html(robot, "not a result", tmp_path / "x.html")


def test_meshes_ur5(tmp_path):

    robot = ptpopt.load_robot("ur5")  # bundled sidecar: illustrative drive data
    res = optimize(robot, [0, -1.2, 1.0, -1.0, -1.5, 0], [1.5, -0.6, 0.5, -1.5, -1.0, 0.5])
    sizes = {}
    for mode in ("auto", "collision"):
        path = replay_html(robot, res, tmp_path / f"{mode}.html", meshes=mode)
        text = path.read_text()
        meshes = [
            c
            for c in _commands(text)
            if c["type"] == "set_object"
            and c["object"]["geometries"][0]["type"] == "BufferGeometry"
            and "/path_" not in c["path"]
        ]
        assert len(meshes) >= 2 * 7  # 7 mesh-bearing links, two motions
        expected = ["decimated"] if mode == "auto" else ["collision"]
        assert read_replay_meta(path)["meshes"] == expected
        sizes[mode] = path.stat().st_size
    assert sizes["collision"] < sizes["auto"] < 3_500_000


def _browser() -> str | None:
    for name in BROWSERS:
        found = shutil.which(name)
        if found:
            return found
    return None


def _run_browser(binary: str, *args: str) -> subprocess.CompletedProcess:
    with tempfile.TemporaryDirectory() as profile:
        return subprocess.run(
            [binary, *BROWSER_FLAGS, f"--user-data-dir={profile}", *args],
            capture_output=True,
            text=True,
            timeout=90,
        )


def test_renders_in_headless_browser(page, tmp_path):
    from ..conftest import require

    binary = require(*BROWSERS, binary=True)  # skips locally without one; fails under CI
    path, _ = page
    url = path.resolve().as_uri()
    dom = _run_browser(
        binary, "--virtual-time-budget=3000", "--enable-logging=stderr", "--v=0", "--dump-dom", url
    )
    assert 'data-ptpopt="ready"' in dom.stdout, dom.stdout[-2000:] + dom.stderr[-2000:]
    assert "<title>planar_2r: reference vs optimal</title>" in dom.stdout
    errors = [
        line
        for line in dom.stderr.splitlines()
        if "CONSOLE" in line and re.search(r"Uncaught|Error", line) and "software WebGL" not in line
    ]
    assert errors == []

    shot = tmp_path / "shot.png"
    _run_browser(
        binary,
        "--window-size=800,600",
        "--virtual-time-budget=3000",
        f"--screenshot={shot}",
        url + "#t=0.4&controls=0",
    )
    from PIL import Image

    img = np.asarray(Image.open(shot).convert("RGB")).astype(float)
    assert img.shape == (600, 800, 3)
    assert img.std() > 10  # not blank
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    reddish = (r > 150) & (g < 120) & (b < 120)  # the optimal (red) robot and path
    assert reddish.sum() > 200
