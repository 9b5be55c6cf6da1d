"""The command line's outputs: all or none, one directory rule, stderr for failures,
a quiet broken pipe, the CSV row limit, the JSON's provenance, the mesh pre-check.

Every case runs the real console script (``python -m ptpopt``).
"""

from __future__ import annotations

import hashlib
import json
import os
import resource
import signal
import subprocess
import sys

import pytest

import ptpopt
from ptpopt.outputs.writers import CSV_MAX_ROWS

from ..cli_run import MOVE, ROOT, env, one_error_line
from ..cli_run import ptpopt as run
from .test_cli_inputs import BRANCHING_URDF, DRIVE_TOML


def leftovers(folder) -> list[str]:
    """Everything under ``folder`` (temporary files included), relative."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def test_missing_parent_folders_are_created_for_every_output(tmp_path):
    js, cv = tmp_path / "a" / "b" / "r.json", tmp_path / "c" / "r.csv"
    html, figs = tmp_path / "d" / "e" / "r.html", tmp_path / "f" / "figs"
    p = run(
        "optimize", "planar_2r", *MOVE, "--json", str(js), "--csv", str(cv),
        "--html", str(html), "--plots", str(figs),
    )  # fmt: skip
    assert p.returncode == 0 and p.stderr == "", p.stderr
    assert js.is_file() and cv.is_file() and html.is_file() and (figs / "overview.png").is_file()
    for path in (js, cv, html):
        assert f"wrote {path}" in p.stdout
    # nothing but the outputs: no temporary file left beside them
    assert not [n for n in leftovers(tmp_path) if "tmp" in n], leftovers(tmp_path)


def test_an_output_that_cannot_be_made_is_refused_before_the_work(tmp_path):
    (tmp_path / "afile").write_text("")
    js, cv = tmp_path / "out" / "r.json", tmp_path / "out" / "r.csv"
    p = run(
        "optimize", "planar_2r", *MOVE, "--json", str(js), "--csv", str(cv),
        "--html", str(tmp_path / "afile" / "r.html"),
    )  # fmt: skip
    line = one_error_line(p)
    assert p.stdout == ""  # refused before the optimisation
    assert "afile" in line and "not a folder" in line and ".tmp" not in line
    assert leftovers(tmp_path) == ["afile"]
    line = one_error_line(run("optimize", "planar_2r", *MOVE, "--html", str(tmp_path / "r.htm_")))
    assert "--html" in line and ".html" in line


def _fsize_limit(limit: int):
    def preexec() -> None:  # a "full disk": writes beyond `limit` bytes fail with EFBIG
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return preexec


@pytest.mark.skipif(sys.platform != "linux", reason="RLIMIT_FSIZE semantics")
def test_a_full_disk_leaves_no_output_at_all(tmp_path):
    """The CSV fails mid-row: neither it nor the JSON (written first) is left behind."""
    js, cv, html = tmp_path / "r.json", tmp_path / "sub" / "r.csv", tmp_path / "r.html"
    p = subprocess.run(
        [sys.executable, "-m", "ptpopt", "optimize", "planar_2r", *MOVE, "--json", str(js),
         "--csv", str(cv), "--dt", "1e-5", "--html", str(html)],
        capture_output=True, text=True, env=env(), timeout=300,
        preexec_fn=_fsize_limit(400_000),
    )  # fmt: skip
    line = one_error_line(p)
    assert f"cannot write {cv}" in line and "too large" in line.lower(), line
    assert leftovers(tmp_path) == []  # no file, no temporary, not even the folder "sub"


def test_csv_row_limit_is_one_line_before_anything_is_written(tmp_path):
    cv = tmp_path / "r.csv"
    p = run("optimize", "planar_2r", *MOVE, "--csv", str(cv), "--dt", "1e-7", "--json", "x.json")
    line = one_error_line(p)
    assert p.stdout == ""
    assert "--dt 1e-07" in line and f"{CSV_MAX_ROWS:,}" in line and "rows" in line
    # the rows it would write: 2 laws x (T / dt + 1), T = 0.749906 s
    assert "14,998,1" in line, line
    assert not cv.exists() and not (tmp_path / "x.json").exists()


def test_a_colliding_reference_exits_1_with_its_reason_on_stderr(tmp_path):
    obstacles = tmp_path / "cell.toml"
    obstacles.write_text(
        '[[obstacle]]\ntype = "sphere"\nradius = 0.03\nposition = [0.21, 0, 0.21]\n'
    )
    js = tmp_path / "r.json"
    p = run("optimize", "planar_2r", *MOVE, "--obstacles", str(obstacles), "--json", str(js))
    line = one_error_line(p, code=1)
    assert "collides" in line and "status 3" in line
    assert "E_ref" in p.stdout  # the numbers stay on stdout
    assert json.loads(js.read_text())["success"] is False  # and in the file


def test_json_records_robot_urdf_hash_version_and_options(tmp_path):
    js = tmp_path / "r.json"
    p = run("optimize", "planar_2r", *MOVE, "--no-gravity", "--accel-fraction", "0.3",
            "--json", str(js))  # fmt: skip
    assert p.returncode == 0, p.stderr
    data = json.loads(js.read_text())
    urdf = ROOT / "robots" / "planar_2r.urdf"
    assert data["robot"]["name"] == "planar_2r"
    assert os.path.samefile(data["robot"]["urdf"], urdf)
    assert data["robot"]["urdf_sha256"] == hashlib.sha256(urdf.read_bytes()).hexdigest()
    assert data["ptpopt_version"] == ptpopt.__version__ == data["version"]
    assert data["command"] == "optimize"
    cli = data["cli_options"]
    assert cli["accel_fraction"] == 0.3 and cli["gravity"] is False and cli["json"] == str(js)
    assert data["options"]["accel_fraction"] == 0.3  # what the optimiser used


def test_missing_visual_mesh_is_found_before_the_optimisation(tmp_path):
    urdf, drive = tmp_path / "branchy.urdf", tmp_path / "drive.toml"
    urdf.write_text(BRANCHING_URDF)
    drive.write_text(DRIVE_TOML)
    html, js = tmp_path / "r.html", tmp_path / "r.json"
    args = ["optimize", str(urdf), "--lock", "j3=0", "--default-drive", str(drive),
            "--start", "0,0", "--goal", "1,0.5",
            "--html", str(html), "--json", str(js)]  # fmt: skip
    line = one_error_line(run(*args))
    assert "missing_link2.stl" in line and "--meshes collision" in line, line
    assert not html.exists() and not js.exists()
    p = run(*args, "--meshes", "collision")
    assert p.returncode == 0, p.stderr
    assert html.is_file() and js.is_file()


def test_a_closed_stdout_is_quiet_and_files_are_still_written(tmp_path):
    """The reader has gone before the first line: no traceback, no 'Broken pipe'."""
    js = tmp_path / "r.json"
    r, w = os.pipe()
    os.close(r)
    try:
        p = subprocess.run(
            [sys.executable, "-m", "ptpopt", "optimize", "planar_2r", *MOVE, "--json", str(js)],
            stdout=w, stderr=subprocess.PIPE, text=True, env=env(), timeout=300,
        )  # fmt: skip
    finally:
        os.close(w)
    assert p.stderr == "" and p.returncode == 0, p.stderr
    assert json.loads(js.read_text())["success"] is True


@pytest.mark.parametrize("args", [["paper"], ["robots"], ["--help"], ["optimize", "--help"]])
def test_head_one_exits_quietly(args):
    cmd = " ".join([sys.executable, "-m", "ptpopt", *args])
    p = subprocess.run(
        ["bash", "-o", "pipefail", "-c", f"{cmd} | head -1"],
        capture_output=True, text=True, env=env(), timeout=300,
    )  # fmt: skip
    assert p.stderr == "", p.stderr
    assert p.returncode == 0 and len(p.stdout.splitlines()) == 1


def test_the_writers_follow_the_same_folder_rule_and_leave_no_temporary(tmp_path, arm):
    """write_json / write_csv create missing folders, like the replay and the plots."""
    import ptpopt
    from ptpopt.outputs.writers import write_csv, write_json

    res = ptpopt.optimize(arm, [-0.68, 1.91], [1.07, 1.32])
    write_json(tmp_path / "a" / "r.json", {"x": 1})
    write_csv(tmp_path / "b" / "c" / "r.csv", arm, res, 0.01)
    assert json.loads((tmp_path / "a" / "r.json").read_text()) == {"x": 1}
    assert (tmp_path / "b" / "c" / "r.csv").read_text().startswith("law,t,")
    assert leftovers(tmp_path) == ["a", "a/r.json", "b", "b/c", "b/c/r.csv"]
    with pytest.raises(ptpopt.InvalidInputError, match="rows"):
        write_csv(tmp_path / "big.csv", arm, res, 1e-7)
    assert not (tmp_path / "big.csv").exists()
