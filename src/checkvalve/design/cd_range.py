"""The Reynolds numbers the pump's valves see while open: the range a Cd design serves.

From the cyclic steady states of the operating conditions (:func:`pump_reynolds`): the Reynolds number
of each valve (Eq. 26) while its disc is off the seat, pooled over valves and conditions. Each
condition's revolution counts once, and within it every sample of the uniform crank-angle grid is an
equal time step, so the pooled distribution is time-weighted. Its 0.5 and 99.5 % points
(:data:`RANGE_QUANTILES`) bound the range; ``J`` quantiles of it are where the I-criterion averages the
prediction variance. :func:`reynolds_grid` is the log-uniform alternative of ``--re-range LO:HI``.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from checkvalve.errors import ParameterError
from checkvalve.parameters import ParameterSet

__all__ = ["RANGE_QUANTILES", "PumpReynolds", "pump_reynolds", "reynolds_grid"]

logger = logging.getLogger(__name__)

#: quantiles of the pooled open-valve Reynolds distribution that bound the pump's range
RANGE_QUANTILES = (0.005, 0.995)
_VALVES = ("inlet", "delivery")


@dataclass(frozen=True)
class PumpReynolds:
    """The Reynolds numbers [-] the pump's valves see while open, pooled and time-weighted.

    Parameters
    ----------
    low, high : float
        The range [-]: the 0.5 and 99.5 % points of the pooled distribution (or ``--re-range``).
    points : numpy.ndarray
        The ``J`` evaluation points of the I-criterion [-], shape ``(J,)``: quantiles of the distribution
        at the midpoints of ``J`` equal-probability bins between the range's quantiles (log-uniform for
        ``--re-range``).
    source : str
        ``"simulated"`` (cyclic steady states) or ``"--re-range"``.
    conditions : tuple of str
        The operating conditions simulated (empty for ``--re-range``).
    samples : dict
        ``(condition, valve)`` -> the open-valve Reynolds numbers [-] on the uniform crank-angle grid.
    open_fraction : dict
        ``(condition, valve)`` -> fraction of the revolution [-] the disc is off its seat.
    """

    low: float
    high: float
    points: np.ndarray
    source: str
    conditions: tuple[str, ...] = ()
    samples: dict = field(default_factory=dict)
    open_fraction: dict = field(default_factory=dict)

    def fraction_outside(
        self, re_min: float, re_max: float, valve: str | None = None
    ) -> dict[str, tuple[float, float]]:
        """Per condition, the fractions of the valves' open time [-] spent below ``re_min`` and above ``re_max``.

        Parameters
        ----------
        re_min, re_max : float
            A Reynolds range [-], e.g. the current bench's lowest and highest.
        valve : str or None, optional
            One valve's open time; None: both valves' open samples pooled.

        Returns
        -------
        dict of str to (float, float)
            Condition -> ``(below, above)``, each in [0, 1]; empty for ``--re-range``.
        """
        out = {}
        for c in self.conditions:
            s = [self.samples[(c, v)] for v in (_VALVES if valve is None else (valve,)) if (c, v) in self.samples]
            both = np.concatenate(s) if s else np.zeros(0)
            out[c] = (float(np.mean(both < re_min)), float(np.mean(both > re_max))) if both.size else (0.0, 0.0)
        return out


def _weighted_quantile(values: np.ndarray, weights: np.ndarray, levels: np.ndarray) -> np.ndarray:
    order = np.argsort(values)
    v, w = values[order], weights[order]
    cum = (np.cumsum(w) - 0.5 * w) / np.sum(w)
    return np.interp(levels, cum, v)


def pump_reynolds(
    pset: ParameterSet, conditions: Sequence[str] | None = None, *, points: int = 64, simulator=None
) -> PumpReynolds:
    """The open-valve Reynolds numbers of the pump's cyclic steady states, pooled and time-weighted.

    Parameters
    ----------
    pset : ParameterSet
        The pump (its Cd correlation included: the current estimate).
    conditions : sequence of str or None, optional
        Operating conditions by name (default all of :func:`~checkvalve.parameters.condition_names`).
    points : int, optional
        Evaluation points ``J`` of the I-criterion (default 64).
    simulator : PumpSimulator or None, optional
        A simulator of ``pset`` to reuse (default: one is built).

    Returns
    -------
    PumpReynolds
        Range (0.5 and 99.5 % points) [-], ``J`` quantiles, samples per condition and valve.

    Raises
    ------
    checkvalve.errors.ParameterError
        An unknown condition, ``points`` below 1, or no valve opens in any condition.
    checkvalve.errors.SolverError
        The cyclic steady state cannot be integrated.
    """
    from checkvalve.parameters import condition_names, load_condition
    from checkvalve.simulation.simulator import PumpSimulator

    if int(points) != points or points < 1:
        raise ParameterError(f"pump_reynolds: points must be a positive integer, not {points}")
    names = tuple(conditions) if conditions is not None else tuple(condition_names())
    sim = simulator or PumpSimulator(pset)
    samples, fractions, pooled, weights = {}, {}, [], []
    for name in names:
        result = sim.steady_state(load_condition(name))
        for v in _VALVES:
            re = result.output(f"{v}_Re")[:-1]  # the grid's last point is the next revolution's first
            is_open = result.state(f"x_{v}")[:-1] > 0.0
            samples[(name, v)] = re[is_open]
            fractions[(name, v)] = float(np.mean(is_open))
            pooled.append(re[is_open])
            weights.append(np.full(int(is_open.sum()), 1.0 / re.size))  # one revolution per condition
        for w in result.warnings:
            logger.info("pump_reynolds: %s: %s", name, w)
    values = np.concatenate(pooled) if pooled else np.zeros(0)
    if values.size == 0:
        raise ParameterError(f"pump_reynolds: no valve opens in the conditions {', '.join(names)}")
    w = np.concatenate(weights)
    lo, hi = _weighted_quantile(values, w, np.array(RANGE_QUANTILES))
    a, b = RANGE_QUANTILES
    levels = a + (b - a) * (np.arange(points) + 0.5) / points
    return PumpReynolds(
        float(lo), float(hi), _weighted_quantile(values, w, levels), "simulated", names, samples, fractions
    )


def reynolds_grid(low: float, high: float, points: int = 64) -> PumpReynolds:
    """The range given by ``--re-range LO:HI``: ``points`` log-uniform Reynolds numbers on [LO, HI].

    Parameters
    ----------
    low, high : float
        The range [-], ``0 < low < high``.
    points : int, optional
        Evaluation points ``J`` (default 64).

    Returns
    -------
    PumpReynolds
        With ``source = "--re-range"`` and no simulated samples.

    Raises
    ------
    checkvalve.errors.ParameterError
        ``low`` or ``high`` not positive and finite, ``low >= high``, or ``points`` below 1.
    """
    if not (np.isfinite(low) and np.isfinite(high) and low > 0 and high > 0):
        raise ParameterError(f"--re-range: LO and HI must be positive Reynolds numbers, not {low:g}:{high:g}")
    if low >= high:
        raise ParameterError(f"--re-range: expected LO < HI, got {low:g}:{high:g}")
    if int(points) != points or points < 1:
        raise ParameterError(f"--re-range: the evaluation points must be a positive integer, not {points}")
    return PumpReynolds(float(low), float(high), np.geomspace(low, high, int(points)), "--re-range")
