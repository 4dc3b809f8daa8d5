"""Pump speed from the piston position: the period of the crank motion, from its mid-stroke crossings.

The level is the middle of the stroke (so an LVDT zero away from top dead centre, or an inverted
LVDT, does not matter); a crossing counts only once the position has gone a quarter stroke past the
level on both sides (noise does not add crossings). Crossings next to invalid (NaN) samples are
dropped; the period is the span of the remaining rising crossings over the whole number of cycles
between them, so crossings lost in gaps do not bias it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["estimate_pump_speed"]


def estimate_pump_speed(time: np.ndarray, piston: np.ndarray) -> float:
    """Pump speed [rpm] from ``piston`` [m] sampled at ``time`` [s] (NaN: invalid samples).

    Parameters
    ----------
    time : numpy.ndarray
        Sample times [s], shape ``(n,)``, increasing.
    piston : numpy.ndarray
        Piston position [m] (or any unit: only crossings count), shape ``(n,)``; NaN marks invalid
        samples.

    Returns
    -------
    float
        ``60 * cycles / span`` [rpm]: the whole number of crank cycles between the first and last
        clear rising mid-stroke crossings over the time between them.

    Raises
    ------
    ValueError
        With the reason, when the record holds less than one clear crank revolution.
    """
    valid = np.isfinite(piston)
    if valid.sum() < 4:
        raise ValueError("piston_position has no valid samples")
    s = piston[valid]
    low, high = np.percentile(s, [1.0, 99.0])
    if not high > low:
        raise ValueError("piston_position does not move")
    level, band = 0.5 * (low + high), 0.25 * (high - low)
    crossings = _rising_crossings(time, piston, level, band)
    if crossings.size < 2:
        raise ValueError("piston_position holds less than one full crank revolution")
    shortest = float(np.min(np.diff(crossings)))  # one period: a gap only makes an interval longer
    cycles = round((crossings[-1] - crossings[0]) / shortest)
    return 60.0 * cycles / float(crossings[-1] - crossings[0])


def _rising_crossings(time: np.ndarray, s: np.ndarray, level: float, band: float) -> np.ndarray:
    """Times [s] where ``s`` rises through ``level``, coming from below ``level - band`` to above ``level + band``."""
    with np.errstate(invalid="ignore"):
        state = np.where(s > level + band, 1, np.where(s < level - band, -1, 0))
    marked = np.nonzero(state)[0]
    if marked.size < 2:
        return np.empty(0)
    rises = np.nonzero((state[marked[:-1]] == -1) & (state[marked[1:]] == 1))[0]
    times = []
    for start, stop in zip(marked[rises], marked[rises + 1], strict=True):
        segment = s[start : stop + 1]
        if not np.all(np.isfinite(segment)):
            continue  # the crossing lies in a gap: its time is unknown
        k = start + int(np.nonzero(segment >= level)[0][0]) - 1
        frac = (level - s[k]) / (s[k + 1] - s[k])
        times.append(time[k] + frac * (time[k + 1] - time[k]))
    return np.asarray(times)
