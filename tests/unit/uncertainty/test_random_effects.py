"""The DerSimonian-Laird between-group variance against a published meta-analysis."""

import numpy as np
import pytest

from checkvalve.uncertainty.random_effects import between_variance

#: the BCG vaccine trials (G. A. Colditz et al., JAMA 271 (1994) 698-702): per trial, tuberculosis cases and
#: non-cases among the vaccinated, then among the controls
BCG = np.array(
    [
        [4, 119, 11, 128],
        [6, 300, 29, 274],
        [3, 228, 11, 209],
        [62, 13536, 248, 12619],
        [33, 5036, 47, 5761],
        [180, 1361, 372, 1079],
        [8, 2537, 10, 619],
        [505, 87886, 499, 87892],
        [29, 7470, 45, 7232],
        [17, 1699, 65, 1600],
        [186, 50448, 141, 27197],
        [5, 2493, 3, 2338],
        [27, 16886, 29, 17825],
    ],
    dtype=float,
)


def test_the_bcg_trials_give_the_published_random_effects_estimate():
    """The log relative risks of the BCG trials, random-effects model by DerSimonian-Laird: tau^2 = 0.3088, and
    the pooled estimate that weights 1 / (v_i + tau^2) give, -0.7141 with 95 % interval [-1.0644, -0.3638], as
    Stata's ``metan`` and R's metafor print them (W. Viechtbauer, J. Stat. Softw. 36(3) (2010); metafor's test
    ``test_misc_metan_vs_rma.uni_with_dat.bcg.r``)."""
    a, b, c, d = BCG.T
    log_rr = np.log(a / (a + b)) - np.log(c / (c + d))
    variance = 1 / a - 1 / (a + b) + 1 / c - 1 / (c + d)
    tau2 = between_variance(log_rr, variance)
    assert tau2 == pytest.approx(0.3088, abs=5e-5)
    w = 1 / (variance + tau2)
    pooled, se = np.sum(w * log_rr) / np.sum(w), np.sum(w) ** -0.5
    assert pooled == pytest.approx(-0.7141, abs=5e-5)
    assert (pooled - 1.959964 * se, pooled + 1.959964 * se) == pytest.approx((-1.0644, -0.3638), abs=5e-5)


def test_no_scatter_beyond_the_variances_is_zero_and_bad_input_is_refused():
    assert between_variance([1.0, 1.0, 1.0], [0.1, 0.2, 0.3]) == 0.0
    with pytest.raises(ValueError, match="at least two"):
        between_variance([1.0], [0.1])
    with pytest.raises(ValueError, match="positive and finite"):
        between_variance([1.0, 2.0], [0.1, 0.0])
