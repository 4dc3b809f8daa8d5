"""Which samples of a trace file the contact fit uses: the screening and the windows of firm contact.

The screening leaves out invalid samples, positions beyond the valve's travel and isolated spikes
(:class:`Rejected`, per channel and reason); the windows (:class:`Window`) are the runs of firm contact
with the seat or the stop, each with the seating it belongs to. Why the fit uses windows of firm contact
is explained in the package docstring of :mod:`checkvalve.estimation.contact`;
:func:`checkvalve.estimation.contact.experiment.prepare_experiment` applies both.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from checkvalve.errors import DatasetError
from checkvalve.estimation.contact.settings import ContactSettings
from checkvalve.estimation.screening import isolated_spikes
from checkvalve.io.traces import REQUIRED_CHANNELS, VALVE_CHANNELS
from checkvalve.parameters import ParameterSet
from checkvalve.physics.kinematics import circle_area
from checkvalve.physics.valve import spring_force

__all__ = ["Rejected", "Window"]

_MAX_GAP = 3  # samples: shorter gaps between windows of the same contact are closed
#: smallest spread a sample is judged against when looking for outliers: a few quantisation steps of a
#: 16-bit channel (pressures over 0-10 MPa: 153 Pa; LTS positions: about 1 um), so that noise-free or
#: quantised records do not make single steps outliers
_OUTLIER_FLOOR = {"pressure": 1e3, "position": 2e-6, "voltage": 5e-4}
#: the channels that tell a sensor's spike from an event of the hydraulics (:func:`_screen`)
_SCREENED = (*(n for n in REQUIRED_CHANNELS if n != "time"), *(c for pair in VALVE_CHANNELS.values() for c in pair))


@dataclass(frozen=True)
class Rejected:
    """Samples of one channel left out of the fit: ``reason`` is ``"invalid"`` (NaN in the file: a dropout,
    a saturated sample, a DAQ gap), ``"beyond travel"`` (a position outside the valve's travel: a sensor
    at its rail) or ``"outlier"`` (an isolated spike, :func:`checkvalve.estimation.screening.isolated_spikes`).

    Parameters
    ----------
    channel : str
        The trace channel (e.g. ``"delivery_position"``, ``"cylinder_pressure"``).
    reason : str
        ``"invalid"``, ``"beyond travel"`` or ``"outlier"``.
    indices : numpy.ndarray
        Sample indices in the file, increasing, int.
    """

    channel: str
    reason: str
    indices: np.ndarray

    @property
    def runs(self) -> list[list[int]]:
        """The rejected samples as inclusive ``[start, stop]`` runs of consecutive indices."""
        idx = np.asarray(self.indices)
        if idx.size == 0:
            return []
        breaks = np.nonzero(np.diff(idx) > 1)[0]
        starts = np.r_[idx[0], idx[breaks + 1]]
        stops = np.r_[idx[breaks], idx[-1]]
        return [[int(a), int(b)] for a, b in zip(starts, stops, strict=True)]


@dataclass(frozen=True)
class Window:
    """Samples ``start..stop`` (inclusive) in contact with the ``contact``: ``"seat"``, ``"stop"``, or
    ``"switched"`` (Eq. 15 with its switches: the whole record, ``phases="all"``).

    Parameters
    ----------
    start : int
        First sample of the window (an index into the
        :class:`~checkvalve.estimation.contact.experiment.Experiment`'s arrays).
    stop : int
        Last sample, inclusive.
    contact : str
        ``"seat"``, ``"stop"`` or ``"switched"``.
    seating : int or None, optional
        Which seating of the disc the window belongs to (an id within its experiment): windows that only
        invalid or rejected samples separate are pieces of one seating and share its seating error; None:
        a seating of its own.
    """

    start: int
    stop: int
    contact: str
    seating: int | None = None

    @property
    def intervals(self) -> int:
        """Sample intervals in the window, ``stop - start`` (the window has one sample more)."""
        return self.stop - self.start


def _firm_windows(
    x, dP, pset: ParameterSet, valve: str, sigma_x, sigma_dP, settings: ContactSettings, cuts=()
) -> tuple[Window, ...]:
    """Runs of firm contact; a window never spans an invalid (NaN) sample of ``x`` or ``dP``, nor a cut
    between revolutions (a sample index ``c`` of ``cuts``: samples ``c`` and ``c + 1`` are not adjacent).
    Windows that only invalid samples separate are pieces of one seating (one ``seating`` id)."""
    d = pset.disc
    x_stop = pset.valve(valve).x_stop
    if settings.phases == "all":
        return tuple(Window(a, b, "switched", k) for k, (a, b) in enumerate(_pieces(0, int(x.size) - 1, cuts)))
    push = dP * circle_area(d.d_valve) + spring_force(x, d.k_spring, d.x_preload)  # Eqs. (13)-(14)
    margin = settings.margin_sigmas * sigma_dP * circle_area(d.d_valve)
    if settings.phases == "position":
        margin = -np.inf  # whatever pushes the disc
    band = 3.0 * sigma_x
    valid = np.isfinite(x) & np.isfinite(dP)
    seat = (x < band) & (push < -margin)
    stop = (x > x_stop - band) & (push > margin)
    out, seating = [], 0
    for contact, mask in (("seat", seat), ("stop", stop)):
        firm = _close_gaps(mask, _MAX_GAP) & valid
        # a seating: a run of contact or of samples that cannot tell (invalid), within one revolution's piece
        for a0, b0 in _runs(_close_gaps(mask | ~valid, _MAX_GAP)):
            for a1, b1 in _pieces(a0, b0, cuts):
                for a, b in _runs(firm[a1 : b1 + 1]):
                    if b - a + 1 >= settings.min_window:
                        out.append(Window(a1 + a, a1 + b, contact, seating))
                seating += 1
    return tuple(sorted(out, key=lambda w: w.start))


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """The inclusive ``(start, stop)`` runs of True in ``mask``."""
    edges = np.diff(np.concatenate([[0], np.asarray(mask, dtype=int), [0]]))
    return [(int(a), int(b)) for a, b in zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0] - 1, strict=True)]


def _pieces(start: int, stop: int, cuts) -> list[tuple[int, int]]:
    """``start..stop`` cut after each sample index of ``cuts`` inside it."""
    inside = [int(c) for c in cuts if start <= c < stop]
    return list(zip([start, *[c + 1 for c in inside]], [*inside, stop], strict=True))


def _close_gaps(mask: np.ndarray, gap: int) -> np.ndarray:
    """Fill runs of at most ``gap`` False samples between True ones (a noisy sample must not split a window)."""
    out = mask.copy()
    idx = np.nonzero(mask)[0]
    for a, b in zip(idx[:-1], idx[1:], strict=True):
        if 1 < b - a <= gap + 1:
            out[a:b] = True
    return out


def _floor(name: str) -> float:
    kind = "pressure" if name.endswith("_pressure") else "voltage" if name.endswith("_voltage") else "position"
    return _OUTLIER_FLOOR[kind]


def _screen(
    channels: dict[str, np.ndarray],
    others: dict[str, np.ndarray],
    x_channel: str,
    x_stop: float,
    settings: ContactSettings,
    where: str,
):
    """The channels the fit reads with every sample it must not use set to NaN, and what was left out.

    Invalid samples (NaN) and positions beyond the valve's travel (``-x_stop`` to ``2 x_stop``: no disc
    gets there, a sensor at its rail does) are an error unless ``settings.mask_invalid``; isolated
    spikes are left out unless ``settings.reject_outliers`` is false (``others``, the file's other
    channels, tell a spike from an event of the hydraulics that they see too).
    """
    out, bad = {}, {}
    for name, y in channels.items():
        y = np.array(y, dtype=float)
        bad[name] = {"invalid": ~np.isfinite(y)}
        if name == x_channel:
            bad[name]["beyond travel"] = np.isfinite(y) & ((y < -x_stop) | (y > 2.0 * x_stop))
        for reason, mask in bad[name].items():
            if mask.any() and not settings.mask_invalid:
                k = int(np.argmax(mask))
                what = (
                    "an invalid (NaN) sample"
                    if reason == "invalid"
                    else f"a position of {y[k] * 1e3:.4g} mm, beyond the valve's travel ({-x_stop * 1e3:.3g} to "
                    f"{2 * x_stop * 1e3:.3g} mm: a sensor at its rail, or a wrong offset)"
                )
                raise DatasetError(
                    f"{where}: channel {name!r} has {what} at index {k} ({int(mask.sum())} such in all); "
                    "--mask-invalid leaves such samples out of the fit"
                )
            y[mask] = np.nan
        out[name] = y
    if settings.reject_outliers and settings.phases != "all":
        screened = {n: (y, _floor("position" if n == x_channel else n)) for n, y in out.items()}
        screened.update({n: (y, _floor(n)) for n, y in others.items() if n not in screened})
        for name, mask in isolated_spikes(screened, settings.outlier_sigmas).items():
            if name in out:
                bad[name]["outlier"] = mask
                out[name][mask] = np.nan
    rejected = tuple(
        Rejected(name, reason, np.nonzero(mask)[0])
        for name, r in bad.items()
        for reason, mask in r.items()
        if mask.any()
    )
    if settings.phases == "all" and rejected:
        r = rejected[0]
        raise DatasetError(
            f"{where}: channel {r.channel!r} has {r.reason} samples (first at {int(r.indices[0])}): a fit over the "
            "whole record (phases='all') needs every sample"
        )
    return out, rejected
