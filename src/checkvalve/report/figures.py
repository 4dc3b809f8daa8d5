"""Shared matplotlib set-up for the report figures (non-interactive backend) and writing one to a file."""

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
