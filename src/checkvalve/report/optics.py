"""Figures of the optics calibrations: LTS calibration lines and residuals, uncertainty budgets."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from checkvalve.estimation.optics import LtsResult
from checkvalve.report.figures import pyplot
from checkvalve.uncertainty import UncertainValue

__all__ = ["plot_lts_calibration", "plot_budgets"]


def plot_lts_calibration(results: list[LtsResult], path: str | Path) -> Path:
    """Per manifold: actual displacement against voltage with the fitted line, and the residuals [um].

    Parameters
    ----------
    results : list of LtsResult
        The LTS calibrations, one column of the figure each (displacements [m], voltages [V]).
    path : str or Path
        Where to save the figure (PNG, 110 dpi).

    Returns
    -------
    Path
        ``path``, the calibration figure.
    """
    plt = pyplot()
    fig, axes = plt.subplots(2, len(results), figsize=(5.5 * len(results), 6.5), squeeze=False, sharex="col")
    for j, r in enumerate(results):
        V = r.voltages
        line = r.intercept + r.scale_factor * V
        ax, res = axes[0, j], axes[1, j]
        ax.plot(V, r.displacements * 1e3, "o", label="Eqs. 32-40")
        ax.plot(V, line * 1e3, "-", label=f"C_act = {r.scale_factor * 1e3:.4f} mm/V")
        ax.set_title(f"{r.manifold.name} manifold (oil gap {r.oil_gap * 1e3:.2f} mm)")
        ax.set_ylabel("actual displacement x_act [mm]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        res.plot(V, (r.displacements - line) * 1e6, "o-")
        res.axhline(0, color="k", lw=0.8)
        res.set_xlabel("sensor voltage change dV [V]")
        res.set_ylabel("deviation from the line [um]")
        res.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_budgets(budgets: dict[str, list[UncertainValue]], path: str | Path, title: str) -> Path:
    """One panel per quantity: each input's share by method (variance share for GUM and Monte Carlo,
    share of the bound for Eq. 31).

    Parameters
    ----------
    budgets : dict of str to list of UncertainValue
        By quantity, its evaluation by each method (each with a ``budget`` of input shares); inputs with a
        share below 1e-4 for every method are left out.
    path : str or Path
        The PNG file to write (110 dpi).
    title : str
        The figure's title.

    Returns
    -------
    Path
        ``path``, as a :class:`~pathlib.Path`.
    """
    plt = pyplot()
    n = len(budgets)
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.8), squeeze=False)
    for ax, (name, results) in zip(axes[0], budgets.items(), strict=True):
        shares = [{e.name: float(e.share) for e in r.budget} for r in results]
        inputs = [e.name for e in results[0].budget if max(s[e.name] for s in shares) > 1e-4]  # drop exact inputs
        width = 0.8 / len(results)
        pos = np.arange(len(inputs))
        for k, (r, s) in enumerate(zip(results, shares, strict=True)):
            ax.bar(pos + k * width, [100 * s[i] for i in inputs], width, label=r.method)
        ax.set_xticks(pos + width * (len(results) - 1) / 2, inputs)
        ax.set_ylabel("share [%]")
        ax.set_title(name)
        ax.grid(alpha=0.3, axis="y")
        ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
