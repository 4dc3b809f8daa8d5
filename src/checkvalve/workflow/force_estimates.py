"""The pump stage's force estimates: the flow forces by the paper's method and by the model, and Figure 16.

The paper's Section 5 estimates the flow forces from the measured disc position, "assuming flow rate and
fluid acceleration are dominated by disc motion during opening"
(:func:`checkvalve.physics.flow_forces.disc_motion_flow_forces`); it finds 0.2 and 2.2 N at the delivery
valve against a pressure force above 85 N. Here, per condition and valve:

- **the traces**: the positions of the condition's trace file among those the valve's contact stage
  fitted, converted as that stage converts them (:func:`checkvalve.estimation.contact.prepare_experiments`:
  the LTS voltages through its ``lts.json``), differentiated by a cubic Savitzky-Golay filter. The
  noise decides its window: the shortest (at least 5 samples) whose noise floor, three standard deviations
  of the transient force that the position noise alone gives through the filter, is a tenth of the
  negligibility threshold (:data:`NEGLIGIBLE_FORCE_RATIO` of the largest
  pressure force). The openings (from the last sample at or below the seat to the first at the stop) are
  found on the position smoothed over :data:`DETECTION_WINDOW` samples; the largest forces over them are
  kept, and those with the window doubled beside them (how much the number owes to the smoothing).
- **the model**: the same terms with its valve flow (Eqs. 23-24: orifice flow plus disc) over the main
  opening (lift-off to the stop) of the nominal revolution; the disc's share alone; the peak's place
  after lift-off and the largest force beyond the first :data:`LIFT_OFF_EXCLUDED_DEG`; and the model's
  position sampled at the traces' rate and differentiated as they are.
- **Figure 16** (:mod:`checkvalve.workflow.figure16`): the inlet valve's opening at
  :data:`~checkvalve.workflow.figure16.FIGURE16_CONDITION` with stiction on (Eq. 16) for the film
  thicknesses :data:`~checkvalve.workflow.figure16.FIGURE16_FILMS_M` (the paper's legend is not legible in
  our copy), each a cyclic steady state warm-started from the stiction-free one, against it and the
  measured positions.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from checkvalve.errors import CheckvalveError
from checkvalve.physics.flow_forces import disc_motion_flow_forces
from checkvalve.physics.kinematics import circle_area
from checkvalve.physics.valve import pressure_force
from checkvalve.workflow import results as res

__all__ = [
    "NEGLIGIBLE_FORCE_RATIO",
    "DETECTION_WINDOW",
    "LIFT_OFF_EXCLUDED_DEG",
    "estimate_forces",
    "trace_flow_forces",
    "model_flow_forces",
]


#: a neglected force below this fraction of the largest pressure force counts as negligible
NEGLIGIBLE_FORCE_RATIO = 0.05

log = logging.getLogger(__name__)

_ORDER = 3  # the Savitzky-Golay polynomial (cubic: the second derivative is not biased by a parabola's)
_SIGMAS = 3.0  # the noise floor and the detection band, in standard deviations of the position noise
_FLOOR_SHARE = 0.1  # the noise floor as a share of the negligibility threshold
_MAX_WINDOW = 201  # samples: the longest window tried
#: samples of the Savitzky-Golay smoothing the openings are found on (1.1 ms at 10 kHz)
DETECTION_WINDOW = 11
#: degrees after lift-off left out of the model's "beyond lift-off" transient force
LIFT_OFF_EXCLUDED_DEG = 2.0


def _savgol(x: np.ndarray, window: int, deriv: int, dt: float) -> np.ndarray:
    from scipy.signal import savgol_filter

    return savgol_filter(x, window, _ORDER, deriv=deriv, delta=dt)


def _acceleration_gain(window: int, dt: float) -> float:
    """Standard deviation of the filter's second derivative per unit white position noise [1/s^2]."""
    from scipy.signal import savgol_coeffs

    return float(np.sqrt(np.sum(savgol_coeffs(window, _ORDER, deriv=2, delta=dt) ** 2)))


def _openings(x_s: np.ndarray, band: float, x_stop: float) -> list[tuple[int, int]]:
    """``(first, last)`` sample of each complete main opening of a smoothed lift ``x_s``.

    An opening runs from the last sample at or below the seat (``x_s <= 0``) before the lift passes
    ``band`` to the first sample at the stop (``x_s >= x_stop - band``) or, if it never gets there, the
    highest one before the lift falls back below ``band``; only openings that reach half the stop count
    (not a bounce), and only complete ones (seated before, at the stop or back below ``band`` after,
    within the record).
    """
    above = x_s > band
    out = []
    for i in np.nonzero(~above[:-1] & above[1:])[0] + 1:
        back = np.nonzero(~above[i:])[0]
        seated = np.nonzero(x_s[:i] <= 0.0)[0]
        k = i + int(back[0]) if back.size else x_s.size
        at_stop = np.nonzero(x_s[i:k] >= x_stop - band)[0]
        if seated.size == 0 or (at_stop.size == 0 and back.size == 0):
            continue  # lifted before the record starts, or still rising at its end
        end = i + int(at_stop[0]) if at_stop.size else i + int(np.argmax(x_s[i:k]))
        if x_s[i : end + 1].max() >= 0.5 * x_stop:
            out.append((int(seated[-1]), end))
    return out


def _constants(pset) -> tuple[float, float, float, float]:
    d = pset.disc
    return pset.fluid.rho, d.damping_length, circle_area(d.d_valve), circle_area(d.d_port)


def _largest(v: np.ndarray, a: np.ndarray, pset) -> tuple[float, float]:
    """The largest |steady| and |transient| flow force [N] of the disc motion ``v``, ``a`` (Section 5)."""
    F_s, F_t = disc_motion_flow_forces(v, a, *_constants(pset))  # Section 5, Eqs. (18)-(19)
    return float(np.nanmax(np.abs(F_s))), float(np.nanmax(np.abs(F_t)))


def _sampled_forces(x, dt, window, band, x_stop, pset) -> tuple[float, float] | None:
    """The largest flow forces over the openings of the sampled lift ``x`` with the filter ``window``."""
    spans = _openings(_savgol(x, DETECTION_WINDOW, 0, dt), band, x_stop)
    if not spans:
        return None
    idx = np.concatenate([np.arange(a, b + 1) for a, b in spans])
    return _largest(_savgol(x, window, 1, dt)[idx], _savgol(x, window, 2, dt)[idx], pset)


def trace_flow_forces(experiment, pset, valve: str, threshold: float, synthetic: bool = False) -> res.TraceFlowForces:
    """The paper's Section 5 estimate from one prepared position record (see the module docstring).

    Parameters
    ----------
    experiment : checkvalve.estimation.contact.Experiment
        The record as the contact fit prepares it: times [s], positions [m] (an invalid sample is
        interpolated from its neighbours), pressure difference [Pa], the position noise [m].
    pset : ParameterSet
        The parameter set (disc and port areas, density, damping length, the valve's stop).
    valve : {"inlet", "delivery"}
        The valve.
    threshold : float
        The negligibility threshold as a fraction of the largest pressure force (the noise floor is a
        tenth of it).
    synthetic : bool, optional
        Whether the record's file says it is synthetic (recorded, shown on the page).

    Returns
    -------
    TraceFlowForces
        The largest forces over the openings, the window and the noise floor.

    Raises
    ------
    checkvalve.errors.EstimationError
        If the record is not evenly sampled or has no complete opening.

    References
    ----------
    Section 5 and Eqs. (13), (18) and (19) of the seed paper.
    """
    from checkvalve.errors import EstimationError

    t, x = experiment.time, np.asarray(experiment.position, dtype=float)
    dt = float(np.median(np.diff(t)))
    if not np.allclose(np.diff(t), dt, rtol=1e-3):
        raise EstimationError(f"{experiment.source}: not evenly sampled (revolutions cut out?)")
    bad = ~np.isfinite(x)
    if bad.any():
        x = x.copy()
        x[bad] = np.interp(t[bad], t[~bad], x[~bad])
    x_stop = pset.valve(valve).x_stop
    band = _SIGMAS * experiment.sigma_x
    spans = _openings(_savgol(x, DETECTION_WINDOW, 0, dt), band, x_stop)
    if not spans:
        raise EstimationError(f"{experiment.source}: no complete opening of the {valve} valve")
    idx = np.concatenate([np.arange(a, b + 1) for a, b in spans])
    rho, L, A_valve, _ = _constants(pset)
    F_p = float(np.nanmax(pressure_force(experiment.dP[idx], A_valve)))  # Eq. (13)
    added_mass = rho * L * A_valve  # [kg]: Eq. (19) with dQ/dt = A_valve a

    def floor(w: int) -> float:
        return _SIGMAS * experiment.sigma_x * added_mass * _acceleration_gain(w, dt)

    window = next(
        (w for w in range(_ORDER + 2, _MAX_WINDOW + 1, 2) if floor(w) <= _FLOOR_SHARE * threshold * F_p), _MAX_WINDOW
    )

    def forces(w: int) -> tuple[float, float]:
        return _largest(_savgol(x, w, 1, dt)[idx], _savgol(x, w, 2, dt)[idx], pset)

    steady, transient = forces(window)
    return res.TraceFlowForces(
        source=experiment.source,
        synthetic=synthetic,
        sample_rate_hz=1.0 / dt,
        openings=len(spans),
        sigma_x_m=float(experiment.sigma_x),
        window_samples=window,
        window_ms=1e3 * window * dt,
        noise_floor_n=floor(window),
        pressure_n=F_p,
        steady_flow_n=steady,
        transient_flow_n=transient,
        doubled_window_transient_flow_n=forces(2 * window - 1)[1],
    )


def model_flow_forces(result, valve: str, traces: res.TraceFlowForces | None) -> res.ModelFlowForces | None:
    """The model's flow forces over the main opening of a nominal revolution (see the module docstring).

    Parameters
    ----------
    result : SimulationResult
        The nominal cyclic steady state.
    valve : {"inlet", "delivery"}
        The valve.
    traces : TraceFlowForces or None
        The traces' estimate at the same condition: its sample rate, window and noise band are used to
        sample and differentiate the model's position as the traces are (None: not done).

    Returns
    -------
    ModelFlowForces or None
        The forces [N]; None if the valve does not open in the revolution.

    References
    ----------
    Section 5 and Eqs. (13), (18), (19) and (23)-(24) of the seed paper.
    """
    timing = result.metrics["valve_timing"][valve]
    if timing.opens is None:
        return None
    pset = result.parameters
    angle = 360.0 * result.revolution.tau
    x, v = result.state(f"x_{valve}"), result.state(f"v_{valve}")
    end = timing.reaches_stop if timing.reaches_stop is not None else float(angle[np.argmax(x)])
    since = (angle - timing.opens) % 360.0
    m = since <= (end - timing.opens) % 360.0  # the main opening: lift-off to the stop
    F_t = np.abs(result.output(f"{valve}_F_transient_flow"))
    accel = result.output(f"{valve}_accel")
    disc = _largest(v[m], accel[m], pset)
    sampled = None
    if traces is not None:
        period = result.condition.period
        dt = 1.0 / traces.sample_rate_hz
        t = np.arange(0.0, 2.0 * period, dt)  # two revolutions from TDC, as the traces start
        xs = np.interp(t % period, result.revolution.tau * period, x)
        band = _SIGMAS * traces.sigma_x_m
        sampled = _sampled_forces(xs, dt, traces.window_samples, band, pset.valve(valve).x_stop, pset)
    beyond = m & (since > LIFT_OFF_EXCLUDED_DEG)
    return res.ModelFlowForces(
        opens_deg=float(timing.opens),
        pressure_n=float(np.max(result.output(f"{valve}_F_pressure")[m])),
        steady_flow_n=float(np.max(np.abs(result.output(f"{valve}_F_steady_flow")[m]))),
        transient_flow_n=float(np.max(F_t[m])),
        disc_motion_steady_flow_n=disc[0],
        disc_motion_transient_flow_n=disc[1],
        transient_peak_after_lift_off_deg=float(since[m][np.argmax(F_t[m])]),
        lift_off_excluded_deg=LIFT_OFF_EXCLUDED_DEG,
        beyond_lift_off_transient_flow_n=float(np.max(F_t[beyond])) if beyond.any() else 0.0,
        sampled_steady_flow_n=sampled[0] if sampled else None,
        sampled_transient_flow_n=sampled[1] if sampled else None,
        max_speed_m_s=float(np.max(v[m])),
        max_acceleration_m_s2=float(np.max(np.abs(accel[m]))),
    )


def _experiments(calibrations: Sequence, valve: str, pset) -> tuple[dict, dict[str, str]]:
    """The valve's prepared records by condition, each with whether its file says it is synthetic (from the
    contact stages' trace files), and why a file could not be used, by file."""
    from checkvalve.estimation.contact import ContactSettings, prepare_experiments
    from checkvalve.io.traces import read_traces

    found, why = {}, {}
    for st in calibrations:
        d = getattr(st, "data", None)
        if st.kind != "contact" or d is None or d.fit.valve != valve:
            continue
        prov = d.provenance
        scale = prov.scale_factor_mm_per_v * 1e-3 if prov.scale_factor_mm_per_v else None
        for path in prov.traces:
            try:
                traces = read_traces(path)
                condition = traces.attributes.get("condition")
                if condition is None or condition in found:
                    continue
                settings = ContactSettings(mask_invalid=True)
                exp = prepare_experiments([(traces, str(path))], valve, pset, settings, prov.lts, scale)[0]
                synthetic = bool(traces.attributes.get("synthetic")) or traces.source == "simulated"
                found[condition] = (exp, synthetic)
            except CheckvalveError as exc:
                why[Path(path).name] = str(exc)
    return found, why


def estimate_forces(
    nominal: dict, calibrations: Sequence, say: Callable[[str], None] | None = None, stiction_solved=None
):
    """The force estimates of the pump stage: per condition and valve, and Figure 16.

    Parameters
    ----------
    nominal : dict of str to SimulationResult
        The nominal cyclic steady states by condition name.
    calibrations : sequence of StageResult
        The pump stage's calibrations; the ``contact`` ones name the trace files (and their LTS
        conversion) of each valve.
    say : callable or None, optional
        Called with one-line progress messages.
    stiction_solved : sequence or None, optional
        Figure 16's runs if already started (:func:`~checkvalve.workflow.figure16.start_stiction_runs`);
        None: solved here.

    Returns
    -------
    estimates : ForceEstimates
        The record (``pump.json``'s ``force_estimates``).
    study : StictionStudy or None
        Figure 16's curves (None without :data:`~checkvalve.workflow.figure16.FIGURE16_CONDITION` among the
        conditions).
    """
    from checkvalve.workflow.figure16 import FIGURE16_CONDITION, FIGURE16_FILMS_M, stiction_study

    t0 = time.perf_counter()
    pset = next(iter(nominal.values())).parameters
    conditions: dict[str, dict[str, res.FlowForceEstimate]] = {c: {} for c in nominal}
    measured = {}
    for valve in ("inlet", "delivery"):
        measured[valve], why = _experiments(calibrations, valve, pset)
        for c, result in nominal.items():
            traces, note = None, ""
            if c in measured[valve]:
                try:
                    exp, synthetic = measured[valve][c]
                    traces = trace_flow_forces(exp, pset, valve, NEGLIGIBLE_FORCE_RATIO, synthetic)
                except CheckvalveError as exc:
                    note = str(exc)
            else:
                note = f"no trace file of the {valve} valve's contact stages is of this condition" + (
                    " (" + "; ".join(f"{f}: {m}" for f, m in why.items()) + ")" if why else ""
                )
            model = model_flow_forces(result, valve, traces)
            if model is not None:
                conditions[c][valve] = res.FlowForceEstimate(model, traces, note)
    study = None
    if FIGURE16_CONDITION in nominal:
        if say:
            say(f"Figure 16: {len(FIGURE16_FILMS_M)} cyclic steady states with stiction")
        exp, synthetic = measured["inlet"].get(FIGURE16_CONDITION, (None, False))
        study = stiction_study(nominal[FIGURE16_CONDITION], exp, synthetic=synthetic, solved=stiction_solved)
    smoothing = (
        f"a cubic Savitzky-Golay filter, its window the shortest whose noise floor ({_SIGMAS:g} standard "
        "deviations of the transient force from the position noise alone) is a tenth of the negligibility "
        f"threshold; the openings found on the position smoothed over {DETECTION_WINDOW} samples"
    )
    record = res.ForceEstimates(conditions, smoothing, study.record if study else None, time.perf_counter() - t0)
    return record, study
