"""What ``cd_fit.json`` keeps of a discharge-coefficient calibration (:class:`checkvalve.estimation.cd.CdFit`):
the coefficients of Eq. 27, their covariance, the fit statistics and the opening test."""

from __future__ import annotations

from dataclasses import dataclass

from checkvalve.schemas import Record, entry

__all__ = ["CdCoefficient", "CdSource", "OpeningFit", "OpeningTest", "CdFitRecord"]


@dataclass(frozen=True)
class CdCoefficient(Record):
    """One coefficient of Eq. 27: estimate, standard error and 95 % interval."""

    value: float
    stderr: float
    ci95: tuple[float, float]


@dataclass(frozen=True)
class CdSource(Record):
    """The bench table fitted: its file, hash, sheet (of a workbook) and the rows dropped as invalid."""

    file: str | None
    sha256: str | None
    sheet: str | None
    dropped_rows: tuple[str, ...]


@dataclass(frozen=True)
class OpeningFit(Record):
    """The separate fit at one opening [mm] of the opening test: points and weighted residual sum of squares."""

    opening_mm: float
    n_points: int
    rss: float


@dataclass(frozen=True)
class OpeningTest(Record):
    """Does Cd depend on the opening: the F-test of the pooled fit against one fit per opening (``p_value``
    None and a ``reason`` where it was not tested)."""

    p_value: float | None
    reason: str | None = entry(optional=True, default=None)
    F: float | None = entry(optional=True, default=None)
    df: tuple[int, int] | None = entry(optional=True, default=None)
    rss_pooled: float | None = entry(optional=True, default=None)
    rss_separate: float | None = entry(optional=True, default=None)
    openings: int = 0
    per_opening: tuple[OpeningFit, ...] | None = entry(optional=True, default=None)


@dataclass(frozen=True)
class CdFitRecord(Record):
    """A Cd calibration as ``cd_fit.json`` keeps it (the loaded form of :class:`CdFit`): the coefficients
    of Eq. 27 with their covariance, the data's Reynolds range [-], the fit statistics, the opening test."""

    parameters: dict[str, CdCoefficient]
    covariance: tuple[tuple[float, ...], ...]
    correlation: tuple[tuple[float, ...], ...]
    parameter_order: tuple[str, ...]
    reynolds_range: tuple[float, float]
    n_points: int
    openings_mm: tuple[float, ...]
    residual_std: float
    cd_residual_std: float
    chi2_reduced: float
    absolute_sigma: bool
    opening_dependence_p_value: float | None
    opening_test: OpeningTest
    max_relative_difference_from_eq28: float
    fluid: dict[str, float]
    success: bool
    message: str
    jacobian_method: str
    loss: str
    starts: int
    source: CdSource
    duplicate_rows: tuple[dict[str, int], ...]
    duplicate_rows_dropped: bool
