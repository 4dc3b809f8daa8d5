"""Tables whose header cells are ``name [unit]`` or ``name (unit)``, read into SI arrays with strict checks.

Files: delimited text (CSV/TXT, read by :func:`checkvalve.io.delimited.read_delimited_text`: ``;``, ``,``
or tab, decimal comma or point, UTF-8 or Latin-1) and workbooks (``.xlsx`` by openpyxl, ``.ods`` by
odfpy). In a workbook the table is the first sheet that has the schema's required columns, or the
sheet named by ``sheet``; its header is the first row that is not empty and not a ``#`` comment.

- Lines (rows) whose first cell starts with ``#`` are comments; blank lines (rows) are skipped.
- Every column needs a unit (any unit pint parses, of the dimension the schema expects), except the
  columns the schema declares as identifiers (e.g. ``run``). A column without a unit is an error, not
  a guess. Columns the schema does not know are ignored if they have a unit.
- ``mapping`` renames the file's columns to the schema's by their name without the unit:
  ``{"flow_rate": "Q"}`` reads column ``Q [L/min]`` as ``flow_rate`` (the CLI's ``--columns flow_rate=Q``),
  ``{"opening": "Öffnung"}`` reads ``Öffnung (mm)``.

A pandas DataFrame whose column labels are such header cells (:func:`table_from_frame`) goes through the
same checks; its rows are numbered by position from 0 (``row 3``).

Every problem is a one-line :class:`~checkvalve.errors.DatasetError` naming the file, the column and
the line (in a workbook: the sheet and the spreadsheet row).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from checkvalve import units
from checkvalve.errors import DatasetError
from checkvalve.io.delimited import numbers, read_delimited_text, split_header

__all__ = [
    "Column",
    "Table",
    "read_table",
    "table_from_frame",
    "parse_column_mapping",
    "duplicate_rows",
    "WORKBOOK_ENGINES",
]

#: workbook suffixes and the pandas engine that reads them
WORKBOOK_ENGINES = {".xlsx": "openpyxl", ".xlsm": "openpyxl", ".ods": "odf"}


@dataclass(frozen=True)
class Column:
    """A column of a table schema: name, SI unit, required or optional, identifier, sign constraint.

    Parameters
    ----------
    name : str
        The schema's name of the column (the file's header cell is ``name [unit]``, or another name
        mapped to it).
    unit : str, optional
        The SI unit its values are converted to; the file's unit must have the same dimension
        (default ``"1"``, dimensionless).
    required : bool, optional
        A file without this column is an error (default); else the column may be absent.
    identifier : bool, optional
        The column holds labels (e.g. ``run``), read as strings and written without a unit.
    positive : bool, optional
        Values must be > 0 (a non-positive value is an invalid row).
    """

    name: str
    unit: str = "1"
    required: bool = True
    identifier: bool = False
    positive: bool = False


@dataclass(frozen=True)
class Table:
    """Columns in SI by schema name, the identifier columns as strings, and each row's line number.

    ``lines`` are line numbers in a text file, spreadsheet row numbers in a workbook (then ``sheet``
    names the sheet).

    Parameters
    ----------
    path : pathlib.Path
        The file read.
    data : dict of str to numpy.ndarray
        The numeric columns by schema name, in the schema's SI units, each of shape ``(n,)``.
    ids : dict of str to list of str
        The identifier columns by schema name, ``n`` strings each.
    lines : numpy.ndarray
        Line (row) number of each of the ``n`` rows kept, shape ``(n,)``, int.
    units : dict of str to str, optional
        The unit each column was written in in the file (``""`` for identifiers).
    dropped : tuple of str, optional
        One message per row left out by ``drop_invalid`` (its location, column and problem).
    sheet : str or None, optional
        The workbook sheet read; None for a text file.
    frame : bool, optional
        Read from a DataFrame (:func:`table_from_frame`): ``lines`` are row positions from 0.
    """

    path: Path
    data: dict[str, np.ndarray]
    ids: dict[str, list[str]]
    lines: np.ndarray
    units: dict[str, str] = field(default_factory=dict)
    dropped: tuple[str, ...] = ()
    sheet: str | None = None
    frame: bool = False

    def __len__(self) -> int:
        return int(self.lines.size)

    def where(self, line: int) -> str:
        """``"line 12"``, or ``"sheet 'Bench', row 12"`` in a workbook.

        Parameters
        ----------
        line : int
            A line number (text file) or spreadsheet row number (workbook), as in ``lines``.

        Returns
        -------
        str
            The location, for an error message.
        """
        return _location(self.sheet, line, self.frame)


def _location(sheet: str | None, line: int, frame: bool = False) -> str:
    if frame:
        return f"row {line}"
    return f"line {line}" if sheet is None else f"sheet {sheet!r}, row {line}"


def parse_column_mapping(text: str | None) -> dict[str, str]:
    """``"flow_rate=Q,pressure_drop=dP"`` -> ``{"flow_rate": "Q", "pressure_drop": "dP"}``.

    Parameters
    ----------
    text : str or None
        The CLI's ``--columns`` value: comma-separated ``NAME=COLUMN`` pairs (spaces around names are
        stripped); None or ``""`` for no mapping.

    Returns
    -------
    dict of str to str
        Schema name -> the file's column name (without its unit), for :func:`read_table`'s ``mapping``.

    Raises
    ------
    checkvalve.errors.DatasetError
        If a part has no ``=`` or an empty name on either side.
    """
    if not text:
        return {}
    out = {}
    for part in text.split(","):
        ours, sep, theirs = part.partition("=")
        if not sep or not ours.strip() or not theirs.strip():
            raise DatasetError(f"--columns {text!r}: expected NAME=COLUMN[,NAME=COLUMN...], e.g. flow_rate=Q")
        out[ours.strip()] = theirs.strip()
    return out


@dataclass(frozen=True)
class _Grid:
    """A table as read, before the schema: header cells, one column per cell, each row's line/row number."""

    header: list[str]
    columns: list[pd.Series]
    lines: np.ndarray
    header_line: int
    decimal: str = "."
    sheet: str | None = None
    frame: bool = False


def read_table(
    path: str | Path,
    schema: Sequence[Column],
    mapping: Mapping[str, str] | None = None,
    drop_invalid: bool = False,
    *,
    sheet: str | None = None,
) -> Table:
    """Read a ``name [unit]`` table into SI (see the module docstring).

    Parameters
    ----------
    path : str or pathlib.Path
        A CSV/TXT file, or an ``.xlsx`` / ``.ods`` workbook.
    schema : sequence of Column
        The columns expected.
    mapping : mapping of str to str, optional
        Schema name -> the file's column name (its name without the unit).
    drop_invalid : bool, optional
        Rows with a non-finite value or a non-positive value in a ``positive`` column are dropped and
        listed in ``Table.dropped`` instead of being an error.
    sheet : str or None, optional
        The workbook sheet to read (default: the first that has the required columns); an error for a
        text file.

    Returns
    -------
    Table
        The schema's columns in SI, the identifiers as strings, each row's line (row) number.

    Raises
    ------
    checkvalve.errors.DatasetError
        If ``mapping`` names a column the schema does not have, ``sheet`` is given for a text file or
        names no sheet, the file cannot be read, no sheet has the required columns, a header cell is
        malformed, a column is repeated or missing, a non-identifier column has no unit or an unknown
        or inconvertible one, there are no data rows, a cell is not a number, a value is not finite or
        not positive where it must be (unless ``drop_invalid``), or no valid row remains.
    """
    path = Path(path)
    mapping, file_name = _file_names(schema, mapping)
    required = [file_name[c.name] for c in schema if c.required]
    identifiers = {file_name[c.name] for c in schema if c.identifier}
    if path.suffix.lower() in WORKBOOK_ENGINES:
        from checkvalve.io.workbook import read_workbook

        grid = read_workbook(path, sheet, required)
    elif sheet is not None:
        raise DatasetError(f"{path}: --sheet {sheet!r} applies to .xlsx and .ods workbooks, not to a text file")
    else:
        text = read_delimited_text(path, text=lambda cell: _name_of(cell) in identifiers)
        frame = text.frame
        grid = _Grid(
            header=list(frame.columns),
            columns=[frame[c] for c in frame.columns],
            lines=text.lines,
            header_line=text.header_line,
            decimal=text.decimal,
        )
    return _to_table(path, grid, schema, file_name, drop_invalid, hint=not mapping)


def table_from_frame(
    frame: pd.DataFrame,
    schema: Sequence[Column],
    mapping: Mapping[str, str] | None = None,
    drop_invalid: bool = False,
    *,
    name: str = "DataFrame",
) -> Table:
    """A pandas DataFrame with ``name [unit]`` column labels into SI, with the checks of :func:`read_table`.

    Parameters
    ----------
    frame : pandas.DataFrame
        One column per header cell (``"opening [mm]"``, ``"Öffnung (mm)"``, ``"run"``); columns of
        numbers, or of text that reads as numbers (``"0.25"``).
    schema : sequence of Column
        The columns expected.
    mapping : mapping of str to str, optional
        Schema name -> the frame's column name (its name without the unit).
    drop_invalid : bool, optional
        Drop rows with a non-finite value, or a non-positive one in a ``positive`` column, instead of
        failing (listed in ``Table.dropped``).
    name : str, optional
        What the messages call the frame, in place of a file name.

    Returns
    -------
    Table
        As :func:`read_table`, with ``frame`` true: ``lines`` are the rows' positions from 0.

    Raises
    ------
    checkvalve.errors.DatasetError
        The one-line errors of :func:`read_table` (``DataFrame: row 3, column 'flow_rate': ...``).

    Examples
    --------
    >>> import pandas as pd
    >>> t = table_from_frame(pd.DataFrame({"Q [L/min]": [6.0]}), [Column("Q", "m^3/s")])
    >>> round(float(t.data["Q"][0]) * 60_000, 9)  # [m^3/s] -> [L/min]
    6.0
    """
    mapping, file_name = _file_names(schema, mapping)
    grid = _Grid(
        header=[str(c) for c in frame.columns],
        columns=[frame.iloc[:, j].reset_index(drop=True) for j in range(frame.shape[1])],
        lines=np.arange(len(frame)),
        header_line=0,
        frame=True,
    )
    return _to_table(Path(name), grid, schema, file_name, drop_invalid, hint=not mapping)


def _file_names(schema: Sequence[Column], mapping: Mapping[str, str] | None) -> tuple[dict[str, str], dict[str, str]]:
    """The mapping checked against the schema, and each schema column's name in the file."""
    mapping = dict(mapping or {})
    known = {c.name for c in schema}
    for ours in mapping:
        if ours not in known:
            raise DatasetError(f"--columns: {ours!r} is not a column of this table (known: {', '.join(sorted(known))})")
    return mapping, {c.name: _name_of(mapping.get(c.name, c.name)) for c in schema}


def duplicate_rows(table: Table, names: Sequence[str]) -> list[tuple[int, int]]:
    """Rows whose values in ``names`` repeat those of an earlier row.

    Parameters
    ----------
    table : Table
        A table as :func:`read_table` returns it.
    names : sequence of str
        Numeric columns (keys of ``table.data``) compared; rows are repeats when all of them are equal.

    Returns
    -------
    list of tuple
        ``(line, first_line)`` per repeating row: its line (row) number and that of the first row
        with the same values, in file order.
    """
    frame = pd.DataFrame({n: table.data[n] for n in names})
    repeat = frame.duplicated(keep="first").to_numpy()
    if not repeat.any():
        return []
    group = frame.groupby(list(names), sort=False).ngroup().to_numpy()
    first = np.empty(group.max() + 1, dtype=int)
    first[group[~repeat]] = np.flatnonzero(~repeat)
    return list(zip(table.lines[repeat].tolist(), table.lines[first[group[repeat]]].tolist(), strict=True))


def _name_of(cell: str) -> str:
    """A column's name without its unit (``Q [L/min]`` and ``Q`` name the same column)."""
    try:
        return split_header(cell)[0]
    except ValueError:
        return cell.strip()


def _where(path: Path, sheet: str | None) -> str:
    return str(path) if sheet is None else f"{path}: sheet {sheet!r}"


def _to_table(path: Path, grid: _Grid, schema, file_name: dict[str, str], drop_invalid: bool, hint: bool) -> Table:
    """Check ``grid`` against ``schema`` and convert it to SI."""
    where = _where(path, grid.sheet)
    parsed = []
    for cell in grid.header:
        try:
            parsed.append(split_header(cell))
        except ValueError as exc:
            at = "header" if grid.frame else _location(grid.sheet, grid.header_line)
            raise DatasetError(f"{path}: {at}: {exc}") from None
    names = [n for n, _ in parsed]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise DatasetError(f"{where}: duplicate column(s) {', '.join(dupes)}")
    missing = [file_name[c.name] for c in schema if c.required and file_name[c.name] not in names]
    if missing:
        raise DatasetError(
            f"{where}: missing column(s) {', '.join(missing)} (columns found: {', '.join(names) or 'none'})"
            + ("; map other names with --columns NAME=COLUMN" if hint else "")
        )
    by_file = {v: k for k, v in file_name.items()}
    spec = {c.name: c for c in schema}
    columns: dict[str, tuple[int, str]] = {}
    for index, (name, unit) in enumerate(parsed):
        ours = by_file.get(name)
        col = spec.get(ours) if ours else None
        if col is not None and col.identifier:
            columns[col.name] = (index, "")
            continue
        if not unit:
            raise DatasetError(
                f"{where}: column {name!r} has no unit (write it as '{name} [unit]'"
                + (f", e.g. '{name} [{col.unit}]')" if col is not None else ")")
            )
        try:
            ok = units.compatible(unit, col.unit) if col is not None else (units.parse_unit(unit) is not None)
        except units.UnitError:
            raise DatasetError(f"{where}: column {name!r} has unknown unit {unit!r}") from None
        if not ok:
            raise DatasetError(f"{where}: column {name!r} is in {unit!r}, which is not convertible to {col.unit!r}")
        if col is not None:
            columns[col.name] = (index, unit)
    n = grid.lines.size
    if n == 0:
        raise DatasetError(f"{where}: no data rows after the header")
    checks = [
        _Check.of(file_name[name], grid.columns[index], grid.decimal, spec[name].positive)
        for name, (index, _) in columns.items()
        if not spec[name].identifier
    ]
    not_number = np.logical_or.reduce([c.not_number for c in checks]) if checks else np.zeros(n, dtype=bool)
    invalid = np.logical_or.reduce([c.invalid for c in checks]) & ~not_number if checks else not_number
    fatal = not_number if drop_invalid else not_number | invalid
    if fatal.any():  # the first row in error, as a reader going row by row meets it
        i = int(np.argmax(fatal))
        hint_drop = "" if not_number[i] else " (use --drop-invalid to skip such rows)"
        raise DatasetError(f"{path}: {_row_problem(grid, i, checks)}{hint_drop}")
    dropped = tuple(_row_problem(grid, int(i), checks) for i in np.flatnonzero(invalid))
    keep = ~invalid
    if not keep.any():
        raise DatasetError(f"{where}: no valid data rows ({len(dropped)} dropped)")
    numeric = [name for name in columns if not spec[name].identifier]
    data = {
        name: units.to_si(check.values[keep], columns[name][1]) for name, check in zip(numeric, checks, strict=True)
    }
    ids = {
        name: grid.columns[index].astype(str).to_numpy()[keep].tolist()
        for name, (index, _) in columns.items()
        if spec[name].identifier
    }
    return Table(
        path=path,
        data=data,
        ids=ids,
        lines=grid.lines[keep],
        units={name: u for name, (_, u) in columns.items()},
        dropped=dropped,
        sheet=grid.sheet,
        frame=grid.frame,
    )


@dataclass(frozen=True)
class _Check:
    """One numeric column: its values in the file's unit and which cells are not numbers / invalid."""

    column: str
    cells: pd.Series
    values: np.ndarray
    not_number: np.ndarray
    nonfinite: np.ndarray
    nonpositive: np.ndarray

    @property
    def invalid(self) -> np.ndarray:
        return self.nonfinite | self.nonpositive

    @classmethod
    def of(cls, column: str, cells: pd.Series, decimal: str, positive: bool) -> _Check:
        values, not_number = numbers(cells, decimal)
        nonfinite = ~np.isfinite(values) & ~not_number
        with np.errstate(invalid="ignore"):
            nonpositive = values <= 0 if positive else np.zeros(values.size, dtype=bool)
        return cls(column, cells, values, not_number, nonfinite, nonpositive)


def _row_problem(grid: _Grid, i: int, checks: Sequence[_Check]) -> str:
    """The first problem of row ``i``: a cell that is not a number, else the first invalid value."""
    at = _location(grid.sheet, int(grid.lines[i]), grid.frame)
    for c in checks:
        if c.not_number[i]:
            return f"{at}, column {c.column!r}: {str(c.cells.iloc[i])!r} is not a number"
    for c in checks:
        if c.nonfinite[i] or c.nonpositive[i]:
            return f"{at}, column {c.column!r}: {c.values[i]:.15g} " + (
                "is not finite" if c.nonfinite[i] else "must be positive"
            )
    raise AssertionError(f"row {i} has no problem")
