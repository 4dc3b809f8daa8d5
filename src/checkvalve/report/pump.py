"""Figures of the calibrated pump: pressures and valve flows over a revolution, prediction histograms,
uncertainty budgets. They read simulation results and the propagation's JSON, never solve anything."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from checkvalve.report.figures import pyplot

__all__ = ["plot_pressures", "plot_valve_flows", "plot_prediction_histograms", "plot_budgets"]

_MPA, _LPM = 1e-6, 6e4  # Pa -> MPa, m^3/s -> L/min


def _per_condition(nominal: dict, path, ylabel: str, draw) -> Path:
    """One panel per condition over crank angle; ``draw(ax, angle, result)`` fills a panel."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(nominal), figsize=(5 * len(nominal), 3.8), squeeze=False, sharey=True)
    for ax, r in zip(axes[0], nominal.values(), strict=True):
        draw(ax, 360.0 * r.revolution.tau, r)
        ax.set_xlabel("crank angle [deg after TDC]")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel(ylabel)
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_pressures(nominal: dict, path: str | Path) -> Path:
    """Cylinder and load pressure over one periodic revolution, one panel per condition."""

    def draw(ax, a, r):
        ax.plot(a, r.state("P_cyl") * _MPA, label="cylinder $P_{cyl}$")
        ax.plot(a, r.state("P_load") * _MPA, label="load line $P_{load}$")
        ax.set_title(f"{r.condition.name} ({r.condition.speed_rpm:.0f} rpm)")

    return _per_condition(nominal, path, "pressure [MPa]", draw)


def plot_valve_flows(nominal: dict, path: str | Path) -> Path:
    """Inlet and delivery valve flows over a revolution with the backflow (negative flow) shaded, as in
    the paper's Figure 15; one panel per condition."""

    def draw(ax, a, r):
        for valve, color in (("inlet", "tab:blue"), ("delivery", "tab:orange")):
            q = r.output(f"{valve}_Q") * _LPM
            ax.plot(a, q, color=color, label=f"{valve} valve")
            ax.fill_between(a, q, 0.0, where=q < 0, color=color, alpha=0.35, lw=0)
        ax.axhline(0.0, color="0.3", lw=0.8)
        ax.set_title(f"{r.condition.name}: shaded = backflow")

    return _per_condition(nominal, path, "flow [L/min]", draw)


def plot_prediction_histograms(predictions: dict, path: str | Path) -> Path:
    """Monte Carlo histogram of every prediction at every condition, with the nominal value and the Monte
    Carlo and GUM 95 % intervals."""
    plt = pyplot()
    conds = list(predictions["conditions"])
    names = list(predictions["conditions"][conds[0]]["predictions"])
    fig, axes = plt.subplots(len(names), len(conds), figsize=(4.2 * len(conds), 2.3 * len(names)), squeeze=False)
    for j, c in enumerate(conds):
        for i, n in enumerate(names):
            ax = axes[i][j]
            p = predictions["conditions"][c]["predictions"].get(n)
            if not p or not p.get("values"):
                ax.set_axis_off()
                continue
            ax.hist(p["values"], bins=25, color="0.75")
            ax.axvline(p["nominal"], color="k", lw=1.2, label="nominal")
            for x in p["monte_carlo"]["ci95"]:
                ax.axvline(x, color="tab:red", ls="--", lw=1)
            for x in p["gum"]["ci95"]:
                ax.axvline(x, color="tab:blue", ls=":", lw=1.2)
            ax.set_title(f"{c}: {p['label']}", fontsize=9)
            ax.set_xlabel(p["unit"], fontsize=8)
            ax.tick_params(labelsize=7)
    axes[0][0].plot([], [], color="tab:red", ls="--", label="Monte Carlo 95 %")
    axes[0][0].plot([], [], color="tab:blue", ls=":", label="GUM 95 %")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return Path(path)


def plot_budgets(predictions: dict, path: str | Path) -> Path:
    """Share of each calibrated group in the (GUM) variance of every prediction, one panel per condition."""
    plt = pyplot()
    conds = list(predictions["conditions"])
    fig, axes = plt.subplots(1, len(conds), figsize=(5 * len(conds), 3.6), squeeze=False, sharey=True)
    for ax, c in zip(axes[0], conds, strict=True):
        preds = predictions["conditions"][c]["predictions"]
        names = list(preds)
        groups = list(next(iter(preds.values()))["gum"]["budget_share"])
        left = np.zeros(len(names))
        for g in groups:
            share = np.array([preds[n]["gum"]["budget_share"][g] for n in names])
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
