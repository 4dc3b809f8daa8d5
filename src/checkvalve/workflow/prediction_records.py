"""The records of the pump's predictions: per condition and quantity, the GUM and Monte Carlo intervals.

What :func:`checkvalve.workflow.prediction.propagate_to_predictions` returns (``pump.json``'s
``predictions``): a :class:`Propagation` of one :class:`ConditionPredictions` per condition, each with a
:class:`Prediction` per quantity of :data:`checkvalve.workflow.prediction.PREDICTIONS`: its
:class:`GumInterval`, its :class:`MonteCarloInterval` and their comparison by JCGM 101 section 8
(:class:`Jcgm101Check`).
"""

from __future__ import annotations

from dataclasses import dataclass

from checkvalve.schemas import Record, entry

__all__ = [
    "GumInterval",
    "MonteCarloInterval",
    "Jcgm101Check",
    "Prediction",
    "ConditionPredictions",
    "Propagation",
]


@dataclass(frozen=True)
class GumInterval(Record):
    """First order (GUM): standard uncertainty ``u``, ``y +- 1.96 u``, each group's share of the variance and
    part of ``u``, and the second-order term over one standard deviation in units of ``u`` (None: not computable)."""

    u: float | None
    ci95: tuple[float | None, float | None]
    budget_share: dict[str, float | None]
    budget_u: dict[str, float | None]
    nonlinearity: float | None


@dataclass(frozen=True)
class MonteCarloInterval(Record):
    """Monte Carlo (JCGM 101): mean, standard deviation, the 2.5 % and 97.5 % quantiles with their bootstrap
    standard errors, the valid samples, and whether the interval holds the nominal prediction."""

    mean: float
    std: float
    ci95: tuple[float, float]
    ci95_endpoint_se: tuple[float, float]
    samples: int
    contains_nominal: bool


@dataclass(frozen=True)
class Jcgm101Check(Record):
    """JCGM 101 section 8: the endpoint differences of the GUM and Monte Carlo intervals against the numerical
    tolerance (``ndig`` significant digits of ``u``), and whether they are within two bootstrap standard errors."""

    d_low: float
    d_high: float
    tolerance: float
    validated: bool
    ndig: float
    within_sampling_noise: bool


@dataclass(frozen=True)
class Prediction(Record):
    """One predicted quantity at one condition [``unit``]: nominal, GUM and Monte Carlo (None with fewer than
    two valid samples, and then no ``values``), their comparison, and the Monte Carlo values."""

    label: str
    unit: str
    nominal: float
    gum: GumInterval
    monte_carlo: MonteCarloInterval | None
    jcgm101_section8: Jcgm101Check | None
    values: tuple[float, ...] | None = entry(optional=True, default=None)


@dataclass(frozen=True)
class ConditionPredictions(Record):
    """The predictions at one condition, the solves that failed also when repeated with tighter integrator
    tolerances (left out of the distributions, and said so; the first five reasons), and how many solves
    needed that repetition (and then succeeded or failed)."""

    failed_points: int
    failure_reasons: tuple[str, ...]
    predictions: dict[str, Prediction]
    retried_points: int = entry(optional=True, default=0)


@dataclass(frozen=True)
class Propagation(Record):
    """What :func:`propagate_to_predictions` computed: the predictions per condition, the Monte Carlo samples
    and seed, and the number of GUM solves."""

    conditions: dict[str, ConditionPredictions]
    samples: int
    seed: int
    gum_points: int
