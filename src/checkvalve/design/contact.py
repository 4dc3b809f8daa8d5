"""Which rig conditions, and how many revolutions, make a valve's seat and stop parameters identifiable.

For each candidate operating condition (speed, mean load pressure or ``(Cd A)_vo``, charge pressure)
the pump is simulated at its cyclic steady state with the current parameters and sampled, noise-free,
at 10 kHz; the record is prepared exactly as the contact fit prepares a trace file (the same windows
of firm contact: ``margin_sigmas`` times the noise force) and transcribed by the contact fit's own
:func:`~checkvalve.estimation.contact.transcription.build_problem` at the true parameters (its start
builder simulates the windows with the fit's discretisation, which is the optimum for noise-free
data). The information is then read off the fit's Laplace covariance
(:func:`~checkvalve.estimation.contact.transcription.covariance`, the parameter block of the inverse
KKT matrix): ``inv(cov) - diag(1 / prior_sigma^2)``. That block is the inverse of the Schur
complement of the Gauss-Newton Hessian over the states (bound by the collocation constraints) and the
per-window seating errors (with their prior), so the seating nuisance is already eliminated, and what
is left after taking the parameters' own prior off is the data's information. It is symmetric and
positive semi-definite up to rounding (the small negative eigenvalues are clipped). One revolution's
information is the difference between the records of two and of one revolution (a window that spans
top dead centre, the inlet seat's, counts once per revolution as in a long record).

The design (:mod:`checkvalve.design.optimal`) spends ``revolutions`` over the candidates, D-optimal
(or A-optimal for one ``target``), with the fit's Gaussian prior as prior information. The verdict of
a parameter mimics the fit's profile likelihood in the Gaussian approximation: the interval ``theta +-
z se`` (``z`` the square root of the chi-square quantile at the fit's level; ``se`` with the
parameter's own prior left out, as the profile leaves it out) inside the search bounds is
``identifiable``; only its lower (upper) end inside, ``lower_bound_only`` (``upper_bound_only``).
A stiffness acts through the deflection ``F / k``, linear in the compliance ``1 / k``: once the
Gaussian interval of the compliance reaches zero (``z ln(10) se >= 1``, an error above about a fifth
of a decade) the profile in ``log k`` flattens towards a rigid contact and stays open above, so the
upper end is then taken as open (the shipped inlet fit: 0.29 decades, ``lower_bound_only``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy import stats

from checkvalve.choices import VALVES
from checkvalve.design.contact_candidates import (
    CONTACTS,
    DP_SIGMA,
    POSITION_SIGMA,
    SAMPLE_RATE,
    candidate_information,
    default_candidates,
    read_candidates,
    true_theta,
)
from checkvalve.design.contact_result import ContactAnswer, ContactDesign, DesignCandidate, ParameterPrediction
from checkvalve.design.optimal import approximate_design, exact_design
from checkvalve.errors import EstimationError, ParameterError
from checkvalve.estimation.contact.settings import DEFAULT_FREE, FREE_PARAMETERS, ContactSettings, theta_of
from checkvalve.parameters import (
    OperatingCondition,
    ParameterSet,
    condition_names,
    load_condition,
    load_parameters,
    with_values,
)
from checkvalve.physics.kinematics import circle_area
from checkvalve.simulation import PumpSimulator

#: the candidates (grid, file, information) are in :mod:`checkvalve.design.contact_candidates`; its two
#: readers most callers want are re-exported here
__all__ = ["design_contact", "design_files", "read_candidates", "candidate_information"]

_MAX_NEEDED = 100_000  # revolutions: beyond this a contact is "none in range"


def _profile_se(M: np.ndarray, prior: np.ndarray, j: int) -> float:
    """Standard error of parameter ``j`` with its own prior left out (the profile's curvature) [decades]."""
    S = M.copy()
    S[j, j] -= prior[j, j]
    rest = [k for k in range(M.shape[0]) if k != j]
    eff = S[j, j] - (S[j, rest] @ np.linalg.solve(S[np.ix_(rest, rest)], S[rest, j]) if rest else 0.0)
    return 1.0 / math.sqrt(eff) if eff > 1e-12 * max(M[j, j], 1e-300) else math.inf


def _verdict(theta: float, se: float, lo: float, hi: float, stiffness: bool, z: float) -> str:
    """The profile's verdict in the Gaussian approximation; a stiffness also in its compliance ``1 / k``."""
    low_ok, high_ok = theta - z * se > lo, theta + z * se < hi
    if stiffness:  # the data are linear in the deflection F / k: no upper end once 1/k - z se(1/k) <= 0
        high_ok = high_ok and z * math.log(10.0) * se < 1.0
    return {(True, True): "identifiable", (True, False): "lower_bound_only", (False, True): "upper_bound_only"}.get(
        (low_ok, high_ok), "not_identifiable"
    )


def _judge(M, prior, theta, bounds, z) -> list[tuple[float, float, str]]:
    cov = np.linalg.inv(M)
    out = []
    for j in range(M.shape[0]):
        se_p = _profile_se(M, prior, j)
        out.append((math.sqrt(cov[j, j]), se_p, _verdict(theta[j], se_p, *bounds[j], z)))
    return out


def _needed(infos, prior, theta, bounds, z, idx, budget) -> tuple[int | None, np.ndarray | None]:
    """The fewest revolutions (and their plan) with which every parameter of ``idx`` is identifiable."""
    F, P = infos[:, idx][:, :, idx], prior[np.ix_(idx, idx)]
    th, bd = theta[idx], [bounds[k] for k in idx]

    def ok(counts) -> bool:
        return all(v == "identifiable" for *_, v in _judge(P + np.tensordot(counts, F, axes=1), P, th, bd, z))

    best = approximate_design(F, "D", budget=budget, prior=P).weights
    if not ok(_MAX_NEEDED * best):
        return None, None
    lo_n, hi_n = 0, 1
    while not ok(hi_n * best):
        lo_n, hi_n = hi_n, 2 * hi_n
    while hi_n - lo_n > 1:
        mid = (lo_n + hi_n) // 2
        lo_n, hi_n = (lo_n, mid) if ok(mid * best) else (mid, hi_n)
    for n in range(hi_n, hi_n + 4):
        counts = exact_design(F, n, "D", prior=P).counts
        if ok(counts):
            return n, counts
    return hi_n, np.round(hi_n * best).astype(int)


def _rescue_stop(cond, valve, pset, settings, free) -> tuple[float | None, DesignCandidate | None]:
    """The largest stop height (steps down, then bisection, re-simulating ``cond``) with firm stop contact, and
    the candidate there (the search itself only looks for windows)."""
    x0 = pset.valve(valve).x_stop

    def trial(xs, information=False):
        p2 = with_values(pset, {f"valve.{valve}.x_stop": xs}, "design: x_stop search")
        c = candidate_information(cond, valve, p2, free, settings, information=information)
        return c if c.status == "ok" and c.windows["stop"] > 0 else None

    hi, lo = x0, None
    for f in (0.95, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3):
        if trial(f * x0) is not None:
            lo = f * x0
            break
        hi = f * x0
    if lo is None:
        return None, None
    for _ in range(3):  # to under 1.5 % of x_stop
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if trial(mid) is not None else (lo, mid)
    return lo, trial(lo, information=True)


def _none_because(contact, names, idx, cands, conds, valve, pset, settings, prior, theta, bounds, z, free) -> str:
    """Why no candidate identifies ``contact``, with numbers, and what rig change would."""
    threshold = settings.margin_sigmas * settings.pressure_sigma * circle_area(pset.disc.d_valve)
    k_key = FREE_PARAMETERS[f"k_{contact}"].key.format(v=valve)
    k = pset.flat()[k_key]
    seen = [c for c in cands if c.margin_n.get(contact) is not None]
    best = max(seen, key=lambda c: c.margin_n[contact]) if seen else max(cands, key=lambda c: c.max_lift_mm or 0.0)
    noise = (
        f"{settings.margin_sigmas:g} x the noise force ({threshold:.3g} N = {settings.margin_sigmas:g} x "
        f"{settings.pressure_sigma / 1e3:.3g} kPa x {circle_area(pset.disc.d_valve) * 1e6:.0f} mm^2)"
    )

    def weak(c: DesignCandidate) -> str:
        push = c.margin_n[contact] + threshold
        return (
            f"the push of up to {push:.3g} N at {c.name} deflects the {k:.3g} N/m {contact} by "
            f"{push / k * 1e9:.3g} nm, "
            f"against a seating repeatability of {settings.seating_sigma * 1e6:g} um and "
            f"{settings.position_sigma * 1e6:.3g} um position noise"
        )

    if any(c.windows.get(contact, 0) for c in cands):
        return (
            f"none in range: there are windows of firm {contact} contact, but {', '.join(names)} would need more "
            f"than {_MAX_NEEDED} revolutions: {weak(best)}"
        )
    margin = best.margin_n.get(contact)
    if margin is None:
        where = f"the disc never reaches its {contact} (largest lift {best.max_lift_mm:.3g} mm at {best.name})"
    elif margin >= 0:
        where = (
            f"the {valve} disc is pressed onto its {contact} by more than {noise} for fewer than "
            f"{settings.min_window} samples in a row at best ({best.name}: largest push "
            f"{margin + threshold:.3g} N, margin {margin:+.2g} N)"
        )
    else:
        where = (
            f"the {valve} disc is never pressed onto its {contact} by more than {noise} at any candidate: the "
            f"largest push is {best.margin_n[contact] + threshold:.3g} N at {best.name} (margin "
            f"{best.margin_n[contact]:+.2f} N)"
        )
    if contact != "stop":
        return f"none in range: {where}"
    xs, at = _rescue_stop(conds[best.name], valve, pset, settings, free)
    x0, d = pset.valve(valve).x_stop, pset.disc
    change = []
    if xs is not None:
        change.append(f"a stop lowered to x_stop = {xs * 1e3:.3f} mm (from {x0 * 1e3:.3f} mm) gives firm contact there")
    if margin is not None and 0 < -margin / d.k_spring < d.x_preload:
        dx = -margin / d.k_spring
        change.append(
            f"a spring preload {dx * 1e3:.2g} mm lower (x_preload {(d.x_preload - dx) * 1e3:.3g} mm) would too, to "
            "first order (the spring force at the stop falls one for one)"
        )
    tail = "; ".join(change) or "no stop height down to 0.3 x_stop gives firm contact there"
    if at is not None:
        F = np.asarray(at.information)[None]
        n, _ = _needed(F, prior, theta, bounds, z, idx, 1)
        tail += f"; even then {', '.join(names)} would need " + (
            f"{n} revolution(s) there" if n is not None else f"more than {_MAX_NEEDED} revolutions: {weak(at)}"
        )
    return f"none in range: {where}; {tail}"


def _settings_and_pset(valve, pset, fit, settings) -> tuple[ParameterSet, ContactSettings, str | None]:
    """The parameter set (with a contact fit's estimates), the fit's settings and noise (or the synthetic traces')."""
    pset = pset or load_parameters()
    source = None
    if isinstance(fit, (str, Path)):
        from checkvalve.estimation.contact.result import ContactFit

        try:
            text, source = Path(fit).read_text(), str(fit)
        except OSError as exc:
            raise ParameterError(f"--fit {fit}: cannot be read ({exc.strerror or exc})") from None
        fit = ContactFit.from_json(text)
    base = settings or getattr(fit, "settings", None) or ContactSettings()
    sx, sp = POSITION_SIGMA, DP_SIGMA
    if fit is not None:
        if fit.valve != valve:
            raise ParameterError(f"--fit is a contact fit of the {fit.valve} valve, not of the {valve} valve")
        exps = tuple(getattr(fit, "experiments", ()))
        if exps:
            sx = float(np.median([getattr(e, "sigma_x", None) or e.position_sigma_um * 1e-6 for e in exps]))
            sp = float(np.median([getattr(e, "sigma_dP", None) or e.pressure_sigma_kpa * 1e3 for e in exps]))
        values = {}
        for est in fit.parameters:
            fp = FREE_PARAMETERS.get(est.name)
            if fp and fp.key and fp.scale == "log" and math.isfinite(est.value) and est.value > 0:
                values[fp.key.format(v=valve)] = est.value
        pset = with_values(pset, values, f"contact fit {source or ''}".strip())
        source = source or "contact fit"
    settings = replace(
        base,
        position_sigma=(settings.position_sigma if settings and settings.position_sigma else sx),
        pressure_sigma=(settings.pressure_sigma if settings and settings.pressure_sigma else sp),
    )
    return pset, settings, source


def _check(valve, free, revolutions, target) -> list[str]:
    if valve not in VALVES:
        raise ParameterError(f"--valve must be {' or '.join(map(repr, VALVES))}, not {valve!r}")
    free = list(dict.fromkeys(free))
    bad = [n for n in free if n not in FREE_PARAMETERS]
    if bad or not free:
        raise ParameterError(
            f"unknown free parameter(s) {', '.join(bad) or '(none given)'}; valid: {', '.join(FREE_PARAMETERS)}"
        )
    if isinstance(revolutions, bool) or int(revolutions) != revolutions or revolutions < 1:
        raise ParameterError(f"--revolutions must be a whole number of at least 1, not {revolutions!r}")
    if target is not None and target not in free:
        raise ParameterError(f"--target {target!r} is not a free parameter; expected one of {', '.join(free)}")
    return free


def design_contact(
    valve: str,
    pset: ParameterSet | None = None,
    fit=None,
    candidates: str | Path | Sequence[OperatingCondition] | None = None,
    revolutions: int = 10,
    free: Sequence[str] = DEFAULT_FREE,
    target: str | None = None,
    settings: ContactSettings | None = None,
    plausible_only: bool = True,
    progress: Callable[[str], None] | None = None,
) -> ContactDesign:
    """The rig conditions and revolutions that best identify a valve's contact parameters (module docstring).

    Parameters
    ----------
    valve : str
        ``"inlet"`` or ``"delivery"``.
    pset : ParameterSet or None, optional
        The parameter set (default the packaged Table 1).
    fit : ContactFit, ContactFitRecord, str, pathlib.Path or None, optional
        A contact fit of ``valve`` (or its ``contact_fit.json``): its estimates overlay ``pset``, its noise
        levels (median over its files) and, for a :class:`ContactFit`, its settings are used. Without it
        the noise is that of the shipped synthetic traces: 3 um on positions, 3 kPa on each pressure
        channel, so :data:`DP_SIGMA` (4.24 kPa) on the pressure difference.
    candidates : str, pathlib.Path, sequence of OperatingCondition or None, optional
        A candidate file (:func:`read_candidates`), the conditions themselves, or None for
        :func:`default_candidates`.
    revolutions : int, optional
        Revolutions to spend, at least 1.
    free : sequence of str, optional
        Free parameters of the contact fit (default ``k_seat, c_seat, k_stop, c_stop``).
    target : str or None, optional
        A free parameter whose variance the plan minimises (A-optimal); None: D-optimal.
    settings : ContactSettings or None, optional
        The fit's settings (margin, seating, prior, bounds; its noise levels win over the fit's).
    plausible_only : bool, optional
        Plan only candidates whose (solved) ``(Cd A)_vo`` lies in Table 1's plausible range (the others
        are simulated and reported, not planned).
    progress : callable or None, optional
        ``progress(message)`` after each candidate.

    Returns
    -------
    ContactDesign
        Candidates with their windows and information, the plan, predicted errors and verdicts under the
        plan and under the paper's three conditions, and per contact the answer.

    Raises
    ------
    checkvalve.errors.ParameterError
        A bad valve, free parameter, target, revolutions, candidate file or fit.
    checkvalve.errors.EstimationError
        No candidate can be simulated, or the design problem is not solved.
    """
    t0 = time.perf_counter()
    free = _check(valve, free, revolutions, target)
    pset, settings, source = _settings_and_pset(valve, pset, fit, settings)
    if candidates is None:
        conds = default_candidates()
    elif isinstance(candidates, (str, Path)):
        conds = read_candidates(candidates)
    else:
        conds = list(candidates)
    if not conds:
        raise ParameterError("the candidate list is empty; give at least one operating condition")
    paper = [load_condition(n) for n in condition_names()]
    sim = PumpSimulator(pset)
    done = []
    for c in (*conds, *paper):
        done.append(candidate_information(c, valve, pset, free, settings, sim))
        if progress is not None:
            progress(f"{c.name}: {done[-1].status}, {done[-1].seconds:.2f} s")
    cands, refs = done[: len(conds)], done[len(conds) :]
    usable = [
        i
        for i, c in enumerate(cands)
        if c.status in ("ok", "no window of firm contact") and (c.vo_area_plausible or not plausible_only)
    ]
    if not usable:
        raise EstimationError(
            "no candidate can be planned: "
            + "; ".join(f"{c.name}: {c.status if c.status != 'ok' else 'implausible (Cd A)_vo'}" for c in cands)
        )
    p = len(free)
    theta = true_theta(pset, valve, free)
    prior_sigma = np.array([settings.prior_decades if FREE_PARAMETERS[n].scale == "log" else 100.0 for n in free])
    prior = np.diag(1.0 / prior_sigma**2)
    bounds = [(*(theta_of(n, b) for b in settings.bounds_of(n)), n.startswith("k_")) for n in free]
    z = math.sqrt(float(stats.chi2.ppf(settings.level, 1)))
    F = np.array([cands[i].information for i in usable])
    criterion, tgt = ("A", free.index(target)) if target else ("D", None)
    ex = exact_design(F, int(revolutions), criterion, prior=prior, target=tgt)
    counts = np.zeros(len(cands), dtype=int)
    counts[usable] = ex.counts
    ref_ok = [i for i, c in enumerate(refs) if c.status == "ok"]
    paper_counts = np.zeros(len(refs), dtype=int)
    for k in range(int(revolutions)):
        paper_counts[ref_ok[k % len(ref_ok)]] += 1 if ref_ok else 0
    M_plan = prior + np.tensordot(counts, np.array([c.information for c in cands]), axes=1)
    M_paper = prior + np.tensordot(paper_counts, np.array([c.information for c in refs]), axes=1)
    judged = zip(_judge(M_plan, prior, theta, bounds, z), _judge(M_paper, prior, theta, bounds, z), strict=True)
    preds = []
    for j, ((se, pse, verdict), (se_r, pse_r, verdict_r)) in enumerate(judged):
        log = FREE_PARAMETERS[free[j]].scale == "log"
        preds.append(
            ParameterPrediction(
                name=free[j],
                unit=FREE_PARAMETERS[free[j]].unit,
                value=float(10 ** theta[j]) if log else float(theta[j] * 1e-6),
                bounds=settings.bounds_of(free[j]),
                se_plan_decades=_finite(se),
                se_plan_percent=_finite(100 * math.log(10) * se) if log else None,
                profile_se_plan_decades=_finite(pse),
                verdict_plan=verdict,
                se_paper_decades=_finite(se_r),
                se_paper_percent=_finite(100 * math.log(10) * se_r) if log else None,
                profile_se_paper_decades=_finite(pse_r),
                verdict_paper=verdict_r,
            )
        )
    answers = []
    by_name = {c.name: c for c in (*conds, *paper)}
    for contact in CONTACTS:
        names = [n for n in free if n.endswith(f"_{contact}")]
        if not names:
            continue
        idx = [free.index(n) for n in names] + [j for j, n in enumerate(free) if n.rsplit("_", 1)[-1] not in CONTACTS]
        n, plan = _needed(F, prior, theta, bounds, z, idx, int(revolutions))
        if n is None:
            sub = [cands[i] for i in usable]
            text = _none_because(
                contact, names, idx, sub, by_name, valve, pset, settings, prior, theta, bounds, z, free
            )
            answers.append(ContactAnswer(contact, tuple(names), "none", None, {}, text))
            continue
        where = {cands[usable[i]].name: int(k) for i, k in enumerate(plan) if k}
        mine = ", ".join(f"{p_.name} {p_.verdict_plan}" for p_ in preds if p_.name in names)
        text = (
            f"{', '.join(names)} identifiable with {n} revolution(s): "
            + "; ".join(f"{k} at {name}" for name, k in where.items())
            + f". Under the plan of {revolutions}: {mine}"
        )
        answers.append(ContactAnswer(contact, tuple(names), "plan", n, where, text))
    sign_p, ld_p = np.linalg.slogdet(M_plan)
    sign_r, ld_r = np.linalg.slogdet(M_paper)
    warnings = [f"{c.name}: {c.status}" for c in (*cands, *refs) if c.status not in ("ok", "no window of firm contact")]
    warnings += [
        f"{c.name}: the solved (Cd A)_vo = {c.vo_area_m2:.3g} m^2 is outside Table 1's plausible range"
        + (" (not planned)" if plausible_only else "")
        for c in cands
        if c.vo_area_plausible is False
    ]
    all_c = (*cands, *refs)
    return ContactDesign(
        valve=valve,
        free=tuple(free),
        criterion=criterion,
        target=target,
        revolutions=int(revolutions),
        fit_source=source,
        position_sigma_um=settings.position_sigma * 1e6,
        pressure_sigma_kpa=settings.pressure_sigma / 1e3,
        margin_sigmas=settings.margin_sigmas,
        noise_force_n=settings.margin_sigmas * settings.pressure_sigma * circle_area(pset.disc.d_valve),
        seating_sigma_um=settings.seating_sigma * 1e6,
        prior_decades=settings.prior_decades,
        level=settings.level,
        sample_rate_hz=SAMPLE_RATE,
        candidates=tuple(replace(c, planned_revolutions=int(k)) for c, k in zip(cands, counts, strict=True)),
        paper_conditions=tuple(refs),
        solver=ex.approximate.solver,
        status=ex.approximate.status,
        exchanges=ex.exchanges,
        criterion_value=ex.value,
        plan={c.name: int(k) for c, k in zip(cands, counts, strict=True) if k},
        paper_plan={c.name: int(k) for c, k in zip(refs, paper_counts, strict=True) if k},
        d_ratio=float(math.exp((ld_p - ld_r) / p)) if sign_p > 0 and sign_r > 0 else math.nan,
        parameters=tuple(preds),
        contacts=tuple(answers),
        wall_time_s=time.perf_counter() - t0,
        seconds_per_candidate=float(np.mean([c.seconds for c in all_c])),
        warnings=tuple(warnings),
    )


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def design_files(result: ContactDesign) -> dict[str, Callable[[Path], None]]:
    """The files of a contact design, for :func:`checkvalve.io.output.write_files` (joined to the output folder).

    Parameters
    ----------
    result : ContactDesign
        The design.

    Returns
    -------
    dict of str to callable
        ``"contact_design.json"`` (the record) and ``"design_contact.png"``
        (:func:`checkvalve.report.design_contact.design_contact_figure`), each ``writer(path)``.
    """
    from checkvalve.report.figures import save_figure

    text = result.to_json()
    return {
        "contact_design.json": lambda p: Path(p).write_text(text),
        "design_contact.png": lambda p: save_figure(result.plot(), p),
    }
