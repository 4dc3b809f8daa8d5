"""Flow-bench runs for the Cd fit: the table's columns, the bench's default uncertainties, the data read.

The table itself (CSV in any lab's locale, ``.xlsx``, ``.ods``) is read by :mod:`checkvalve.io.tables`;
here the bench's schema (:data:`BENCH_COLUMNS`), the reading-based sigma of its transducers, and what a
repeated row is.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from checkvalve.io.output import file_sha256
from checkvalve.io.tables import Column, duplicate_rows, read_table

__all__ = ["BENCH_COLUMNS", "DUPLICATE_KEY", "BenchUncertainty", "BenchData", "load_bench_data"]

logger = logging.getLogger(__name__)

#: the columns of a flow-bench CSV (SI units shown; any unit of that dimension is accepted)
BENCH_COLUMNS = (
    Column("opening", "m", positive=True),
    Column("flow_rate", "m^3/s", positive=True),
    Column("pressure_drop", "Pa", positive=True),
    Column("flow_rate_sigma", "m^3/s", required=False, positive=True),
    Column("pressure_drop_sigma", "Pa", required=False, positive=True),
    Column("temperature", "K", required=False),
    Column("run", required=False, identifier=True),
)
#: the columns whose repetition makes a row a duplicate
DUPLICATE_KEY = ("opening", "flow_rate", "pressure_drop")


@dataclass(frozen=True)
class BenchUncertainty:
    """Reading-based default uncertainties (one standard deviation) of the bench transducers.

    ``sigma = relative * reading + offset``: the gear flow meter 0.5 % of reading + 0.005 L/min,
    the differential pressure 0.25 % of reading + 0.1 kPa. Used where a row has no sigma column.
    """

    flow_relative: float = 0.005
    flow_offset: float = 0.005 / 60_000  # m^3/s (0.005 L/min)
    dp_relative: float = 0.0025
    dp_offset: float = 100.0  # Pa

    def flow(self, Q):
        return self.flow_relative * Q + self.flow_offset

    def pressure_drop(self, dP):
        return self.dp_relative * dP + self.dp_offset


@dataclass(frozen=True)
class BenchData:
    """Flow-bench points in SI with their uncertainties."""

    opening: np.ndarray
    flow_rate: np.ndarray
    pressure_drop: np.ndarray
    flow_sigma: np.ndarray
    dp_sigma: np.ndarray
    runs: tuple[str, ...] = ()
    temperature: np.ndarray | None = None
    source: str = ""
    sha256: str = ""
    dropped: tuple[str, ...] = ()
    lines: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    #: the workbook sheet read (None for a text file: ``lines`` are then line numbers, else sheet rows)
    sheet: str | None = None
    #: ``(line, first_line)`` of each row that repeats an earlier row's opening, flow and pressure drop
    duplicates: tuple[tuple[int, int], ...] = ()
    #: whether those repeats were left out (``drop_duplicates``) or are in the data (and the fit)
    duplicates_dropped: bool = False

    def __len__(self) -> int:
        return int(self.flow_rate.size)

    def duplicate_rows(self) -> list[dict]:
        """The repeated rows for ``cd_fit.json``: ``{"line": 12, "same_as": 5}`` (``"row"`` in a workbook)."""
        key = "line" if self.sheet is None else "row"
        return [{key: int(a), "same_as": int(b)} for a, b in self.duplicates]


def load_bench_data(
    path: str | Path,
    mapping: dict[str, str] | None = None,
    drop_invalid: bool = False,
    uncertainty: BenchUncertainty | None = None,
    *,
    sheet: str | None = None,
    drop_duplicates: bool = False,
) -> BenchData:
    """Read a flow-bench table (see :mod:`checkvalve.io.tables` and :data:`BENCH_COLUMNS`).

    Parameters
    ----------
    path
        CSV/TXT, ``.xlsx`` or ``.ods``.
    mapping
        Schema name -> the file's column name (``--columns``).
    drop_invalid
        Drop rows with non-finite or non-positive values (listed in ``dropped``) instead of failing.
    uncertainty
        The reading-based sigma where the file has no sigma columns.
    sheet
        The workbook sheet (default: the first with the bench columns).
    drop_duplicates
        Leave out rows that repeat an earlier row's opening, flow rate and pressure drop. Either way
        they are listed in ``duplicates`` and logged as a warning: kept, they weigh twice in the fit.

    Returns
    -------
    BenchData
    """
    t = read_table(path, BENCH_COLUMNS, mapping, drop_invalid, sheet=sheet)
    repeats = duplicate_rows(t, DUPLICATE_KEY)
    keep = np.ones(len(t), dtype=bool)
    if repeats:
        first_line, first_of = repeats[0]
        logger.warning(
            "%s: %d row(s) repeat an earlier row's opening, flow rate and pressure drop (first: %s repeats %s); %s",
            path,
            len(repeats),
            t.where(first_line),
            t.where(first_of),
            "dropped"
            if drop_duplicates
            else "kept in the fit, where each counts again (--drop-duplicates leaves them out)",
        )
        if drop_duplicates:
            keep = ~np.isin(t.lines, [a for a, _ in repeats])
    u = uncertainty or BenchUncertainty()
    data = {k: v[keep] for k, v in t.data.items()}
    Q, dP = data["flow_rate"], data["pressure_drop"]
    runs = t.ids.get("run", ())
    return BenchData(
        opening=data["opening"],
        flow_rate=Q,
        pressure_drop=dP,
        flow_sigma=data.get("flow_rate_sigma", u.flow(Q)),
        dp_sigma=data.get("pressure_drop_sigma", u.pressure_drop(dP)),
        runs=tuple(r for r, k in zip(runs, keep, strict=True) if k) if drop_duplicates and runs else tuple(runs),
        temperature=data.get("temperature"),
        source=str(path),
        sha256=file_sha256(path),
        dropped=t.dropped,
        lines=t.lines[keep],
        sheet=t.sheet,
        duplicates=tuple(repeats),
        duplicates_dropped=bool(drop_duplicates and repeats),
    )
