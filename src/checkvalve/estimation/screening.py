"""Screening measured samples before a fit: robust noise levels and isolated outliers (spikes).

A rig's channels carry single-sample spikes (EMI on a pressure line, a glitch of the LTS controller)
that a least-squares fit would follow. :func:`isolated_spikes` finds them by each sample's departure
from the mean of its two neighbours, ``d_k = y_k - (y_{k-1} + y_{k+1}) / 2``: a spike of height ``A``
gives ``d_k = A`` while ``d`` two and three samples away, which do not involve ``y_k``, stays at the
noise. A sample is a spike when ``|d_k|`` exceeds ``n_sigmas`` robust standard deviations of ``d`` over
the record *and* ``contrast`` times ``|d|`` at those samples, and the neighbours' ``d`` are about
``-A / 2`` each (the spike comes back; a corner does not), and no other channel departs at the same
time. Real dynamics are not isolated in this
sense: the pressure ringing after a valve opens (zigzags of ~1 MPa from sample to sample in the shipped
traces), a valve event and a wobbling disc move ``d`` at the neighbours as well; the one-sample
pressure pulse of a valve that opens (1-2 MPa at the shipped high speed, as tall as an EMI spike) is
seen by the disc's position in the same samples, while a sensor's spike is in its channel alone. A running-median
(Hampel) filter was tried first and took the corners of those valve events for outliers.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

__all__ = ["noise_std", "isolated_spikes"]


def noise_std(y: np.ndarray) -> float:
    """Robust white-noise standard deviation from second differences: 1.4826 MAD / sqrt(6).

    Non-finite samples (and the differences that touch them) are left out; NaN when fewer than three
    finite differences remain.

    Parameters
    ----------
    y : numpy.ndarray
        Evenly sampled record, shape ``(n,)`` [any unit]; NaN marks invalid samples.

    Returns
    -------
    float
        The noise's standard deviation [unit of ``y``]: the second difference of white noise has
        variance ``6 sigma^2``, and ``1.4826 MAD`` estimates a normal standard deviation robustly (a
        smooth signal adds little to the second differences, outliers and events do not move the
        median). NaN when fewer than three finite second differences exist.

    References
    ----------
    P. J. Rousseeuw, C. Croux, "Alternatives to the median absolute deviation", J. Am. Stat. Assoc. 88
    (1993) 1273-1283 (the MAD and its consistency factor 1.4826 for the normal distribution).
    """
    d2 = np.diff(np.asarray(y, dtype=float), 2)
    d2 = d2[np.isfinite(d2)]
    if d2.size < 3:
        return math.nan
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / math.sqrt(6.0))


def _departures(y: np.ndarray, floor: float) -> np.ndarray:
    """``|d_k|`` in robust standard deviations of ``d`` (0 where undefined); ``floor`` bounds the deviation
    from below, as the white-noise level of ``y`` (``d`` of white noise has ``sqrt(1.5)`` times its sd)."""
    d = np.full(y.shape, np.nan)
    d[1:-1] = y[1:-1] - 0.5 * (y[:-2] + y[2:])  # departure from the mean of the two neighbours
    finite = d[np.isfinite(d)]
    spread = 1.4826 * float(np.median(np.abs(finite - np.median(finite)))) if finite.size >= 3 else 0.0
    return np.nan_to_num(d / max(spread, floor * math.sqrt(1.5)))


def _near(mask: np.ndarray, width: int) -> np.ndarray:
    """True within ``width`` samples of a True sample."""
    out = mask.copy()
    for shift in range(1, width + 1):
        out[shift:] |= mask[:-shift]
        out[:-shift] |= mask[shift:]
    return out


def isolated_spikes(
    channels: Mapping[str, tuple[np.ndarray, float]], n_sigmas: float = 8.0, contrast: float = 4.0, width: int = 2
) -> dict[str, np.ndarray]:
    """The isolated single-sample spikes of each channel (module docstring), as boolean masks by name.

    Parameters
    ----------
    channels : mapping of str to (numpy.ndarray, float)
        Each channel's samples (evenly sampled, one time base; NaN marks invalid samples, never flagged)
        and its floor [unit of the channel]: the smallest white-noise level a sample is judged against
        (e.g. the sensor's resolution), so that noise-free or quantised records do not make single
        steps spikes.
    n_sigmas : float
        Threshold on ``|d|`` in robust standard deviations of ``d`` over the record.
    contrast : float
        How many times larger the spike's ``|d|`` must be than ``|d|`` two and three samples away
        (which do not involve the spike): ringing and fast dynamics move those too. The two
        neighbours' ``d`` must also be about minus half the spike's (a quarter to three quarters): a
        spike comes back, a corner (a valve opening, where the slope changes at once) does not.
    width : int
        A spike within ``width`` samples of a departure beyond ``n_sigmas`` in another channel is an
        event of the hydraulics (the pressure pulse of a valve that opens, seen by the disc too), not
        a sensor's spike, and is kept.

    Returns
    -------
    dict of str to numpy.ndarray of bool
        True at the spikes of each channel.
    """
    z = {n: _departures(np.asarray(y, dtype=float), floor) for n, (y, floor) in channels.items() if len(y) >= 7}
    events = {n: np.abs(v) > n_sigmas for n, v in z.items()}
    out = {}
    for name, (y, _) in channels.items():
        if name not in z:
            out[name] = np.zeros(len(y), dtype=bool)
            continue
        d = z[name]
        a = np.abs(d)
        around = np.zeros(a.shape)
        for shift in (2, 3):
            around[shift:] = np.maximum(around[shift:], a[:-shift])
            around[:-shift] = np.maximum(around[:-shift], a[shift:])
        sign = np.sign(d)
        halves = [np.zeros(a.shape), np.zeros(a.shape)]
        halves[0][1:] = -d[:-1] * sign[1:]
        halves[1][:-1] = -d[1:] * sign[:-1]
        returns = np.logical_and.reduce([(h > 0.25 * a) & (h < 0.75 * a) for h in halves])
        elsewhere = np.zeros(a.shape, dtype=bool)
        for other, ev in events.items():
            if other != name:
                elsewhere |= ev
        out[name] = events[name] & (a > contrast * around) & returns & ~_near(elsewhere, width)
    return out
