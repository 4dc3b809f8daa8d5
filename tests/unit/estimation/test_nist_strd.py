"""The engine on the 27 NIST StRD certified nonlinear-regression problems, from both starting points."""

import pytest

from checkvalve.estimation import fit_curve
from checkvalve.estimation.strd import log_relative_error, read_strd

from ...conftest import SHARED

NIST = SHARED / "nist_strd"
FILES = sorted(NIST.glob("*.dat")) if NIST.is_dir() else []
#: Lanczos1's certified RSS (1.4e-25) is below what double precision reproduces: residuals of
#: 1e-13 on responses of order 1 carry only about three correct digits, and so does every standard
#: error computed from them. Its estimates still agree to 10 digits.
SE_LIMITED_BY_DOUBLE_PRECISION = {"Lanczos1"}

pytestmark = pytest.mark.skipif(not FILES, reason=f"the NIST StRD files are not at {NIST} (shared/ absent)")


@pytest.mark.parametrize("start", [0, 1], ids=["start1", "start2"])
@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_certified_values_to_six_digits(path, start):
    problem = read_strd(path)
    result = fit_curve(problem.model, problem.x, problem.y, problem.starts[start])
    assert result.success, result.message
    assert log_relative_error(result.values, problem.certified).min() >= 6.0
    assert (
        log_relative_error(result.rss, problem.certified_rss) >= 6.0 or problem.name in SE_LIMITED_BY_DOUBLE_PRECISION
    )
    if problem.name not in SE_LIMITED_BY_DOUBLE_PRECISION:
        assert log_relative_error(result.stderr, problem.certified_stderr).min() >= 6.0


def test_all_27_problems_are_there():
    assert len(FILES) == 27
