"""Uncertain inputs: a value with a tolerance or a standard uncertainty and a distribution.

- ``tolerance`` is a +- bound, as in the paper's tables. Without ``std`` it is the half-width of a
  rectangular distribution (standard uncertainty ``tolerance / sqrt(3)``, GUM 4.3.7), or of a
  triangular one (``tolerance / sqrt(6)``).
- ``std`` is a standard uncertainty; its default distribution is normal.
- Both may be given (e.g. an index measured with a bound and a GUM uncertainty): Eq. (31) then moves
  the input by ``tolerance`` and GUM and Monte Carlo use ``std``.
- ``distribution="given"`` takes a ``sampler(rng, n)`` that draws the input's samples (``std``
  required for GUM).
- The other shapes of JCGM 101 6.4 (see :mod:`checkvalve.uncertainty.distributions`): ``"arcsine"``
  (U-shaped, half-width ``tolerance``), ``"trapezoidal"`` (base half-width ``tolerance``, top ``beta``
  times that), ``"curvilinear_trapezoidal"`` (a rectangle of half-width ``tolerance`` whose limits are
  each known to ``+- limit_tolerance``) and ``"student_t"`` (location ``value``, scale ``std`` =
  ``s / sqrt(n)``, ``dof`` = ``nu``; GUM takes ``std`` as the standard uncertainty with ``nu`` degrees of
  freedom, GUM G.3, while its standard deviation is ``std sqrt(nu / (nu - 2))``, JCGM 101 6.4.9).
- ``dof`` gives any input's standard uncertainty its degrees of freedom (GUM G.3, G.4.2) for the
  Welch-Satterthwaite formula; None is infinite (a rectangular bound taken as exact, GUM G.4.2).

Inputs with neither, or zero, are exact.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import stats

from checkvalve.uncertainty import distributions

__all__ = ["UncertainInput", "DISTRIBUTIONS", "sample_inputs"]

#: the distribution names; ``"given"`` stays last (files take every other one)
DISTRIBUTIONS = ("rectangular", "normal", "triangular", *distributions.SHAPES, "given")


@dataclass(frozen=True)
class UncertainInput:
    """One named input quantity (see the module docstring)."""

    name: str
    value: float
    tolerance: float | None = None
    std: float | None = None
    distribution: str | None = None
    unit: str = ""
    sampler: Callable[[np.random.Generator, int], np.ndarray] | None = None
    dof: float | None = None
    beta: float | None = None
    limit_tolerance: float | None = None

    def __post_init__(self):
        if not math.isfinite(self.value):
            raise ValueError(f"input {self.name!r}: the value must be finite, not {self.value}")
        for label, v in (("tolerance", self.tolerance), ("std", self.std)):
            if v is not None and not (math.isfinite(v) and v >= 0):
                raise ValueError(f"input {self.name!r}: the {label} must be zero or positive, not {v}")
        if self.distribution is not None and self.distribution not in DISTRIBUTIONS:
            raise ValueError(
                f"input {self.name!r}: distribution {self.distribution!r} is not one of {', '.join(DISTRIBUTIONS)}"
            )
        if self.kind == "given" and (self.sampler is None or self.std is None):
            raise ValueError(f"input {self.name!r}: a 'given' distribution needs a sampler and a std")
        if self.kind == "normal" and self.std is None and self.tolerance:
            raise ValueError(f"input {self.name!r}: a normal distribution needs a std, not only a tolerance")
        self._check_shape()

    def _check_shape(self):
        """The parameters of the JCGM 101 shapes and the degrees of freedom."""
        name, kind = self.name, self.kind
        if self.dof is not None and not self.dof > 0:  # also rejects NaN
            raise ValueError(f"input {name!r}: the dof must be positive (or None for infinite), not {self.dof}")
        shape_parameters = (
            ("beta", self.beta, "trapezoidal"),
            ("limit_tolerance", self.limit_tolerance, "curvilinear_trapezoidal"),
        )
        for label, v, owner in shape_parameters:
            if v is not None and kind != owner:
                raise ValueError(f"input {name!r}: {label} belongs to a {owner} distribution, not a {kind} one")
            if v is None and kind == owner:
                raise ValueError(f"input {name!r}: a {owner} distribution needs a {label}")
        if kind == "trapezoidal" and not 0 <= self.beta <= 1:
            raise ValueError(f"input {name!r}: beta must be between 0 and 1, not {self.beta}")
        if kind == "curvilinear_trapezoidal":
            if self.tolerance is None or self.std is not None:
                raise ValueError(f"input {name!r}: a curvilinear_trapezoidal distribution takes a tolerance, not a std")
            d, a = self.limit_tolerance, self.tolerance
            if not (0 <= d < a or d == a == 0):  # JCGM 101 6.4.3.1: the limits' ranges do not overlap
                raise ValueError(f"input {name!r}: limit_tolerance must be at least 0 and below tolerance {a}, not {d}")
        if kind == "student_t" and (self.std is None or self.dof is None or math.isinf(self.dof)):
            raise ValueError(f"input {name!r}: a student_t distribution needs a std (its scale) and a finite dof")

    @property
    def kind(self) -> str:
        """The distribution in use: as given, else normal with a std, else rectangular."""
        if self.distribution is not None:
            return self.distribution
        return "normal" if self.std is not None else "rectangular"

    @property
    def standard_uncertainty(self) -> float:
        """``u(x)``: ``std``, else from the tolerance: over sqrt(3) (rectangular), sqrt(6) (triangular), by the
        formulas of :mod:`~checkvalve.uncertainty.distributions` for the other shapes."""
        if self.std is not None:
            return float(self.std)
        if not self.tolerance:
            return 0.0
        if self.kind in distributions.SHAPES:
            return distributions.standard_deviation(self.kind, float(self.tolerance), self.beta, self.limit_tolerance)
        return float(self.tolerance) / (math.sqrt(6.0) if self.kind == "triangular" else math.sqrt(3.0))

    @property
    def standard_deviation(self) -> float:
        """The standard deviation of the distribution: ``standard_uncertainty``, except for a ``student_t``
        input, whose is ``std sqrt(dof / (dof - 2))`` (infinite for ``dof <= 2``, JCGM 101 6.4.9.4)."""
        if self.kind == "student_t":
            return distributions.standard_deviation("student_t", float(self.std), dof=self.dof)
        return self.standard_uncertainty

    @property
    def eq31_step(self) -> float:
        """How far Eq. (31) moves the input: its tolerance, else its standard uncertainty."""
        return float(self.tolerance) if self.tolerance is not None else self.standard_uncertainty

    @property
    def half_width(self) -> float:
        """Half-width of the rectangular, triangular, arcsine or trapezoidal (base) distribution, the nominal one
        of the curvilinear trapezoid, or the scale of a ``student_t``."""
        if self.kind == "student_t":
            return float(self.std)
        if self.tolerance is not None and self.std is None:
            return float(self.tolerance)
        if self.kind in distributions.SHAPES:
            return distributions.half_width_for(self.kind, self.standard_uncertainty, self.beta)
        return self.standard_uncertainty * (math.sqrt(6.0) if self.kind == "triangular" else math.sqrt(3.0))

    def quantile(self, u: np.ndarray) -> np.ndarray:
        """The inverse distribution function at probabilities ``u`` (for correlated sampling).

        Parameters
        ----------
        u : numpy.ndarray
            Probabilities in (0, 1), any shape.

        Returns
        -------
        numpy.ndarray
            Input values, in the input's unit, shape of ``u``; the nominal value everywhere for an exact
            input.

        Raises
        ------
        ValueError
            For a ``"given"`` distribution, which has no quantile function here.

        References
        ----------
        JCGM 101:2008, Evaluation of measurement data - Supplement 1 to the GUM - Propagation of distributions
        using a Monte Carlo method, 6.4 (the distributions) and 6.4.8 (correlated inputs).
        """
        kind = self.kind
        if self.standard_uncertainty == 0.0:
            return np.full(np.shape(u), self.value)
        if kind == "normal":
            return self.value + self.standard_uncertainty * stats.norm.ppf(u)
        a = self.half_width
        if kind == "rectangular":
            return self.value + a * (2.0 * u - 1.0)
        if kind == "triangular":
            return self.value + a * np.where(u < 0.5, np.sqrt(2.0 * u) - 1.0, 1.0 - np.sqrt(2.0 * (1.0 - u)))
        if kind in distributions.SHAPES:
            return self.value + distributions.quantile(kind, u, a, self.beta, self.limit_tolerance, self.dof)
        raise ValueError(f"input {self.name!r}: a 'given' distribution cannot be correlated")

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` independent draws.

        Parameters
        ----------
        rng, n
            The random generator and the number of draws, as in :func:`~checkvalve.uncertainty.distributions.sample`.

        Returns
        -------
        numpy.ndarray
            Shape (n,), in the input's unit, from its distribution (rectangular, normal, triangular, one of
            :mod:`~checkvalve.uncertainty.distributions` or the given sampler); the nominal value repeated for an
            exact input.

        References
        ----------
        JCGM 101:2008, Evaluation of measurement data - Supplement 1 to the GUM - Propagation of distributions
        using a Monte Carlo method, 6.4 (probability density functions of the inputs).
        """
        if self.standard_uncertainty == 0.0 and self.kind != "given":
            return np.full(n, self.value)
        kind = self.kind
        if kind == "normal":
            return rng.normal(self.value, self.standard_uncertainty, n)
        if kind == "rectangular":
            a = self.half_width
            return rng.uniform(self.value - a, self.value + a, n)
        if kind == "triangular":
            a = self.half_width
            return rng.triangular(self.value - a, self.value, self.value + a, n)
        if kind in distributions.SHAPES:
            return self.value + distributions.sample(
                kind, rng, n, self.half_width, self.beta, self.limit_tolerance, self.dof
            )
        return np.asarray(self.sampler(rng, n), dtype=float).reshape(n)


def sample_inputs(
    inputs: list[UncertainInput], rng: np.random.Generator, n: int, correlation: np.ndarray | None
) -> dict[str, np.ndarray]:
    """``n`` joint draws of every input.

    Independent inputs are drawn directly. Correlated ones (non-zero off-diagonal ``correlation``)
    through a Gaussian copula: normal scores with that correlation, mapped through each input's
    quantile function. Each input keeps its own distribution, whichever it is (but ``"given"``). For
    normal inputs this is the multivariate normal of JCGM 101 6.4.8 exactly; for the others the
    correlation ``r`` holds for the normal scores, and the inputs' own (Pearson) correlation is not
    exactly ``r``: for uniform marginals it is ``6/pi asin(r/2)`` (Kruskal 1958), within 0.02 of ``r``
    (tests/unit/uncertainty/test_distributions.py checks that and the other shapes' distance from ``r``).

    Parameters
    ----------
    inputs : list of UncertainInput
        The inputs, in the order of ``correlation``.
    rng : numpy.random.Generator
        The random generator.
    n : int
        Number of trials.
    correlation : numpy.ndarray or None
        Correlation matrix, shape (len(inputs), len(inputs)), positive definite on the correlated
        inputs; None for independent inputs.

    Returns
    -------
    dict of str to numpy.ndarray
        Input name -> draws of shape (n,).

    Raises
    ------
    numpy.linalg.LinAlgError
        If the correlation matrix of the correlated inputs is not positive definite.
    ValueError
        If a correlated input has a ``"given"`` distribution.

    References
    ----------
    JCGM 101:2008, Evaluation of measurement data - Supplement 1 to the GUM - Propagation of distributions
    using a Monte Carlo method, 6.4.8.
    """
    out = {}
    if correlation is None:
        correlated = np.zeros(len(inputs), dtype=bool)
    else:
        off = np.abs(correlation - np.eye(len(inputs))) > 0
        correlated = off.any(axis=1)
    idx = np.nonzero(correlated)[0]
    if idx.size:
        R = correlation[np.ix_(idx, idx)]
        L = np.linalg.cholesky(R)
        z = rng.standard_normal((n, idx.size)) @ L.T
        u = stats.norm.cdf(z)
        for j, i in enumerate(idx):
            out[inputs[i].name] = inputs[i].quantile(u[:, j])
    for i, inp in enumerate(inputs):
        if not correlated[i]:
            out[inp.name] = inp.sample(rng, n)
    return out
