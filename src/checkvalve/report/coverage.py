"""What the coverage studies measured: the summary that ``benchmarks/bench_coverage.py --write`` writes and
the report reads (``data/coverage.json`` in this package is the shipped one).

Each study (``cd``, ``prediction``, ``contact``, and ``contact_shipped``: the contact study in the shipped
regime) checks one estimator on SYNTHETIC experiments with a known truth: per estimated quantity, how many
experiments' 95 % intervals held the truth (with the exact Clopper-Pearson interval of that coverage and the
band a true 95 % gives with that many experiments), and the mean and standard deviation of ``z = (estimate -
truth) / standard error`` (with the band n standard normal values give the latter). The numbers are computed
by the benchmark; this module only declares the file, reads it and merges a study's section into it
(:func:`write_coverage_studies`), so the studies can be run separately.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from checkvalve.errors import DatasetError
from checkvalve.io.output import write_files
from checkvalve.schemas import Record, entry, read_record

__all__ = [
    "SHIPPED_COVERAGE",
    "COVERAGE_VERDICTS",
    "SPREAD_VERDICTS",
    "CONTACT_SECTIONS",
    "CoverageQuantity",
    "CoverageStudy",
    "CoverageSummary",
    "load_coverage",
    "write_coverage_studies",
]

#: the summary shipped with the package (made by ``benchmarks/bench_coverage.py --write`` with this path)
SHIPPED_COVERAGE = Path(__file__).resolve().parent / "data" / "coverage.json"
#: the coverage's verdicts: inside the binomial band of a true 95 %, below it, above it
COVERAGE_VERDICTS = ("ok", "LOW", "HIGH")
#: the spread's verdicts: sd of z inside its chi-square band, below it (intervals too wide), above it
SPREAD_VERDICTS = ("ok", "WIDE", "NARROW")
#: the contact study's sections: ``contact`` (both valves, several seats, baseline records) and
#: ``contact_shipped`` (the regime the report's recipes fit: the shipped seats, three conditions jointly); the
#: page shows each that holds the fit's valve
CONTACT_SECTIONS = ("contact", "contact_shipped")
_WHAT = "coverage summary (benchmarks/bench_coverage.py --write)"


@dataclass(frozen=True)
class CoverageQuantity(Record):
    """One estimated quantity of a study: how often its 95 % intervals held the truth, and the spread of z.

    The statistics are None where fewer than 2 experiments were counted (``n < 2``).
    """

    name: str = entry(name=True)
    #: experiments counted, and how many of them had the truth inside their 95 % interval
    n: int
    covered: int
    #: experiments run for this quantity but not counted (a fit that failed, a solve that failed)
    left_out: int
    coverage: float | None
    #: the exact (Clopper-Pearson) 95 % interval of the coverage
    coverage_ci95: tuple[float, float] | None
    #: the 2.5-97.5 % range of the coverage that a true 95 % gives with n experiments (binomial)
    band: tuple[float, float] | None
    #: ``ok``, ``LOW`` or ``HIGH`` (the coverage inside, below or above ``band``)
    verdict: str | None
    z_mean: float | None
    z_sd: float | None
    #: the 95 % range of the sd of n standard normal values (chi-square)
    z_sd_band: tuple[float, float] | None
    #: ``ok``, ``WIDE`` (sd of z below its band: intervals too wide) or ``NARROW``
    z_sd_verdict: str | None
    #: what the quantity belongs to, for the report to find it (contact: ``valve``, ``parameter``, ``seat_factor``)
    labels: dict[str, str] = entry(default_factory=dict)


@dataclass(frozen=True)
class CoverageStudy(Record):
    """One study's run: what it checks, how it was run (the command, seeds, when, from which commit), and its
    quantities in the order printed."""

    name: str = entry(name=True)
    #: the estimator and interval checked, in words
    estimator: str
    #: the exact command line that wrote this section
    command: str
    #: experiments per case (benches, noise seeds), and the first and last seed
    experiments: int
    seeds: tuple[int, int]
    #: when it was run (``YYYY-MM-DD HH:MM:SS UTC``), its wall time [s]
    created: str
    wall_time_s: float
    #: ``git rev-parse HEAD`` of the checkout (None outside one), and the tracked files that differed from it
    #: (``git status``; the summary itself not counted; None outside a checkout)
    commit: str | None
    modified: tuple[str, ...] | None
    checkvalve: str
    #: the study's header line as printed, and the lines about experiments left out
    summary: str
    quantities: tuple[CoverageQuantity, ...]
    notes: tuple[str, ...] = ()

    def quantity(self, name: str) -> CoverageQuantity | None:
        """The quantity called ``name``.

        Parameters
        ----------
        name : str
            The quantity's name (``"Cd_inf"``, ``"delivery [cc/rev]"``).

        Returns
        -------
        CoverageQuantity or None
            The quantity, or None where the study has none of that name.
        """
        return next((q for q in self.quantities if q.name == name), None)


@dataclass(frozen=True)
class CoverageSummary(Record):
    """The coverage studies' results by study name (``cd``, ``prediction``, ``contact``): ``coverage.json``."""

    studies: tuple[CoverageStudy, ...]

    def study(self, name: str) -> CoverageStudy | None:
        """The study called ``name``.

        Parameters
        ----------
        name : str
            The study (``"cd"``, ``"prediction"``, ``"contact"``).

        Returns
        -------
        CoverageStudy or None
            The study, or None where it has not been written into this summary.
        """
        return next((s for s in self.studies if s.name == name), None)

    def with_study(self, study: CoverageStudy) -> CoverageSummary:
        """This summary with one study's section replaced or added.

        Parameters
        ----------
        study : CoverageStudy
            The section; one of the same name is replaced in its place, a new one is added at the end.

        Returns
        -------
        CoverageSummary
            A new summary; the other studies' sections as they were.
        """
        names = [s.name for s in self.studies]
        if study.name in names:
            studies = tuple(study if s.name == study.name else s for s in self.studies)
        else:
            studies = (*self.studies, study)
        return replace(self, studies=studies)


def load_coverage(path: str | Path | None = None) -> CoverageSummary | None:
    """The coverage summary, or None when there is none.

    Parameters
    ----------
    path : str or pathlib.Path, optional
        The file (default: the one shipped with the package, :data:`SHIPPED_COVERAGE`).

    Returns
    -------
    CoverageSummary or None
        The summary; None where the file does not exist (the report then says that no study was run).

    Raises
    ------
    DatasetError
        ``"<path>: not a coverage summary ...: <key>: ..."``: the file is not strict JSON, or a key has another
        type than declared, or a verdict is not one of the words the benchmark writes.
    """
    path = SHIPPED_COVERAGE if path is None else Path(path)
    if not path.exists():
        return None
    summary = read_record(path, CoverageSummary, _WHAT)
    for study in summary.studies:
        for q in study.quantities:
            at = f"studies.{study.name}.quantities.{q.name}"
            for key, allowed in (("verdict", COVERAGE_VERDICTS), ("z_sd_verdict", SPREAD_VERDICTS)):
                value = getattr(q, key)
                if value is not None and value not in allowed:
                    raise DatasetError(
                        f"{path}: not a {_WHAT}: {at}.{key}: {value!r} is not one of {', '.join(allowed)}"
                    )
            if not 0 <= q.covered <= q.n or q.left_out < 0:
                raise DatasetError(
                    f"{path}: not a {_WHAT}: {at}: covered {q.covered} of n {q.n}, left out {q.left_out}"
                )
    return summary


def write_coverage_studies(path: str | Path, studies: list[CoverageStudy]) -> Path:
    """Put each study's section into the summary at ``path``, keeping the other studies' sections.

    The file is read first (an existing one that is not a summary is an error, and stays as it was) and written
    atomically (a temporary file beside it, renamed into place), so a study run alone (``--only contact``)
    updates only its own section.

    Parameters
    ----------
    path : str or pathlib.Path
        The summary (created if absent).
    studies : list of CoverageStudy
        The sections to write; one of the same name in the file is replaced in place, a new one added at the end.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    DatasetError
        The existing file is not a coverage summary (:func:`load_coverage`).
    """
    path = Path(path)
    summary = load_coverage(path) or CoverageSummary(())
    for study in studies:
        summary = summary.with_study(study)
    text = summary.to_json()  # as the record writes itself (the schema tests read it back byte for byte)
    write_files({path: lambda tmp: tmp.write_text(text, encoding="utf-8")}, overwrite=True)
    return path
