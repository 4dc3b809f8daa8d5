"""One trace file prepared for the contact fit: positions, pressure difference, revolutions, noise, windows.

Which samples are fitted (windows of firm contact) is explained in the package docstring of
:mod:`checkvalve.estimation.contact`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from checkvalve.choices import PHASES, VALVES
from checkvalve.errors import DatasetError, ParameterError
from checkvalve.estimation.contact.settings import ContactSettings
from checkvalve.estimation.crank import CrankFit, fit_crank
from checkvalve.estimation.screening import isolated_spikes, noise_std
from checkvalve.io.traces import REQUIRED_CHANNELS, VALVE_CHANNELS, Traces
from checkvalve.parameters import ParameterSet
from checkvalve.physics.kinematics import circle_area
from checkvalve.physics.valve import spring_force

__all__ = [
    "Window",
    "Experiment",
    "Rejected",
    "prepare_experiment",
    "prepare_experiments",
    "load_shape",
    "with_seating_errors",
]

_PRESSURE_SIGMA_FLOOR = 300.0  # Pa: the interpolation error of 10 kHz pressures near valve events
_POSITION_SIGMA_FLOOR = 1e-7  # m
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
        First sample of the window (an index into the :class:`Experiment`'s arrays).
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


@dataclass(frozen=True)
class Experiment:
    """One trace file, prepared for the fit: the samples, the windows, the noise levels.

    Parameters
    ----------
    source : str
        The file, for messages and the result.
    time : numpy.ndarray
        Sample times used [s], shape ``(n,)`` (the chosen revolutions, or the first one when averaged).
    position : numpy.ndarray
        Measured disc position [m], shape ``(n,)``; NaN where a sample was rejected.
    dP : numpy.ndarray
        Pressure difference in the valve's opening direction [Pa], shape ``(n,)``: tank minus cylinder
        for the inlet valve, cylinder minus load for the delivery valve.
    dP_rate : numpy.ndarray
        Its time derivative [Pa/s], shape ``(n,)`` (for the ``delay`` parameter).
    angle_deg : numpy.ndarray
        Crank angle from top dead centre [deg], in ``[0, 360)``, shape ``(n,)``.
    windows : tuple of Window
        The windows fitted, in sample order.
    sigma_x : float
        Standard uncertainty of ``position`` [m].
    sigma_dP : float
        Standard uncertainty of ``dP`` [Pa].
    crank : checkvalve.estimation.crank.CrankFit
        The crank fit of the piston position.
    revolutions : int
        Complete revolutions used.
    averaged : bool
        Whether they were averaged at equal crank angle.
    rejected : tuple of Rejected, optional
        Samples left out of the fit, per channel and reason.
    """

    source: str
    time: np.ndarray
    position: np.ndarray
    dP: np.ndarray
    dP_rate: np.ndarray
    angle_deg: np.ndarray
    windows: tuple[Window, ...]
    sigma_x: float
    sigma_dP: float
    crank: CrankFit
    revolutions: int
    averaged: bool
    rejected: tuple[Rejected, ...] = ()

    @property
    def n_fitted(self) -> int:
        """Samples fitted: the samples of every window."""
        return sum(w.intervals + 1 for w in self.windows)


def _positions(traces: Traces, valve: str, where: str, lts, scale_factor) -> tuple[np.ndarray, str]:
    ch = traces.channels
    if f"{valve}_position" in ch:
        return ch[f"{valve}_position"], f"{valve}_position"
    voltage = f"{valve}_lts_voltage"
    if voltage not in ch:
        raise DatasetError(f"{where}: missing channel '{valve}_position' (or '{voltage}')")
    if lts is not None:
        from checkvalve.estimation.lts_positions import positions_from_voltages

        return positions_from_voltages(ch[voltage], lts)[0], voltage
    if scale_factor is not None:
        return scale_factor * ch[voltage], voltage  # Eq. (41)
    raise DatasetError(
        f"{where}: channel '{voltage}' needs a scale factor: give --lts lts.json (the exact relation of "
        "calibrate lts) or --scale-factor MM_PER_V"
    )


def _revolution_slices(t: np.ndarray, crank: CrankFit, wanted) -> list[slice]:
    half = 0.5 * float(np.median(np.diff(t)))  # a TDC within half a sample of either end counts
    tdc = crank.tdc_times(t[0] - half, t[-1] + half)
    revs = [
        slice(int(np.searchsorted(t, a)), int(np.searchsorted(t, b))) for a, b in zip(tdc[:-1], tdc[1:], strict=True)
    ]
    if wanted is None:
        return revs or [slice(0, t.size)]
    bad = [k for k in wanted if not 0 <= k < len(revs)]
    if bad:
        raise ParameterError(
            f"revolution(s) {bad} do not exist: the record has {len(revs)} complete revolution(s) (0-based)"
        )
    return [revs[k] for k in wanted]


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


def prepare_experiments(
    traces: Sequence[tuple[Traces, str]],
    valve: str,
    pset: ParameterSet,
    settings: ContactSettings,
    lts=None,
    scale_factor: float | None = None,
) -> list[Experiment]:
    """:func:`prepare_experiment` for each ``(traces, where)``, LTS voltages converted through the ``valve``'s
    manifold of the LTS file ``lts`` (a geometry TOML or an ``lts.json``; None: none).

    Parameters
    ----------
    traces : sequence of (Traces, str)
        The records and what messages call each (its file).
    valve : str
        ``"inlet"`` or ``"delivery"``.
    pset : ParameterSet
        The parameter set.
    settings : ContactSettings
        The fit's settings.
    lts : str or pathlib.Path or None
        The LTS file (:func:`checkvalve.estimation.lts_positions.lts_manifold`).
    scale_factor : float or None
        Eq. (41)'s scale factor [m/V] where there is no LTS file.

    Returns
    -------
    list of Experiment
        One per record, in order.

    Raises
    ------
    DatasetError
        A record the fit cannot use, or an LTS file without the valve's manifold.
    """
    from checkvalve.estimation.lts_positions import lts_manifold

    manifold = lts_manifold(lts, valve)
    return [prepare_experiment(t, valve, pset, settings, where, manifold, scale_factor) for t, where in traces]


def prepare_experiment(
    traces: Traces,
    valve: str,
    pset: ParameterSet,
    settings: ContactSettings,
    where: str,
    lts=None,
    scale_factor: float | None = None,
) -> Experiment:
    """Positions, pressure difference, crank angle, revolutions, noise levels and windows of one file.

    The valve's position comes from ``<valve>_position``, else from ``<valve>_lts_voltage`` through
    ``lts`` (exact) or ``scale_factor`` (linear, Eq. (41)). Invalid samples, positions beyond the
    travel and isolated spikes are screened (see :class:`ContactSettings`); the crank is fitted to the
    piston position; the revolutions are chosen (and averaged if asked); the noise levels are estimated
    unless given; the windows of firm contact are found (Eqs. (13)-(14) for the push on the disc).

    Parameters
    ----------
    traces : checkvalve.io.traces.Traces
        The trace file, in SI.
    valve : str
        ``"inlet"`` or ``"delivery"``.
    pset : checkvalve.parameters.ParameterSet
        The parameter set: crank radius and rod length, disc diameter, spring, the valve's travel.
    settings : ContactSettings
        Which samples are fitted, noise levels, screening.
    where : str
        The file, for messages and :attr:`Experiment.source`.
    lts : checkvalve.estimation.optics.LtsManifold or None, optional
        An LTS calibration (from a ``calibrate lts`` result) turning voltages into positions by the exact
        relation (Eqs. (37)-(40) inverted); None: not used.
    scale_factor : float or None, optional
        Linear LTS scale factor [m/V], used when the file has only the voltage and ``lts`` is None.

    Returns
    -------
    Experiment
        The samples used, the windows, the noise levels, the crank fit and the rejected samples.

    Raises
    ------
    checkvalve.errors.ParameterError
        If ``valve`` or ``settings.phases`` is unknown, or a requested revolution does not exist.
    checkvalve.errors.DatasetError
        If the valve has neither position nor voltage, a voltage has no conversion, a sample is invalid
        or beyond the travel without ``mask_invalid`` (or any is rejected with ``phases="all"``), the
        crank cannot be fitted, the valve never opens, or no window of firm contact is found.

    References
    ----------
    Eqs. (13)-(15), (37)-(40) and (41) of the seed paper.
    """
    if valve not in VALVES:
        raise ParameterError(f"valve must be {' or '.join(map(repr, VALVES))}, not {valve!r}")
    if settings.phases not in PHASES:
        raise ParameterError(f"phases must be one of {', '.join(PHASES)}, not {settings.phases!r}")
    ch = traces.channels
    x, x_channel = _positions(traces, valve, where, lts, scale_factor)
    high, low = ("tank_pressure", "cylinder_pressure") if valve == "inlet" else ("cylinder_pressure", "load_pressure")
    read, rejected = _screen(
        {"piston_position": ch["piston_position"], high: ch[high], low: ch[low], x_channel: x},
        {n: ch[n] for n in _SCREENED if n in ch},
        x_channel,
        pset.valve(valve).x_stop,
        settings,
        where,
    )
    x, dP = read[x_channel], read[high] - read[low]
    t = ch["time"]
    piston = read["piston_position"]
    ok = np.isfinite(piston)
    crank = fit_crank(t[ok], piston[ok], pset.pump.crank_radius, pset.pump.rod_length, traces.pump_speed_rpm, where)
    slices = _revolution_slices(t, crank, settings.revolutions)
    if settings.phase_average and len(slices) > 1:
        # every revolution resampled at the crank angles of the first one, then averaged
        ref = slices[0]
        t_used = t[ref]
        phase = crank.angle(t_used)
        xs, ps = [], []
        for s in slices:
            th = crank.angle(t[s])
            shift = 2 * math.pi * round((th[0] - phase[0]) / (2 * math.pi))
            xs.append(np.interp(phase + shift, th, x[s]))
            ps.append(np.interp(phase + shift, th, dP[s]))
        x_used, dP_used = np.mean(xs, axis=0), np.mean(ps, axis=0)
        reduction = math.sqrt(len(slices))
    else:
        idx = np.concatenate([np.arange(s.start, s.stop) for s in slices])
        t_used, x_used, dP_used, reduction = t[idx], x[idx], dP[idx], 1.0
    sigma_x = settings.position_sigma or max(noise_std(x_used), _POSITION_SIGMA_FLOOR)
    sigma_dP = (
        settings.pressure_sigma / reduction
        if settings.pressure_sigma
        else max(noise_std(dP_used), _PRESSURE_SIGMA_FLOOR)
    )
    opening = 10.0 * sigma_x + 5e-6
    if not np.nanmax(x_used) >= opening:
        raise DatasetError(
            f"{where}: the {valve} valve never opens in the data (largest position "
            f"{np.nanmax(x_used) * 1e6:.3g} um, below {opening * 1e6:.3g} um)"
        )
    gaps = np.diff(t_used)
    cuts = np.nonzero(gaps > 1.5 * np.median(gaps))[0]  # windows must not span a cut between revolutions
    windows = _firm_windows(x_used, dP_used, pset, valve, sigma_x, sigma_dP, settings, cuts)
    if not windows:
        raise DatasetError(
            f"{where}: the {valve} disc is never in firm contact with its seat or stop (no window to fit)"
        )
    angle = np.degrees(np.mod(crank.angle(t_used), 2 * math.pi))
    return Experiment(
        source=where,
        time=t_used,
        position=x_used,
        dP=dP_used,
        dP_rate=_rate(dP_used, t_used),
        angle_deg=angle,
        windows=windows,
        sigma_x=float(sigma_x),
        sigma_dP=float(sigma_dP),
        crank=crank,
        revolutions=len(slices),
        averaged=bool(settings.phase_average and len(slices) > 1),
        rejected=rejected,
    )


def load_shape(e: Experiment, win: Window, pset: ParameterSet, valve: str) -> np.ndarray:
    """The measured push into the contact over a window, scaled to 1 at its largest (for the seating term).

    Parameters
    ----------
    e : Experiment
        The prepared file.
    win : Window
        One of its windows.
    pset : checkvalve.parameters.ParameterSet
        The parameter set (disc diameter, spring stiffness and preload).
    valve : str
        ``"inlet"`` or ``"delivery"`` (not used: the disc parameters are shared).

    Returns
    -------
    numpy.ndarray
        ``|dP A_valve + F_spring(x)|`` over the window's ``win.intervals + 1`` samples divided by its
        largest value, in ``[0, 1]``.

    References
    ----------
    Eqs. (13)-(14) of the seed paper: the pressure and spring forces on the disc.
    """
    d = pset.disc
    sl = slice(win.start, win.stop + 1)
    push = np.abs(e.dP[sl] * circle_area(d.d_valve) + spring_force(e.position[sl], d.k_spring, d.x_preload))
    return push / max(float(np.max(push)), 1e-12)


def with_seating_errors(e: Experiment, pset: ParameterSet, valve: str, errors) -> Experiment:
    """``e`` with each window's position off by its own load-proportional seating error (the fit's seating term).

    The forward model of the seating term (package docstring): window ``i``'s measured positions plus
    ``errors[i]`` times its :func:`load_shape`. For SYNTHETIC data of a disc that does not seat the same way
    each time (the tests and ``benchmarks/bench_coverage.py --seating`` draw the errors).

    Parameters
    ----------
    e : Experiment
        The prepared file.
    pset : checkvalve.parameters.ParameterSet
        The parameter set (disc diameter, spring stiffness and preload).
    valve : str
        ``"inlet"`` or ``"delivery"``.
    errors : array_like
        One seating error per window of ``e`` [m], in the order of ``e.windows`` (the pieces of one seating,
        windows with the same ``seating`` id, take the same error in the fit's model: give them one).

    Returns
    -------
    Experiment
        A copy of ``e`` with the positions changed inside its windows.

    Raises
    ------
    ValueError
        If ``errors`` does not have one entry per window.
    """
    errors = np.asarray(errors, dtype=float)
    if errors.shape != (len(e.windows),):
        raise ValueError(f"one seating error per window: {len(e.windows)} windows, errors of shape {errors.shape}")
    x = e.position.copy()
    for err, win in zip(errors, e.windows, strict=True):
        x[win.start : win.stop + 1] += err * load_shape(e, win, pset, valve)
    return replace(e, position=x)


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


def _rate(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """dy/dt: central differences (:func:`numpy.gradient`), one-sided next to an invalid sample."""
    rate = np.gradient(y, t)
    step = np.diff(y) / np.diff(t)
    ahead, back = np.r_[step, np.nan], np.r_[np.nan, step]
    fix = ~np.isfinite(rate)
    rate[fix] = np.where(np.isfinite(ahead), ahead, back)[fix]
    return rate
