"""Figure of a contact design (reads a :class:`~checkvalve.design.contact_result.ContactDesign`).

Draws a new :class:`matplotlib.figure.Figure`, not managed by pyplot (nothing to close).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from checkvalve.design.contact_result import ContactDesign

__all__ = ["design_contact_figure"]


def design_contact_figure(result: ContactDesign) -> Figure:
    """One revolution's information per candidate, and the predicted errors of the plan and the paper's conditions.

    Parameters
    ----------
    result : ContactDesign
        The design whose candidates and predictions are drawn.

    Returns
    -------
    matplotlib.figure.Figure
        Left: per candidate (the paper's conditions last) and free parameter, ``1 / sqrt(F_jj)``, the
        standard error one revolution alone would give without correlations [decades, log axis; none
        drawn without information], the planned revolutions above. Right: per parameter the profile
        standard error (own prior left out) under the plan and under the paper's conditions, with the
        largest error that is still ``identifiable`` (the nearer search bound over z, and for a
        stiffness ``1 / (z ln 10)``).
    """
    from matplotlib.figure import Figure

    cands = (*result.candidates, *result.paper_conditions)
    free = result.free
    fig = Figure(figsize=(13, 5))
    ax1, ax2 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [2.2, 1]})
    width = 0.8 / len(free)
    x = np.arange(len(cands))
    for j, name in enumerate(free):
        diag = np.array([c.information_diagonal[j] for c in cands])
        se = np.where(diag > 0, 1.0 / np.sqrt(np.maximum(diag, 1e-300)), np.nan)
        offset = (j - (len(free) - 1) / 2) * width
        bars = ax1.bar(x + offset, se, width, label=name)
        for i in np.flatnonzero(np.isnan(se)):  # no information: a mark on the axis instead of a bar
            mark = {"marker": "x", "ms": 5, "color": bars.patches[0].get_facecolor(), "clip_on": False}
            ax1.plot(x[i] + offset, 0.0, transform=ax1.get_xaxis_transform(), **mark)
    ax1.set_yscale("log")
    top = ax1.get_ylim()[1]
    for i, c in enumerate(cands):
        n = c.planned_revolutions if i < len(result.candidates) else result.paper_plan.get(c.name, 0)
        if n:
            color = "tab:red" if i < len(result.candidates) else "0.4"
            ax1.annotate(f"{n} rev", (i, top), ha="center", va="top", fontsize=8, color=color)
    ax1.set_yscale("log")
    labels = [c.name + ("" if c.status == "ok" else " (!)") for c in cands]
    ax1.set_xticks(x, labels, rotation=35, ha="right", fontsize=7)
    ax1.axvline(len(result.candidates) - 0.5, color="k", lw=0.8, ls=":")
    ax1.set_ylabel("se of one revolution alone [decades] (x: no information)")
    ax1.set_title(f"{result.valve} valve: information of one revolution (planned revolutions in red)")
    ax1.legend(fontsize=8)
    ax1.grid(alpha=0.3, axis="y", which="both")
    z = math.sqrt(2.0) * _erfinv(result.level)
    xp = np.arange(len(free))
    for k, (attr, color, label) in enumerate(
        (("profile_se_plan_decades", "tab:red", "plan"), ("profile_se_paper_decades", "0.45", "paper's conditions"))
    ):
        vals = [getattr(result.prediction(n), attr) for n in free]
        shown = [v if v is not None else 10.0 for v in vals]
        ax2.bar(xp + (k - 0.5) * 0.38, shown, 0.38, color=color, label=label + " (10: no information)")
    for j, n in enumerate(free):
        p = result.prediction(n)
        if not (p.value > 0 and p.bounds[0] > 0):  # a linear parameter (offset, delay): no line
            continue
        theta = math.log10(p.value)
        room = min(theta - math.log10(p.bounds[0]), math.log10(p.bounds[1]) - theta) / z
        if n.startswith("k_"):
            room = min(room, 1.0 / (z * math.log(10.0)))
        ax2.plot([j - 0.45, j + 0.45], [room, room], color="k", lw=1.5)
    ax2.plot([], [], color="k", lw=1.5, label="largest se still identifiable")
    ax2.set_yscale("log")
    ax2.set_xticks(xp, free)
    ax2.set_ylabel("predicted profile se [decades]")
    ax2.set_title(f"{result.revolutions} revolutions: D-ratio plan / paper {result.d_ratio:.3g}")
    ax2.legend(fontsize=8, loc="upper left")
    ax2.grid(alpha=0.3, axis="y", which="both")
    fig.tight_layout()
    return fig


def _erfinv(level: float) -> float:
    """``erfinv(level)``: the two-sided normal quantile over sqrt(2) (1.96 / sqrt(2) at 95 %)."""
    from scipy.special import erfinv

    return float(erfinv(level))
