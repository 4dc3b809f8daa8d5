"""Optimal designs on the Fisher information: D-, A- and I-optimal weights (cvxpy) and exact designs.

Candidates ``i = 1..m`` each bring, per unit of effort (one bench run, one pump revolution), the
information ``F_i`` (``J^T J / sigma^2`` in the fit's coordinates). A design spends a budget ``N``:

- *approximate*: fractions ``w_i >= 0``, ``sum w_i = 1``, information ``M(w) = P + N sum_i w_i F_i``
  (``P`` the information already held: a prior, or data already measured);
- *exact*: integer counts ``n_i``, ``sum n_i = N``, information ``M = P + sum_i n_i F_i``.

The criteria, all convex in ``w`` (disciplined convex programming, so cvxpy solves them to the global
optimum):

=========  ==========================================  =========================================
criterion  minimised (the value reported)              cvxpy atom
=========  ==========================================  =========================================
``"D"``    ``-log det M`` (reported: ``log det M``)    ``log_det``
``"A"``    ``trace M^-1``; with a target ``c``:        ``matrix_frac(I, M)``, ``matrix_frac(c, M)``
           ``c^T M^-1 c`` (the variance of ``c^T p``)
``"I"``    ``mean_j g_j^T M^-1 g_j`` over the rows      ``matrix_frac(G^T, M) / J``
           ``g_j`` of ``G``: the mean variance of a
           prediction over its range
=========  ==========================================  =========================================

The problem is solved in coordinates scaled so that the candidates' mean information has a unit
diagonal (the criteria transform exactly; only the solver's conditioning changes). The exact design
rounds the approximate one (efficient rounding, Pukelsheim and Rieder 1992) and then moves one unit of
effort at a time from one candidate to another while the criterion improves (a Fedorov exchange).
"""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from checkvalve.errors import EstimationError, ParameterError

__all__ = ["CRITERIA", "ApproximateDesign", "ExactDesign", "approximate_design", "exact_design", "criterion_value"]

CRITERIA = ("D", "A", "I")
#: solvers tried in turn (both ship with cvxpy; Clarabel is interior point, SCS the first-order fallback)
_SOLVERS = ("CLARABEL", "SCS")
#: a weight below this fraction of the largest is taken as zero
_ZERO_WEIGHT = 1e-5


@dataclass(frozen=True)
class ApproximateDesign:
    """The optimal fractions of effort over the candidates.

    Parameters
    ----------
    weights : numpy.ndarray
        Fraction of the budget per candidate [-], shape ``(m,)``, non-negative, summing to 1.
    criterion : str
        ``"D"``, ``"A"`` or ``"I"``.
    value : float
        The criterion at ``M(weights)``: ``log det M`` for D, the variance (trace, target or mean
        prediction variance) for A and I [fit coordinates squared].
    solver : str
        The cvxpy solver that solved it.
    status : str
        The solver's status (``"optimal"`` or ``"optimal_inaccurate"``).
    """

    weights: np.ndarray
    criterion: str
    value: float
    solver: str
    status: str


@dataclass(frozen=True)
class ExactDesign:
    """An integer number of runs per candidate.

    Parameters
    ----------
    counts : numpy.ndarray
        Runs (revolutions) per candidate, int, shape ``(m,)``, summing to the budget.
    value : float
        The criterion at ``M(counts)`` (as :attr:`ApproximateDesign.value`).
    exchanges : int
        Single-run moves the exchange made after the rounding.
    approximate : ApproximateDesign
        The approximate design it was rounded from (same budget).
    """

    counts: np.ndarray
    value: float
    exchanges: int
    approximate: ApproximateDesign


def _check(infos, criterion, prior, predict, target) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The candidates' information (m, p, p), the prior (p, p) and the A/I weight matrix X (p, k) or None."""
    F = np.asarray(infos, dtype=float)
    if F.ndim != 3 or F.shape[1] != F.shape[2] or F.shape[0] < 1:
        raise ParameterError(f"design: information must have shape (candidates, p, p), not {F.shape}")
    if not np.all(np.isfinite(F)):
        raise ParameterError("design: a candidate's information is not finite")
    p = F.shape[1]
    F = 0.5 * (F + np.transpose(F, (0, 2, 1)))
    P = np.zeros((p, p)) if prior is None else np.asarray(prior, dtype=float)
    if P.shape != (p, p) or not np.all(np.isfinite(P)):
        raise ParameterError(f"design: the prior information must be a finite ({p}, {p}) matrix")
    if criterion not in CRITERIA:
        raise ParameterError(f"design: criterion {criterion!r}; expected one of {', '.join(CRITERIA)}")
    X = None
    if criterion == "A":
        if target is None:
            X = np.eye(p)
        else:
            c = np.eye(p)[int(target)] if np.ndim(target) == 0 else np.asarray(target, dtype=float)
            if c.shape != (p,):
                raise ParameterError(f"design: the A-optimal target must be an index or a ({p},) vector")
            X = c[:, None]
    elif criterion == "I":
        G = np.asarray(predict, dtype=float) if predict is not None else None
        if G is None or G.ndim != 2 or G.shape[1] != p or G.shape[0] < 1 or not np.all(np.isfinite(G)):
            raise ParameterError(f"design: the I-optimal criterion needs prediction gradients of shape (J, {p})")
        # mean_j g_j^T M^-1 g_j = trace(M^-1 W) with W = G^T G / J = X X^T: X square (p, p), whatever J
        lam, V = np.linalg.eigh(G.T @ G / G.shape[0])
        X = V * np.sqrt(np.clip(lam, 0.0, None))
    return F, 0.5 * (P + P.T), X


def _loss(M: np.ndarray, criterion: str, X: np.ndarray | None) -> np.ndarray:
    """The minimised form of the criterion for a stack of information matrices ``(..., p, p)``; inf if singular."""
    M = np.asarray(M)
    if criterion == "D":
        sign, logdet = np.linalg.slogdet(M)
        return np.where(sign > 0, -logdet, np.inf)
    out = np.full(M.shape[:-2], np.inf)
    ok = np.linalg.eigvalsh(M)[..., 0] > 1e-13 * np.maximum(np.abs(M).max(axis=(-2, -1)), 1e-300)
    if np.any(ok):
        Y = np.linalg.solve(M[ok], np.broadcast_to(X, M[ok].shape[:-2] + X.shape))
        out[ok] = np.einsum("ij,...ij->...", X, Y)
    return out


def criterion_value(M, criterion: str, *, predict=None, target=None) -> float:
    """The criterion of an information matrix, as the designs report it.

    Parameters
    ----------
    M : array_like
        Information matrix [fit coordinates^-2], shape ``(p, p)``.
    criterion : {"D", "A", "I"}
        See the module docstring.
    predict : array_like, optional
        Prediction gradients ``G``, shape ``(J, p)`` (criterion ``"I"``).
    target : int or array_like, optional
        Index or weight vector ``c`` of the A-optimal target (default: the trace).

    Returns
    -------
    float
        ``log det M`` for D (``-inf`` if singular); for A and I the variance [fit coordinates squared]
        (``inf`` if singular).

    Raises
    ------
    checkvalve.errors.ParameterError
        A shape does not fit, or the criterion is unknown.
    """
    M = np.asarray(M, dtype=float)
    _, _, X = _check(M[None], criterion, None, predict, target)
    loss = float(_loss(0.5 * (M + M.T), criterion, X))
    return -loss if criterion == "D" else loss


def approximate_design(infos, criterion: str = "D", *, budget: float = 1.0, prior=None, predict=None, target=None):
    """The optimal fractions of effort over the candidates (the convex problem of the module docstring).

    Parameters
    ----------
    infos : array_like
        Information per unit of effort of each candidate, shape ``(m, p, p)``, symmetric positive
        semi-definite [fit coordinates^-2].
    criterion : {"D", "A", "I"}, optional
        The design criterion (default D-optimal).
    budget : float, optional
        Units of effort ``N`` (runs, revolutions) the weights share; matters only with a ``prior``.
    prior : array_like, optional
        Information already held, shape ``(p, p)`` (default none).
    predict : array_like, optional
        Prediction gradients, shape ``(J, p)``; required for ``"I"``.
    target : int or array_like, optional
        For ``"A"``: the parameter index or weight vector whose variance is minimised (default: the
        trace of the covariance).

    Returns
    -------
    ApproximateDesign
        The weights, the criterion's value at them, the solver and its status.

    Raises
    ------
    checkvalve.errors.ParameterError
        Shapes do not fit, the criterion is unknown or the budget is not positive.
    checkvalve.errors.EstimationError
        The candidates (with the prior) cannot determine every parameter (their total information is
        singular), or no solver solves the problem.

    References
    ----------
    S. Boyd, L. Vandenberghe, "Convex Optimization", Cambridge (2004), Section 7.5 (experiment design);
    F. Pukelsheim, "Optimal Design of Experiments", SIAM (2006), Chapters 6 and 9.
    """
    F, P, X = _check(infos, criterion, prior, predict, target)
    if not budget > 0:
        raise ParameterError(f"design: the budget must be positive, not {budget}")
    m, p = F.shape[0], F.shape[1]
    total = P + budget * F.mean(axis=0)
    eig = np.linalg.eigvalsh(total)
    if eig[0] <= 1e-12 * max(eig[-1], 1e-300):
        raise EstimationError(
            "design: no combination of the candidates determines every parameter (their total information is singular)"
        )
    # solved per unit of effort, M / budget = P / budget + sum w_i F_i (the same weights), in coordinates
    # scaled to a unit diagonal of the mean: the solver's tolerances then mean the same for any budget
    s = 1.0 / np.sqrt(np.diag(total / budget))
    Fs = F * np.outer(s, s)
    Ps = P * np.outer(s, s) / budget
    w = cp.Variable(m, nonneg=True)
    Mexpr = Ps + cp.reshape(Fs.reshape(m, p * p).T @ w, (p, p), order="C")
    Msym = 0.5 * (Mexpr + Mexpr.T)
    if criterion == "D":
        objective = cp.Maximize(cp.log_det(Msym))
    else:
        objective = cp.Minimize(cp.matrix_frac(X * s[:, None], Msym))
    problem = cp.Problem(objective, [cp.sum(w) == 1])
    failures = []
    for solver in _SOLVERS:
        try:
            problem.solve(solver=solver)
        except cp.SolverError as exc:
            failures.append(f"{solver}: {exc}")
            continue
        if problem.status in ("optimal", "optimal_inaccurate") and w.value is not None:
            weights = np.clip(np.asarray(w.value, dtype=float), 0.0, None)
            weights[weights < _ZERO_WEIGHT * weights.max()] = 0.0
            weights /= weights.sum()
            M = P + budget * np.tensordot(weights, F, axes=1)
            value = -float(_loss(M, criterion, X)) if criterion == "D" else float(_loss(M, criterion, X))
            return ApproximateDesign(weights, criterion, value, solver, str(problem.status))
        failures.append(f"{solver}: {problem.status}")
    raise EstimationError(f"design: the {criterion}-optimal problem was not solved ({'; '.join(failures)})")


def _round(weights: np.ndarray, n: int) -> np.ndarray:
    """Efficient rounding of ``weights`` to ``n`` runs (Pukelsheim and Rieder 1992) on their support."""
    support = weights > 0
    counts = np.zeros(weights.size, dtype=int)
    counts[support] = np.maximum(np.ceil((n - 0.5 * support.sum()) * weights[support]), 0).astype(int)
    with np.errstate(divide="ignore", invalid="ignore"):
        while counts.sum() < n:
            counts[np.argmin(np.where(support, counts / weights, np.inf))] += 1
        while counts.sum() > n:
            counts[np.argmax(np.where(support & (counts > 0), (counts - 1) / weights, -np.inf))] -= 1
    return counts


def exact_design(infos, n: int, criterion: str = "D", *, prior=None, predict=None, target=None) -> ExactDesign:
    """The best design of ``n`` runs: the approximate design rounded, then single-run exchanges.

    Parameters
    ----------
    infos : array_like
        Information per run of each candidate, shape ``(m, p, p)`` (as :func:`approximate_design`).
    n : int
        Runs (revolutions) to spend, at least 1.
    criterion : {"D", "A", "I"}, optional
        The design criterion.
    prior, predict, target
        As :func:`approximate_design`.

    Returns
    -------
    ExactDesign
        Counts per candidate, the criterion's value, the exchanges made and the approximate design.

    Raises
    ------
    checkvalve.errors.ParameterError
        ``n`` is below 1, or as :func:`approximate_design`.
    checkvalve.errors.EstimationError
        As :func:`approximate_design`.

    References
    ----------
    F. Pukelsheim, S. Rieder, "Efficient rounding of approximate designs", Biometrika 79 (1992) 763-770;
    V. V. Fedorov, "Theory of Optimal Experiments", Academic Press (1972) (the exchange algorithm).
    """
    if int(n) != n or n < 1:
        raise ParameterError(f"design: the number of runs must be a positive integer, not {n}")
    n = int(n)
    F, P, X = _check(infos, criterion, prior, predict, target)
    approx = approximate_design(F, criterion, budget=n, prior=P, predict=predict, target=target)
    counts = _round(approx.weights, n)
    M = P + np.tensordot(counts, F, axes=1)
    loss = float(_loss(M, criterion, X))
    exchanges = 0
    for _ in range(20 * n):  # each exchange lowers the loss; the bound only guards against cycling on ties
        best = (loss - 1e-12 * abs(loss) if np.isfinite(loss) else np.inf, None)  # a strict improvement
        for i in np.flatnonzero(counts):
            trial = _loss(M - F[i] + F, criterion, X)  # one run moved from candidate i to each j
            trial[i] = np.inf
            j = int(np.argmin(trial))
            if trial[j] < best[0]:
                best = (float(trial[j]), (i, j))
        if best[1] is None:
            break
        i, j = best[1]
        counts[i] -= 1
        counts[j] += 1
        M = M - F[i] + F[j]
        loss = best[0]
        exchanges += 1
    value = -loss if criterion == "D" else loss
    return ExactDesign(counts, float(value), exchanges, approx)
