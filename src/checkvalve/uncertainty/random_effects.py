"""Between-group variance of a random effect from group estimates and their within-group variances."""

from __future__ import annotations

import numpy as np

__all__ = ["between_variance"]


def between_variance(estimates, variances) -> float:
    """The DerSimonian-Laird estimate of the variance of a random effect between groups.

    Each group ``i`` gives an estimate ``y_i`` of its own effect with within-group variance ``v_i``; the
    effects scatter about a common mean with variance ``tau^2``. With weights ``w_i = 1 / v_i``, the
    weighted mean ``m`` and Cochran's ``Q = sum w_i (y_i - m)^2`` (expected ``n - 1`` when ``tau = 0``),
    ``tau^2 = max(0, (Q - (n - 1)) / (sum w_i - sum w_i^2 / sum w_i))``.

    Parameters
    ----------
    estimates : array_like
        The group estimates ``y_i``, shape ``(n,)``, ``n >= 2``.
    variances : array_like
        Their within-group variances ``v_i`` (positive), shape ``(n,)``, in the square of the unit of
        ``estimates``.

    Returns
    -------
    float
        ``tau^2`` [unit of ``estimates`` squared], 0 when the scatter of the estimates is no larger than
        their within-group variances explain.

    Raises
    ------
    ValueError
        If fewer than two groups are given, the shapes differ, or a variance is not positive and finite.

    References
    ----------
    R. DerSimonian, N. Laird, "Meta-analysis in clinical trials", Controlled Clinical Trials 7 (1986)
    177-188, Eq. (3) (the method-of-moments estimate).

    Examples
    --------
    >>> round(between_variance([0.0, 2.0], [1.0, 1.0]), 12)  # Q = 2, one degree of freedom, sum w = 2
    1.0
    >>> between_variance([0.0, 0.5], [1.0, 1.0])  # scatter within what the variances explain
    0.0
    """
    y, v = np.asarray(estimates, float), np.asarray(variances, float)
    if y.ndim != 1 or y.shape != v.shape or y.size < 2:
        raise ValueError(f"need at least two estimates with one variance each, not shapes {y.shape} and {v.shape}")
    if not np.all(np.isfinite(v) & (v > 0)):
        raise ValueError("every within-group variance must be positive and finite")
    w = 1.0 / v
    m = np.sum(w * y) / np.sum(w)
    q = float(np.sum(w * (y - m) ** 2))
    return max(0.0, (q - (y.size - 1)) / float(np.sum(w) - np.sum(w**2) / np.sum(w)))
