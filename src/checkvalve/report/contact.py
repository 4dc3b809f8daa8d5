"""Figures of a contact fit: measured against fitted positions, residuals, profile likelihoods.

Each function draws a new :class:`matplotlib.figure.Figure`, not managed by pyplot (nothing to close).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from checkvalve.estimation.contact import FREE_PARAMETERS, ContactFit

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "contact_positions_figure",
    "contact_residuals_figure",
    "profiles_figure",
]

_ZOOM_DEG = 25.0


def _first_revolution(e):
    """Indices of the first revolution of an experiment (by crank angle wrapping)."""
    wraps = np.nonzero(np.diff(e.angle_deg) < -180)[0]
    return np.arange(0, wraps[0] + 1) if wraps.size else np.arange(e.angle_deg.size)


def contact_positions_figure(fit: ContactFit) -> Figure:
    """Per experiment: the first revolution over crank angle, and zooms on the start (closing) and the
    end (the rise before opening) of its first seat window. Fitted samples are the windows of firm contact.

    Parameters
    ----------
    fit : ContactFit
        The fit whose experiments and fitted positions are drawn.

    Returns
    -------
    matplotlib.figure.Figure
        One row of three panels per experiment: the revolution and the two zooms.
    """
    from matplotlib.figure import Figure

    n = len(fit.experiments)
    fig = Figure(figsize=(14, 3.6 * n))
    axes = fig.subplots(n, 3, squeeze=False, gridspec_kw={"width_ratios": [2, 1, 1]})
    for row, (e, model) in enumerate(zip(fit.experiments, fit.fitted_positions, strict=True)):
        rev = _first_revolution(e)
        seat = [w for w in e.windows if w.contact in ("seat", "switched") and w.start <= rev[-1]]
        for col, ax in enumerate(axes[row]):
            ax.plot(e.angle_deg[rev], e.position[rev] * 1e3, ".", ms=2, color="0.5", label="measured")
            ax.plot(e.angle_deg[rev], model[rev] * 1e3, "-", color="tab:red", lw=1.4, label="fitted (windows)")
            ax.set_xlabel("crank angle [deg after TDC]")
            ax.grid(alpha=0.3)
            if col == 0:
                ax.set_ylabel(f"{fit.valve} position [mm]")
                ax.set_title(Path(e.source).name)
                ax.legend(fontsize=8, loc="upper right")
            elif seat:
                w = seat[0]
                centre = e.angle_deg[w.start] if col == 1 else e.angle_deg[min(w.stop, rev[-1])]
                ax.set_xlim(centre - _ZOOM_DEG, centre + _ZOOM_DEG)
                inside = np.abs(e.angle_deg[rev] - centre) < _ZOOM_DEG
                if inside.any():
                    lo, hi = np.min(e.position[rev][inside]), np.max(e.position[rev][inside])
                    pad = 0.1 * (hi - lo) + 5e-6
                    ax.set_ylim((lo - pad) * 1e3, (hi + pad) * 1e3)
                ax.set_title("closing: window start" if col == 1 else "before opening: window end")
    fig.tight_layout()
    return fig


def contact_residuals_figure(fit: ContactFit) -> Figure:
    """Measured minus fitted position [um] over crank angle, at the fitted samples.

    Parameters
    ----------
    fit : ContactFit
        The fit whose residuals at the fitted samples are drawn.

    Returns
    -------
    matplotlib.figure.Figure
        One axis with the residuals of every experiment and their rms in the title.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 3.5))
    ax = fig.subplots()
    for e, model in zip(fit.experiments, fit.fitted_positions, strict=True):
        ok = np.isfinite(model)
        ax.plot(e.angle_deg[ok], (e.position[ok] - model[ok]) * 1e6, ".", ms=2, label=Path(e.source).name)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xlabel("crank angle [deg after TDC]")
    ax.set_ylabel("residual [um]")
    ax.set_title(f"{fit.valve} valve: residuals, rms {fit.record.rms_residual_um:.2f} um")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def profiles_figure(fit: ContactFit) -> Figure:
    """The profile likelihood of each free parameter (delta chi-square), with the 95 % threshold.

    Parameters
    ----------
    fit : ContactFit
        The fit whose profile likelihoods are drawn.

    Returns
    -------
    matplotlib.figure.Figure
        One panel per profiled parameter, titled with its identifiability.
    """
    from matplotlib.figure import Figure

    params = [p for p in fit.parameters if p.profile]
    fig = Figure(figsize=(3.8 * max(len(params), 1), 3.4))
    axes = fig.subplots(1, max(len(params), 1), squeeze=False)
    from scipy import stats

    threshold = float(stats.chi2.ppf(fit.settings.level, 1)) * max(1.0, fit.chi2_reduced)
    for ax, p in zip(axes[0], params, strict=False):
        v, d = np.array(p.profile).T
        ax.plot(v, d, "o-", ms=3)
        ax.axhline(threshold, color="tab:red", ls="--", lw=1, label="95 % threshold")
        ax.axvline(p.value, color="0.5", lw=0.8)
        if FREE_PARAMETERS[p.name].scale == "log" and np.max(v) > 3 * np.min(v):
            ax.set_xscale("log")
        else:
            ax.ticklabel_format(axis="x", style="sci", scilimits=(-3, 4))
        ax.set_xlabel(f"{p.name} [{p.unit}]")
        ax.set_ylabel("delta chi-square")
        ax.set_ylim(bottom=-0.2, top=max(2.0 * threshold, min(float(np.max(d)), 10 * threshold)))
        ax.set_title(p.identifiability.replace("_", " "), fontsize=10)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig
