"""Optimal flow-bench runs for the discharge-coefficient correlation (Eq. 27), judged where the pump runs.

Which (opening, flow) runs should the bench make so that the fitted Cd is most precise over the
Reynolds numbers the pump's valves actually see?

1. **The pump's range** (:mod:`checkvalve.design.cd_range`): the Reynolds numbers of both valves
   while open, from the cyclic steady states of the operating conditions, pooled and time-weighted;
   its 0.5 and 99.5 % points bound the range and ``J`` quantiles of it are the points where the
   I-criterion averages the prediction variance. ``--re-range LO:HI`` replaces it by a log-uniform grid.
2. **Candidates**: openings (default: the bench's lowest to highest opening, 8 levels, linear) times
   flows (a geometric grid of 24 from ``flow_min`` to ``flow_max``, default the bench's lowest and highest).
   A candidate whose predicted pressure drop ``rho/2 (Q / (Cd A_o))^2`` (Eqs. 22, 25) exceeds the
   bench's highest by more than 10 % (the differential transducer's range) is left out and counted.
   At one flow all openings share ``g`` (below), so their information differs by the factor
   ``1/sigma^2`` only: every opening but the one of smallest sigma is dominated (moving its runs to
   that one raises the information in the Loewner order, which improves every criterion) and is left
   out too (counted as ``n_dominated``). This is exact, and spares the solver weights of 1e-3 that an
   interior-point method leaves on such ties.
3. **Information of one run**: ``g g^T / sigma^2`` with ``g = dCd/d(Cd_inf, A, ln B, ln C)`` of Eq. 27 at
   the run's Reynolds number (Eq. 26: it depends on the flow only) and the current estimate, and
   ``sigma`` the fit's own effective-variance sigma (``checkvalve.estimation.cd._residual_sigma``) with
   the reading-based :class:`~checkvalve.estimation.cd_bench.BenchUncertainty` at the predicted flow and
   pressure drop. The bench already measured has the same information from its own rows and sigmas.
   Since ``g`` depends on the flow only, the opening enters only through ``sigma``: at one flow the
   smallest opening within the transducer's range (highest pressure drop, smallest relative error) is
   the most informative, so plans favour it; Eq. 27 has no opening dependence to learn.
4. **Design**: :func:`checkvalve.design.optimal.exact_design` (I-, D- or A-optimal) for the plan of N
   runs, and :func:`~checkvalve.design.optimal.approximate_design` per run (the weights; without prior
   information they do not depend on N) for the approximate design reported. The predicted
   covariance is the inverse information with *absolute* sigma; ``calibrate cd`` scales its covariance
   by the reduced chi-square, expected 1 when the stated transducer uncertainties are right.

The simulated confirmation (:func:`simulate_bench`, SYNTHETIC) is in ``tests/unit/test_design_cd.py``
and ``benchmarks/bench_design.py --only cd``.
"""

from __future__ import annotations

import re as _re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from checkvalve.design.cd_range import PumpReynolds, pump_reynolds, reynolds_grid
from checkvalve.design.cd_result import CdDesign, design_files
from checkvalve.design.optimal import CRITERIA, criterion_value, exact_design
from checkvalve.errors import DatasetError, ParameterError
from checkvalve.estimation.cd import CdFit, _residual_sigma, _to_log, _wu_log_jacobian, wu_model
from checkvalve.estimation.cd_bench import BenchData, BenchUncertainty, load_bench_data
from checkvalve.estimation.cd_result import CdFitRecord
from checkvalve.parameters import ParameterSet, load_parameters
from checkvalve.physics.orifice import measured_discharge_coefficient, reynolds_coefficient, reynolds_number
from checkvalve.physics.valve import curtain_area

__all__ = [
    "PumpReynolds",
    "pump_reynolds",
    "reynolds_grid",
    "parse_range",
    "cd_design_options",
    "run_information",
    "design_cd",
    "simulate_bench",
    "CdDesign",
    "design_files",
]

#: a candidate whose predicted pressure drop exceeds the bench's highest by more than this is left out
DP_MARGIN = 0.10
_LPM = 60_000.0  # m^3/s -> L/min
#: fewest runs of a plan: ``calibrate cd`` fits the 4 coefficients to at least 6 points
MIN_RUNS = 6


_NUMBER = r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*"


def parse_range(text: str, option: str, count: bool = False) -> tuple:
    """Parse ``"LO:HI"`` (or ``"LO:HI:N"`` with ``count``) as given to a command-line option.

    Parameters
    ----------
    text : str
        The option's value, e.g. ``"5:200"`` or ``"0.2:1.2:6"``.
    option : str
        The option's name for the message, e.g. ``"--re-range"``.
    count : bool, optional
        Expect a third field ``N``, a positive integer (``--openings``).

    Returns
    -------
    tuple
        ``(lo, hi)`` floats, or ``(lo, hi, n)`` with ``n`` an int.

    Raises
    ------
    checkvalve.errors.ParameterError
        The text is not of that form, a bound is not positive, ``LO > HI`` (``LO >= HI`` without
        ``count``, or with ``N > 1``), or ``N`` is not a positive integer.
    """
    form = "LO:HI:N" if count else "LO:HI"
    pattern = _NUMBER + ":" + _NUMBER + (r":\s*(\d+)\s*" if count else "")
    m = _re.fullmatch(pattern, str(text))
    if m is None:
        raise ParameterError(f"{option}: expected {form} (numbers{', N an integer' if count else ''}), not {text!r}")
    lo, hi = float(m.group(1)), float(m.group(2))
    if not (lo > 0 and hi > 0):
        raise ParameterError(f"{option}: LO and HI must be positive, not {text!r}")
    if not count:
        if lo >= hi:
            raise ParameterError(f"{option}: expected LO < HI, not {text!r}")
        return lo, hi
    n = int(m.group(3))
    if n < 1 or (n > 1 and lo >= hi) or (n == 1 and lo != hi):
        raise ParameterError(f"{option}: expected LO < HI and N >= 2 levels (or LO:LO:1), not {text!r}")
    return lo, hi, n


def cd_design_options(
    re_range: str | None = None,
    openings: str | None = None,
    flow_max: float | None = None,
    flow_min: float | None = None,
) -> dict:
    """The keyword arguments of :func:`design_cd` from the command line's options (mm, L/min -> SI).

    Parameters
    ----------
    re_range : str or None, optional
        ``--re-range LO:HI`` [-].
    openings : str or None, optional
        ``--openings LO:HI:N`` in mm.
    flow_max : float or None, optional
        ``--flow-max Q`` in L/min.
    flow_min : float or None, optional
        ``--flow-min Q`` in L/min.

    Returns
    -------
    dict
        ``re_range`` (tuple [-]), ``openings`` (``(lo, hi, n)`` in m), ``flow_max`` and ``flow_min``
        [m^3/s], the ones given.

    Raises
    ------
    checkvalve.errors.ParameterError
        A malformed range (:func:`parse_range`), or a non-positive ``flow_max`` or ``flow_min``.
    """
    out: dict = {}
    if re_range is not None:
        out["re_range"] = parse_range(re_range, "--re-range")
    if openings is not None:
        lo, hi, n = parse_range(openings, "--openings", count=True)
        out["openings"] = (lo * 1e-3, hi * 1e-3, n)
    for key, value in (("flow_max", flow_max), ("flow_min", flow_min)):
        if value is not None:
            if not (np.isfinite(value) and value > 0):
                raise ParameterError(f"--{key.replace('_', '-')}: expected a positive flow in L/min, not {value}")
            out[key] = float(value) / _LPM
    return out


def run_information(re, cd, Q, dP, sigma_Q, sigma_dP, coefficients) -> np.ndarray:
    """Fisher information of one bench run each, ``g g^T / sigma^2`` in (Cd_inf, A, ln B, ln C).

    Parameters
    ----------
    re, cd : numpy.ndarray
        Reynolds number (Eq. 26) and discharge coefficient (Eq. 25) of each run [-], shape ``(n,)``.
    Q, dP : numpy.ndarray
        Flow [m^3/s] and pressure drop [Pa] of each run, shape ``(n,)``.
    sigma_Q, sigma_dP : numpy.ndarray
        Their standard uncertainties [m^3/s], [Pa], shape ``(n,)``.
    coefficients : array_like
        ``(Cd_inf, A, B, C)`` [-] at which ``g`` and the effective-variance sigma are evaluated.

    Returns
    -------
    numpy.ndarray
        Shape ``(n, 4, 4)`` [-], absolute (the sigmas taken as stated).
    """
    p = np.asarray(coefficients, dtype=float)
    g = _wu_log_jacobian(np.asarray(re, dtype=float), _to_log(p))
    sigma = _residual_sigma(cd, re, Q, dP, sigma_Q, sigma_dP, p)
    return g[:, :, None] * g[:, None, :] / (sigma**2)[:, None, None]


def _estimate(fit, pset: ParameterSet) -> tuple[np.ndarray, str]:
    if isinstance(fit, CdFit):
        return np.asarray(fit.coefficients, dtype=float), f"the fit of {fit.data.source or 'the bench data'}"
    if isinstance(fit, CdFitRecord):
        values = [fit.parameters[n].value for n in ("Cd_inf", "A", "B", "C")]
        return np.array(values, dtype=float), f"cd_fit.json of {fit.source.file or 'the bench data'}"
    d = pset.discharge
    return np.array([d.Cd_inf, d.wu_A, d.wu_B, d.wu_C]), "the parameter set (Eq. 28 in the packaged set)"


def _bench_of(bench, fit) -> BenchData:
    if bench is not None:
        return bench
    if isinstance(fit, CdFit):
        return fit.data
    if isinstance(fit, CdFitRecord) and fit.source.file and Path(fit.source.file).is_file():
        return load_bench_data(fit.source.file, sheet=fit.source.sheet)
    if isinstance(fit, CdFitRecord):
        raise DatasetError(
            f"design cd: the fit's bench table {fit.source.file!r} cannot be read; give the current bench table"
        )
    raise ParameterError("design cd: give the current bench table (BENCH.csv) or a fit (--fit cd_fit.json)")


def _check_points(points, bench: BenchData) -> int:
    n = len(bench) if points is None else points
    if isinstance(n, bool) or int(n) != n or n < MIN_RUNS:
        raise ParameterError(
            f"--points: expected an integer of at least {MIN_RUNS} (calibrate cd fits the 4 coefficients "
            f"to at least {MIN_RUNS} runs), not {n}"
        )
    return int(n)


def _candidate_grid(bench, openings, flow_min, flow_max, flow_levels):
    q_lo = float(np.min(bench.flow_rate)) if flow_min is None else float(flow_min)
    if flow_max is None:
        flow_max = float(np.max(bench.flow_rate))
    if not (np.isfinite(flow_max) and flow_max > q_lo):
        raise ParameterError(
            f"--flow-max: expected a flow above the lowest candidate flow, {q_lo * _LPM:.4g} L/min, "
            f"not {flow_max * _LPM:.4g} L/min"
        )
    if openings is None:
        openings = (float(np.min(bench.opening)), float(np.max(bench.opening)), 8)
    lo, hi, n = openings
    if not (lo > 0 and hi >= lo and int(n) == n and n >= 1 and (n == 1 or hi > lo)):
        raise ParameterError(f"--openings: expected 0 < LO < HI [mm] and N >= 2 levels, not {openings}")
    xs = np.linspace(lo, hi, int(n)) if n > 1 else np.array([lo])
    qs = np.geomspace(q_lo, flow_max, int(flow_levels))
    return xs, qs


def design_cd(
    bench: BenchData | None = None,
    *,
    fit: CdFit | CdFitRecord | None = None,
    pset: ParameterSet | None = None,
    points: int | None = None,
    criterion: str = "I",
    re_range: tuple[float, float] | None = None,
    openings: tuple[float, float, int] | None = None,
    flow_max: float | None = None,
    flow_min: float | None = None,
    conditions: Sequence[str] | None = None,
    reynolds: PumpReynolds | None = None,
    flow_levels: int = 24,
    evaluation_points: int = 64,
    uncertainty: BenchUncertainty | None = None,
) -> CdDesign:
    """The optimal flow-bench runs for the Cd correlation over the pump's range (module docstring).

    Parameters
    ----------
    bench : BenchData or None, optional
        The current bench (its rows give the comparison and the defaults of the candidates); default
        the fit's data (a :class:`~checkvalve.estimation.cd.CdFit`) or the table a ``cd_fit.json`` names.
    fit : CdFit or CdFitRecord or None, optional
        The current estimate of ``(Cd_inf, A, B, C)``; default the parameter set's (Eq. 28).
    pset : ParameterSet or None, optional
        rho [kg/m^3], mu [Pa s], d_port [m] and the pump; default :func:`~checkvalve.parameters.load_parameters`.
    points : int or None, optional
        Runs of the plan ``N`` (``--points``; default the bench's number of rows), at least 6.
    criterion : {"I", "D", "A"}, optional
        I: mean variance of the predicted Cd over the pump's range (default); D: ``log det`` of the
        information; A: trace of the covariance of (Cd_inf, A, ln B, ln C).
    re_range : tuple of float or None, optional
        ``(LO, HI)`` [-]: a log-uniform range instead of the simulated one (``--re-range``).
    openings : tuple or None, optional
        ``(lo [m], hi [m], levels)`` of the candidate openings (``--openings``, linear).
    flow_max : float or None, optional
        Highest candidate flow [m^3/s] (``--flow-max``; default the bench's highest).
    flow_min : float or None, optional
        Lowest candidate flow [m^3/s] (``--flow-min``: what the flow meter still reads; default the
        bench's lowest). The pump passes through Reynolds numbers below today's bench while its valves open
        and close; only runs at lower flows can cover them.
    conditions : sequence of str or None, optional
        The operating conditions whose range counts (default all).
    reynolds : PumpReynolds or None, optional
        A range already computed (skips the simulation; ``re_range`` takes precedence).
    flow_levels : int, optional
        Levels of the geometric flow grid (default 24).
    evaluation_points : int, optional
        ``J`` points of the I-criterion (default 64).
    uncertainty : BenchUncertainty or None, optional
        Reading-based sigmas of the planned runs (default :class:`BenchUncertainty`).

    Returns
    -------
    CdDesign
        The approximate and exact designs, the predicted precision of the plan and of the current bench.

    Raises
    ------
    checkvalve.errors.ParameterError
        Bad ``criterion``, ``points`` (< 6), ``re_range``, ``openings`` or ``flow_max`` (not above the
        bench's lowest flow), no bench and no fit, or no candidate within the pressure-drop range.
    checkvalve.errors.DatasetError
        The bench table a ``cd_fit.json`` names cannot be read.
    checkvalve.errors.EstimationError
        The candidates cannot determine the four coefficients, or the design problem is not solved.
    """
    if criterion not in CRITERIA:
        raise ParameterError(f"--criterion: expected one of {', '.join(CRITERIA)}, not {criterion!r}")
    pset = pset or load_parameters()
    bench = _bench_of(bench, fit)
    n_runs = _check_points(points, bench)
    p, estimate_source = _estimate(fit, pset)
    rho, mu, d_port = pset.fluid.rho, pset.fluid.mu, pset.disc.d_port
    if re_range is not None:
        rng = reynolds_grid(*re_range, evaluation_points)
    else:
        rng = reynolds or pump_reynolds(pset, conditions, points=evaluation_points)
    xs, qs = _candidate_grid(bench, openings, flow_min, flow_max, flow_levels)
    X, Q = (a.ravel() for a in np.meshgrid(xs, qs, indexing="ij"))
    re = reynolds_number(Q, rho, mu, d_port)  # Eq. (26)
    cd = wu_model(re, p)
    dP = 0.5 * rho * (Q / (cd * curtain_area(X, d_port))) ** 2  # Eq. (25) solved for dP
    dp_limit = (1 + DP_MARGIN) * float(np.max(bench.pressure_drop))
    ok = dP <= dp_limit
    if not ok.any():
        raise ParameterError("design cd: every candidate exceeds the bench's pressure-drop range; lower --flow-max")
    u = uncertainty or BenchUncertainty()
    sigma = _residual_sigma(cd, re, Q, dP, u.flow(Q), u.pressure_drop(dP), p)
    # at one flow every opening has the same g: only the one of smallest sigma can carry weight
    best = np.full(X.size, False)
    for k in range(qs.size):
        at = np.flatnonzero(ok & (np.abs(Q - qs[k]) <= 1e-12 * qs[k]))
        if at.size:
            best[at[np.argmin(sigma[at])]] = True
    ok_count, dominated = int(ok.sum()), int(ok.sum() - best.sum())
    ok = best
    infos = run_information(re[ok], cd[ok], Q[ok], dP[ok], u.flow(Q[ok]), u.pressure_drop(dP[ok]), p)
    # the current bench, from its own rows and sigmas, as calibrate cd weighs them
    re_b = reynolds_number(bench.flow_rate, rho, mu, d_port)
    cd_b = measured_discharge_coefficient(
        bench.flow_rate, curtain_area(bench.opening, d_port), bench.pressure_drop, rho
    )
    M_bench = run_information(
        re_b, cd_b, bench.flow_rate, bench.pressure_drop, bench.flow_sigma, bench.dp_sigma, p
    ).sum(axis=0)
    G = _wu_log_jacobian(rng.points, _to_log(p))
    predict = G if criterion == "I" else None
    exact = exact_design(infos, n_runs, criterion, predict=predict)
    approx = exact.approximate
    M_plan = np.tensordot(exact.counts, infos, axes=1)
    return CdDesign(
        criterion=criterion,
        approximate=approx,
        exact=exact,
        estimate=p,
        estimate_source=estimate_source,
        fluid={"rho": rho, "mu": mu, "d_port": d_port},
        bench=bench,
        reynolds=rng,
        candidate_opening=X[ok],
        candidate_flow=Q[ok],
        candidate_reynolds=re[ok],
        candidate_pressure_drop=dP[ok],
        grid_openings=xs,
        grid_flows=qs,
        dropped=X.size - ok_count,
        dominated=dominated,
        pressure_drop_limit=dp_limit,
        information_plan=M_plan,
        information_bench=M_bench,
        bench_reynolds=re_b,
        values={
            "plan": criterion_value(M_plan, criterion, predict=predict),
            "current": criterion_value(M_bench, criterion, predict=predict),
        },
    )


def simulate_bench(
    opening,
    flow_rate,
    seed: int,
    *,
    coefficients=None,
    pset: ParameterSet | None = None,
    uncertainty: BenchUncertainty | None = None,
) -> BenchData:
    """A SYNTHETIC bench at the given settings: true Cd from ``coefficients``, readings with transducer noise.

    The noise model of ``datasets/generate_cd_runs.py``: normal, one standard deviation the reading-based
    :class:`BenchUncertainty` of the true flow and pressure drop; the row sigmas are those of the
    readings (as :func:`~checkvalve.estimation.cd_bench.load_bench_data` computes them).

    Parameters
    ----------
    opening, flow_rate : array_like
        The runs' settings: opening [m] and true flow [m^3/s], shape ``(n,)``.
    seed : int
        Seed of :func:`numpy.random.default_rng`.
    coefficients : array_like or None, optional
        The true ``(Cd_inf, A, B, C)`` [-] (default the parameter set's, Eq. 28).
    pset : ParameterSet or None, optional
        rho, mu and d_port (default the packaged set).
    uncertainty : BenchUncertainty or None, optional
        The transducers' sigmas (default :class:`BenchUncertainty`).

    Returns
    -------
    BenchData
        The synthetic readings in SI, ``source`` naming it SYNTHETIC with the seed.
    """
    pset = pset or load_parameters()
    p = _estimate(None, pset)[0] if coefficients is None else np.asarray(coefficients, dtype=float)
    rho, d_port = pset.fluid.rho, pset.disc.d_port
    x = np.asarray(opening, dtype=float)
    Q = np.asarray(flow_rate, dtype=float)
    re = reynolds_coefficient(rho, pset.fluid.mu, d_port) * Q  # Eq. (26)
    dP = 0.5 * rho * (Q / (wu_model(re, p) * curtain_area(x, d_port))) ** 2  # Eq. (25)
    u = uncertainty or BenchUncertainty()
    rng = np.random.default_rng(seed)
    Q_meas = Q + rng.normal(size=Q.size) * u.flow(Q)
    dP_meas = dP + rng.normal(size=dP.size) * u.pressure_drop(dP)
    return BenchData(
        opening=x,
        flow_rate=Q_meas,
        pressure_drop=dP_meas,
        flow_sigma=u.flow(Q_meas),
        dp_sigma=u.pressure_drop(dP_meas),
        source=f"SYNTHETIC bench (seed {seed})",
    )
