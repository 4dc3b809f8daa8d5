"""The contact fit: IPOPT on the transcribed windows, Gauss-Newton covariance, profiles, restarts."""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np
from scipy import stats

from checkvalve.errors import EstimationError, ParameterError
from checkvalve.estimation.contact.experiment import Experiment, load_shape
from checkvalve.estimation.contact.result import (
    ContactFit,
    ContactFitRecord,
    ExperimentRecord,
    ParameterEstimate,
    SeatingRecord,
    estimate_from_profile,
)
from checkvalve.estimation.contact.settings import (
    DEFAULT_FREE,
    FREE_PARAMETERS,
    LINEAR_UNIT,
    ContactSettings,
    theta_of,
    value_of,
)
from checkvalve.estimation.contact.transcription import build_problem, covariance, seating_key
from checkvalve.estimation.contact.transcription import scale_sensitivity as scale_sensitivity_of
from checkvalve.estimation.profile import SOLVED, profile_likelihood
from checkvalve.parameters import ParameterSet
from checkvalve.uncertainty.gum import welch_satterthwaite
from checkvalve.uncertainty.random_effects import between_variance

__all__ = ["fit_contact", "MAX_CHI2_REDUCED"]

#: a profile point below the optimum's objective by more than this fraction of the interval threshold
#: restarts the fit from it (less moves the interval ends by a few per cent of their half width)
_RESTART_FRACTION = 0.1
_MAX_RESTARTS = 2
_AT_BOUND = 0.01  # theta units (decades, um, us): this close to its search bound a parameter is pinned there
#: a reduced chi-square above this says the model cannot describe the data (a fit of the right model to data
#: with the noise it states stays near 1; the shipped traces give 1.0 +- 0.15)
MAX_CHI2_REDUCED = 100.0


def fit_contact(
    experiments: Sequence[Experiment],
    pset: ParameterSet,
    valve: str,
    free: Sequence[str] = DEFAULT_FREE,
    settings: ContactSettings | None = None,
    start: dict[str, float] | None = None,
    profiles: bool = True,
    progress: Callable[[str], None] | None = None,
    scale_sensitivity: bool = False,
) -> ContactFit:
    """Fit the free parameters of one valve to one or more prepared experiments (package docstring).

    ``start`` gives starting values by name (SI); the default is the parameter set (0 for offset and
    delay). Raises :class:`ParameterError` for an unknown free parameter and :class:`EstimationError`
    when IPOPT fails at the optimum (its status is in the message).

    Parameters
    ----------
    experiments : sequence of Experiment
        The prepared files (:func:`~checkvalve.estimation.contact.experiment.prepare_experiment`), fitted
        jointly.
    pset : checkvalve.parameters.ParameterSet
        The parameter set: the fixed parameters, and the starts and prior centres of the free ones.
    valve : str
        ``"inlet"`` or ``"delivery"``.
    free : sequence of str, optional
        Free parameters, keys of :data:`~checkvalve.estimation.contact.settings.FREE_PARAMETERS`
        (repeats ignored; default ``k_seat, c_seat, k_stop, c_stop``).
    settings : ContactSettings or None, optional
        The fit's settings (default ``ContactSettings()``).
    start : dict of str to float or None, optional
        Starting values by name [SI], clipped to the search bounds.
    profiles : bool, optional
        Compute the profile likelihoods (intervals and identifiability verdicts); False: Gauss-Newton
        standard errors only, verdict ``not_profiled``.
    progress : callable or None, optional
        ``progress(message)`` for each profile point and restart.
    scale_sensitivity : bool, optional
        Also give how the estimates move with the LTS scale factor (Eq. 41 scales every measured position,
        its noise and the seating sigmas): ``d ln p / d ln s`` (offset, delay: ``d p / d ln s`` [SI]) at the
        optimum, from the implicit function theorem on the same NLP
        (:func:`~checkvalve.estimation.contact.transcription.scale_sensitivity`; a parameter at its search
        bound stays there, 0), in the result's ``scale_sensitivity``.

    Returns
    -------
    checkvalve.estimation.contact.result.ContactFit
        Per free parameter its estimate [SI], standard error, profile interval and verdict; the
        correlation matrix and the pairs beyond 0.95; the RMS residual [m], the reduced chi-square,
        IPOPT's status and iterations, the samples and windows fitted, the wall time, the model's
        positions per file (NaN outside the windows), the settings, and the ``scale_sensitivity``.

    Raises
    ------
    checkvalve.errors.ParameterError
        If a free parameter is unknown or none is given, or IPOPT refuses ``settings.ipopt_options``.
    checkvalve.errors.EstimationError
        If a file's position is constant over its windows (a trace stuck at its rail), IPOPT does not solve
        the fit (at the start or after a restart), a window cannot be simulated from the starting values,
        or the reduced chi-square at the optimum exceeds
        :data:`MAX_CHI2_REDUCED` (the model cannot describe the data; the message gives the numbers).

    References
    ----------
    D. J. Venzon, S. H. Moolgavkar, Appl. Statist. 37 (1988) 87-94 (profile-likelihood intervals, the
    threshold the chi-square quantile with one degree of freedom at ``settings.level``; Student's t quantile
    squared where a seating term estimated from the seatings' scatter gives the estimate finite dof).
    """
    settings = settings or ContactSettings()
    free = list(dict.fromkeys(free))
    unknown = [n for n in free if n not in FREE_PARAMETERS]
    if unknown or not free:
        raise ParameterError(
            f"unknown free parameter(s) {', '.join(unknown) or '(none given)'}; valid: {', '.join(FREE_PARAMETERS)}"
        )
    for e in (e for e in experiments if e.windows):
        x = np.concatenate([e.position[w.start : w.stop + 1] for w in e.windows])
        if np.nanmax(x) == np.nanmin(x):
            raise EstimationError(
                f"{e.source}: the {valve} position is {np.nanmax(x) * 1e3:.6g} mm at all {x.size} samples of its "
                f"{len(e.windows)} window(s): a trace stuck at its rail, which the model cannot describe"
            )
    t_start = time.perf_counter()
    # seatings per contact: windows that only invalid samples separate are pieces of one seating
    seatings = Counter(k[1] for k in {seating_key(i, w) for i, e in enumerate(experiments) for w in e.windows})
    estimated = {c for c, n in seatings.items() if n >= 2 and settings.seating_estimate and settings.seating_sigma > 0}
    # the seatings of an estimated contact are first fitted without the term (its errors held at zero): their
    # scatter gives its sigma
    seating = {c: 0.0 if c in estimated else settings.seating_sigma for c in seatings}
    problem = build_problem(experiments, pset, valve, free, settings, dict.fromkeys(seatings, settings.seating_sigma))
    problem = problem.configured(seating)
    flat = pset.flat()
    theta0 = np.array(
        [
            theta_of(
                n, (start or {}).get(n, flat[FREE_PARAMETERS[n].key.format(v=valve)] if FREE_PARAMETERS[n].key else 0.0)
            )
            for n in free
        ]
    )
    theta0 = np.clip(theta0, problem.lbx[: len(free)], problem.ubx[: len(free)])
    sol, w_opt, status, iters = _solved(problem, problem.w0_builder(theta0))
    found = {c: _seating_scatter(problem, w_opt, experiments, pset, valve, c) for c in estimated}
    scattered = {c: seatings[c] for c, sigma in found.items() if sigma > 0}  # contact -> its seatings
    # the estimated seating terms' entries of the unknowns: held, they leave the position noise's share
    drop = [j for k, j in problem.seating_index.items() if k[1] in estimated] if scattered else None
    if scattered:  # refit with the seating term the seatings' scatter calls for
        seating.update(found)
        problem = problem.configured(seating)
        sol, w_opt, status, more = _solved(problem, problem.w0_builder(theta0), iters)
        iters += more
    n_samples = sum(e.n_fitted for e in experiments)
    for restart in range(_MAX_RESTARTS + 1):
        misfit, prior = (np.asarray(v).ravel() for v in problem.objective_parts(w_opt))
        f_opt = float(misfit[0] + np.sum(prior))
        chi2_red = float(misfit[0]) / max(n_samples - len(free), 1)
        if not chi2_red <= MAX_CHI2_REDUCED:
            sigma_um = ", ".join(f"{e.sigma_x * 1e6:.3g}" for e in experiments)
            raise EstimationError(
                f"the model cannot describe the {valve} valve's data: reduced chi-square {chi2_red:.3g} (above "
                f"{MAX_CHI2_REDUCED:g}) over {n_samples} samples in {sum(len(e.windows) for e in experiments)} "
                f"window(s), against a position noise of {sigma_um} um; nothing is written (a sensor at its rail, "
                "a wrong scale factor or offset, or a noise level stated too small?)"
            )
        cov = covariance(problem, w_opt)
        theta = w_opt[: len(free)]
        threshold = _threshold(settings.level, math.inf, chi2_red)
        # the same optimum without the estimated seating terms: the position noise's share of each variance
        noise_only = covariance(problem, w_opt, fixed=drop) if drop is not None else None
        estimates, better = [], None
        for j, name in enumerate(free):
            contact = name.rsplit("_", 1)[-1]
            dof = math.inf
            if drop is not None:  # the seatings of its own contact, or (offset, delay, ...) the fewest scattered
                n_c = scattered.get(contact, min(scattered.values()))
                dof = _effective_dof(cov[j, j], noise_only[j, j], n_c)
            threshold_j = _threshold(settings.level, dof, chi2_red)
            unseen = contact in ("seat", "stop") and not any(
                w.contact in (contact, "switched") for e in experiments for w in e.windows
            )
            if unseen:  # the data do not involve this parameter: its profile is flat, no need to compute it
                est = replace(
                    estimate_from_profile(name, theta[j], cov[j, j], (), threshold),
                    ci95_profile=(None, None),
                    identifiability="not_identifiable",
                    note=f"no window of firm {contact} contact: the disc is never pressed onto its {contact} by "
                    f"more than the noise force, so the data say nothing about it",
                )
            else:
                sd_j = math.sqrt(cov[j, j]) if np.isfinite(cov[j, j]) and cov[j, j] > 0 else settings.profile_step
                first = float(np.clip(0.5 * sd_j, 1e-6, settings.profile_step))
                prof, best, stopped = (
                    profile_likelihood(
                        problem,
                        sol,
                        w_opt,
                        j,
                        threshold_j,
                        first_step=first,
                        step=settings.profile_step,
                        max_steps=settings.profile_max_steps,
                        name=name,
                        display=lambda th, n=name: value_of(n, th),
                        progress=progress,
                        at_bound=_AT_BOUND,
                    )
                    if profiles
                    else ((), None, {})
                )
                if best is not None and (better is None or best[0] < better[0]):
                    better = best
                est = _solver_ended(
                    estimate_from_profile(name, theta[j], cov[j, j], prof, threshold_j, free, dof), stopped
                )
            estimates.append(est)
        # a profile that went below the optimum found a better one: start again from there
        if better is None or better[0] > f_opt - _RESTART_FRACTION * threshold or restart == _MAX_RESTARTS:
            break
        if progress is not None:
            progress(f"a profile point lowers the objective by {f_opt - better[0]:.3g}: refitting from it")
        sol, w_opt, status, more = _solved(problem, better[1], iters)
        iters += more
    sensitivity = None
    if scale_sensitivity:
        # a parameter at its search bound stays there; d ln p = ln(10) d theta (decades), d p = 1e-6 d theta
        at = [j for j in range(len(free)) if min(w_opt[j] - problem.lbx[j], problem.ubx[j] - w_opt[j]) < _AT_BOUND]
        d = scale_sensitivity_of(problem, w_opt, np.asarray(sol["lam_g"]).ravel(), at)
        sensitivity = {
            n: float(d[j] * (math.log(10.0) if FREE_PARAMETERS[n].scale == "log" else LINEAR_UNIT))
            for j, n in enumerate(free)
        }
    wall_time = time.perf_counter() - t_start
    sd = np.sqrt(np.clip(np.diag(cov), 0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd, sd)
    pairs = tuple(
        (free[i], free[k], float(corr[i, k]))
        for i in range(len(free))
        for k in range(i + 1, len(free))
        if abs(corr[i, k]) > 0.95
    )
    model = np.asarray(problem.residual_fn(w_opt)).ravel()
    fitted, offset_pos, measured_all, model_all = [], 0, [], []
    for e in experiments:
        full = np.full(e.position.size, np.nan)
        for win in e.windows:
            n = win.intervals + 1
            full[win.start : win.stop + 1] = model[offset_pos : offset_pos + n]
            measured_all.append(e.position[win.start : win.stop + 1])
            model_all.append(model[offset_pos : offset_pos + n])
            offset_pos += n
        fitted.append(full)
    rms = float(np.sqrt(np.mean((np.concatenate(measured_all) - np.concatenate(model_all)) ** 2)))
    return ContactFit(
        ContactFitRecord(
            valve=valve,
            parameters=tuple(estimates),
            correlation=tuple(tuple(row) for row in corr.tolist()),
            parameter_order=tuple(p.name for p in estimates),
            correlated_pairs=pairs,
            rms_residual_um=rms * 1e6,
            chi2_reduced=chi2_red,
            success=True,
            status=status,
            iterations=iters,
            n_samples=n_samples,
            n_windows=sum(len(e.windows) for e in experiments),
            seating=tuple(SeatingRecord(c, n, seating[c] * 1e6, c in estimated) for c, n in sorted(seatings.items())),
            wall_time_s=wall_time,
            experiments=tuple(ExperimentRecord.of(e) for e in experiments),
        ),
        correlation=corr,
        experiments=tuple(experiments),
        fitted_positions=tuple(fitted),
        settings=settings,
        scale_sensitivity=sensitivity,
    )


def _solved(problem, w0: np.ndarray, before: int = 0):
    """IPOPT from ``w0``: ``(sol, w, status, iterations)``; an :class:`EstimationError` if it does not solve
    (``before``: the iterations of earlier solves of the same fit, for the message)."""
    sol, w, status, iters = problem.solve(w0)
    if status not in SOLVED:
        raise EstimationError(f"IPOPT did not solve the contact fit: {status} after {before + iters} iterations")
    return sol, w, status, iters


def _solver_ended(est: ParameterEstimate, stopped: dict[int, float]) -> ParameterEstimate:
    """``est`` with a note for each side of its profile that ended because IPOPT solved no point there
    (``stopped``: side -> theta, from :func:`profile_likelihood`) before the profile crossed: that side's
    missing bound is the solver's, not the data's."""
    ends = dict(zip((-1, 1), est.ci95_profile, strict=True))
    notes = [
        f"its profile's {'lower' if side < 0 else 'upper'} side ends at {value_of(est.name, theta):.4g} "
        f"{est.unit}, where IPOPT solved no point (warm or cold): no bound on that side is the solver's doing, "
        "not the data's"
        for side, theta in sorted(stopped.items())
        if ends[side] is None
    ]
    return replace(est, note="; ".join(n for n in (est.note, *notes) if n)) if notes else est


def _seating_scatter(problem, w: np.ndarray, experiments, pset: ParameterSet, valve: str, contact: str) -> float:
    """The seating repeatability [m] the seatings of ``contact`` show at the fit ``w`` (made without their term).

    Each seating's residual projected on its load shape (:func:`load_shape`; the windows of one seating
    pooled) is its seating error, with the variance the position noise gives it; the scatter of these
    beyond that variance (DerSimonian-Laird, :func:`~checkvalve.uncertainty.random_effects.between_variance`)
    is the repeatability. Their common part is no scatter: the fitted stiffness takes it (it is how the
    seated disc yields under load).
    """
    model = np.asarray(problem.residual_fn(w)).ravel()
    moments, at = {}, 0  # per seating (its windows pooled): sum of residual x shape, of shape^2 / sigma^2
    for i, e in enumerate(experiments):
        for win in e.windows:
            n = win.intervals + 1
            if win.contact == contact:
                shape = load_shape(e, win, pset, valve)
                key = seating_key(i, win)
                rs, ss = moments.get(key, (0.0, 0.0))
                residual = e.position[win.start : win.stop + 1] - model[at : at + n]
                moments[key] = (
                    rs + float(residual @ shape) / e.sigma_x**2,
                    ss + float(shape @ shape) / e.sigma_x**2,
                )
            at += n
    errors = [rs / ss for rs, ss in moments.values()]
    return math.sqrt(between_variance(errors, [1.0 / ss for _, ss in moments.values()]))


def _effective_dof(var_total: float, var_noise: float, seatings: int) -> float:
    """Welch-Satterthwaite degrees of freedom of a variance whose seating share was estimated from ``seatings``.

    ``var_total`` is the parameter's variance with the estimated seating term, ``var_noise`` without it (its
    share from the position noise, known: infinite degrees of freedom); the rest, the seating's share, has
    the ``seatings - 1`` of the scatter it came from: ``(seatings - 1) (var_total / var_seating)^2``.

    References
    ----------
    JCGM 100:2008 (GUM), Eq. (G.2b).
    """
    var_seating = var_total - var_noise
    if not (math.isfinite(var_total) and var_seating > 0):
        return math.inf
    return welch_satterthwaite(
        math.sqrt(var_total), [math.sqrt(max(var_noise, 0.0)), math.sqrt(var_seating)], [math.inf, seatings - 1]
    )


def _threshold(level: float, dof: float, chi2_red: float) -> float:
    """The profile's delta chi-square at ``level``: Student's t quantile with ``dof`` degrees of freedom,
    squared (the chi-square quantile with one degree of freedom when infinite), times the reduced
    chi-square if above one."""
    return float(stats.t.ppf(0.5 + level / 2, dof)) ** 2 * max(1.0, chi2_red)
