"""Uncertainty propagation through any function of named inputs: Eq. (31), GUM and JCGM 101 Monte Carlo.

``propagate(f, inputs, method)`` evaluates ``f(**values)``, where ``values`` holds each input by name
as a float (or, for Monte Carlo, a 1-D array of trials: ``f`` must be vectorised with numpy, or pass
``vectorized=False``). ``f`` may return a scalar or a 1-D vector.

- ``"eq31"``, the paper's Eq. (31): each input with a non-zero tolerance is moved by **+tolerance**,
  one at a time, the others at nominal, and the absolute changes are summed. The paper's printed
  ``Delta 0 x_i`` is garbled; the + direction reproduces Table 3 to 0.02 percentage points (the -
  direction to 0.05), and a one-sided move is what a one-at-a-time bound means. The result is a worst-
  case bound, not a standard uncertainty.
- ``"gum"``, first order (GUM 5.1.2 and 5.2.2): sensitivity coefficients ``c_i = df/dx_i`` from exact
  derivatives (CasADi tracing, complex step, or differences as a last resort: see
  :mod:`checkvalve.derivatives`), ``u_c^2 = c^T V c`` with the input covariance ``V`` (from the
  standard uncertainties and a correlation matrix, or given), expanded uncertainty ``U = k u_c``
  (``k`` the normal quantile of the coverage probability unless given).
- ``"monte_carlo"``, JCGM 101: vectorised draws (correlated inputs through a Gaussian copula), the
  adaptive number of trials of its 7.9 (batches of ``max(10^4, 100/(1-p))`` trials until twice the
  standard deviations of the batch means of y, u(y) and the interval ends fall below the numerical
  tolerance for ``ndig`` significant digits of u(y)), the probabilistically symmetric coverage interval
  (7.7), and the validation of the GUM result of its 8 (both interval ends within the numerical
  tolerance). A fixed ``trials`` count skips the adaptive scheme.

The **budget** lists, per input, its sensitivity coefficient, its contribution and its share: for GUM
``c_i u(x_i)`` and ``(c_i u(x_i))^2 / u_c^2``; for Eq. (31) ``|Delta f_i|`` and its share of the bound;
for Monte Carlo the standard deviation of ``f`` when only that input varies and that variance's share
of ``u^2(y)`` (first-order effects; shares need not sum to one for nonlinear or correlated models).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np
from scipy import stats

from checkvalve.derivatives import build_evaluator
from checkvalve.uncertainty.inputs import UncertainInput, sample_inputs
from checkvalve.uncertainty.result import BudgetEntry, UncertainValue

__all__ = ["propagate", "METHODS", "numerical_tolerance", "validate_gum"]

METHODS = ("eq31", "gum", "monte_carlo")
_BUDGET_TRIALS = 100_000


def numerical_tolerance(u: float, ndig: int = 2) -> float:
    """JCGM 101 7.9.2: write ``u = c 10^l`` with ``c`` an ``ndig``-digit integer; the tolerance is ``10^l / 2``.

    Parameters
    ----------
    u : float
        A standard uncertainty, in the unit of the output.
    ndig : int, optional
        Number of significant decimal digits regarded as meaningful in ``u``.

    Returns
    -------
    float
        The numerical tolerance, in the unit of ``u``; 0 when ``u`` is not positive and finite.

    References
    ----------
    JCGM 101:2008, Evaluation of measurement data - Supplement 1 to the GUM - Propagation of distributions
    using a Monte Carlo method, 7.9.2.
    """
    if not (u > 0 and math.isfinite(u)):
        return 0.0
    exponent = math.floor(math.log10(u)) - (ndig - 1)
    return 0.5 * 10.0**exponent


def validate_gum(gum_interval, mc_interval, mc_std, ndig: int = 2) -> dict:
    """JCGM 101 section 8: the GUM interval is validated when both its endpoints lie within the numerical
    tolerance (of ``mc_std`` to ``ndig`` digits, 7.9.2) of the Monte Carlo endpoints.

    Returns ``d_low``, ``d_high`` (the endpoint differences), ``tolerance``, ``validated`` and ``ndig``.

    Parameters
    ----------
    gum_interval : tuple
        ``(low, high)`` of the GUM coverage interval, floats or arrays of shape (m,).
    mc_interval : tuple
        ``(low, high)`` of the Monte Carlo coverage interval, same shapes.
    mc_std : float or numpy.ndarray
        The Monte Carlo standard uncertainty ``u(y)``, scalar or shape (m,).
    ndig : int, optional
        Significant digits of ``u(y)`` for the numerical tolerance.

    Returns
    -------
    dict
        ``d_low`` and ``d_high`` (absolute endpoint differences), ``tolerance`` (float, or an array for a
        vector output), ``validated`` (bool: every difference within the tolerance) and ``ndig``.

    References
    ----------
    JCGM 101:2008, Evaluation of measurement data - Supplement 1 to the GUM - Propagation of distributions
    using a Monte Carlo method, 7.9.2 and section 8.
    """
    mc_std = np.asarray(mc_std, dtype=float)
    scalar = mc_std.ndim == 0
    delta = _shape(_tolerances(mc_std, ndig), scalar)
    d_low = np.abs(np.asarray(gum_interval[0]) - np.asarray(mc_interval[0]))
    d_high = np.abs(np.asarray(gum_interval[1]) - np.asarray(mc_interval[1]))
    return {
        "d_low": _shape(np.atleast_1d(d_low), scalar),
        "d_high": _shape(np.atleast_1d(d_high), scalar),
        "tolerance": delta,
        "validated": bool(np.all(np.maximum(d_low, d_high) <= delta)),
        "ndig": ndig,
    }


def _as_inputs(inputs) -> list[UncertainInput]:
    items = list(inputs.values()) if isinstance(inputs, Mapping) else list(inputs)
    names = [i.name for i in items]
    if len(set(names)) != len(names):
        raise ValueError(f"input names must be unique: {names}")
    if not items:
        raise ValueError("no inputs")
    return items


def _covariance(items, correlation, covariance) -> tuple[np.ndarray, np.ndarray | None]:
    n = len(items)
    u = np.array([i.standard_uncertainty for i in items])
    if covariance is not None:
        V = np.asarray(covariance, dtype=float)
        if V.shape != (n, n) or not np.allclose(V, V.T):
            raise ValueError(f"covariance must be a symmetric {n}x{n} matrix")
        d = np.sqrt(np.diag(V))
        with np.errstate(invalid="ignore", divide="ignore"):
            R = np.where(np.outer(d, d) > 0, V / np.outer(d, d), np.eye(n))
        if not np.allclose(d, u, rtol=1e-9, atol=0):
            raise ValueError("the covariance's diagonal must be the inputs' standard uncertainties squared")
        return V, R
    if correlation is None:
        return np.diag(u**2), None
    R = np.asarray(correlation, dtype=float)
    if R.shape != (n, n) or not np.allclose(R, R.T) or not np.allclose(np.diag(R), 1.0):
        raise ValueError(f"correlation must be a symmetric {n}x{n} matrix with unit diagonal")
    if np.min(np.linalg.eigvalsh(R)) < -1e-12:
        raise ValueError("correlation must be positive semi-definite")
    return R * np.outer(u, u), R


def _call(f, items, values: Mapping[str, object]) -> np.ndarray:
    return np.asarray(f(**values), dtype=float)


def propagate(
    f: Callable,
    inputs: Sequence[UncertainInput] | Mapping[str, UncertainInput],
    method: str = "gum",
    *,
    correlation=None,
    covariance=None,
    level: float = 0.95,
    coverage_factor: float | None = None,
    trials: int | None = None,
    ndig: int = 2,
    seed: int | None = 0,
    max_trials: int = 10_000_000,
    vectorized: bool = True,
    budget: bool = True,
) -> UncertainValue:
    """Propagate the inputs' uncertainty through ``f`` (see the module docstring).

    Parameters
    ----------
    f : callable
        Function of the inputs by keyword name, returning a scalar or a 1-D vector; vectorised over
        trials for Monte Carlo unless ``vectorized=False``.
    inputs : sequence or mapping of UncertainInput
        The uncertain inputs (a sequence, or a mapping by name); names must be unique.
    method : {"eq31", "gum", "monte_carlo"}, optional
        The propagation: the paper's Eq. (31) bound, GUM first order, or JCGM 101 Monte Carlo.
    correlation : numpy.ndarray or None, optional
        Correlation matrix between the inputs, in the order given, shape (n, n).
    covariance : numpy.ndarray or None, optional
        Covariance matrix instead of ``correlation`` (its diagonal must be the squared standard
        uncertainties).
    level : float, optional
        Coverage probability of the intervals, in (0, 1).
    coverage_factor : float or None, optional
        ``k`` of the GUM expanded uncertainty (default: the normal quantile for ``level``).
    trials : int or None, optional
        Monte Carlo trials (default: adaptive, JCGM 101 7.9).
    ndig : int, optional
        Significant digits of u(y) the adaptive Monte Carlo and the section 8 validation aim for.
    seed : int or None, optional
        Random seed (the same seed gives the same result).
    max_trials : int, optional
        Cap of the adaptive scheme; reaching it is reported (``converged=False``).
    vectorized : bool, optional
        False to call ``f`` once per trial.
    budget : bool, optional
        Compute the per-input budget (for Monte Carlo it costs one extra run per input).

    Returns
    -------
    UncertainValue
        Value, uncertainty (the Eq. (31) bound, or a standard uncertainty), coverage interval, budget,
        and for Monte Carlo the trials, convergence, numerical tolerance and the GUM validation.

    Raises
    ------
    ValueError
        For an unknown method, a level outside (0, 1), duplicate or no inputs, both or an invalid
        correlation or covariance, an ``f`` that is not finite at the nominal inputs or not vectorised, Monte
        Carlo trials outside ``f``'s domain, or ``trials``/``max_trials`` too small.

    References
    ----------
    Eq. (31) and Table 3 of the seed paper.
    JCGM 100:2008, Evaluation of measurement data - Guide to the expression of uncertainty in measurement
    (GUM), 5.1.2 and 5.2.2 (combined standard uncertainty) and 6.2-6.3 (expanded uncertainty).
    JCGM 101:2008, Evaluation of measurement data - Supplement 1 to the GUM - Propagation of distributions
    using a Monte Carlo method, 6.4.8, 7.7, 7.9 and section 8.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, not {method!r}")
    if not 0 < level < 1:
        raise ValueError(f"level must be between 0 and 1, not {level}")
    items = _as_inputs(inputs)
    if correlation is not None and covariance is not None:
        raise ValueError("give a correlation or a covariance, not both")
    V, R = _covariance(items, correlation, covariance)
    x0 = {i.name: i.value for i in items}
    y0 = _call(f, items, x0)
    if y0.ndim > 1 or not np.all(np.isfinite(y0)):
        raise ValueError("f must return a finite scalar or 1-D vector at the nominal inputs")
    k = coverage_factor if coverage_factor is not None else float(stats.norm.ppf(0.5 + level / 2))
    if method == "eq31":
        return _eq31(f, items, y0)
    gum = _gum(f, items, y0, V, k, level)
    if method == "gum":
        return gum
    return _monte_carlo(f, items, y0, R, gum, level, trials, ndig, seed, max_trials, vectorized, budget)


def _eq31(f, items, y0) -> UncertainValue:
    deltas = []
    for inp in items:
        step = inp.eq31_step
        if step == 0.0:
            deltas.append(np.zeros_like(y0))
            continue
        moved = {i.name: i.value for i in items}
        moved[inp.name] = inp.value + step  # Eq. (31): + tolerance, one input at a time
        deltas.append(_call(f, items, moved) - y0)
    deltas = np.array(deltas)
    bound = np.sum(np.abs(deltas), axis=0)  # Eq. (31)
    entries = []
    for inp, d in zip(items, deltas, strict=True):
        step = inp.eq31_step
        with np.errstate(invalid="ignore", divide="ignore"):
            share = np.where(bound > 0, np.abs(d) / bound, 0.0)
        entries.append(BudgetEntry(inp.name, d / step if step else np.zeros_like(d), np.abs(d), share, inp.eq31_step))
    return UncertainValue(
        value=y0, uncertainty=bound, method="eq31", budget=tuple(entries), interval=(y0 - bound, y0 + bound)
    )


def _gum(f, items, y0, V, k, level) -> UncertainValue:
    p0 = np.array([i.value for i in items])
    names = [i.name for i in items]
    scalar = y0.ndim == 0

    def model(_, p):
        return f(**dict(zip(names, (p[j] for j in range(len(names))), strict=True)))

    ev = build_evaluator(model, np.zeros(0), p0, 1 if scalar else y0.size)
    C = ev.jacobian(p0).reshape(1 if scalar else y0.size, len(items))  # sensitivity coefficients
    cov_y = C @ V @ C.T
    u_y = np.sqrt(np.clip(np.diag(cov_y), 0.0, None))
    u_in = np.sqrt(np.diag(V))
    entries = []
    for j, inp in enumerate(items):
        contrib = C[:, j] * u_in[j]
        with np.errstate(invalid="ignore", divide="ignore"):
            share = np.where(u_y > 0, contrib**2 / u_y**2, 0.0)
        entries.append(
            BudgetEntry(inp.name, _shape(C[:, j], scalar), _shape(contrib, scalar), _shape(share, scalar), u_in[j])
        )
    u = _shape(u_y, scalar)
    return UncertainValue(
        value=y0,
        uncertainty=u,
        method="gum",
        budget=tuple(entries),
        interval=(y0 - k * u, y0 + k * u),
        expanded=k * u,
        coverage_factor=k,
        level=level,
        covariance=cov_y,
        jacobian_method=ev.method,
    )


def _tolerances(u, ndig) -> np.ndarray:
    return np.array([numerical_tolerance(float(v), ndig) for v in np.atleast_1d(u)])


def _shape(a, scalar):
    return float(a[0]) if scalar else np.asarray(a)


def _evaluate(f, items, draws, n, vectorized):
    with np.errstate(all="ignore"):  # trials outside the domain are counted and reported below
        if vectorized:
            y = np.asarray(f(**draws), dtype=float)
        else:
            y = np.array([np.asarray(f(**{k: v[t] for k, v in draws.items()}), dtype=float) for t in range(n)])
    if y.ndim == 0 or y.shape[0] != n:
        raise ValueError(f"f returned shape {y.shape} for {n} trials: it must be vectorised (or pass vectorized=False)")
    bad = ~np.all(np.isfinite(y.reshape(n, -1)), axis=1)
    if bad.any():
        raise ValueError(f"{int(bad.sum())} of {n} Monte Carlo trials fell outside the function's domain (non-finite)")
    return y


def _summaries(y, level):
    lo, hi = (1 - level) / 2, (1 + level) / 2
    return np.mean(y, axis=0), np.std(y, axis=0, ddof=1), np.quantile(y, lo, axis=0), np.quantile(y, hi, axis=0)


def _monte_carlo(f, items, y0, R, gum, level, trials, ndig, seed, max_trials, vectorized, budget) -> UncertainValue:
    rng = np.random.default_rng(seed)
    scalar = y0.ndim == 0
    if trials is not None:
        if trials < 2:
            raise ValueError(f"trials must be at least 2, not {trials}")
        y = _evaluate(f, items, sample_inputs(items, rng, trials, R), trials, vectorized)
        batches, converged = [y], True
    else:
        batch = max(10_000, math.ceil(100 / (1 - level)))  # JCGM 101 7.9.2 (a)
        batches, converged = [], False
        stats_h = []
        while sum(b.shape[0] for b in batches) + batch <= max_trials:
            b = _evaluate(f, items, sample_inputs(items, rng, batch, R), batch, vectorized)
            batches.append(b)
            stats_h.append(_summaries(b, level))
            if len(batches) < 2:
                continue
            s = np.array(stats_h)  # (h, 4, ...) batch means, stds, low, high
            spread = np.std(s, axis=0, ddof=1) / math.sqrt(len(batches))
            u_all = np.std(np.concatenate(batches), axis=0, ddof=1)
            delta = _tolerances(u_all, ndig)
            if np.all(2 * spread <= delta):  # JCGM 101 7.9.4
                converged = True
                break
        if not batches:
            raise ValueError(f"max_trials = {max_trials} is below one batch of {batch} trials")
        y = np.concatenate(batches)
    mean, std, low, high = _summaries(y, level)
    delta = _shape(_tolerances(std, ndig), scalar)
    validation = validate_gum(gum.interval, (low, high), std, ndig)
    entries = []
    if budget:
        n_b = min(y.shape[0], _BUDGET_TRIALS)
        for inp in items:
            u_in = inp.standard_uncertainty
            if u_in == 0.0:
                s_i = np.zeros_like(std)
            else:
                draws = {i.name: np.full(n_b, i.value) for i in items}
                draws[inp.name] = inp.sample(rng, n_b)
                s_i = np.std(_evaluate(f, items, draws, n_b, vectorized), axis=0, ddof=1)
            with np.errstate(invalid="ignore", divide="ignore"):
                share = np.where(std > 0, s_i**2 / std**2, 0.0)
                sensitivity = s_i / u_in if u_in else np.zeros_like(s_i)
            entries.append(
                BudgetEntry(
                    inp.name,
                    _shape(np.atleast_1d(sensitivity), scalar),
                    _shape(np.atleast_1d(s_i), scalar),
                    _shape(np.atleast_1d(share), scalar),
                    u_in,
                )
            )
    cov = np.atleast_2d(np.cov(y.reshape(y.shape[0], -1), rowvar=False))
    return UncertainValue(
        value=_shape(np.atleast_1d(mean), scalar),
        uncertainty=_shape(np.atleast_1d(std), scalar),
        method="monte_carlo",
        budget=tuple(entries),
        interval=(_shape(np.atleast_1d(low), scalar), _shape(np.atleast_1d(high), scalar)),
        level=level,
        covariance=cov,
        trials=int(y.shape[0]),
        converged=converged,
        numerical_tolerance=delta,
        gum_validation=validation,
        gum=gum,
    )
