"""Shared matplotlib set-up for the report figures (non-interactive backend) and writing one to a file; the
pump stage's Figure 16 (stiction at the inlet valve's opening), drawn from its study, never solving."""

from __future__ import annotations


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(figure, path, dpi: int = 110):
    """Write ``figure`` to the PNG file ``path`` at ``dpi`` and return the path.

    Parameters
    ----------
    figure : matplotlib.figure.Figure
        A figure of :mod:`checkvalve.report` (built without pyplot: nothing to close).
    path : str or pathlib.Path
        The file to write.
    dpi : int
        Resolution [dots per inch].

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    from pathlib import Path

    figure.savefig(path, dpi=dpi)
    return Path(path)


def stiction_figure(study):
    """The paper's Figure 16: the inlet valve's lift over its opening with stiction for a range of film
    thicknesses, against the stiction-free model and the measured positions.

    Parameters
    ----------
    study : checkvalve.workflow.figure16.StictionStudy
        The curves (crank angle [deg], lift [m] by label, the stiction-free one first; the measured samples
        in the window, or None) and the record (condition, window, whether the trace is synthetic).

    Returns
    -------
    matplotlib.figure.Figure
        One panel, lift [mm] against crank angle [deg after TDC] over the record's window.
    """
    from pathlib import Path

    from matplotlib.figure import Figure

    rec = study.record
    lo, hi = rec.window_deg
    fig = Figure(figsize=(7.5, 4.4))
    ax = fig.subplots()
    a = study.angle_deg
    keep = (a >= lo) & (a <= hi)
    if study.traces_lift is not None:
        what = "SYNTHETIC trace" if rec.traces_synthetic else "measured"
        ax.plot(study.traces_angle_deg, 1e3 * study.traces_lift, ".", color="0.55", ms=2.5,
                label=f"{what} ({Path(rec.traces).name})")  # fmt: skip
    colours = iter(["tab:red", "tab:orange", "tab:olive", "tab:green", "tab:cyan", "tab:blue", "tab:purple"])
    for i, (label, x) in enumerate(study.lifts.items()):
        style = {"color": "k", "lw": 2.0} if i == 0 else {"color": next(colours, None), "lw": 1.3}
        ax.plot(a[keep], 1e3 * x[keep], label=f"model, {label}", **style)
    ax.set_xlim(lo, hi)
    ax.set_xlabel("crank angle [deg after TDC]")
    ax.set_ylabel("inlet valve lift [mm]")
    ax.set_title(f"Effect of stiction on inlet valve opening, {rec.condition} (the paper's Figure 16)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    return fig
