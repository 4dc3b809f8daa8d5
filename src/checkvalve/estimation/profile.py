"""Profile likelihood of any transcribed fit: the objective with one parameter fixed, stepping out from the optimum.

The contact fit uses it for its intervals and verdicts (:mod:`checkvalve.estimation.contact`); any fit
whose NLP offers the small protocol of :func:`profile_likelihood` can.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

import numpy as np

__all__ = ["profile_likelihood", "crossing", "solve_warm_then_cold", "SOLVED"]

log = logging.getLogger(__name__)

#: IPOPT's return statuses of a solution
SOLVED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def solve_warm_then_cold(problem, w0: np.ndarray, theta: np.ndarray, lam_x, lam_g, lbx=None, ubx=None):
    """``problem.solve`` from ``w0`` with the multipliers ``lam_x``, ``lam_g`` (a warm start); where that
    does not solve, again from ``problem.w0_builder(theta)`` (a cold start from a forward simulation).

    Parameters
    ----------
    problem : object
        The transcribed fit (the protocol of :func:`profile_likelihood`).
    w0 : numpy.ndarray
        The warm start of the unknowns.
    theta : numpy.ndarray
        The parameters [theta scale] the cold start simulates from, shape ``(problem.n_theta,)``.
    lam_x, lam_g : numpy.ndarray
        Multipliers of the bounds and the constraints from an earlier solution.
    lbx, ubx : numpy.ndarray, optional
        Bounds of the unknowns (default the problem's).

    Returns
    -------
    sol : dict
        The last solve's solution.
    w : numpy.ndarray
        Its unknowns.
    status : str
        Its IPOPT status: in :data:`SOLVED` if either start solved.
    """
    sol, w, status, _ = problem.solve(w0, lbx, ubx, lam_x, lam_g)
    if status not in SOLVED:
        sol, w, status, _ = problem.solve(problem.w0_builder(theta), lbx, ubx)
    return sol, w, status


def profile_likelihood(
    problem,
    sol,
    w_opt: np.ndarray,
    j: int,
    threshold: float,
    *,
    first_step: float,
    step: float,
    max_steps: int,
    name: str = "",
    display: Callable[[float], float] = float,
    progress: Callable[[str], None] | None = None,
    at_bound: float = 0.01,
    flat_points: int = 3,
    flat_rise: float = 0.01,
):
    """Delta chi-square of the misfit plus the other priors, stepping out from the optimum each way.

    ``problem`` is any transcribed fit with ``n_theta`` parameters first in its unknowns ``w``, bounds
    ``lbx`` / ``ubx``, ``objective_parts(w) -> (misfit, prior per parameter)``, ``w0_builder(theta)`` (a
    cold start) and ``solve(w0, lbx, ubx, lam_x0, lam_g0) -> (sol, w, status, iterations)`` (IPOPT's
    ``sol`` with its multipliers); ``sol`` and ``w_opt`` are the optimum. Parameter ``j`` is fixed on a
    grid stepping out each way; the others are re-optimised, warm-started from the previous point.

    The first step is ``first_step`` (the caller gives e.g. half the Gauss-Newton standard error); it
    doubles while the profile stays flat, up to four times ``step``, for at most ``max_steps`` points
    a side, and a side ends once the rise passes 1.5 ``threshold``, or once the profile is flat there:
    ``flat_points`` points in a row at the full step (``4 step``), each within ``flat_rise`` times
    ``threshold`` of the point before it and all below ``threshold``, and one solve at the search bound
    still below ``threshold`` (no crossing on that side, as the points out to the bound would show, at a
    fraction of the solves; if the bound's point is above it, the side steps on to find the crossing).
    Each point records the other
    parameters that lie within ``at_bound`` of a search bound there (see :func:`crossing`). ``display``
    turns a coordinate into the value shown by ``progress``.

    Parameters
    ----------
    problem : object
        The transcribed fit, with the protocol above (``n_theta``, ``lbx``, ``ubx``, ``objective_parts``,
        ``w0_builder``, ``solve``); e.g. :class:`checkvalve.estimation.contact.transcription.Problem`.
    sol : dict
        IPOPT's solution at the optimum (its ``lam_x`` and ``lam_g`` warm-start the first points).
    w_opt : numpy.ndarray
        The optimal unknowns, shape ``(len(lbx),)``, the ``n_theta`` parameters first.
    j : int
        Index of the profiled parameter, ``0 <= j < n_theta``.
    threshold : float
        The delta chi-square of the interval (e.g. 3.84 for 95 % and one parameter); a side stops at
        1.5 times it.
    first_step : float
        First step from the optimum [theta scale of parameter ``j``], positive.
    step : float
        The nominal step [theta scale]; the step doubles while the profile is flat, up to ``4 step``.
    max_steps : int
        The most points per side.
    name : str, optional
        The parameter's name, for the log and ``progress``.
    display : callable, optional
        ``display(theta_j) -> float``, the value ``progress`` shows (default: the coordinate itself).
    progress : callable, optional
        ``progress(message)`` called after each point; None: silent.
    at_bound : float, optional
        Distance to a search bound [theta scale] within which another parameter counts as pinned.
    flat_points : int, optional
        Points in a row at the full step, each changing the profile by less than ``flat_rise`` times
        ``threshold``, that end a side as flat; 0: a side goes on to its search bound.
    flat_rise : float, optional
        The largest change between two such points, as a fraction of ``threshold``.

    Returns
    -------
    points : tuple of (theta_j, delta, pinned)
        Sorted by ``theta_j``; the optimum is the point with ``delta == 0``.
    best : (float, numpy.ndarray) or None
        The lowest point met, (objective with every prior, w): when it lies below the optimum the
        optimiser had stopped in a local minimum, and the caller may restart from it.
    stopped : dict of int to float
        Per side (-1 lower, +1 upper) that ended because no solve (warm, then cold) converged: the value
        of parameter ``j`` [theta scale] where it failed. A side not listed ended for the data's reasons
        (a crossing, flat, its search bound or ``max_steps``).

    References
    ----------
    D. J. Venzon, S. H. Moolgavkar, "A method for computing profile-likelihood-based confidence
    intervals", Appl. Statist. 37 (1988) 87-94; A. Raue et al., "Structural and practical
    identifiability analysis of partially observed dynamical models by exploiting the profile
    likelihood", Bioinformatics 25 (2009) 1923-1929.
    """
    misfit, prior = (np.asarray(v).ravel() for v in problem.objective_parts(w_opt))
    base = float(misfit[0] + np.sum(prior) - prior[j])
    points = [(float(w_opt[j]), 0.0, ())]
    best = None  # (objective with every prior, w) of the lowest profile point
    stopped: dict[int, float] = {}  # side -> where no solve converged

    def solve_at(value, w_prev, lam_x, lam_g):
        """Parameter ``j`` fixed at ``value``, the others re-optimised: (sol, w, delta, pinned), or None."""
        nonlocal best
        lbx, ubx = problem.lbx.copy(), problem.ubx.copy()
        lbx[j] = ubx[j] = value
        w0 = w_prev.copy()
        w0[j] = value
        # a cold start from a forward simulation at this value before giving up on the side
        theta = np.where(np.arange(problem.n_theta) == j, value, w_prev[: problem.n_theta])
        s, w_new, status = solve_warm_then_cold(problem, w0, theta, lam_x, lam_g, lbx, ubx)
        if status not in SOLVED:
            log.info("profile of %s: no solution at %g (%s); side ends", name, value, status)
            return None
        mf, pr = (np.asarray(v).ravel() for v in problem.objective_parts(w_new))
        delta = float(mf[0] + np.sum(pr) - pr[j]) - base
        pinned = tuple(
            k
            for k in range(problem.n_theta)
            if k != j and min(w_new[k] - problem.lbx[k], problem.ubx[k] - w_new[k]) < at_bound
        )
        total = float(mf[0] + np.sum(pr))
        if best is None or total < best[0]:
            best = (total, w_new.copy())
        if progress is not None:
            progress(f"profile {name}: {display(value):.4g} -> delta chi2 {delta:.3g}")
        return s, w_new, delta, pinned

    for direction in (-1.0, 1.0):
        w_prev, lam_x, lam_g = w_opt.copy(), np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel()
        delta_theta = first_step * direction
        value, last, flat, probe = float(w_opt[j]), 0.0, 0, bool(flat_points)
        bound = float(problem.lbx[j] if direction < 0 else problem.ubx[j])
        for _ in range(max_steps):
            if (value - bound) * direction >= 0:
                break
            value = float(np.clip(value + delta_theta, problem.lbx[j], problem.ubx[j]))
            solved = solve_at(value, w_prev, lam_x, lam_g)
            if solved is None:
                stopped[int(direction)] = value
                break
            s, w_new, delta, pinned = solved
            points.append((value, delta, pinned))
            if delta > threshold * 1.5:
                break
            at_full_step = abs(delta_theta) >= 4.0 * step
            flat = flat + 1 if at_full_step and abs(delta - last) < flat_rise * threshold and delta < threshold else 0
            lam = (np.asarray(s["lam_x"]).ravel(), np.asarray(s["lam_g"]).ravel())
            if probe and flat >= flat_points and (bound - value) * direction > 0:
                # flat for flat_points full steps: one solve at the search bound decides whether the side ends
                there = solve_at(bound, w_new, *lam)
                if there is not None and there[2] < threshold:
                    points.append((bound, there[2], there[3]))
                    log.info("profile of %s: flat, and below the threshold at the bound %g; side ends", name, bound)
                    break
                probe = False  # it rises before the bound: step on to find where
            if delta - last < 0.25 * threshold:  # flattish: widen the step
                delta_theta = min(abs(delta_theta) * 2.0, 4.0 * step) * direction
            w_prev, (lam_x, lam_g), last = w_new, lam, delta
    return tuple(sorted(points)), best, stopped


def crossing(points, threshold: float, side: int):
    """Where the profile crosses the threshold on one side (theta scale), or None; and the parameters
    that reached a search bound on the way out to it, which void the crossing: the rise then comes
    from that search bound, not from the data.

    Parameters
    ----------
    points : sequence of (float, float, tuple of int)
        The profile as :func:`profile_likelihood` returns it: ``(theta_j, delta, pinned)`` sorted by
        ``theta_j``, one with ``delta == 0`` (the optimum).
    threshold : float
        The delta chi-square to cross.
    side : int
        Negative: the lower side; otherwise the upper side.

    Returns
    -------
    value : float or None
        The crossing [theta scale], interpolated linearly in ``sqrt(delta)`` between the two points
        around it (exact for a quadratic profile); None if the profile does not cross on that side, or
        a parameter was pinned on the way.
    pinned : tuple of int
        Indices of the parameters pinned at a search bound up to the crossing (sorted), if any.

    Raises
    ------
    StopIteration
        If no point has ``delta == 0``.
    """
    centre = next(i for i, (_, d, _) in enumerate(points) if d == 0.0)
    seq = points[: centre + 1][::-1] if side < 0 else points[centre:]
    pinned: set[int] = set()
    for (t0, d0, _), (t1, d1, p1) in zip(seq[:-1], seq[1:], strict=True):
        pinned.update(p1)
        if d1 >= threshold > d0:
            if pinned:
                return None, tuple(sorted(pinned))
            # interpolate sqrt(delta), linear in the parameter for a quadratic profile
            r0, r1 = math.sqrt(max(d0, 0.0)), math.sqrt(d1)
            return t0 + (math.sqrt(threshold) - r0) / (r1 - r0) * (t1 - t0), ()
    return None, ()
