"""Figures of a discharge-coefficient calibration (reads a :class:`~checkvalve.estimation.cd.CdFit`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from checkvalve.estimation.cd import CdFit, opening_groups, wu_model
from checkvalve.physics.orifice import wu_discharge_coefficient
from checkvalve.report.figures import pyplot

__all__ = ["plot_cd_fit", "plot_cd_residuals", "EQ28"]

#: the paper's correlation, drawn for comparison
EQ28 = (0.7864, -0.8738, 0.1058, 0.9505)


def plot_cd_fit(result: CdFit, path: str | Path) -> Path:
    """Cd against Re: points by opening, the fit with 95 % confidence and prediction bands, Eq. 28."""
    plt = pyplot()
    lo, hi = result.reynolds_range
    re = np.linspace(0.0, hi * 1.15, 300)
    pred = result.fit.predict(re, 0.95)
    # prediction band in Cd units: the weighted residual variance times a typical sigma^2 would mix
    # scales, so the band uses the median Cd standard deviation of the data
    sigma_new = np.median(result.cd_sigma) * np.sqrt(result.chi2_reduced if not result.fit.absolute_sigma else 1.0)
    band = result.fit.predict(re, 0.95, sigma_new=sigma_new)["prediction"]
    fig, ax = plt.subplots(figsize=(7.5, 5))
    ax.fill_between(re, band[0], band[1], color="0.88", label="95 % prediction band")
    ax.fill_between(
        re, pred["confidence"][0], pred["confidence"][1], color="tab:blue", alpha=0.3, label="95 % confidence band"
    )
    ax.plot(re, pred["y"], color="tab:blue", lw=2, label="fit (Eq. 27)")
    ax.plot(re, wu_discharge_coefficient(re, *EQ28), "k--", lw=1.2, label="paper Eq. 28")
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
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_cd_residuals(result: CdFit, path: str | Path) -> Path:
    """Normalised residuals ``(Cd - fit) / sigma`` against Re, by opening."""
    plt = pyplot()
    z = (result.cd - wu_model(result.reynolds, result.fit.values)) / result.cd_sigma
    fig, ax = plt.subplots(figsize=(7.5, 3.5))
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
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
