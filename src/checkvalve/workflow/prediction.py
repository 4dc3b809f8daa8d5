"""Calibrated uncertainty carried into the pump's predictions: Monte Carlo and first-order (GUM) side by side.

The calibrated quantities enter as **groups** of coordinates with a joint covariance, each moving some
parameter-set entries through a linear map in transformed space (``ln`` for the contact parameters and
for the Cd coefficients B and C, the plain value for Cd_inf and A: the coordinates each fit estimates in)::

    theta = theta_hat + sum_g L_g u_g,   u_g ~ N(0, Sigma_g),   value_k = exp(theta_k) or theta_k

e.g. the Cd group (Cd_inf, A, ln B, ln C of Eq. 27, the covariance of the flow-bench fit, L = I), a
contact group (ln k_seat and ln c_seat of the fit, L = I) and an LTS scale-factor group (one coordinate,
the relative error of Eq. 41's factor, whose column of L is the fit's ``d ln p / d ln s``). Groups are
independent of each other, so the GUM variance of a prediction is the sum of the groups' parts
``c_g^T Sigma_g c_g``, which is the budget.

- **Monte Carlo** (JCGM 101): ``samples`` draws of every ``u_g`` from one seeded generator, in the
  calling process; each draw is a parameter set whose cyclic steady state is solved (warm-started from
  the nominal periodic state and the nominal's slow-direction Jacobian) by whichever executor is given;
  2.5 % and 97.5 % quantiles.
- **GUM**: central differences along the principal directions of every ``Sigma_g`` with steps of one
  standard deviation (each solve warm-started as a draw is); ``y +- 1.96 u``; compared with the Monte Carlo
  interval by JCGM 101 section 8.

The numbers depend on the seed and on nothing else: the draws are made here, and every solve starts
from the same nominal state, whichever process or machine runs it. The records of the result are in
:mod:`checkvalve.workflow.prediction_records`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from checkvalve.errors import CheckvalveError, SolverError
from checkvalve.parameters import OperatingCondition, ParameterSet, with_values
from checkvalve.uncertainty import validate_gum
from checkvalve.workflow.prediction_records import (
    ConditionPredictions,
    GumInterval,
    Jcgm101Check,
    MonteCarloInterval,
    Prediction,
    Propagation,
)

__all__ = [
    "CalibratedGroup",
    "PREDICTIONS",
    "prediction_values",
    "propagate_to_predictions",
    "nominal_state",
    "nominal_states",
    "RETRY_TIGHTENING",
]

_CC = 1e6  # m^3 -> cm^3

#: prediction name -> (label, unit, how to read it, unrounded, from a cyclic steady state's metrics (SI, at least
#: :func:`~checkvalve.simulation.metrics.flow_metrics`) and the displaced volume per revolution [m^3])
PREDICTIONS: dict[str, tuple[str, str, Callable]] = {
    "delivery": ("delivery per revolution", "cc/rev", lambda m, vd: _CC * m["delivery_m3"]),
    "volumetric_efficiency": ("volumetric efficiency", "%", lambda m, vd: 100.0 * m["delivery_m3"] / vd),
    "backflow_inlet": ("inlet backflow", "cc/rev", lambda m, vd: _CC * m["backflow_m3"]["inlet"]),
    "backflow_delivery": ("delivery backflow", "cc/rev", lambda m, vd: _CC * m["backflow_m3"]["delivery"]),
    "closes_inlet": ("inlet valve closes", "deg ATDC", lambda m, vd: m["valve_timing"]["inlet"].closes),
    "closes_delivery": ("delivery valve closes", "deg ATDC", lambda m, vd: m["valve_timing"]["delivery"].closes),
}
_Z95 = 1.959963984540054
_BOOTSTRAP = 200


@dataclass(frozen=True)
class CalibratedGroup:
    """One calibration's uncertain coordinates: their covariance and how they move parameter-set entries.

    ``effect[k]`` maps the coordinates to the transformed entry ``keys[k]`` (a row of ``L_g``);
    ``log[k]`` says whether that entry is moved in ``ln`` (relative) or in value.
    """

    name: str
    label: str
    coordinates: tuple[str, ...]
    covariance: np.ndarray
    keys: tuple[str, ...]
    log: tuple[bool, ...]
    effect: np.ndarray  # (len(keys), len(coordinates))

    def principal(self) -> tuple[np.ndarray, np.ndarray]:
        """Standard deviations and unit directions of the principal axes of the covariance."""
        lam, vec = np.linalg.eigh(np.asarray(self.covariance, dtype=float))
        return np.sqrt(np.clip(lam, 0.0, None)), vec


def _moved(pset: ParameterSet, groups: Sequence[CalibratedGroup], shifts: Sequence[np.ndarray]) -> dict[str, float]:
    """Parameter-set entries after moving each group's coordinates by ``shifts[g]``."""
    flat = pset.flat()
    theta: dict[str, float] = {}
    is_log: dict[str, bool] = {}
    for g, u in zip(groups, shifts, strict=True):
        for key, log, dk in zip(g.keys, g.log, g.effect @ u, strict=True):
            theta[key] = theta.get(key, 0.0) + float(dk)
            is_log[key] = log
    return {k: flat[k] * math.exp(dk) if is_log[k] else flat[k] + dk for k, dk in theta.items()}


def prediction_values(metrics: dict, displaced: float) -> dict[str, float | None]:
    """The predicted quantities of one cyclic steady state, unrounded.

    Parameters
    ----------
    metrics : dict
        Its metrics (a ``SimulationResult``'s, or :meth:`PumpSimulator.steady_metrics`'s), SI.
    displaced : float
        The volume the piston displaces per revolution [m^3].

    Returns
    -------
    dict of str to float or None
        By name of :data:`PREDICTIONS`, the value in that entry's unit (cc/rev, %, deg ATDC); ``None``
        where the quantity does not exist (e.g. a valve that never closes).
    """
    return {
        name: (None if (v := read(metrics, displaced)) is None else float(v))
        for name, (_, _, read) in PREDICTIONS.items()
    }


# ----------------------------------------------------------------------------------------------
# the work a process does (module level, so that process pools and Dask workers can import it)
# ----------------------------------------------------------------------------------------------


#: how much tighter the integrator tolerances are on the retry of a failed solve (CVODES can fail its error
#: test at a contact event at one tolerance and pass it at another)
RETRY_TIGHTENING = 10.0


def _steady(pset: ParameterSet, condition, z0, vo_area, settings=None, jacobian=None) -> tuple[dict | str, bool]:
    """The predicted quantities of one parameter set's cyclic steady state, or the one-line reason it has none,
    and whether that reason is the solver's (worth repeating tighter) rather than the parameter set's."""
    from checkvalve.simulation import PumpSimulator

    try:
        sim = PumpSimulator(pset, settings)
        periodic, metrics = sim.steady_metrics(condition, z_guess=z0, vo_guess=vo_area, jacobian_guess=jacobian)
    except SolverError as exc:
        return str(exc), True
    except CheckvalveError as exc:  # e.g. coefficients for which the valve-flow equation has no unique root
        return str(exc), False
    if not periodic.converged:
        return "periodic solution not converged", True
    return prediction_values(metrics, sim.displaced_volume), False


def solve_points(task: tuple) -> list[tuple[dict | str, bool]]:
    """Cyclic steady states of one condition at several parameter points (one executor task).

    ``task = (pset, condition, points, z0, vo_area)`` or ``(..., jacobian)``; each point is a dict of
    entries to replace; ``jacobian`` (the nominal's slow-direction Jacobian,
    :func:`checkvalve.simulation.periodic.slow_jacobian`) starts each first solve.
    Returns per point ``(outcome, retried)``: the predicted quantities, or a one-line reason where the
    point is not a valid parameter set or its periodic solution could not be found, and whether the first
    solve failed and was repeated with integrator tolerances :data:`RETRY_TIGHTENING` times tighter (and
    its own Jacobian).
    """
    from checkvalve.simulation import SolverSettings

    pset, condition, points, z0, vo_area, *rest = task
    jacobian = rest[0] if rest else None
    tighter = SolverSettings().tightened(RETRY_TIGHTENING)
    out: list[tuple[dict | str, bool]] = []
    for values in points:
        try:
            point = with_values(pset, values, "monte carlo sample")
        except CheckvalveError as exc:  # not a valid parameter set: nothing to retry
            out.append((str(exc), False))
            continue
        outcome, retried = _steady(point, condition, z0, vo_area, jacobian=jacobian)
        if retried:
            outcome, _ = _steady(point, condition, z0, vo_area, tighter)
        out.append((outcome, retried))
    return out


def nominal_state(task: tuple):
    """The nominal cyclic steady state of one condition and its slow-direction Jacobian there (one executor task).

    Parameters
    ----------
    task : tuple
        ``(pset, condition)``: the parameter set and the :class:`OperatingCondition`.

    Returns
    -------
    tuple
        ``(SimulationResult, jacobian)``, the Jacobian as :func:`checkvalve.simulation.periodic.slow_jacobian`
        gives it (every GUM point's and Monte Carlo draw's ``jacobian_guess``).

    Raises
    ------
    SolverError
        If it does not converge.
    """
    from checkvalve.simulation import PumpSimulator
    from checkvalve.simulation.periodic import slow_jacobian

    pset, condition = task
    sim = PumpSimulator(pset)
    r = sim.steady_state(condition)
    if not r.periodic.converged:
        raise SolverError(f"condition {condition.name}: the nominal cyclic steady state did not converge")
    p = sim.parameter_vector(condition, r.periodic.vo_area)
    return r, slow_jacobian(sim.integrator, condition, p, r.periodic.z0)


def nominal_states(pset: ParameterSet, conditions: Sequence[OperatingCondition], executor) -> dict[str, tuple]:
    """:func:`nominal_state` of every condition, side by side on ``executor``.

    Parameters
    ----------
    pset : ParameterSet
        The calibrated parameter set.
    conditions : sequence of OperatingCondition
        The conditions.
    executor : concurrent.futures.Executor
        Where the solves go.

    Returns
    -------
    dict of str to tuple
        By condition name, :func:`nominal_state`'s ``(SimulationResult, jacobian)``.

    Raises
    ------
    SolverError
        If a nominal state does not converge.
    """
    futures = {c.name: executor.submit(nominal_state, (pset, c)) for c in conditions}
    return {name: f.result() for name, f in futures.items()}


def _run(executor, tasks: list[tuple], progress: Callable[[int, int], None] | None) -> list[list]:
    from concurrent.futures import as_completed

    futures = {executor.submit(solve_points, t): i for i, t in enumerate(tasks)}
    results: list[list | None] = [None] * len(tasks)
    done_points, total = 0, sum(len(t[2]) for t in tasks)
    for fut in as_completed(futures):
        i = futures[fut]
        results[i] = fut.result()
        done_points += len(tasks[i][2])
        if progress:
            progress(done_points, total)
    return results  # type: ignore[return-value]


# ----------------------------------------------------------------------------------------------
# the propagation
# ----------------------------------------------------------------------------------------------


def _draws(groups: Sequence[CalibratedGroup], samples: int, seed: int) -> list[list[np.ndarray]]:
    rng = np.random.default_rng(seed)
    per_group = []
    for g in groups:
        sd, vec = g.principal()
        z = rng.standard_normal((samples, len(g.coordinates)))
        per_group.append((z * sd) @ vec.T)
    return [[per_group[gi][s] for gi in range(len(groups))] for s in range(samples)]


def _gum_points(groups: Sequence[CalibratedGroup]) -> list[tuple[int, list[np.ndarray]]]:
    """(group, shifts) for the +sd and -sd points of each principal axis, in that order."""
    pts = []
    for gi, g in enumerate(groups):
        sd, vec = g.principal()
        for a in range(len(g.coordinates)):
            if sd[a] == 0.0:
                continue
            for sign in (1.0, -1.0):
                shifts = [np.zeros(len(h.coordinates)) for h in groups]
                shifts[gi] = sign * sd[a] * vec[:, a]
                pts.append((gi, shifts))
    return pts


def _bootstrap_se(y: np.ndarray, rng: np.random.Generator) -> tuple[float, float]:
    idx = rng.integers(0, y.size, (_BOOTSTRAP, y.size))
    q = np.quantile(y[idx], [0.025, 0.975], axis=1)
    return float(np.std(q[0], ddof=1)), float(np.std(q[1], ddof=1))


def _summary(name, y0, mc, gum_pm, groups, gum_group, rng) -> Prediction:
    """``gum_pm``: per principal axis, the prediction one standard deviation up and down; ``gum_group``:
    the group of each axis."""
    label, unit, _ = PREDICTIONS[name]
    y = np.array([v for v in mc if v is not None], dtype=float)
    # GUM: u^2 = sum over groups of sum over principal axes (c_a sd_a)^2, c_a sd_a = (y+ - y-) / 2
    parts = {g.name: 0.0 for g in groups}
    curvature = 0.0  # the largest second-order change over one sd, (y+ + y- - 2 y0) / 2
    for gi, (plus, minus) in zip(gum_group, gum_pm, strict=True):
        parts[groups[gi].name] += ((plus - minus) / 2.0) ** 2
        curvature = max(curvature, abs(plus + minus - 2.0 * y0) / 2.0)
    u = math.sqrt(sum(parts.values()))
    gum = GumInterval(
        u=u,
        ci95=(y0 - _Z95 * u, y0 + _Z95 * u),
        budget_share={k: (v / u**2 if u > 0 else 0.0) for k, v in parts.items()},
        budget_u={k: math.sqrt(v) for k, v in parts.items()},
        # second-order term over one sd in units of u: near 0 the first order is enough; near 1 it is not
        nonlinearity=curvature / u if u > 0 else 0.0,
    )
    if y.size < 2:
        return Prediction(label, unit, y0, gum, None, None)
    lo, hi = np.quantile(y, [0.025, 0.975])
    se_lo, se_hi = _bootstrap_se(y, rng)
    std = float(np.std(y, ddof=1))
    check = validate_gum(gum.ci95, (lo, hi), std, ndig=2)
    monte_carlo = MonteCarloInterval(
        mean=float(np.mean(y)),
        std=std,
        ci95=(float(lo), float(hi)),
        ci95_endpoint_se=(se_lo, se_hi),
        samples=int(y.size),
        contains_nominal=bool(lo <= y0 <= hi),
    )
    check["within_sampling_noise"] = bool(check["d_low"] <= 2 * se_lo and check["d_high"] <= 2 * se_hi)
    section8 = Jcgm101Check(**{k: (float(v) if not isinstance(v, bool) else v) for k, v in check.items()})
    return Prediction(label, unit, y0, gum, monte_carlo, section8, tuple(y.tolist()))


def propagate_to_predictions(
    pset: ParameterSet,
    groups: Sequence[CalibratedGroup],
    conditions: Sequence[OperatingCondition],
    samples: int,
    seed: int,
    executor,
    progress: Callable[[int, int], None] | None = None,
    batch: int = 4,
    nominal: dict[str, tuple] | None = None,
) -> tuple[Propagation, dict]:
    """Monte Carlo and GUM uncertainty of the predictions at each condition (see the module docstring).

    Parameters
    ----------
    pset : ParameterSet
        The calibrated nominal values.
    groups : sequence of CalibratedGroup
        The independent groups of calibrated coordinates with their covariances.
    conditions : sequence of OperatingCondition
        The operating conditions to predict at.
    samples : int
        Monte Carlo draws per condition (at least 2).
    seed : int
        Seed of the draws (``seed + 1`` seeds the bootstrap of the interval endpoints).
    executor : concurrent.futures.Executor
        Any ``concurrent.futures``-style executor (a process pool, or a Dask ``Client.get_executor()``).
    progress : callable, optional
        Called as ``progress(done, total)`` with the parameter points solved so far.
    batch : int, optional
        Parameter points per executor task.
    nominal : dict or None, optional
        :func:`nominal_states` of these conditions, if already solved; default: solved here.

    Returns
    -------
    propagation : Propagation
        The GUM and Monte Carlo results of every prediction at every condition.
    nominal : dict of str to SimulationResult
        The nominal cyclic steady states by condition name (for plots and ``pump.json``).

    Raises
    ------
    ValueError
        If ``samples`` is below 2.
    SolverError
        If the nominal cyclic steady state of a condition does not converge.

    References
    ----------
    .. [1] JCGM 100:2008 (GUM), Evaluation of measurement data -- Guide to the expression of uncertainty
       in measurement, section 5.1 (law of propagation of uncertainty) and section 6 (expanded
       uncertainty, here ``k = 1.96``).
    .. [2] JCGM 101:2008, Supplement 1 to the GUM -- Propagation of distributions using a Monte Carlo
       method, section 7 (the Monte Carlo method; 7.7, the probabilistically symmetric coverage interval)
       and section 8 (validation of the GUM uncertainty framework).
    """
    if samples < 2:
        raise ValueError(f"samples must be at least 2, not {samples}")
    solved = nominal if nominal is not None else nominal_states(pset, conditions, executor)
    nominal = {c.name: solved[c.name][0] for c in conditions}
    draws = _draws(groups, samples, seed)
    gum_pts = _gum_points(groups)
    # every point (the GUM points one sd apart, then the Monte Carlo draws) starts from the nominal's periodic
    # state and slow-direction Jacobian: as close to the solution as a point's own Jacobian gets, at a third
    # of the work (benchmarks/bench_mc_warm_start.py)
    points = [_moved(pset, groups, s) for _, s in gum_pts] + [_moved(pset, groups, s) for s in draws]
    tasks, owners = [], []
    for c in conditions:
        r, jacobian = solved[c.name]
        for i in range(0, len(points), batch):
            tasks.append((pset, c, points[i : i + batch], r.periodic.z0, r.periodic.vo_area, jacobian))
            owners.append(c.name)
    results = _run(executor, tasks, progress)
    per_condition: dict[str, list] = {c.name: [] for c in conditions}
    retried: dict[str, int] = dict.fromkeys(per_condition, 0)
    for owner, res in zip(owners, results, strict=True):
        per_condition[owner].extend(outcome for outcome, _ in res)
        retried[owner] += sum(again for _, again in res)
    rng = np.random.default_rng(seed + 1)
    out: dict[str, ConditionPredictions] = {}
    gum_group = [gi for gi, _ in gum_pts[::2]]
    for c in conditions:
        res = per_condition[c.name]
        gum_res, mc_res = res[: len(gum_pts)], res[len(gum_pts) :]
        failures = [r for r in res if isinstance(r, str)]
        y0s = prediction_values(nominal[c.name].metrics, nominal[c.name].displaced_volume)
        predictions = {}
        for name in PREDICTIONS:
            y0 = y0s[name]
            if y0 is None:
                continue
            gum_pm = []
            for k in range(0, len(gum_res), 2):
                plus, minus = gum_res[k], gum_res[k + 1]
                if isinstance(plus, str) or isinstance(minus, str) or plus[name] is None or minus[name] is None:
                    gum_pm.append((float("nan"), float("nan")))
                else:
                    gum_pm.append((plus[name], minus[name]))
            mc = [r[name] for r in mc_res if not isinstance(r, str)]
            predictions[name] = _summary(name, y0, mc, gum_pm, groups, gum_group, rng)
        out[c.name] = ConditionPredictions(
            len(failures), tuple(sorted(set(failures))[:5]), predictions, retried_points=retried[c.name]
        )
    return Propagation(out, samples, seed, len(gum_pts)), nominal
