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
import pandas as pd

from checkvalve import units
from checkvalve.errors import DatasetError
from checkvalve.io.output import file_sha256
from checkvalve.io.tables import Column, duplicate_rows, read_table, table_from_frame

__all__ = ["BENCH_COLUMNS", "DUPLICATE_KEY", "MAX_CD", "BenchUncertainty", "BenchData", "load_bench_data"]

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
#: the largest measured Cd a point may have: above it, more flow than an ideal (frictionless) orifice passes
MAX_CD = 1.0


@dataclass(frozen=True)
class BenchUncertainty:
    """Reading-based default uncertainties (one standard deviation) of the bench transducers.

    ``sigma = relative * reading + offset``: the gear flow meter 0.5 % of reading + 0.005 L/min,
    the differential pressure 0.25 % of reading + 0.1 kPa. Used where a row has no sigma column.

    Parameters
    ----------
    flow_relative : float, optional
        Flow meter's relative part [1] (default 0.005, 0.5 % of reading).
    flow_offset : float, optional
        Flow meter's constant part [m^3/s] (default 0.005 L/min).
    dp_relative : float, optional
        Differential pressure transducer's relative part [1] (default 0.0025).
    dp_offset : float, optional
        Differential pressure transducer's constant part [Pa] (default 100 Pa).

    References
    ----------
    JCGM 100:2008 (GUM), 4.3 (a type B standard uncertainty from the instrument's specification).
    """

    flow_relative: float = 0.005
    flow_offset: float = 0.005 / 60_000  # m^3/s (0.005 L/min)
    dp_relative: float = 0.0025
    dp_offset: float = 100.0  # Pa

    def flow(self, Q):
        """Standard uncertainty of a flow reading, ``flow_relative * Q + flow_offset``.

        Parameters
        ----------
        Q : float or numpy.ndarray
            Flow rate readings [m^3/s].

        Returns
        -------
        float or numpy.ndarray
            One standard deviation per reading [m^3/s], of the shape of ``Q``.
        """
        return self.flow_relative * Q + self.flow_offset

    def pressure_drop(self, dP):
        """Standard uncertainty of a pressure-drop reading, ``dp_relative * dP + dp_offset``.

        Parameters
        ----------
        dP : float or numpy.ndarray
            Pressure drop readings [Pa].

        Returns
        -------
        float or numpy.ndarray
            One standard deviation per reading [Pa], of the shape of ``dP``.
        """
        return self.dp_relative * dP + self.dp_offset


@dataclass(frozen=True)
class BenchData:
    """Flow-bench points in SI with their uncertainties.

    Parameters
    ----------
    opening : numpy.ndarray
        Valve opening of each point [m], shape ``(n,)``.
    flow_rate : numpy.ndarray
        Flow rate [m^3/s], shape ``(n,)``.
    pressure_drop : numpy.ndarray
        Pressure drop across the valve [Pa], shape ``(n,)``.
    flow_sigma : numpy.ndarray
        Standard uncertainty of ``flow_rate`` [m^3/s], shape ``(n,)``: the file's column, else
        :meth:`BenchUncertainty.flow`.
    dp_sigma : numpy.ndarray
        Standard uncertainty of ``pressure_drop`` [Pa], shape ``(n,)``: the file's column, else
        :meth:`BenchUncertainty.pressure_drop`.
    runs : tuple of str, optional
        The ``run`` label of each point, if the file has the column; else empty.
    temperature : numpy.ndarray or None, optional
        Oil temperature [K], shape ``(n,)``, if the file has the column.
    source : str, optional
        The file read.
    sha256 : str, optional
        SHA-256 of the file's bytes (hex).
    dropped : tuple of str, optional
        One message per row left out by ``drop_invalid``.
    lines : numpy.ndarray, optional
        Line (or sheet row) number of each point, shape ``(n,)``, int.
    sheet : str or None, optional
        The workbook sheet read (None for a text file: ``lines`` are then line numbers, else sheet rows).
    duplicates : tuple of (int, int), optional
        ``(line, first_line)`` of each row that repeats an earlier row's opening, flow and pressure drop.
    duplicates_dropped : bool, optional
        Whether those repeats were left out (``drop_duplicates``) or are in the data (and the fit).
    """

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
        """The repeated rows for ``cd_fit.json``: ``{"line": 12, "same_as": 5}`` (``"row"`` in a workbook).

        Returns
        -------
        list of dict
            One ``{"line" | "row": int, "same_as": int}`` per entry of ``duplicates``, in file order.
        """
        key = "line" if self.sheet is None else "row"
        return [{key: int(a), "same_as": int(b)} for a, b in self.duplicates]

    def check_measured_cd(self, cd: np.ndarray) -> None:
        """Refuse a point whose measured Cd (Eq. 25) exceeds :data:`MAX_CD`: a wrong opening, flow or pressure drop.

        Parameters
        ----------
        cd : numpy.ndarray
            The measured discharge coefficient of each point [-], shape ``(len(self),)``.

        Raises
        ------
        checkvalve.errors.DatasetError
            Naming the first such point's line (or sheet row), its Cd and how many there are.

        References
        ----------
        Eq. (25) of the seed paper: ``Cd = Q / (A_o sqrt(2 dP / rho))``, the flow over an ideal orifice's.
        """
        beyond = np.flatnonzero(~(cd <= MAX_CD))
        if beyond.size:
            i, label = int(beyond[0]), "line" if self.sheet is None else f"sheet {self.sheet!r}, row"
            at = f"{label} {int(self.lines[i])}: " if self.lines.size == cd.size else ""
            raise DatasetError(
                f"{self.source or 'the data'}: {at}the measured Cd (Eq. 25) is {cd[i]:.4g}, more flow than an ideal "
                f"orifice of the curtain area passes (Cd <= {MAX_CD:g}); check the opening, flow rate and pressure "
                f"drop and their units ({beyond.size} such point(s))"
            )


def load_bench_data(
    path: str | Path | pd.DataFrame,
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
    path : str, pathlib.Path or pandas.DataFrame
        CSV/TXT, ``.xlsx`` or ``.ods``; or a pandas DataFrame whose column labels are the header cells
        (:func:`checkvalve.io.tables.table_from_frame`: the same checks, rows numbered from 0, source
        ``"DataFrame"`` and no hash).
    mapping : dict of str to str or None, optional
        Schema name -> the file's column name (``--columns``).
    drop_invalid : bool, optional
        Drop rows with non-finite or non-positive values, or a flow or pressure drop below its standard
        uncertainty (listed in ``dropped``), instead of failing.
    uncertainty : BenchUncertainty or None, optional
        The reading-based sigma where the file has no sigma columns (default ``BenchUncertainty()``).
    sheet : str or None, optional
        The workbook sheet (default: the first with the bench columns); an error for a DataFrame.
    drop_duplicates : bool, optional
        Leave out rows that repeat an earlier row's opening, flow rate and pressure drop. Either way
        they are listed in ``duplicates`` and logged as a warning: kept, they weigh twice in the fit.

    Returns
    -------
    BenchData
        The points in SI, their sigma (the file's columns, else ``uncertainty``), the file's hash, the
        rows dropped and the repeated rows.

    Raises
    ------
    checkvalve.errors.DatasetError
        As :func:`checkvalve.io.tables.read_table`: a missing, malformed or wrongly-united column, a
        cell that is not a number, a non-finite or non-positive value, or a flow or pressure drop smaller
        than its own standard uncertainty (the transducer cannot tell it from zero) (unless
        ``drop_invalid``), no valid row.
    """
    if isinstance(path, pd.DataFrame):
        if sheet is not None:
            raise DatasetError(f"DataFrame: --sheet {sheet!r} applies to .xlsx and .ods workbooks, not to a DataFrame")
        t = table_from_frame(path, BENCH_COLUMNS, mapping, drop_invalid)
        source, sha256 = str(t.path), ""
    else:
        t = read_table(path, BENCH_COLUMNS, mapping, drop_invalid, sheet=sheet)
        source, sha256 = str(path), file_sha256(path)
    repeats = duplicate_rows(t, DUPLICATE_KEY)
    keep = np.ones(len(t), dtype=bool)
    if repeats:
        first_line, first_of = repeats[0]
        logger.warning(
            "%s: %d row(s) repeat an earlier row's opening, flow rate and pressure drop (first: %s repeats %s); %s",
            source,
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
    sigma = {
        "flow_rate": t.data.get("flow_rate_sigma", u.flow(t.data["flow_rate"])),
        "pressure_drop": t.data.get("pressure_drop_sigma", u.pressure_drop(t.data["pressure_drop"])),
    }
    unreadable = _below_resolution(t, sigma, keep)
    if unreadable and not drop_invalid:
        raise DatasetError(f"{source}: {unreadable[0][1]} (use --drop-invalid to skip such rows)")
    keep &= ~np.isin(np.arange(len(t)), [i for i, _ in unreadable])
    data = {k: v[keep] for k, v in t.data.items()}
    runs = t.ids.get("run", ())
    return BenchData(
        opening=data["opening"],
        flow_rate=data["flow_rate"],
        pressure_drop=data["pressure_drop"],
        flow_sigma=sigma["flow_rate"][keep],
        dp_sigma=sigma["pressure_drop"][keep],
        runs=tuple(r for r, k in zip(runs, keep, strict=True) if k) if runs else (),
        temperature=data.get("temperature"),
        source=source,
        sha256=sha256,
        dropped=(*t.dropped, *(message for _, message in unreadable)),
        lines=t.lines[keep],
        sheet=t.sheet,
        duplicates=tuple(repeats),
        duplicates_dropped=bool(drop_duplicates and repeats),
    )


def _below_resolution(t, sigma: dict[str, np.ndarray], keep: np.ndarray) -> list[tuple[int, str]]:
    """The kept rows whose flow or pressure drop is smaller than its own standard uncertainty: (row, message).

    Such a reading does not tell the quantity from zero (a flow of 1e-300 L/min would otherwise set the
    correlation's lower validity limit at Re 1e-299).
    """
    out = []
    for name, s in sigma.items():
        unit = t.units[name]
        for i in np.flatnonzero(keep & (t.data[name] < s)):
            value, resolution = (float(units.from_si(x, unit)) for x in (t.data[name][i], s[i]))
            out.append(
                (
                    int(i),
                    f"{t.where(int(t.lines[i]))}, column {name!r}: {value:.6g} {unit} is below its standard "
                    f"uncertainty {resolution:.3g} {unit} (the transducer's resolution): not a reading",
                )
            )
    return sorted(out)
