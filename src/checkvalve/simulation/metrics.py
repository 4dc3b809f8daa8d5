"""Derived quantities of one periodic revolution: volumes, valve timing, extremes, force budget.

Volumes come from the integrator's quadratures (exact to the integration tolerance); extremes from the
output grid (0.1 degree by default). Valve events are found on the grid as sign changes of ``x`` (the
disc's lift; negative: seat compressed) and ``x - x_stop`` and then located between the two grid
points by a bracketed root solve on the integrator itself (:func:`event_locator`), to 1e-5 degree;
without a locator they are interpolated linearly on the grid.

Linear interpolation is not good enough for a seat impact: the disc arrives at 0.13-0.19 m/s and is
stopped within a few hundredths of a degree, so the lift is kinked inside the grid interval and the
interpolated angle is late, by up to 0.05 degree at the delivery seat and by up to a whole interval
at the stiffer inlet seat (where it lands within 0.001 degree of the next grid point), whatever the
true angle: the Monte Carlo values of a closing angle cluster on the grid.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from checkvalve.model import FORCE_TERMS, OUTPUT_NAMES, QUADRATURE_NAMES, VALVES
from checkvalve.simulation.integrate import Revolution

__all__ = ["ValveTiming", "valve_timing", "event_locator", "flow_metrics", "revolution_metrics"]

log = logging.getLogger(__name__)

#: (grid index k, level) -> crank angle [deg] where the position crosses ``level`` between samples k and k+1
Locator = Callable[[int, float], float]

_EVENT_XTOL_DEG = 1e-5  # the located angle's tolerance: ten times below the 1e-4 degree asked of it
_MAX_ITERATIONS = 60


@dataclass(frozen=True)
class ValveTiming:
    """Crank angles [deg after TDC, 0-360] of the main opening of a valve; None where it does not happen.

    The **main opening** is the interval with the disc off its seat (``x > 0``) that holds the
    revolution's largest lift. ``opens`` is its lift-off (the last rise of ``x`` through 0 before the
    largest lift) and ``closes`` its first seating (the first fall of ``x`` through 0 after it);
    ``reaches_stop`` is the first arrival at the stop (``x = x_stop``) within it and ``leaves_stop`` the
    last departure. ``openings`` counts every interval off the seat (more than one: the disc bounced).

    These angles do not jump when a bounce appears or disappears: a bounce off the seat at closing
    grows from zero amplitude *after* the first seating (which ``closes`` is), chatter at opening
    *before* the last lift-off (which ``opens`` is), and neither holds the largest lift. (The end of
    the last bounce, by contrast, would jump by the bounce's length as it appears.) That holds for bounces
    of that shape, the ones the model shows; a grazing touch of the seat appearing before the main seating
    would move ``closes`` by its length, and an excursion shorter than one grid cell is not seen.
    """

    opens: float | None
    reaches_stop: float | None
    leaves_stop: float | None
    closes: float | None
    openings: int


def _sign_changes(signal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Grid indices k of the rises (``signal > 0`` from sample k+1) and the falls of ``signal``."""
    above = signal > 0
    rises = np.nonzero(~above[:-1] & above[1:])[0]
    falls = np.nonzero(above[:-1] & ~above[1:])[0]
    return rises, falls


def _interpolated(angle: np.ndarray, signal: np.ndarray) -> Locator:
    """The linear interpolation of ``signal`` (position) on the grid, as a :data:`Locator`."""

    def locate(k: int, level: float) -> float:
        s0, s1 = signal[k] - level, signal[k + 1] - level
        frac = s0 / (s0 - s1) if s1 != s0 else 0.0
        return float(angle[k] + frac * (angle[k + 1] - angle[k]))

    return locate


def valve_timing(angle_deg: np.ndarray, x: np.ndarray, x_stop: float, locate: Locator | None = None) -> ValveTiming:
    """Timing of the main opening of a valve from its position ``x`` over one periodic revolution.

    ``angle_deg`` runs from 0 to 360 with the first and last samples the same instant. The events are
    found on the grid and each located between its two samples by ``locate`` (see :class:`ValveTiming`
    for what they are).

    Parameters
    ----------
    angle_deg : numpy.ndarray
        Crank angle after top dead centre [deg], shape (N+1,), from 0 to 360.
    x : numpy.ndarray
        Disc position [m], shape (N+1,), on the same grid.
    x_stop : float
        Maximum opening of the valve [m].
    locate : callable or None, optional
        ``locate(k, level)`` -> the crank angle [deg] in ``[angle_deg[k], angle_deg[k+1]]`` where the
        position crosses ``level`` [m] (0 or ``x_stop``), e.g. from :func:`event_locator`; None for the
        linear interpolation of ``x`` on the grid.

    Returns
    -------
    ValveTiming
        Opening, reaching and leaving the stop, and closing angles [deg] of the main opening (None where
        an event does not happen), and the number of openings.
    """
    angle_deg, x = np.asarray(angle_deg, dtype=float), np.asarray(x, dtype=float)
    locate = locate or _interpolated(angle_deg, x)
    n = x.size - 1  # intervals; sample n is sample 0 one revolution later
    rises, falls = _sign_changes(x)
    peak = int(np.argmax(x[:n]))
    if rises.size == 0 or falls.size == 0 or x[peak] <= 0:
        return ValveTiming(None, None, None, None, 0)
    # lift-off: the last rise before the peak (going back round the revolution); seating: the first fall after
    rise = int(rises[np.argmin((peak - rises - 1) % n)])
    fall = int(falls[np.argmin((falls - peak) % n)])
    span = (fall - rise) % n

    def inside(k: np.ndarray) -> np.ndarray:
        return k[(k - rise) % n < span]

    stop_rises, stop_falls = (inside(k) for k in _sign_changes(x - x_stop))
    reach = int(stop_rises[np.argmin((stop_rises - rise) % n)]) if stop_rises.size else None
    leave = int(stop_falls[np.argmax((stop_falls - rise) % n)]) if stop_falls.size else None

    def at(k: int | None, level: float) -> float | None:
        return None if k is None else locate(k, level) % 360.0

    return ValveTiming(at(rise, 0.0), at(reach, x_stop), at(leave, x_stop), at(fall, 0.0), int(rises.size))


def _bracketed_root(
    f: Callable[[float], tuple[float, float]], b: float, fa: float, fb: float, slope_a: float, xtol: float
) -> tuple[float, int]:
    """A root of ``f`` in ``[0, b]`` (``fa = f(0)`` and ``fb = f(b)`` of opposite signs): Newton steps where
    they stay inside the bracket, Illinois (modified regula falsi) steps where not.

    ``f(d) -> (value, slope)``; ``slope_a`` is the slope at 0. Stops at a Newton step shorter than ``xtol``,
    taken without evaluating ``f`` there (the error after it is of the order of its square), or when the
    bracket is shorter; returns ``(root, evaluations)``.
    """
    a, d, fd, slope = 0.0, 0.0, fa, slope_a
    kept = 0  # which end the last step kept: -1 a, +1 b (Illinois halves an end's value kept twice)
    for evaluations in range(_MAX_ITERATIONS):
        newton = d - fd / slope if slope != 0.0 else math.nan
        is_newton = a < newton < b
        if is_newton and abs(newton - d) < xtol:
            return newton, evaluations
        c = newton if is_newton else (a * fb - b * fa) / (fb - fa)
        fc, slope = f(c)
        d, fd = c, fc
        if fc == 0.0:
            return c, evaluations + 1
        if (fc > 0) == (fb > 0):
            b, fb = c, fc
            if kept == -1 and not is_newton:
                fa /= 2.0
            kept = -1
        else:
            a, fa = c, fc
            if kept == 1 and not is_newton:
                fb /= 2.0
            kept = 1
        if b - a < xtol:
            return c, evaluations + 1
    log.warning("valve event not located to %.3g of a revolution in %d evaluations", xtol, _MAX_ITERATIONS)
    return d, _MAX_ITERATIONS


def event_locator(integrator, rev: Revolution, p: np.ndarray, state: int, xtol_deg: float = _EVENT_XTOL_DEG) -> Locator:
    """A :data:`Locator` for position state ``state`` that solves for the crossing on the integrator.

    For a sign change between grid samples k and k+1 the function ``g(d) = x(tau_k + d) - level`` is the
    position integrated from sample k (its state is known) over a duration ``d``
    (:meth:`~checkvalve.simulation.integrate.RevolutionIntegrator.advance`); its slope is the disc
    velocity, the next state, so the bracketed solve takes Newton steps (two or three evaluations for
    a seat impact, where the disc arrives at constant speed; Illinois steps where a Newton step leaves
    the bracket, e.g. a disc creeping off its stop).

    Parameters
    ----------
    integrator : RevolutionIntegrator
        The integrator that made ``rev``.
    rev : Revolution
        The revolution on its output grid.
    p : numpy.ndarray
        The parameter vector of the revolution.
    state : int
        Index of the position in :data:`~checkvalve.model.STATE_NAMES`; its velocity is the next state.
    xtol_deg : float, optional
        Tolerance on the located angle [deg].

    Returns
    -------
    callable
        ``locate(k, level)`` -> crank angle [deg].

    Raises
    ------
    SolverError
        (from the returned callable) If CVODES fails between the two samples.
    """
    period = 2.0 * math.pi / float(p[integrator.model.parameter_names.index("condition.speed")])

    def locate(k: int, level: float) -> float:
        z0, tau0 = rev.z[k], float(rev.tau[k])
        h = float(rev.tau[k + 1]) - tau0

        def g(d: float) -> tuple[float, float]:
            z = integrator.advance(z0, tau0, p, d)
            return float(z[state]) - level, float(z[state + 1]) * period  # [m], [m per revolution]

        fa, fb = float(z0[state]) - level, float(rev.z[k + 1, state]) - level
        if fa == 0.0:
            return 360.0 * tau0
        d, _ = _bracketed_root(g, h, fa, fb, float(z0[state + 1]) * period, xtol_deg / 360.0)
        return 360.0 * (tau0 + d)

    return locate


def flow_metrics(
    rev: Revolution,
    x_stop: dict[str, float],
    period: float,
    locators: dict[str, Locator] | None = None,
) -> dict:
    """The metrics of one periodic revolution that need no model outputs: volumes, pressures and valve timing.

    Parameters
    ----------
    rev : Revolution
        The revolution on its output grid, starting at top dead centre.
    x_stop : dict of str to float
        Maximum opening per valve [m].
    period : float
        Duration of the revolution [s].
    locators : dict of str to callable, optional
        Per valve, how to locate its events between grid samples (:func:`event_locator`); a valve without
        one has them interpolated linearly on the grid.

    Returns
    -------
    dict
        ``delivery_m3`` and ``intake_m3`` [m^3 per revolution], ``backflow_m3`` per valve [m^3],
        ``load_pressure_pa`` (``min``, ``mean``, ``max``) and ``cylinder_pressure_pa`` (``min``, ``max``)
        [Pa], ``vo_flow_mean_m3_s`` [m^3/s], and per valve ``valve_timing`` (:class:`ValveTiming`).

    References
    ----------
    Eq. (18) of the seed paper (the flows whose quadratures are the volumes).
    """
    q = dict(zip(QUADRATURE_NAMES, rev.q[-1], strict=True))
    angle = rev.tau * 360.0
    P_cyl, P_load = rev.z[:, 0], rev.z[:, 1]
    return {
        "delivery_m3": q["Q_delivery"],
        "intake_m3": q["Q_inlet"],
        "backflow_m3": {v: -q[f"backflow_{v}"] for v in VALVES},
        "load_pressure_pa": {"min": float(P_load.min()), "mean": q["P_load"] / period, "max": float(P_load.max())},
        "cylinder_pressure_pa": {"min": float(P_cyl.min()), "max": float(P_cyl.max())},
        "vo_flow_mean_m3_s": q["Q_vo"] / period,
        "valve_timing": {
            v: valve_timing(angle, rev.z[:, 2 + 2 * i], x_stop[v], (locators or {}).get(v))
            for i, v in enumerate(VALVES)
        },
    }


def revolution_metrics(
    rev: Revolution,
    outputs: np.ndarray,
    x_stop: dict[str, float],
    period: float,
    locators: dict[str, Locator] | None = None,
) -> dict:
    """The metrics of one periodic revolution (SI unless the key says otherwise): :func:`flow_metrics` and
    those read off the model outputs.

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
    locators : dict of str to callable, optional
        As :func:`flow_metrics` takes them.

    Returns
    -------
    dict
        :func:`flow_metrics`'s entries, and per valve ``max_reynolds`` [1], ``max_pressure_force_n``,
        ``force_budget_n`` and ``force_budget_open_n`` [N] (the last None for a term where the disc is
        never between seat and stop).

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
    out = flow_metrics(rev, x_stop, period, locators)
    out |= {"max_reynolds": {}, "max_pressure_force_n": {}, "force_budget_n": {}, "force_budget_open_n": {}}
    for i, v in enumerate(VALVES):
        out["max_reynolds"][v] = float(np.max(y[f"{v}_Re"]))
        out["max_pressure_force_n"][v] = float(np.max(y[f"{v}_F_pressure"]))
        out["force_budget_n"][v] = {t: float(np.max(np.abs(y[f"{v}_F_{t}"]))) for t in FORCE_TERMS}
        x = rev.z[:, 2 + 2 * i]
        free = (x > 0) & (x < x_stop[v])  # disc off the seat and off the stop
        out["force_budget_open_n"][v] = {
            t: (float(np.max(np.abs(y[f"{v}_F_{t}"][free]))) if free.any() else None) for t in FORCE_TERMS
        }
    return out
