"""Plain-file outputs: the sampled trajectories as CSV, results as JSON."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np


def write_csv(path: str | Path, robot: Any, result: Any, dt: float = 1e-3) -> None:
    """Write reference and optimal trajectories sampled every ``dt`` [s].

    Columns: ``law,t,q_<joint>...,v_<joint>...,a_<joint>...,tau_<joint>...``
    in [s], [rad], [rad/s], [rad/s^2], [N m]; ``t = 0`` and ``t = T`` are
    always included.
    """
    names = robot.joint_names
    header = ["law", "t"] + [f"{k}_{n}" for k in ("q", "v", "a", "tau") for n in names]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for label, traj in (("reference", result.reference), ("optimal", result.optimal)):
            t = traj.sample(dt)
            q, v, a = traj.at_time(t)
            tau = robot.inverse_dynamics(q, v, a)
            for k in range(len(t)):
                w.writerow(
                    [label, repr(float(t[k]))]
                    + [repr(float(x)) for x in np.concatenate([q[k], v[k], a[k], tau[k]])]
                )


def write_json(path: str | Path, payload: Any) -> None:
    """Write ``payload`` as indented JSON with a final newline."""
    Path(path).write_text(json.dumps(payload, indent=2) + "\n")
