"""Figure 16 of the paper: the inlet valve's opening with stiction on (Eq. 16) for a range of oil films.

At :data:`FIGURE16_CONDITION`, for the film thicknesses :data:`FIGURE16_FILMS_M` (the paper's legend is
not legible in our copy), each a cyclic steady state warm-started from the stiction-free one, against it
and the measured inlet positions within :data:`FIGURE16_WINDOW_DEG`. The pump stage starts the runs ahead
of its Monte Carlo solves (:func:`start_stiction_runs`) and collects them with its force estimates
(:func:`checkvalve.workflow.force_estimates.estimate_forces`), whose smoothing of the traces this uses.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence

import numpy as np

from checkvalve.errors import CheckvalveError
from checkvalve.workflow import results as res
from checkvalve.workflow.force_estimates import DETECTION_WINDOW, _savgol

__all__ = [
    "FIGURE16_CONDITION",
    "FIGURE16_FILMS_M",
    "FIGURE16_WINDOW_DEG",
    "StictionStudy",
    "stiction_study",
    "stiction_run",
    "start_stiction_runs",
]

#: the condition Figure 16 is drawn at (the paper's: baseline)
FIGURE16_CONDITION = "baseline"
#: the stiction film thicknesses of Figure 16 [m]; below 5 um the inlet does not open within a revolution
FIGURE16_FILMS_M = (5e-6, 10e-6, 20e-6, 50e-6, 100e-6)
#: the crank angles of Figure 16 [deg after TDC]: the inlet valve's opening
FIGURE16_WINDOW_DEG = (30.0, 130.0)


@dataclasses.dataclass(frozen=True)
class StictionStudy:
    """Figure 16's curves and its record: the model's crank angles [deg after TDC], the inlet lift [m] of
    each converged run by its label (the stiction-free one first), and the measured angles and lifts within
    the window (None without a trace)."""

    angle_deg: np.ndarray
    lifts: dict[str, np.ndarray]
    traces_angle_deg: np.ndarray | None
    traces_lift: np.ndarray | None
    record: res.Figure16


def _half_lift(angle: np.ndarray, x: np.ndarray, x_stop: float) -> float | None:
    """The first crank angle [deg] at which the lift reaches half the stop (linear between samples)."""
    k = np.nonzero(x >= 0.5 * x_stop)[0]
    if k.size == 0 or k[0] == 0:
        return None
    i = int(k[0])
    f = (0.5 * x_stop - x[i - 1]) / (x[i] - x[i - 1])
    return float(angle[i - 1] + f * (angle[i] - angle[i - 1]))


def stiction_run(task: tuple):
    """One film of Figure 16 (one executor task): the cyclic steady state with stiction.

    Parameters
    ----------
    task : tuple
        ``(nominal, film)``: the stiction-free cyclic steady state (a ``SimulationResult``) and the film
        thickness [m].

    Returns
    -------
    SimulationResult or str
        The cyclic steady state with stiction, warm-started from the nominal's, or the one-line reason it failed.
    """
    from checkvalve.parameters.loader import with_values
    from checkvalve.simulation.simulator import PumpSimulator

    nominal, film = task
    ps = with_values(nominal.parameters, {"valve.film_thickness": film}, "Figure 16")
    ps = dataclasses.replace(ps, model=dataclasses.replace(ps.model, stiction=True))
    try:
        return PumpSimulator(ps).steady_state(nominal.condition, nominal.periodic.z0, nominal.periodic.vo_area)
    except CheckvalveError as exc:  # recorded, not raised: one film failing leaves the others
        return str(exc)


def start_stiction_runs(nominal, executor, films: Sequence[float] = FIGURE16_FILMS_M) -> list:
    """:func:`stiction_run` of each film submitted to ``executor`` (e.g. ahead of the Monte Carlo solves, so
    that they overlap).

    Parameters
    ----------
    nominal : SimulationResult
        The stiction-free cyclic steady state at Figure 16's condition.
    executor : concurrent.futures.Executor
        Where the runs go.
    films : sequence of float, optional
        The film thicknesses [m] (default Figure 16's).

    Returns
    -------
    list of concurrent.futures.Future
        One per film, in order; their results are what :func:`stiction_study` takes as ``solved``.
    """
    return [executor.submit(stiction_run, (nominal, h)) for h in films]


def stiction_study(
    nominal,
    experiment=None,
    films: Sequence[float] = FIGURE16_FILMS_M,
    synthetic: bool = False,
    solved: Sequence | None = None,
) -> StictionStudy:
    """The paper's Figure 16: the inlet valve's opening with stiction for a range of films ``films``.

    Parameters
    ----------
    nominal : SimulationResult
        The stiction-free cyclic steady state (its parameter set and condition are used).
    experiment : checkvalve.estimation.contact.Experiment or None, optional
        The measured inlet positions at the same condition (None: no comparison).
    films : sequence of float, optional
        Minimum oil-film thicknesses ``h`` of Eq. (16) [m].
    synthetic : bool, optional
        Whether the measured record's file says it is synthetic (recorded, shown in the figure).
    solved : sequence or None, optional
        Per film, :func:`stiction_run`'s outcome (e.g. from the futures of :func:`start_stiction_runs`);
        None: solved here, one after the other.

    Returns
    -------
    StictionStudy
        The curves and the record: per film, when the lift reaches half the stop, the delay against the
        stiction-free run, the RMS difference from the measured positions in the window, the largest
        stiction force.

    References
    ----------
    Eq. (16), Section 5 and Figure 16 of the seed paper.
    """
    t0 = time.perf_counter()
    pset, condition = nominal.parameters, nominal.condition
    x_stop = pset.inlet.x_stop
    angle = 360.0 * nominal.revolution.tau
    lo, hi = FIGURE16_WINDOW_DEG
    m_angle = m_lift = traces_half = None
    if experiment is not None:
        a = experiment.angle_deg
        keep = (a >= lo) & (a <= hi) & np.isfinite(experiment.position)
        m_angle, m_lift = a[keep], experiment.position[keep]
        revs = np.split(np.arange(a.size), np.nonzero(np.diff(a) < 0)[0] + 1)
        dt = float(np.median(np.diff(experiment.time)))
        smooth = _savgol(np.nan_to_num(experiment.position), DETECTION_WINDOW, 0, dt)
        halves = [h for r in revs if (h := _half_lift(a[r], smooth[r], x_stop)) is not None]
        traces_half = float(np.mean(halves)) if halves else None

    def run(film, result, message="") -> tuple[res.StictionRun, np.ndarray | None]:
        if result is None:
            return res.StictionRun(film, False, None, None, None, None, message), None
        x = result.state("x_inlet")
        rms = None
        if m_angle is not None:
            rms = float(1e3 * np.sqrt(np.mean((np.interp(m_angle, angle, x) - m_lift) ** 2)))
        free = (x > 0) & (x < x_stop)
        f_st = float(np.max(np.abs(result.output("inlet_F_stiction")[free]))) if film and free.any() else None
        ok = bool(result.periodic.converged)
        message = "" if ok else "; ".join(result.warnings)  # why it did not converge
        record = res.StictionRun(film, ok, _half_lift(angle, x, x_stop), None, rms, f_st, message)
        return record, x if ok else None

    free_run, free_lift = run(None, nominal)
    lifts = {"no stiction": free_lift}
    runs = []
    for i, h in enumerate(films):
        outcome = stiction_run((nominal, h)) if solved is None else solved[i]
        record, lift = run(h, None, outcome) if isinstance(outcome, str) else run(h, outcome)
        if record.half_lift_deg is not None and free_run.half_lift_deg is not None:
            record = dataclasses.replace(record, delay_deg=record.half_lift_deg - free_run.half_lift_deg)
        runs.append(record)
        if lift is not None:
            lifts[f"h = {h * 1e6:g} µm"] = lift
    figure = res.Figure16(
        condition=condition.name,
        window_deg=FIGURE16_WINDOW_DEG,
        stiction_free=free_run,
        runs=tuple(runs),
        traces=experiment.source if experiment is not None else None,
        traces_synthetic=synthetic,
        traces_half_lift_deg=traces_half,
        wall_time_s=time.perf_counter() - t0,
    )
    return StictionStudy(angle, lifts, m_angle, m_lift, figure)
