"""PNG figures of a drive identification: measured vs predicted current per joint.

:func:`write_fit_plots` writes ``current_<joint>.png`` for each identified
joint of a :class:`ptpopt.energy.identify.Identification`: the measured
current (grey), the fitted model's current (red) and, below, the residual;
the samples the fit left out (slow, or at a log's filter edges) are shaded.
matplotlib is imported only here, with the ``Agg`` back end.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .naming import case_slug
from .plots import DPI, pyplot

if TYPE_CHECKING:
    from ..energy.identify import Identification


def write_fit_plots(directory: str | Path, ident: Identification) -> list[Path]:
    """Write one PNG per identified joint into ``directory``; the paths written."""
    plt = pyplot()
    out_dir = Path(directory)
    out_dir.mkdir(parents=True, exist_ok=True)
    names = list(ident.logs[0].joint_names)
    paths = []
    for joint, fit in ident.fits.items():
        j = names.index(joint)
        fig, (ax, axr) = plt.subplots(
            2, 1, figsize=(9, 5), sharex=True, gridspec_kw={"height_ratios": [3, 1]}
        )
        t = ident.time
        ax.plot(t, ident.current[:, j], color="0.55", lw=0.8, label="measured")
        ax.plot(t, ident.predicted[:, j], color="#d9443b", lw=1.0, label="model (fitted)")
        res = np.where(ident.used[:, j], ident.current[:, j] - ident.predicted[:, j], np.nan)
        axr.plot(t, res, color="#3b7dd8", lw=0.6)
        for a in (ax, axr):
            a.fill_between(
                t, 0, 1, where=~ident.used[:, j], color="0.9", transform=a.get_xaxis_transform(),
                label="not fitted" if a is ax else None,
            )  # fmt: skip
            a.grid(alpha=0.3)
        ax.set_ylabel("current [A]")
        axr.set_ylabel("residual [A]")
        axr.set_xlabel("time [s]" + (" (logs one after another)" if len(ident.logs) > 1 else ""))
        ax.set_title(
            f"{joint}: kt {fit.torque_constant:.4g} N m/A, b {fit.viscous_friction:.3g} N m s/rad, "
            f"c {fit.coulomb_friction:.3g} N m; RMS {fit.rms_residual:.3g} A, R² {fit.r2:.4f}",
            fontsize=9,
        )
        ax.legend(loc="upper right", fontsize=8)
        fig.tight_layout()
        path = out_dir / f"current_{case_slug(joint, j)}.png"
        fig.savefig(path, dpi=DPI)
        plt.close(fig)
        paths.append(path)
    return paths
