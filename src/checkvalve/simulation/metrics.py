"""Derived quantities of one periodic revolution: volumes, valve timing, extremes, force budget.

Volumes come from the integrator's quadratures (exact to the integration tolerance); timing and
extremes from the output grid (0.1 degree by default), with crossing angles interpolated linearly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from checkvalve.model import FORCE_TERMS, OUTPUT_NAMES, QUADRATURE_NAMES, VALVES
from checkvalve.simulation.integrate import Revolution

__all__ = ["ValveTiming", "valve_timing", "revolution_metrics"]


@dataclass(frozen=True)
class ValveTiming:
    """Crank angles [deg after TDC, 0-360] of the main opening of a valve; None where it does not happen.

    The main opening is the longest interval with the disc off its seat (``x > 0``); ``openings``
    counts all intervals (more than one means the disc bounced off its seat).
    """

    opens: float | None
    reaches_stop: float | None
    leaves_stop: float | None
    closes: float | None
    openings: int


def _crossings(angle: np.ndarray, signal: np.ndarray) -> list[tuple[float, bool]]:
    """(angle, rising) where ``signal > 0`` changes, linearly interpolated, over one periodic revolution."""
    above = signal > 0
    out = []
    for k in np.nonzero(above[1:] != above[:-1])[0]:
        s0, s1 = signal[k], signal[k + 1]
        frac = s0 / (s0 - s1) if s1 != s0 else 0.0
        out.append((float(angle[k] + frac * (angle[k + 1] - angle[k])) % 360.0, bool(above[k + 1])))
    return out


def valve_timing(angle_deg: np.ndarray, x: np.ndarray, x_stop: float) -> ValveTiming:
    """Timing of the main opening of a valve from its position ``x`` over one periodic revolution.

    ``angle_deg`` runs from 0 to 360 with the first and last samples the same instant.

    Parameters
    ----------
    angle_deg : numpy.ndarray
        Crank angle after top dead centre [deg], shape (N+1,), from 0 to 360.
    x : numpy.ndarray
        Disc position [m], shape (N+1,), on the same grid.
    x_stop : float
        Maximum opening of the valve [m].

    Returns
    -------
    ValveTiming
        Opening, reaching and leaving the stop, and closing angles [deg] of the longest interval with the
        disc off its seat (None where an event does not happen), and the number of openings.
    """
    edges = _crossings(angle_deg, x)
    if not edges:
        return ValveTiming(None, None, None, None, 0)
    rises = [a for a, up in edges if up]
    falls = [a for a, up in edges if not up]
    # pair every rise with the next fall, going round the revolution
    intervals = []
    for a in rises:
        later = [f for f in falls if (f - a) % 360.0 > 0]
        if later:
            f = min(later, key=lambda f: (f - a) % 360.0)
            intervals.append((a, f, (f - a) % 360.0))
    if not intervals:
        return ValveTiming(None, None, None, None, 0)
    opens, closes, length = max(intervals, key=lambda iv: iv[2])

    def inside(angle: float) -> bool:
        return (angle - opens) % 360.0 <= length

    stop_edges = [(a, up) for a, up in _crossings(angle_deg, x - x_stop) if inside(a)]
    reach = [a for a, up in stop_edges if up]
    leave = [a for a, up in stop_edges if not up]

    def first(angles):
        return min(angles, key=lambda a: (a - opens) % 360.0) if angles else None

    def last(angles):
        return max(angles, key=lambda a: (a - opens) % 360.0) if angles else None

    return ValveTiming(opens, first(reach), last(leave), closes, len(intervals))


def revolution_metrics(rev: Revolution, outputs: np.ndarray, x_stop: dict[str, float], period: float) -> dict:
    """The metrics of one periodic revolution (SI unless the key says otherwise).

    Parameters
    ----------
    rev : Revolution
        The revolution on its output grid, starting at top dead centre.
    outputs : numpy.ndarray
        The model outputs on the same grid, shape (N+1, len(OUTPUT_NAMES)).
    x_stop : dict of str to float
        Maximum opening per valve [m].
    period : float
        Duration of the revolution [s].

    Returns
    -------
    dict
        ``delivery_m3`` and ``intake_m3`` [m^3 per revolution], ``backflow_m3`` per valve [m^3],
        ``load_pressure_pa`` (``min``, ``mean``, ``max``) and ``cylinder_pressure_pa`` (``min``, ``max``)
        [Pa], ``vo_flow_mean_m3_s`` [m^3/s], and per valve ``valve_timing`` (:class:`ValveTiming`),
        ``max_reynolds`` [1], ``max_pressure_force_n``, ``force_budget_n`` and ``force_budget_open_n`` [N]
        (the last None for a term where the disc is never between seat and stop).

    Notes
    -----
    The force budget is the largest ``|F|`` of each term of Eq. (20) (and the steady flow force),
    whether or not the term acts in the dynamics, over the whole revolution (``force_budget_n``, where
    seat and stop impacts dominate: the transient flow force includes an added mass times the impact
    deceleration) and over the samples with the disc between seat and stop (``force_budget_open_n``,
    the phase the paper's Section 5 discusses).

    References
    ----------
    Eqs. (18) and (20) and Section 5 of the seed paper.
    """
    y = {name: outputs[:, i] for i, name in enumerate(OUTPUT_NAMES)}
    q = dict(zip(QUADRATURE_NAMES, rev.q[-1], strict=True))
    angle = rev.tau * 360.0
    P_cyl, P_load = rev.z[:, 0], rev.z[:, 1]
    out = {
        "delivery_m3": q["Q_delivery"],
        "intake_m3": q["Q_inlet"],
        "backflow_m3": {v: -q[f"backflow_{v}"] for v in VALVES},
        "load_pressure_pa": {"min": float(P_load.min()), "mean": q["P_load"] / period, "max": float(P_load.max())},
        "cylinder_pressure_pa": {"min": float(P_cyl.min()), "max": float(P_cyl.max())},
        "vo_flow_mean_m3_s": q["Q_vo"] / period,
        "valve_timing": {},
        "max_reynolds": {},
        "max_pressure_force_n": {},
        "force_budget_n": {},
        "force_budget_open_n": {},
    }
    for i, v in enumerate(VALVES):
        out["valve_timing"][v] = valve_timing(angle, rev.z[:, 2 + 2 * i], x_stop[v])
        out["max_reynolds"][v] = float(np.max(y[f"{v}_Re"]))
        out["max_pressure_force_n"][v] = float(np.max(y[f"{v}_F_pressure"]))
        out["force_budget_n"][v] = {t: float(np.max(np.abs(y[f"{v}_F_{t}"]))) for t in FORCE_TERMS}
        x = rev.z[:, 2 + 2 * i]
        free = (x > 0) & (x < x_stop[v])  # disc off the seat and off the stop
        out["force_budget_open_n"][v] = {
            t: (float(np.max(np.abs(y[f"{v}_F_{t}"][free]))) if free.any() else None) for t in FORCE_TERMS
        }
    return out
