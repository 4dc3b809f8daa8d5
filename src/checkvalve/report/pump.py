"""Figures of the calibrated pump: pressures and valve flows over a revolution, prediction histograms,
uncertainty budgets. They read simulation results and the propagation
(:class:`checkvalve.workflow.prediction_records.Propagation`), never solve anything.

A function that returns a :class:`matplotlib.figure.Figure` draws a new one, not managed by pyplot
(nothing to close)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from checkvalve.report.figures import pyplot

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["revolution_figure", "plot_prediction_histograms", "plot_budgets"]

_MPA, _LPM = 1e-6, 6e4  # Pa -> MPa, m^3/s -> L/min


def _draw_pressures(ax, a, r) -> None:
    ax.plot(a, r.state("P_cyl") * _MPA, label="cylinder $P_{cyl}$")
    ax.plot(a, r.state("P_load") * _MPA, label="load line $P_{load}$")
    ax.set_title(f"{r.condition.name} ({r.condition.speed_rpm:.0f} rpm)")


def _draw_flows(ax, a, r) -> None:
    for valve, color in (("inlet", "tab:blue"), ("delivery", "tab:orange")):
        q = r.output(f"{valve}_Q") * _LPM
        ax.plot(a, q, color=color, label=f"{valve} valve")
        ax.fill_between(a, q, 0.0, where=q < 0, color=color, alpha=0.35, lw=0)
    ax.axhline(0.0, color="0.3", lw=0.8)
    ax.set_title(f"{r.condition.name}: shaded = backflow")


#: the panels of :func:`revolution_figure`: name -> (y label, ``draw(ax, crank angle [deg], result)``)
_PANELS = {"pressures": ("pressure [MPa]", _draw_pressures), "flows": ("flow [L/min]", _draw_flows)}


def revolution_figure(nominal, panels: Sequence[str] = ("pressures", "flows")) -> Figure:
    """Quantities over one periodic revolution: one column per condition, one row per panel.

    Parameters
    ----------
    nominal : SimulationResult or mapping of str to SimulationResult
        A cyclic steady state, or several by condition name.
    panels : sequence of str, optional
        ``"pressures"`` (cylinder and load pressure [MPa]) and / or ``"flows"`` (inlet and delivery valve
        flows [L/min], the backflow shaded as in the paper's Figure 15).

    Returns
    -------
    matplotlib.figure.Figure
        One column per condition and one row per panel, rows sharing the y axis.
    """
    from matplotlib.figure import Figure

    if not isinstance(nominal, Mapping):
        nominal = {nominal.condition.name: nominal}
    fig = Figure(figsize=(5 * len(nominal), 3.8 * len(panels)))
    axes = fig.subplots(len(panels), len(nominal), squeeze=False, sharey="row")
    for row, panel in zip(axes, panels, strict=True):
        ylabel, draw = _PANELS[panel]
        for ax, r in zip(row, nominal.values(), strict=True):
            draw(ax, 360.0 * r.revolution.tau, r)
            ax.set_xlabel("crank angle [deg after TDC]")
            ax.grid(alpha=0.3)
        row[0].set_ylabel(ylabel)
        row[0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_prediction_histograms(predictions, path: str | Path) -> Path:
    """Monte Carlo histogram of every prediction at every condition, with the nominal value and the Monte
    Carlo and GUM 95 % intervals.

    Parameters
    ----------
    predictions : Propagation
        The propagation (:class:`checkvalve.workflow.prediction_records.Propagation`): one column per condition,
        one row per prediction, each in its own unit.
    path : str or Path
        The PNG file to write (100 dpi).

    Returns
    -------
    Path
        The file written, ``path``.
    """
    plt = pyplot()
    conds = list(predictions.conditions)
    names = list(predictions.conditions[conds[0]].predictions)
    fig, axes = plt.subplots(len(names), len(conds), figsize=(4.2 * len(conds), 2.3 * len(names)), squeeze=False)
    for j, c in enumerate(conds):
        for i, n in enumerate(names):
            ax = axes[i][j]
            p = predictions.conditions[c].predictions.get(n)
            if not p or not p.values:
                ax.set_axis_off()
                continue
            ax.hist(p.values, bins=25, color="0.75")
            ax.axvline(p.nominal, color="k", lw=1.2, label="nominal")
            for x in p.monte_carlo.ci95:
                ax.axvline(x, color="tab:red", ls="--", lw=1)
            for x in p.gum.ci95:
                ax.axvline(x, color="tab:blue", ls=":", lw=1.2)
            ax.set_title(f"{c}: {p.label}", fontsize=9)
            ax.set_xlabel(p.unit, fontsize=8)
            ax.tick_params(labelsize=7)
    axes[0][0].plot([], [], color="tab:red", ls="--", label="Monte Carlo 95 %")
    axes[0][0].plot([], [], color="tab:blue", ls=":", label="GUM 95 %")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Path(path)


def plot_budgets(predictions, path: str | Path) -> Path:
    """Share of each calibrated group in the (GUM) variance of every prediction, one panel per condition.

    Parameters
    ----------
    predictions : Propagation
        The propagation, with each prediction's GUM ``budget_share`` by group.
    path : str or Path
        Where to save the stacked-bar figure (PNG).

    Returns
    -------
    Path
        ``path``, the budget figure.
    """
    plt = pyplot()
    conds = list(predictions.conditions)
    fig, axes = plt.subplots(1, len(conds), figsize=(5 * len(conds), 3.6), squeeze=False, sharey=True)
    for ax, c in zip(axes[0], conds, strict=True):
        preds = predictions.conditions[c].predictions
        names = list(preds)
        groups = list(next(iter(preds.values())).gum.budget_share)
        left = np.zeros(len(names))
        for g in groups:
            share = np.array([preds[n].gum.budget_share[g] for n in names])
            ax.barh(names, 100 * share, left=100 * left, label=g)
            left += share
        ax.set_xlim(0, 100)
        ax.set_xlabel("share of the variance [%]")
        ax.set_title(c)
    axes[0][0].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Path(path)
