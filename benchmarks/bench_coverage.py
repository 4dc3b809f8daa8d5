"""Do the intervals cover? Coverage studies of the estimators on SYNTHETIC data with a known truth.

A 95 % interval must hold the truth in about 95 % of repeated experiments, and the standardised error
``z = (estimate - truth) / standard error`` must have mean near 0 and standard deviation near 1 (an
interval too wide is a defect too). Each study prints, per quantity: the coverage with its exact
(Clopper-Pearson) binomial 95 % interval, whether it lies inside the band of coverages that 95 % would give
with this many experiments (the binomial 2.5-97.5 % range around 0.95), and the mean and standard deviation
of ``z`` with the band n standard normal values give the latter (``WIDE``: the intervals are too wide).

- ``cd``: flow benches at the shipped bench's runs (``datasets/cd_runs.csv``: openings and flows), true Cd
  from Eq. 28, fresh transducer noise per bench (:func:`checkvalve.design.cd.simulate_bench`, the noise
  model of ``datasets/generate_cd_runs.py``, seeds printed), fitted as ``calibrate cd`` fits
  (:func:`~checkvalve.estimation.cd.fit_discharge_coefficient`). Quantities: the four coefficients
  (t intervals of the fit in the natural coordinates, and for B and C also in ``ln``, the fit's own), and
  Cd at Reynolds numbers across and beyond the bench's range (the pump runs partly outside it).
- ``prediction``: end to end, benches as above, each fitted and its Cd group carried into the delivery per
  revolution at the baseline condition by the report's own propagation
  (:func:`~checkvalve.workflow.prediction.propagate_to_predictions`: GUM along the principal axes of the
  fit's covariance in (Cd_inf, A, ln B, ln C)); the truth is the packaged model (Eq. 28) at that condition.
  Every other parameter is at its true value, so the study isolates the bench fit's share. A fit whose
  coefficients the parameter set refuses (Eq. 27 not rising from Re = 0) is listed and not counted.
- ``routes``: on the shipped bench's fit, the spread of Cd(Re) and of the delivery by first order (GUM), by
  Monte Carlo with the coefficients drawn Gaussian in (B, C) or in (ln B, ln C), and by the parametric
  bootstrap (benches drawn from the fitted curve with the bench's noise, refitted: the estimator's own
  sampling distribution). The route that matches the bootstrap is the right one for the Cd group.
- ``contact``: per valve (``--valves``, both) and seat value (``--factors``: Table 1's k_seat and c_seat times
  0.5, 1, 2), noise seeds of ``--revolutions`` (2) SYNTHETIC complete revolutions at each of ``--conditions``
  (baseline; one record each, fitted jointly as the report's recipes fit their three files; the j-th record's
  noise seeded ``[seed, j]``, the first's ``seed``) (3 um on positions, 3 kPa on each pressure;
  with ``--seating UM`` each window's seating off by its own load-proportional error of that sd, drawn with
  seed ``[seed, 1]``), fitted with k_seat and c_seat free as ``calibrate contact`` fits (the seating
  repeatability estimated from the windows' scatter); Wald intervals in ``ln`` with Student's t at the
  estimate's degrees of freedom (and with ``--profiles`` the profile intervals, and the Wald intervals of
  the fits whose profile interval is two-sided: the report carries only those into the pump). The fits run
  on ``--workers`` (2) processes.

Run: ``python benchmarks/bench_coverage.py [--only cd|prediction|routes|contact] [--quick] [--benches N]
[--first-seed S] [--profiles] [--revolutions N] [--seating UM] [--workers N] [--conditions NAME ...]
[--valves inlet|delivery ...] [--factors X ...] [--section contact|contact_shipped] [--write PATH]``. ``--quick``
(what CI runs): 40 benches for ``cd``, 12 for ``prediction``, no routes or contact; the defaults: 400, 60, 100 draws
and 50 seeds per case.

``--write PATH`` also writes each coverage study's numbers (per quantity: n, covered, coverage, its
Clopper-Pearson interval, the band, the verdicts, mean and sd of z and the sd's band) with its provenance (the
command line, seeds, experiments, UTC date, ``git rev-parse HEAD``, the version) into the JSON summary
``PATH`` (:mod:`checkvalve.report.coverage`), replacing only the sections of the studies run, atomically.
The report shows ``src/checkvalve/report/data/coverage.json`` beside each calibrated group; ``routes``
compares spreads, not coverages, and writes nothing.
"""

from __future__ import annotations

import argparse
import functools
import math
import multiprocessing
import shlex
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy import stats

from checkvalve import __version__
from checkvalve.choices import VALVES
from checkvalve.errors import DatasetError
from checkvalve.io.output import utc_now
from checkvalve.parameters import condition_names
from checkvalve.report.coverage import (
    CONTACT_SECTIONS,
    CoverageQuantity,
    CoverageStudy,
    load_coverage,
    write_coverage_studies,
)

REPO = Path(__file__).resolve().parents[1]
#: Reynolds numbers at which the fitted Cd curve's interval is checked: inside the shipped bench's range
#: (2.8-70) and beyond it at both ends, where the pump's valves also run
RE_CHECK = (1.0, 3.0, 10.0, 30.0, 70.0, 150.0)


def coverage_stats(
    name: str, inside: np.ndarray, z: np.ndarray | None, left_out: int = 0, labels: dict[str, str] | None = None
) -> CoverageQuantity:
    """A quantity's coverage, its Clopper-Pearson 95 % interval, the band around 95 %, mean and sd of z: the
    numbers that are printed (:func:`coverage_line`) and written (``--write``), computed once.

    Parameters
    ----------
    name : str
        The quantity.
    inside : numpy.ndarray of bool
        Whether each experiment's 95 % interval held the truth.
    z : numpy.ndarray or None
        Each experiment's standardised error (None: an interval without one, the profile likelihood's).
    left_out : int, optional
        Experiments run but not counted (failed fits or solves).
    labels : dict of str to str, optional
        What the quantity belongs to (the contact study: valve, parameter, seat factor), for the report.

    Returns
    -------
    CoverageQuantity
        ``verdict`` ``ok`` where the coverage is inside the binomial band of a true 95 %, else ``LOW`` or
        ``HIGH``; ``z_sd_verdict`` ``ok`` where the standard deviation of z is inside the 95 % band that n
        standard normal values give (chi-square), else ``WIDE`` (intervals too wide: sd of z too small) or
        ``NARROW``. Fewer than 2 experiments counted: the statistics are None.
    """
    inside = np.asarray(inside, dtype=bool)
    n, k = inside.size, int(np.sum(inside))
    stats_of = dict.fromkeys(("coverage", "coverage_ci95", "band", "verdict", "z_mean", "z_sd", "z_sd_band",
                              "z_sd_verdict"))  # fmt: skip
    if n >= 2:
        ci = stats.binomtest(k, n).proportion_ci(0.95, method="exact")
        lo, hi = (float(stats.binom.ppf(q, n, 0.95) / n) for q in (0.025, 0.975))
        stats_of.update(
            coverage=k / n,
            coverage_ci95=(float(ci.low), float(ci.high)),
            band=(lo, hi),
            verdict="ok" if lo <= k / n <= hi else ("LOW" if k / n < lo else "HIGH"),
        )
        if z is not None:
            sd = float(np.std(z, ddof=1))
            sd_lo, sd_hi = (float(np.sqrt(stats.chi2.ppf(q, n - 1) / (n - 1))) for q in (0.025, 0.975))
            stats_of.update(
                z_mean=float(np.mean(z)),
                z_sd=sd,
                z_sd_band=(sd_lo, sd_hi),
                z_sd_verdict="ok" if sd_lo <= sd <= sd_hi else ("WIDE" if sd < sd_lo else "NARROW"),
            )
    return CoverageQuantity(name, n=n, covered=k, left_out=left_out, labels=dict(labels or {}), **stats_of)


def coverage_line(q: CoverageQuantity) -> str:
    """One printed line of a quantity (:func:`coverage_stats`): coverage, its Clopper-Pearson 95 % interval, the
    band around 95 % and its verdict, mean and sd of z with the sd's band and verdict."""
    if q.coverage is None:
        return f"  {q.name:36s} {q.n} experiment(s) counted: no coverage to show"
    (ci_lo, ci_hi), (lo, hi) = q.coverage_ci95, q.band
    line = (
        f"  {q.name:36s} coverage {q.coverage:6.1%} [{ci_lo:5.1%}, {ci_hi:5.1%}]  band [{lo:5.1%}, {hi:5.1%}] "
        f"{q.verdict:4s}"
    )
    if q.z_sd is None:
        return f"{line}  ({q.covered} of {q.n})"
    sd_lo, sd_hi = q.z_sd_band
    return f"{line}  z mean {q.z_mean:+6.2f}  sd {q.z_sd:5.2f} [{sd_lo:.2f}, {sd_hi:.2f}] {q.z_sd_verdict}"


def _study(name: str, estimator: str, experiments: int, first_seed: int, elapsed: float, summary: str,
           quantities: list[CoverageQuantity], notes: list[str] = ()) -> CoverageStudy:  # fmt: skip
    """A study's section of the summary; its command and checkout are filled in by :func:`main`."""
    return CoverageStudy(
        name,
        estimator=estimator,
        command="",
        experiments=experiments,
        seeds=(first_seed, first_seed + experiments - 1),
        created=utc_now(),
        wall_time_s=round(elapsed, 1),
        commit=None,
        modified=None,
        checkvalve=__version__,
        summary=summary,
        quantities=tuple(quantities),
        notes=tuple(notes),
    )


def _checkout(written: Path | None) -> tuple[str | None, tuple[str, ...] | None]:
    """``git rev-parse HEAD`` of the repository, and the tracked files other than ``written`` that differ from it
    (None, None outside a git checkout or without git)."""
    try:
        run = {"cwd": REPO, "capture_output": True, "text": True, "check": True, "timeout": 30}
        head = subprocess.run(["git", "rev-parse", "HEAD"], **run).stdout.strip()
        changed = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], **run).stdout
    except (OSError, subprocess.SubprocessError):
        return None, None
    skip = written.resolve() if written else None
    paths = (line[3:].strip() for line in changed.splitlines())
    return head or None, tuple(p for p in paths if (REPO / p).resolve() != skip)


def _benches(n: int, first_seed: int, pset):
    """``n`` SYNTHETIC benches at the shipped bench's runs (seeds ``first_seed`` on), fitted as ``calibrate cd``."""
    from checkvalve.design.cd import simulate_bench
    from checkvalve.estimation.cd import fit_discharge_coefficient, load_bench_data

    shipped = load_bench_data(REPO / "datasets" / "cd_runs.csv")
    for seed in range(first_seed, first_seed + n):
        yield seed, fit_discharge_coefficient(simulate_bench(shipped.opening, shipped.flow_rate, seed, pset=pset), pset)


def _converged(fit) -> bool:
    """Whether a Cd fit converged, also where the pump model cannot use its curve (Eq. 27 falling from Re = 0):
    that is still the estimator's outcome, and leaving it out would keep only the better fits."""
    from checkvalve.estimation.cd import UNUSABLE_BY_MODEL

    return fit.fit.success or fit.fit.message.startswith(UNUSABLE_BY_MODEL)


def cd(benches: int, first_seed: int) -> CoverageStudy:
    """The ``cd`` study (module docstring)."""
    from checkvalve.estimation.cd import (
        CD_PARAMETER_NAMES,
        cd_standard_deviation,
        eq28_coefficients,
        wu_model,
    )
    from checkvalve.parameters import load_parameters

    pset = load_parameters()
    truth = np.array(eq28_coefficients())
    re = np.array(RE_CHECK)
    true_cd = wu_model(re, truth)
    t0 = time.perf_counter()
    rows = {"inside": [], "z": [], "log_inside": [], "log_z": [], "cd_inside": [], "cd_z": [], "failed": 0}
    unusable = 0
    for _, f in _benches(benches, first_seed, pset):
        if not _converged(f):
            rows["failed"] += 1
            continue
        unusable += not f.fit.success
        v, se = f.fit.values, f.fit.stderr
        ci = f.fit.confidence_interval(0.95)
        q = (ci[0, 1] - v[0]) / se[0]  # the t quantile the fit's intervals use
        rows["inside"].append((ci[:, 0] <= truth) & (truth <= ci[:, 1]))
        rows["z"].append((v - truth) / se)
        # B and C in ln, the fit's coordinates: se(ln B) = se(B) / B
        log_z = (np.log(v[2:]) - np.log(truth[2:])) / (se[2:] / v[2:])
        rows["log_z"].append(log_z)
        rows["log_inside"].append(np.abs(log_z) <= q)
        sd = cd_standard_deviation(re, v, f.fit.covariance)
        cd_z = (wu_model(re, v) - true_cd) / sd
        rows["cd_z"].append(cd_z)
        rows["cd_inside"].append(np.abs(cd_z) <= q)
    elapsed = time.perf_counter() - t0
    n_ok = len(rows["z"])
    summary = (
        f"cd: {benches} SYNTHETIC benches at the shipped bench's runs, seeds "
        f"{first_seed}-{first_seed + benches - 1}, true Eq. 28; {n_ok} fits counted ({unusable} of them converged to a "
        f"curve the pump model cannot use), {rows['failed']} failed; "
        f"{elapsed:.0f} s ({elapsed / max(benches, 1):.2f} s per bench)"
    )
    print(summary)
    columns = {  # quantity -> (inside, z) per counted bench; empty arrays keep their column count
        "natural": (np.array(rows["inside"]).reshape(n_ok, 4), np.array(rows["z"]).reshape(n_ok, 4)),
        "log": (np.array(rows["log_inside"]).reshape(n_ok, 2), np.array(rows["log_z"]).reshape(n_ok, 2)),
        "cd": (np.array(rows["cd_inside"]).reshape(n_ok, re.size), np.array(rows["cd_z"]).reshape(n_ok, re.size)),
    }
    names = {
        "natural": CD_PARAMETER_NAMES,
        "log": ("ln B", "ln C"),
        "cd": tuple(f"Cd at Re {r:g}" for r in RE_CHECK),
    }
    quantities = []
    for key, (inside, z) in columns.items():
        for i, name in enumerate(names[key]):
            quantities.append(coverage_stats(name, inside[:, i], z[:, i], rows["failed"]))
            print(coverage_line(quantities[-1]))
    estimator = (
        "the Cd fit (calibrate cd, Eq. 27): t intervals of its coefficients (B and C also in ln) and intervals of "
        "Cd at Re 1-150 from its covariance"
    )
    return _study("cd", estimator, benches, first_seed, elapsed, summary, quantities)


def prediction(benches: int, first_seed: int) -> CoverageStudy:
    """The ``prediction`` study (module docstring)."""
    from types import SimpleNamespace

    from checkvalve.errors import ParameterError
    from checkvalve.parameters import load_condition, load_parameters
    from checkvalve.simulation import PumpSimulator
    from checkvalve.workflow.calibrated import calibrated_model
    from checkvalve.workflow.prediction import propagate_to_predictions

    truth_set = load_parameters()
    condition = load_condition("baseline")
    truth = 1e6 * PumpSimulator(truth_set).steady_state(condition).metrics["delivery_m3"]
    t0 = time.perf_counter()
    inside, z, failed, refused = [], [], [], []
    with ThreadPoolExecutor(1) as executor:
        for seed, f in _benches(benches, first_seed, truth_set):
            stage = SimpleNamespace(kind="cd", name="cd", data=SimpleNamespace(fit=f.to_record()))
            try:
                pset, groups, _ = calibrated_model(truth_set, [stage])
            except ParameterError as exc:  # the fitted coefficients break a relation the parameter set checks
                refused.append(f"seed {seed}: {exc}")
                continue
            propagation, _ = propagate_to_predictions(pset, groups, [condition], 2, 0, executor)
            entry = propagation.conditions[condition.name]
            p = entry.predictions["delivery"]
            if p.gum.u is None or not math.isfinite(p.gum.u):  # a GUM point failed (the 2 MC draws do not count)
                failed.append(f"seed {seed}: a first-order point failed: {'; '.join(entry.failure_reasons)}")
                continue
            lo, hi = p.gum.ci95
            inside.append(lo <= truth <= hi)
            z.append((p.nominal - truth) / p.gum.u)
    elapsed = time.perf_counter() - t0
    summary = (
        f"prediction: {benches} SYNTHETIC benches (seeds {first_seed}-{first_seed + benches - 1}) -> Cd fit -> "
        f"delivery per revolution at {condition.name} (true {truth:.6g} cc/rev, GUM 95 % interval); "
        f"{elapsed:.0f} s ({elapsed / max(benches, 1):.1f} s per bench)"
    )
    print(summary)
    notes = [f"refused by the parameter set (not counted): {line}" for line in refused]
    notes += [f"a solve failed (not counted): {line}" for line in failed]
    for line in notes:
        print(f"  {line}")
    excluded = len(refused) + len(failed)
    q = coverage_stats("delivery [cc/rev]", np.array(inside, dtype=bool), np.array(z), excluded)
    print(coverage_line(q))
    if excluded:  # the benches left out may be the worst fits: the coverage if every one of them had missed
        worst = sum(inside) / (len(inside) + excluded)
        notes.append(f"counting the bench(es) left out ({excluded}) as misses: coverage {worst:.1%}")
        print(f"  {notes[-1]}")
    estimator = (
        f"the delivery per revolution at {condition.name} by the report's first-order (GUM) propagation of the Cd "
        "fit alone (every other parameter at its true value)"
    )
    return _study("prediction", estimator, benches, first_seed, elapsed, summary, [q], notes)


def _predicted(pset, condition, points, z0, vo_area) -> dict[str, np.ndarray]:
    """Every prediction at each point (a dict of parameter-set entries, or a set of the four Cd coefficients);
    NaN where the solve failed or the quantity is absent."""
    from checkvalve.estimation.cd import OVERLAY_KEYS
    from checkvalve.workflow.prediction import PREDICTIONS, solve_points

    points = [c if isinstance(c, dict) else dict(zip(OVERLAY_KEYS, map(float, c), strict=True)) for c in points]
    out = [o for o, _ in solve_points((pset, condition, points, z0, vo_area))]
    return {
        n: np.array([o[n] if isinstance(o, dict) and o[n] is not None else np.nan for o in out]) for n in PREDICTIONS
    }


def routes(draws: int, first_seed: int) -> None:
    """The ``routes`` study: which uncertainty route is right for the Cd fit's share of a prediction.

    On the shipped bench's fit: the standard deviation of Cd at Reynolds numbers across the pump's range,
    and of the delivery per revolution at baseline, by four routes: first order (the delta method, GUM),
    Monte Carlo with the coefficients drawn Gaussian in (Cd_inf, A, B, C) and in (Cd_inf, A, ln B, ln C),
    and the parametric bootstrap (SYNTHETIC benches drawn from the fitted curve with the bench's noise model
    at its runs, refitted as ``calibrate cd`` fits: the estimator's own sampling distribution, which the
    ``cd`` study checks against the truth). The route whose spread matches the bootstrap's is right.
    """
    from types import SimpleNamespace

    from checkvalve.design.cd import simulate_bench
    from checkvalve.estimation.cd import (
        cd_standard_deviation,
        fit_discharge_coefficient,
        load_bench_data,
        wu_model,
    )
    from checkvalve.parameters import load_condition, load_parameters
    from checkvalve.workflow.calibrated import calibrated_model
    from checkvalve.workflow.prediction import PREDICTIONS, propagate_to_predictions

    pset = load_parameters()
    bench = load_bench_data(REPO / "datasets" / "cd_runs.csv")
    fit = fit_discharge_coefficient(bench, pset)
    v, cov = fit.coefficients, fit.fit.covariance
    t0 = time.perf_counter()
    rng = np.random.default_rng(first_seed)
    natural = rng.multivariate_normal(v, cov, draws)
    to_log = np.diag([1.0, 1.0, 1.0 / v[2], 1.0 / v[3]])
    logs = rng.multivariate_normal([v[0], v[1], np.log(v[2]), np.log(v[3])], to_log @ cov @ to_log, draws)
    logs[:, 2:] = np.exp(logs[:, 2:])
    refits = [
        fit_discharge_coefficient(simulate_bench(bench.opening, bench.flow_rate, s, coefficients=v, pset=pset), pset)
        for s in range(first_seed, first_seed + draws)
    ]
    boot = np.array([r.coefficients for r in refits if _converged(r)])  # unusable curves' solves fail, counted
    re = np.array(RE_CHECK)
    linear = cd_standard_deviation(re, v, cov)
    rho = np.max(np.abs(np.triu(fit.fit.correlation, 1)))
    print(
        f"routes: the shipped bench's fit (coefficient correlations up to {rho:.3f}); "
        f"{draws} draws per route, seeds {first_seed}-{first_seed + draws - 1} (bootstrap: SYNTHETIC benches, "
        f"{draws - len(boot)} refits failed)"
    )
    print(f"  {'sd of Cd at Re':24s}" + "".join(f"{r:>9g}" for r in re))
    print(f"  {'first order (GUM)':24s}" + "".join(f"{x:9.2e}" for x in linear))
    sets = {"MC, Gaussian B, C": natural, "MC, Gaussian ln B, ln C": logs, "parametric bootstrap": boot}
    for name, coefficient_sets in sets.items():
        sd = np.std([wu_model(re, c) for c in coefficient_sets], axis=0, ddof=1)
        print(
            f"  {name:24s}"
            + "".join(f"{x:9.2e}" for x in sd)
            + "   (/ first order: "
            + " ".join(f"{x:.2f}" for x in sd / linear)
            + ")"
        )
    # first order by the report's own propagation (+-1 sd along the principal axes of the Cd group, carried in
    # Cd_inf, A, ln B, ln C, about the fitted values)
    stage = SimpleNamespace(kind="cd", name="cd", data=SimpleNamespace(fit=fit.to_record()))
    calibrated, groups, _ = calibrated_model(pset, [stage])
    conditions = [load_condition(n) for n in ("baseline", "high_pressure", "high_speed")]
    with ThreadPoolExecutor(1) as executor:
        propagation, nominal = propagate_to_predictions(calibrated, groups, conditions, 2, 0, executor)
    print("  sd of each prediction by route, / the first-order (GUM) u; failed solves in brackets")
    print(f"  {'condition':14s}{'prediction':24s}{'GUM u':>11s}" + "".join(f"{n:>26s}" for n in sets))
    for condition in conditions:
        name, periodic = condition.name, nominal[condition.name].periodic
        by_route = {n: _predicted(calibrated, condition, c, periodic.z0, periodic.vo_area) for n, c in sets.items()}
        for quantity, p in propagation.conditions[name].predictions.items():
            label, unit, _ = PREDICTIONS[quantity]
            u = p.gum.u
            cells = []
            for y in by_route.values():
                ok = y[quantity][np.isfinite(y[quantity])]
                cells.append(f"{np.std(ok, ddof=1) / u:.2f} ({y[quantity].size - ok.size})" if ok.size > 1 else "-")
            print(f"  {name:14s}{label:24s}{u:>8.3g} {unit:<6s}" + "".join(f"{c:>26s}" for c in cells))
    print(f"  {time.perf_counter() - t0:.0f} s")


#: the seat values of the contact study, as multiples of Table 1's (several seats, as the issue asks)
SEAT_FACTORS = (0.5, 1.0, 2.0)
#: the contact study's free parameters
CONTACT_FREE = ("k_seat", "c_seat")


@functools.cache
def _contact_case(valve: str, factor: float, revolutions: int, conditions: tuple[str, ...]):
    """A contact case's parameter set, its true seat values and its clean SYNTHETIC traces, one record per
    condition (one revolution more than fitted: the fit keeps the complete ones), computed once per process."""
    from checkvalve.parameters import load_condition, load_parameters, with_values
    from checkvalve.simulation import PumpSimulator

    base = load_parameters()
    keys = {n: f"valve.{valve}.{n}" for n in CONTACT_FREE}
    flat = base.flat()
    pset = with_values(base, {k: flat[k] * factor for k in keys.values()}, "coverage study")
    truth = {n: pset.flat()[k] for n, k in keys.items()}
    sim = PumpSimulator(pset)
    records = []
    for condition in map(load_condition, conditions):
        ss = sim.steady_state(condition)
        records.append(sim.traces(condition, ss.periodic.z0, revolutions + 1, vo_area=ss.periodic.vo_area))
    return pset, truth, records


def _contact_fit(
    valve: str, factor: float, seed: int, revolutions: int, seating: float, profiles: bool, conditions: tuple[str, ...]
):
    """One experiment of the contact study: ``seed``'s noise on the case's clean records (the first record's
    generator seeded with ``seed``, the j-th with ``[seed, j]``), fitted jointly.

    Returns
    -------
    dict or None
        Per free parameter ``(z, Wald interval held the truth, profile interval held it, identifiability,
        standard error set by the prior)``, and the fit's wall time [s] under ``"time"``; None if the fit
        failed.
    """
    from bench_contact import with_noise
    from checkvalve.estimation import contact as cf
    from checkvalve.estimation.contact.experiment import with_seating_errors

    pset, truth, records = _contact_case(valve, factor, revolutions, conditions)
    settings = cf.ContactSettings()
    t0 = time.perf_counter()
    try:
        experiments = []
        for j, clean in enumerate(records):
            noisy = with_noise(clean, [seed, j] if j else seed)  # 3 um on positions, 3 kPa on each pressure
            e = cf.prepare_experiment(noisy, valve, pset, settings, f"seed {seed}, {conditions[j]}")
            errors = np.random.default_rng([seed, 1, j] if j else [seed, 1]).normal(0.0, seating * 1e-6, len(e.windows))
            experiments.append(with_seating_errors(e, pset, valve, errors))
        fit = cf.fit_contact(experiments, pset, valve, CONTACT_FREE, settings, profiles=profiles)
    except Exception:  # noqa: BLE001 - counted: a failed fit is a finding of the study
        return None
    out = {"time": time.perf_counter() - t0}
    for n in CONTACT_FREE:
        p = fit.estimate(n)
        z = (np.log(p.value) - np.log(truth[n])) / (p.stderr / p.value)
        lo, hi = p.ci95_profile  # None: the profile never crosses, unbounded on that side
        out[n] = (
            z,
            abs(z) <= stats.t.ppf(0.975, p.dof or np.inf),  # dof None: infinite
            (lo is None or lo <= truth[n]) and (hi is None or truth[n] <= hi),
            p.identifiability,
            p.stderr / p.value > 0.5 * settings.prior_decades * np.log(10.0),
        )
    return out


def contact(
    seeds: int,
    first_seed: int,
    profiles: bool = False,
    revolutions: int = 2,
    seating: float = 0.0,
    workers: int = 2,
    conditions: tuple[str, ...] = ("baseline",),
    valves: tuple[str, ...] = ("inlet", "delivery"),
    factors: tuple[float, ...] = SEAT_FACTORS,
) -> CoverageStudy:
    """The ``contact`` study: per valve and seat value, noise seeds of ``revolutions`` SYNTHETIC complete
    revolutions at each of ``conditions`` (one record each, fitted jointly as the report's recipes fit their
    three files; Table 1 otherwise, 3 um on positions and 3 kPa on each pressure, white; with
    ``seating`` [um], each window's seating off by its own load-proportional error of that sd), fitted as
    ``calibrate contact`` fits with k_seat and c_seat free; Wald intervals in ``ln`` (the fit's coordinates,
    Student's t with the estimate's degrees of freedom), and with ``profiles`` the profile-likelihood
    intervals too, and the Wald intervals of the fits whose profile interval is two-sided (``identifiable``:
    those the report carries into the pump). The fits run on ``workers`` processes."""
    from checkvalve.estimation import contact as cf

    settings = cf.ContactSettings()
    summary = (
        f"contact: {seeds} noise seeds ({first_seed}-{first_seed + seeds - 1}) per valve and seat (k_seat and c_seat "
        f"x {', '.join(f'{f:g}' for f in factors)} of Table 1; {', '.join(valves)}), {revolutions} SYNTHETIC "
        f"revolution(s) at {' + '.join(conditions)}, 3 um / 3 kPa noise, seating errors of {seating:g} um sd per "
        f"window; k_seat, c_seat free; Wald 95 % in ln{', and profile' if profiles else ''}"
    )
    print(summary)
    started = time.perf_counter()
    cases = [(valve, factor) for valve in valves for factor in factors]
    seed_range = range(first_seed, first_seed + seeds)
    runs = [(v, f, seed, revolutions, seating, profiles, conditions) for v, f in cases for seed in seed_range]
    # every case's fits in one pool (no core idles between cases), forked as the study's first run was
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork")) as pool:
        fits = list(pool.map(_contact_fit, *zip(*runs, strict=True)))
    quantities, notes = [], []
    for i, (valve, factor) in enumerate(cases):
        done = [f for f in fits[i * seeds : (i + 1) * seeds] if f is not None]
        failed = seeds - len(done)
        led = ", ".join(f"ln {n} in {k}" for n in CONTACT_FREE if (k := sum(f[n][4] for f in done)))
        per_fit = np.mean([f["time"] for f in done]) if done else math.nan
        notes.append(
            f"{valve} seat x {factor:g}: {len(done)} fits, {failed} failed, {per_fit:.1f} s per fit ({workers} "
            "processes)"
            + (
                f"; the prior (its centre the truth) sets the standard error, above half its "
                f"{settings.prior_decades:g} decades, so z says nothing there: {led}"
                if led
                else ""
            )
        )
        print(f"  {notes[-1]}")
        case = f"{valve} seat x {factor:g}"
        for n in CONTACT_FREE:
            labels = {
                "valve": valve,
                "parameter": n,
                "seat_factor": f"{factor:g}",
                "revolutions": f"{revolutions}",
                "conditions": "+".join(conditions),
                "seating_um": f"{seating:g}",
            }
            z, wald, profile, verdict = (np.array([f[n][k] for f in done]) for k in range(4))
            two_sided = verdict == "identifiable"
            intervals = {f"ln {n} (Wald)": (wald, z)}
            if profiles:
                intervals[f"{n} (profile)"] = (profile, None)
                # the fits whose estimate the report propagates: the Wald interval there is the pump's
                intervals[f"ln {n} (Wald, profile two-sided)"] = (wald[two_sided], z[two_sided])
            for name, (held, zs) in intervals.items():
                kind = name[name.index("(") + 1 : -1]
                left = failed + (int(np.sum(~two_sided)) if "two-sided" in kind else 0)
                q = coverage_stats(f"{case}: {name}", held.astype(bool), zs, left, labels | {"interval": kind})
                quantities.append(q)
                print(coverage_line(replace(q, name=name)))
    estimator = "the contact fit (calibrate contact, k_seat and c_seat free): Wald intervals in ln" + (
        " and profile-likelihood intervals, and the Wald intervals of the fits whose profile interval is two-sided"
        if profiles
        else ""
    )
    elapsed = time.perf_counter() - started
    return _study("contact", estimator, seeds, first_seed, elapsed, summary, quantities, notes)


#: study -> (function, experiments with --quick, experiments by default); the contact study is not in the
#: quick run (about 2-5 s per fit, 6 valve-seat cases)
SECTIONS = {
    "cd": (cd, 40, 400),
    "prediction": (prediction, 12, 60),
    "routes": (routes, 0, 100),
    "contact": (contact, 0, 50),
}


def _positive(text: str) -> int:
    """An argparse type: an integer of at least 1."""
    n = int(text)
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, not {n}")
    return n


def _factor(text: str) -> float:
    """An argparse type: a finite number above 0 (a multiple of a Table 1 value)."""
    x = float(text)
    if not (math.isfinite(x) and x > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number above 0, not {text}")
    return x


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=sorted(SECTIONS), help="run one study (default: all)")
    ap.add_argument("--quick", action="store_true", help="the small run CI makes")
    ap.add_argument("--benches", type=int, help="benches per study (default: 400 / 60, quick 40 / 12)")
    ap.add_argument("--first-seed", type=int, default=5000, help="the first bench's seed (default 5000)")
    ap.add_argument("--profiles", action="store_true", help="contact: profile-likelihood intervals too (slow)")
    ap.add_argument("--revolutions", type=int, default=2, help="contact: complete revolutions per record (default 2)")
    ap.add_argument(
        "--seating", type=float, default=0.0, metavar="UM", help="contact: seating errors per window, sd [um]"
    )
    ap.add_argument("--workers", type=_positive, default=2, help="contact: processes that fit (default 2)")
    ap.add_argument(
        "--conditions",
        nargs="+",
        choices=condition_names(),
        default=["baseline"],
        help="contact: the operating conditions, one record each, fitted jointly (default baseline)",
    )
    ap.add_argument(
        "--valves", nargs="+", choices=VALVES, default=list(VALVES), help="contact: the valves (default both)"
    )
    ap.add_argument(
        "--factors", nargs="+", type=_factor, default=list(SEAT_FACTORS), help="contact: seat values x Table 1's"
    )
    ap.add_argument(
        "--write",
        type=Path,
        metavar="PATH",
        help="also write each study's numbers into this JSON summary, keeping the other studies' sections (the "
        "report's is src/checkvalve/report/data/coverage.json)",
    )
    ap.add_argument(
        "--section",
        choices=CONTACT_SECTIONS,
        help="contact: write the study under this section (default contact; contact_shipped: the regime the "
        "report's recipes fit, which the page shows beside it)",
    )
    args = ap.parse_args(argv)
    if args.section and (args.write is None or args.only not in (None, "contact")):
        ap.error("--section names the contact study's section of the summary: give it with --write and that study")
    command = shlex.join(["python", "benchmarks/bench_coverage.py", *(sys.argv[1:] if argv is None else argv)])
    if args.write is not None:
        try:  # an existing file that is not a summary stops the run before any study
            load_coverage(args.write)
        except DatasetError as exc:
            ap.error(str(exc))
    for name, (study, quick, full) in SECTIONS.items():
        n = args.benches or (quick if args.quick else full)
        if args.only not in (None, name) or not n:
            continue
        result = (
            study(
                n,
                args.first_seed,
                args.profiles,
                args.revolutions,
                args.seating,
                args.workers,
                tuple(args.conditions),
                tuple(args.valves),
                tuple(args.factors),
            )
            if name == "contact"
            else study(n, args.first_seed)
        )
        if args.write is not None and result is not None:  # written after each study: a later one may fail
            commit, modified = _checkout(args.write)
            result = replace(result, command=command, commit=commit, modified=modified)
            if name == "contact" and args.section:
                result = replace(result, name=args.section)
            write_coverage_studies(args.write, [result])
            print(f"  wrote the {result.name} section of {args.write}")


if __name__ == "__main__":
    main()
