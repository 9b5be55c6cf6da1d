"""Drive identification from measured currents: synthetic recovery, log formats, bad logs.

The synthetic logs are the drive model written out here (not the library's
code): ``i = (tau + b qdot + c sgn(qdot)) / (eta kr kt)`` on an excitation
of the bundled ur5, plus 1 % Gaussian current noise (seeded).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ptpopt.cli import main
from ptpopt.energy.identify import (
    LogError,
    identify_drives,
    log_from_arrays,
    predict_currents,
    read_log,
    sidecar_text,
)
from ptpopt.model.drives import load_sidecar
from ptpopt.model.loader import load_robot

from ..cli_run import one_error_line, ptpopt

B = np.array([8.0, 8.0, 5.0, 1.5, 1.5, 1.5])  # viscous [N m s/rad]
C = np.array([10.0, 10.0, 6.0, 2.0, 2.0, 2.0])  # Coulomb [N m]
KT_SCALE = np.array([1.1, 0.9, 1.05, 0.95, 1.2, 0.8])  # true kt / the sidecar's kt
TOL = 0.02  # the target: every parameter within 2 %


@pytest.fixture(scope="module")
def robot():
    return load_robot("ur5")


def excitation(robot, fs=250.0, duration=8.0, seed=1, still=(), jitter=0.0):
    """Two sines per joint about mid-range (analytic q, v, a); joints in ``still`` rest.

    ``jitter``: each time step is ``(1 + jitter * U(-1, 1)) / fs`` (uneven stamps).
    """
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, 1.0 / fs)
    if jitter:
        t = np.concatenate([[0.0], np.cumsum((1 + jitter * rng.uniform(-1, 1, len(t) - 1)) / fs)])
    mid = np.clip((robot.lower + robot.upper) / 2, -1, 1)
    q = np.tile(mid, (len(t), 1))
    v, a = np.zeros_like(q), np.zeros_like(q)
    for j in range(robot.n_joints):
        if robot.joint_names[j] in still:
            continue
        for amp, f in ((0.5, 0.25 * (1 + 0.13 * j)), (0.25, 0.6 * (1 + 0.07 * j))):
            w, ph = 2 * np.pi * f, rng.uniform(0, 2 * np.pi)
            q[:, j] += amp * np.sin(w * t + ph)
            v[:, j] += amp * w * np.cos(w * t + ph)
            a[:, j] -= amp * w * w * np.sin(w * t + ph)
    return t, q, v, a


def true_kt(robot):
    return np.array([robot.drives[n].torque_constant for n in robot.joint_names]) * KT_SCALE


def synthetic(robot, noise=0.01, seed=2, offset=0.0, **kw):
    """``(t, q, v, i)``: the written-out drive model plus ``noise`` x RMS current noise."""
    t, q, v, a = excitation(robot, **kw)
    tau = robot.inverse_dynamics(q, v, a)
    ds = [robot.drives[n] for n in robot.joint_names]
    gain = np.array([d.efficiency * d.gear_ratio for d in ds]) * true_kt(robot)
    i = (tau + B * v + C * np.sign(v)) / gain + offset
    rng = np.random.default_rng(seed)
    i = i + noise * np.sqrt(np.mean(i**2, axis=0)) * rng.standard_normal(i.shape)
    return t, q, v, i


def write_rtde(path, t, q, v, i, delimiter=" ", t0=1141.5):
    cols = ["timestamp"] + [f"actual_{w}_{k}" for w in ("q", "qd") for k in range(6)]
    cols += [f"actual_current_{k}" for k in range(6)] + ["target_current_0"]  # a partial extra
    data = np.column_stack([t + t0, q, v, i, i[:, 0]])
    np.savetxt(path, data, delimiter=delimiter, header=delimiter.join(cols), comments="")
    return path


def write_generic(path, robot, t, q, v, i, drop=None):
    names = robot.joint_names
    cols = ["t"] + [f"{w}_{n}" for w in ("q", "v", "i") for n in names]
    data = np.column_stack([t, q, v, i])
    keep = [k for k, c in enumerate(cols) if c != drop]
    header = ",".join(cols[k] for k in keep)
    np.savetxt(path, data[:, keep], delimiter=",", header=header, comments="")
    return path


def relative_errors(robot, ident):
    kt = true_kt(robot)
    out = {}
    for j, n in enumerate(robot.joint_names):
        f = ident.fits[n]
        out[n] = (
            f.torque_constant / kt[j] - 1,
            f.viscous_friction / B[j] - 1,
            f.coulomb_friction / C[j] - 1,
        )
    return out


@pytest.mark.parametrize("fmt", ["rtde-space", "rtde-comma", "generic"])
def test_recovers_the_parameters_of_a_synthetic_log(robot, tmp_path, fmt):
    data = synthetic(robot)
    path = tmp_path / "log.csv"
    if fmt == "generic":
        write_generic(path, robot, *data)
    else:
        write_rtde(path, *data, delimiter=" " if fmt == "rtde-space" else ",")
    ident = identify_drives(robot, path)
    assert ident.logs[0].format == fmt.split("-")[0]
    for joint, errs in relative_errors(robot, ident).items():
        assert max(abs(e) for e in errs) < TOL, (joint, errs)
        assert ident.fits[joint].r2 > 0.99
        assert ident.fits[joint].offset is None


def test_uneven_time_stamps_are_differenced_on_their_own_steps(robot):
    """A recorder off the controller's clock (the UR10e dataset's ~100 Hz): +-30 % steps."""
    data = synthetic(robot, fs=100.0, duration=12.0, jitter=0.3)
    ident = identify_drives(robot, log_from_arrays(*data, robot.joint_names))
    errs = relative_errors(robot, ident)
    assert max(abs(e) for es in errs.values() for e in es) < TOL, errs


def test_the_residual_is_the_noise_and_is_measured_on_the_fitted_samples(robot):
    """1 % current noise: the RMS residual is 1 % of the RMS current, computed where fitted."""
    t, q, v, i = synthetic(robot)
    ident = identify_drives(robot, log_from_arrays(t, q, v, i, robot.joint_names))
    for j, n in enumerate(robot.joint_names):
        m = ident.used[:, j]
        res = ident.current[m, j] - ident.predicted[m, j]
        assert ident.fits[n].rms_residual == pytest.approx(np.sqrt(np.mean(res**2)))
        assert ident.fits[n].n_samples == m.sum()
        ratio = ident.fits[n].rms_residual / np.sqrt(np.mean(i[:, j] ** 2))
        assert 0.008 < ratio < 0.012, (n, ratio)


def test_torque_share_flags_a_joint_whose_current_is_mostly_friction(robot):
    """The rigid-body share of the current, against the same share of the true model."""
    t, q, v, a = excitation(robot)
    tau = robot.inverse_dynamics(q, v, a)
    ident = identify_drives(robot, log_from_arrays(*synthetic(robot), robot.joint_names))
    for j, n in enumerate(robot.joint_names):
        m = ident.used[:, j]
        truth = np.sqrt(
            np.mean(tau[m, j] ** 2) / np.mean((tau + B * v + C * np.sign(v))[m, j] ** 2)
        )
        assert ident.fits[n].torque_share == pytest.approx(truth, rel=0.01)
    assert [n for n, f in ident.fits.items() if f.weak_torque_constant] == ["wrist_3_joint"]


def test_the_offset_is_fitted_only_when_asked(robot):
    t, q, v, i = synthetic(robot, offset=0.05)
    log = log_from_arrays(t, q, v, i, robot.joint_names)
    plain = identify_drives(robot, log)
    with_offset = identify_drives(robot, log, offset=True)
    for n in robot.joint_names:
        assert with_offset.fits[n].offset == pytest.approx(0.05, abs=0.005)
        assert with_offset.fits[n].rms_residual < plain.fits[n].rms_residual
    errs = relative_errors(robot, with_offset)
    assert max(abs(e) for es in errs.values() for e in es) < TOL


def test_slow_samples_and_filter_edges_are_left_out_of_the_fit(robot):
    t, q, v, i = synthetic(robot)
    log = log_from_arrays(t, q, v, i, robot.joint_names)
    loose = identify_drives(robot, log, min_speed=0.0)
    strict = identify_drives(robot, log, min_speed=0.3)
    for j, n in enumerate(robot.joint_names):
        assert strict.fits[n].n_samples < loose.fits[n].n_samples
        used = strict.used[:, j]
        assert np.all(np.abs(v[used, j]) >= 0.3 - 0.01)  # filtered speed, about the logged one
    edge = int(np.ceil(250.0 / 10.0))
    assert not loose.used[:edge].any() and not loose.used[-edge:].any()
    assert loose.used[edge:-edge].all()


def test_several_logs_are_fitted_together(robot):
    logs = [
        log_from_arrays(*synthetic(robot, seed=s, duration=4.0), robot.joint_names, name=f"l{s}")
        for s in (3, 4)
    ]
    ident = identify_drives(robot, logs)
    assert ident.n_samples == sum(lg.n_samples for lg in logs)
    assert np.all(np.diff(ident.time) > 0)
    assert ident.source(robot.joint_names[0]).startswith("identified from l3, l4 (")
    errs = relative_errors(robot, ident)
    assert max(abs(e) for es in errs.values() for e in es) < TOL


def test_predicted_currents_of_the_true_drives_match_the_noiseless_log(robot):
    t, q, v, i = synthetic(robot, noise=0.0)
    log = log_from_arrays(t, q, v, i, robot.joint_names)
    ident = identify_drives(robot, log)
    assert max(abs(e) for es in relative_errors(robot, ident).values() for e in es) < 2e-3
    fitted = load_robot("ur5", drives=ident.drives(robot))
    pred = predict_currents(fitted, log)
    inner = slice(25, -25)
    for j in range(robot.n_joints):
        rms_i = np.sqrt(np.mean(i[:, j] ** 2))
        moving = np.abs(v[inner, j]) >= 0.01  # a sign flip one sample early costs 2c there
        err = (pred[inner, j] - i[inner, j])[moving]
        assert np.sqrt(np.mean(err**2)) < 2e-3 * rms_i
    unfitted = predict_currents(robot, log)  # no friction, the sidecar's kt: far off
    assert np.sqrt(np.mean((unfitted[inner] - i[inner]) ** 2)) > 0.1 * np.sqrt(np.mean(i**2))


def test_the_sidecar_keeps_gear_ratio_efficiency_and_back_emf(robot, tmp_path):
    ident = identify_drives(robot, log_from_arrays(*synthetic(robot), robot.joint_names, name="L"))
    path = tmp_path / "out.toml"
    path.write_text(sidecar_text(robot, ident), encoding="utf-8")
    side = load_sidecar(path)
    again = load_robot("ur5", drives=path)
    for n in robot.joint_names:
        old, new = robot.drives[n], again.drives[n]
        assert new.gear_ratio == old.gear_ratio and new.efficiency == old.efficiency
        assert new.torque_constant == pytest.approx(ident.fits[n].torque_constant, rel=1e-12)
        assert new.torque_constant != pytest.approx(old.torque_constant, rel=1e-3)
        assert new.kv == pytest.approx(old.kv)  # the log does not measure the back-EMF
        assert side.sources[n]["torque_constant"].startswith("identified from L (")
        assert "RMS residual" in side.sources[n]["torque_constant"]
        assert new.viscous_friction == pytest.approx(ident.fits[n].viscous_friction)
        assert new.coulomb_friction == pytest.approx(ident.fits[n].coulomb_friction)
        assert side.sources[n]["coulomb_friction"] == side.sources[n]["torque_constant"]


def test_only_the_joints_asked_for_are_identified(robot):
    t, q, v, i = synthetic(robot)
    ident = identify_drives(
        robot, log_from_arrays(t, q, v, i, robot.joint_names), joints=["elbow_joint"]
    )
    assert list(ident.fits) == ["elbow_joint"]
    drives = ident.drives(robot)
    assert drives["shoulder_pan_joint"] == robot.drives["shoulder_pan_joint"]
    assert drives["elbow_joint"] != robot.drives["elbow_joint"]


# --------------------------------------------------------------------------
# bad logs: one clear error each


def test_missing_columns_are_named(robot, tmp_path):
    path = write_generic(tmp_path / "g.csv", robot, *synthetic(robot), drop="i_elbow_joint")
    with pytest.raises(LogError, match=r"missing column\(s\) i_elbow_joint"):
        read_log(path, robot)
    bare = tmp_path / "bare.csv"
    bare.write_text("\n".join(path.read_text().splitlines()[1:]) + "\n")
    with pytest.raises(LogError, match="the first line is numbers, not a header"):
        read_log(bare, robot)
    rt = tmp_path / "r.csv"
    rt.write_text("timestamp actual_q_0\n0 1\n", encoding="utf-8")
    with pytest.raises(LogError, match=r"missing column\(s\) actual_q_1, .*UR RTDE"):
        read_log(rt, robot)


def test_time_must_increase(robot):
    t, q, v, i = synthetic(robot)
    t = t.copy()
    t[100] = t[99]
    with pytest.raises(LogError, match="time is not strictly increasing at sample 100"):
        log_from_arrays(t, q, v, i, robot.joint_names)


def test_nan_is_named_with_joint_and_sample(robot, tmp_path):
    t, q, v, i = synthetic(robot)
    i = i.copy()
    i[7, 2] = np.nan
    path = write_generic(tmp_path / "g.csv", robot, t, q, v, i)
    with pytest.raises(
        LogError, match="current of joint 'elbow_joint' is NaN or infinite in sample 7"
    ):
        read_log(path, robot)


def test_arrays_of_the_wrong_shape_or_kind(robot):
    t, q, v, i = synthetic(robot)
    with pytest.raises(LogError, match=r"current must have shape \(2000, 6\), got \(2000, 5\)"):
        log_from_arrays(t, q, v, i[:, :5], robot.joint_names)
    with pytest.raises(LogError, match="q must be an array of numbers"):
        log_from_arrays(t, [["a"] * 6] * len(t), v, i, robot.joint_names)


def test_too_few_samples(robot):
    t, q, v, i = synthetic(robot)
    with pytest.raises(LogError, match=r"too few samples \(10\)"):
        log_from_arrays(t[:10], q[:10], v[:10], i[:10], robot.joint_names)


def test_a_joint_that_never_moves_is_named(robot):
    log = log_from_arrays(*synthetic(robot, still=("wrist_2_joint",)), robot.joint_names)
    with pytest.raises(LogError, match="joint 'wrist_2_joint' never moves"):
        identify_drives(robot, log)
    ok = identify_drives(robot, log, joints=[n for n in robot.joint_names if n != "wrist_2_joint"])
    assert "wrist_2_joint" not in ok.fits


def test_a_short_row_and_a_word_are_named(robot, tmp_path):
    path = write_generic(tmp_path / "g.csv", robot, *synthetic(robot))
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:5] + [lines[5].rsplit(",", 1)[0]] + lines[6:]) + "\n")
    with pytest.raises(LogError, match="row 6 has 18 values, the header 19"):
        read_log(path, robot)
    path.write_text("\n".join(lines[:5] + ["x" + lines[5][1:]] + lines[6:]) + "\n")
    with pytest.raises(LogError, match="row 6: .* is not a number"):
        read_log(path, robot)


def test_a_cutoff_above_nyquist_is_refused(robot):
    log = log_from_arrays(*synthetic(robot), robot.joint_names)
    with pytest.raises(LogError, match="not below the log's Nyquist frequency 125 Hz"):
        identify_drives(robot, log, cutoff_hz=200.0)


# --------------------------------------------------------------------------
# command line


def test_cli_identify_writes_a_sidecar_and_plots(robot, tmp_path):
    log = write_rtde(tmp_path / "rtde.csv", *synthetic(robot, duration=4.0))
    out, plots = tmp_path / "out" / "ur5.toml", tmp_path / "plots"
    two = ["shoulder_lift_joint", "elbow_joint"]
    p = ptpopt(
        "identify", "ur5", str(log), "--out", str(out), "--plots", str(plots),
        "--joints", ",".join(two),
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    assert "shoulder_lift_joint" in p.stdout and "R^2" in p.stdout
    assert "weak kt" not in p.stdout  # the wrist 3 is not among the two
    again = load_robot("ur5", drives=out)
    kt = true_kt(robot)
    for j, n in enumerate(robot.joint_names):
        if n in two:
            assert again.drives[n].torque_constant == pytest.approx(kt[j], rel=TOL)
        else:
            assert again.drives[n] == robot.drives[n]
    pngs = sorted(f.name for f in plots.iterdir())
    assert pngs == sorted(f"current_{n}.png" for n in two)
    assert all((plots / f).read_bytes()[:4] == b"\x89PNG" for f in pngs)


@pytest.mark.parametrize(
    "extra, message",
    [
        (("--cutoff", "0"), "--cutoff must be a finite frequency > 0 Hz"),
        (("--min-speed", "nan"), "--min-speed must be a finite speed"),
        (("--joints", "elbow,"), "unknown joint 'elbow'"),
    ],
)
def test_cli_bad_options_are_one_line(robot, tmp_path, capsys, extra, message):
    log = write_generic(tmp_path / "g.csv", robot, *synthetic(robot, duration=2.0))
    code = main(["identify", "ur5", str(log), "--out", str(tmp_path / "o.toml"), *extra])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and message in err[0], err
    assert not (tmp_path / "o.toml").exists()


def test_cli_bad_log_is_one_line_exit_2(robot, tmp_path):
    t, q, v, i = synthetic(robot, duration=2.0)
    log = write_generic(tmp_path / "g.csv", robot, t[::-1].copy(), q, v, i)
    p = ptpopt("identify", "ur5", str(log), "--out", str(tmp_path / "o.toml"))
    line = one_error_line(p)
    assert "time is not strictly increasing at sample 1" in line
    assert not (tmp_path / "o.toml").exists()


def test_validate_script_compares_the_model_and_the_log_target(robot, tmp_path, capsys):
    """dev/quality/validate_currents.py: with the true drives, our error is the 1 % noise."""
    import importlib.util

    script = Path(__file__).resolve().parents[2] / "dev" / "quality" / "validate_currents.py"
    spec = importlib.util.spec_from_file_location("validate_currents", script)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    t, q, v, i = synthetic(robot, noise=0.01, duration=4.0)
    log = write_generic(tmp_path / "g.csv", robot, t, q, v, i)
    with open(log) as f:  # a target-current column per joint: the measured current + 0.5 A
        lines = f.read().splitlines()
    extra = ",".join(f"i_target_{n}" for n in robot.joint_names)
    rows = [f"{ln},{','.join(f'{x + 0.5:.9g}' for x in i[k])}" for k, ln in enumerate(lines[1:])]
    log.write_text("\n".join([f"{lines[0]},{extra}", *rows]) + "\n")
    ident = identify_drives(robot, log_from_arrays(t, q, v, i, robot.joint_names))
    drives = tmp_path / "true.toml"
    drives.write_text(sidecar_text(robot, ident), encoding="utf-8")
    assert mod.main(["ur5", str(log), "--drives", str(drives), "--work"]) == 0
    out = capsys.readouterr().out.splitlines()
    table: dict[str, list[str]] = {}  # the first table (the work table follows)
    for ln in out:
        if ln.split()[:1] and ln.split()[0] in robot.drives:
            table.setdefault(ln.split()[0], ln.split())
    for n in robot.joint_names:
        row = [float(x) for x in table[n][1:]]
        rms_i, ours_moving, target_all = row[0], row[2], row[3]
        assert ours_moving < 0.015 * rms_i, (n, row)
        assert target_all == pytest.approx(0.5, rel=1e-6)
    assert any(ln.startswith("total") for ln in out)
    assert mod.main(["ur5", str(tmp_path / "missing.csv")]) == 2
    assert "log not found" in capsys.readouterr().err


def test_cli_names_the_joints_with_a_weak_kt(robot, tmp_path, capsys):
    log = write_generic(tmp_path / "g.csv", robot, *synthetic(robot, duration=4.0))
    assert main(["identify", "ur5", str(log), "--out", str(tmp_path / "o.toml")]) == 0
    out = capsys.readouterr().out
    assert "weak kt (wrist_3_joint):" in out
    assert [ln for ln in out.splitlines() if ln.endswith("(weak kt)")][0].startswith("wrist_3")
    side = load_sidecar(tmp_path / "o.toml")
    assert side.sources["wrist_3_joint"]["torque_constant"].startswith("identified from")
