"""Figure of a flow-bench design (reads a :class:`~checkvalve.design.cd_result.CdDesign`).

Draws a new :class:`matplotlib.figure.Figure`, not managed by pyplot (nothing to close).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from checkvalve.design.cd_result import CdDesign

__all__ = ["design_cd_figure"]


def design_cd_figure(result: CdDesign) -> Figure:
    """Current and planned runs in (Re, opening), and the predicted Cd band of each over Re.

    Parameters
    ----------
    result : CdDesign
        The design whose runs and predicted bands are drawn.

    Returns
    -------
    matplotlib.figure.Figure
        Left: runs by Reynolds number (log axis) and opening [mm], marker area by the number of
        planned runs. Right: the predicted Cd's +-2 sd band (absolute sigma) about the estimate (Eq. 27
        at the current coefficients; a band of width 1e-3 would not show on Cd's own scale) for the
        current bench and for the plan; the pump's Reynolds range shaded on both.
    """
    from matplotlib.figure import Figure

    rng = result.reynolds
    re_cur = result.bench_reynolds
    used = result.exact.counts > 0
    re_all = np.concatenate([re_cur, result.candidate_reynolds[used], [rng.low, rng.high]])
    lo = max(float(np.min(re_all[re_all > 0])) / 1.5, 1e-3 * float(np.max(re_all)))
    hi = float(np.max(re_all)) * 1.3
    fig = Figure(figsize=(12, 5))
    ax1, ax2 = fig.subplots(1, 2)
    for ax in (ax1, ax2):
        ax.axvspan(max(rng.low, lo), rng.high, color="tab:green", alpha=0.08)
        ax.set_xscale("log")
        ax.set_xlim(lo, hi)
        ax.grid(alpha=0.3, which="both")
        ax.set_xlabel("Reynolds number Re [-] (Eq. 26)")
    ax1.scatter(
        re_cur, result.bench.opening * 1e3, s=18, color="0.45", marker="o", label=f"current ({len(re_cur)} runs)"
    )
    counts = result.exact.counts[used]
    ax1.scatter(
        result.candidate_reynolds[used],
        result.candidate_opening[used] * 1e3,
        s=20 + 8 * counts,
        facecolors="none",
        edgecolors="tab:red",
        lw=1.5,
        label=f"plan ({result.n_runs} runs; area: runs at the point)",
    )
    for r, x, n in zip(result.candidate_reynolds[used], result.candidate_opening[used] * 1e3, counts, strict=True):
        ax1.annotate(str(int(n)), (r, x), textcoords="offset points", xytext=(6, 6), fontsize=7, color="tab:red")
    ax1.set_ylabel("opening x [mm]")
    ax1.set_title("bench runs")
    ax1.legend(fontsize=8, loc="best")
    re = np.geomspace(lo, hi, 300)
    for which, color, label in (("current", "0.45", "current bench"), ("plan", "tab:red", "plan")):
        sd = result.cd_sd(re, which)
        mean_sd = float(np.mean(result.cd_sd(rng.points, which)))
        ax2.fill_between(re, -2 * sd, 2 * sd, color=color, alpha=0.3, label=f"{label} +-2 sd (mean sd {mean_sd:.2g})")
    ax2.axhline(0.0, color="k", lw=0.8)
    ax2.plot([], [], color="tab:green", alpha=0.3, lw=8, label=f"pump range Re {rng.low:.2g}-{rng.high:.3g}")
    inside = (re >= rng.low) & (re <= rng.high)
    top = 2.0 * float(np.max(result.cd_sd(re[inside] if inside.any() else re, "current")))
    ax2.set_ylim(-1.6 * top, 1.6 * top)
    ax2.set_ylabel("predicted Cd - Cd at the estimate [-]")
    ax2.set_title(f"predicted Cd: the plan lowers the mean sd by {result.sd_factor:.2f}x")
    ax2.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    return fig
