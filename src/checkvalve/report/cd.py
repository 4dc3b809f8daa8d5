"""Figures of a discharge-coefficient calibration (reads a :class:`~checkvalve.estimation.cd.CdFit`).

Each function draws a new :class:`matplotlib.figure.Figure`, not managed by pyplot (nothing to close).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from checkvalve.estimation.cd import CdFit, eq28_coefficients, opening_groups, wu_model
from checkvalve.physics.orifice import wu_discharge_coefficient

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["cd_fit_figure", "cd_residuals_figure"]


def cd_fit_figure(result: CdFit) -> Figure:
    """Cd against Re: points by opening, the fit with 95 % confidence and prediction bands, Eq. 28.

    Parameters
    ----------
    result : CdFit
        The calibration whose points, fit and bands are drawn.

    Returns
    -------
    matplotlib.figure.Figure
        One axis: Cd over Re with the bands, the paper's curve and the data range.
    """
    from matplotlib.figure import Figure

    lo, hi = result.reynolds_range
    re = np.linspace(0.0, hi * 1.15, 300)
    pred = result.fit.predict(re, 0.95)
    # prediction band in Cd units: the weighted residual variance times a typical sigma^2 would mix
    # scales, so the band uses the median Cd standard deviation of the data
    sigma_new = np.median(result.cd_sigma) * np.sqrt(result.chi2_reduced if not result.fit.absolute_sigma else 1.0)
    band = result.fit.predict(re, 0.95, sigma_new=sigma_new)["prediction"]
    fig = Figure(figsize=(7.5, 5))
    ax = fig.subplots()
    ax.fill_between(re, band[0], band[1], color="0.88", label="95 % prediction band")
    ax.fill_between(
        re, pred["confidence"][0], pred["confidence"][1], color="tab:blue", alpha=0.3, label="95 % confidence band"
    )
    ax.plot(re, pred["y"], color="tab:blue", lw=2, label="fit (Eq. 27)")
    ax.plot(re, wu_discharge_coefficient(re, *eq28_coefficients()), "k--", lw=1.2, label="paper Eq. 28")
    for g in opening_groups(result.opening):
        ax.errorbar(
            result.reynolds[g],
            result.cd[g],
            yerr=result.cd_sigma[g],
            fmt="o",
            ms=4,
            capsize=2,
            label=f"x = {result.opening[g[0]] * 1e3:.2f} mm",
        )
    ax.axvspan(lo, hi, color="tab:green", alpha=0.06, label=f"data range Re {lo:.1f}-{hi:.1f}")
    ax.axvline(lo, color="tab:green", lw=0.8)
    ax.axvline(hi, color="tab:green", lw=0.8)
    ax.set_xlabel("Reynolds number Re [-] (Eq. 26)")
    ax.set_ylabel("discharge coefficient Cd [-] (Eq. 25)")
    ax.set_xlim(0, hi * 1.15)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("Discharge coefficient calibration")
    fig.tight_layout()
    return fig


def cd_residuals_figure(result: CdFit) -> Figure:
    """Normalised residuals ``(Cd - fit) / sigma`` against Re, by opening.

    Parameters
    ----------
    result : CdFit
        The calibration whose normalised residuals are drawn.

    Returns
    -------
    matplotlib.figure.Figure
        One axis of normalised residuals with the +-2 sigma lines.
    """
    from matplotlib.figure import Figure

    z = (result.cd - wu_model(result.reynolds, result.fit.values)) / result.cd_sigma
    fig = Figure(figsize=(7.5, 3.5))
    ax = fig.subplots()
    for g in opening_groups(result.opening):
        ax.plot(result.reynolds[g], z[g], "o", ms=4, label=f"x = {result.opening[g[0]] * 1e3:.2f} mm")
    ax.axhline(0, color="k", lw=0.8)
    for k in (-2, 2):
        ax.axhline(k, color="0.6", lw=0.8, ls=":")
    ax.set_xlabel("Reynolds number Re [-]")
    ax.set_ylabel("(Cd - fit) / sigma [-]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=4)
    fig.tight_layout()
    return fig
