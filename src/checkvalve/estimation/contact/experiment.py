"""One trace file prepared for the contact fit: positions, pressure difference, revolutions, noise, windows.

Which samples are fitted (windows of firm contact) is explained in the package docstring of
:mod:`checkvalve.estimation.contact`; the screening of the samples and the windows are in
:mod:`checkvalve.estimation.contact.selection`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from checkvalve.choices import PHASES, VALVES
from checkvalve.errors import DatasetError, ParameterError
from checkvalve.estimation.contact.selection import _SCREENED, Rejected, Window, _firm_windows, _screen
from checkvalve.estimation.contact.settings import ContactSettings
from checkvalve.estimation.crank import CrankFit, fit_crank
from checkvalve.estimation.screening import noise_std
from checkvalve.io.traces import Traces
from checkvalve.parameters import ParameterSet
from checkvalve.physics.kinematics import circle_area
from checkvalve.physics.valve import spring_force

__all__ = [
    "Experiment",
    "prepare_experiment",
    "prepare_experiments",
    "load_shape",
    "with_seating_errors",
]

_PRESSURE_SIGMA_FLOOR = 300.0  # Pa: the interpolation error of 10 kHz pressures near valve events
_POSITION_SIGMA_FLOOR = 1e-7  # m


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


def _rate(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """dy/dt: central differences (:func:`numpy.gradient`), one-sided next to an invalid sample."""
    rate = np.gradient(y, t)
    step = np.diff(y) / np.diff(t)
    ahead, back = np.r_[step, np.nan], np.r_[np.nan, step]
    fix = ~np.isfinite(rate)
    rate[fix] = np.where(np.isfinite(ahead), ahead, back)[fix]
    return rate
