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

__all__ = ["Column", "Table", "read_table", "parse_column_mapping", "duplicate_rows", "WORKBOOK_ENGINES"]

#: workbook suffixes and the pandas engine that reads them
WORKBOOK_ENGINES = {".xlsx": "openpyxl", ".xlsm": "openpyxl", ".ods": "odf"}
#: rows of each sheet looked at to find its header when choosing the sheet
_HEADER_SEARCH_ROWS = 100


@dataclass(frozen=True)
class Column:
    """A column of a table schema: name, SI unit, required or optional, identifier, sign constraint."""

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
    """

    path: Path
    data: dict[str, np.ndarray]
    ids: dict[str, list[str]]
    lines: np.ndarray
    units: dict[str, str] = field(default_factory=dict)
    dropped: tuple[str, ...] = ()
    sheet: str | None = None

    def __len__(self) -> int:
        return int(self.lines.size)

    def where(self, line: int) -> str:
        """``"line 12"``, or ``"sheet 'Bench', row 12"`` in a workbook."""
        return _location(self.sheet, line)


def _location(sheet: str | None, line: int) -> str:
    return f"line {line}" if sheet is None else f"sheet {sheet!r}, row {line}"


def parse_column_mapping(text: str | None) -> dict[str, str]:
    """``"flow_rate=Q,pressure_drop=dP"`` -> ``{"flow_rate": "Q", "pressure_drop": "dP"}``."""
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
    path
        A CSV/TXT file, or an ``.xlsx`` / ``.ods`` workbook.
    schema
        The columns expected.
    mapping
        Schema name -> the file's column name (its name without the unit).
    drop_invalid
        Rows with a non-finite value or a non-positive value in a ``positive`` column are dropped and
        listed in ``Table.dropped`` instead of being an error.
    sheet
        The workbook sheet to read (default: the first that has the required columns); an error for a
        text file.

    Returns
    -------
    Table
        The schema's columns in SI, the identifiers as strings, each row's line (row) number.
    """
    path = Path(path)
    mapping = dict(mapping or {})
    known = {c.name for c in schema}
    for ours in mapping:
        if ours not in known:
            raise DatasetError(f"--columns: {ours!r} is not a column of this table (known: {', '.join(sorted(known))})")
    file_name = {c.name: _name_of(mapping.get(c.name, c.name)) for c in schema}
    required = [file_name[c.name] for c in schema if c.required]
    identifiers = {file_name[c.name] for c in schema if c.identifier}
    if path.suffix.lower() in WORKBOOK_ENGINES:
        grid = _read_workbook(path, sheet, required)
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


def duplicate_rows(table: Table, names: Sequence[str]) -> list[tuple[int, int]]:
    """Rows whose values in ``names`` repeat those of an earlier row.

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
            raise DatasetError(f"{path}: {_location(grid.sheet, grid.header_line)}: {exc}") from None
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
    at = _location(grid.sheet, int(grid.lines[i]))
    for c in checks:
        if c.not_number[i]:
            return f"{at}, column {c.column!r}: {str(c.cells.iloc[i])!r} is not a number"
    for c in checks:
        if c.nonfinite[i] or c.nonpositive[i]:
            return f"{at}, column {c.column!r}: {c.values[i]:.15g} " + (
                "is not finite" if c.nonfinite[i] else "must be positive"
            )
    raise AssertionError(f"row {i} has no problem")


def _read_workbook(path: Path, sheet: str | None, required: Sequence[str]) -> _Grid:
    """The table of one sheet of an ``.xlsx`` / ``.ods`` workbook (``sheet``, or the first with ``required``)."""
    engine = WORKBOOK_ENGINES[path.suffix.lower()]
    kind = path.suffix.lower().lstrip(".")
    if path.is_dir():
        raise DatasetError(f"{path}: is a directory, expected a .{kind} workbook")
    if not path.exists():
        raise DatasetError(f"{path}: no such file")
    try:
        book = pd.ExcelFile(path, engine=engine)
    except Exception as exc:  # the engines raise zip, XML and their own errors
        raise DatasetError(f"{path}: cannot be read as a .{kind} workbook ({type(exc).__name__})") from None
    with book:
        names = [str(s) for s in book.sheet_names]
        if sheet is not None:
            if sheet not in names:
                raise DatasetError(f"{path}: no sheet {sheet!r} (sheets: {', '.join(map(repr, names))})")
            chosen = sheet
        else:
            found = {}
            for name in names:
                head = _sheet_grid(
                    pd.read_excel(book, sheet_name=name, header=None, nrows=_HEADER_SEARCH_ROWS, na_filter=False), name
                )
                found[name] = [_name_of(c) for c in head.header] if head is not None else []
                if not [r for r in required if r not in found[name]]:
                    break
            else:
                if len(names) > 1:
                    listing = "; ".join(f"sheet {k!r}: {', '.join(v) or 'no header'}" for k, v in found.items())
                    raise DatasetError(
                        f"{path}: no sheet has the column(s) {', '.join(required)} ({listing}); "
                        "map other names with --columns NAME=COLUMN or choose the sheet with --sheet"
                    )
            chosen = name
        grid = _sheet_grid(pd.read_excel(book, sheet_name=chosen, header=None, dtype=object, na_filter=False), chosen)
    if grid is None:
        raise DatasetError(f"{path}: sheet {chosen!r} is empty (no header and no data)")
    return grid


def _sheet_grid(cells: pd.DataFrame, sheet: str) -> _Grid | None:
    """A sheet's cells (``header=None``) as a grid: header row, data rows, spreadsheet row numbers."""
    cells = cells.astype(object).map(_cell)
    filled = cells.notna()
    first = cells.apply(lambda row: next((v for v in row if v is not None), None), axis=1)
    comment = first.map(lambda v: isinstance(v, str) and v.lstrip().startswith("#"))
    content = np.flatnonzero((filled.any(axis=1) & ~comment).to_numpy())
    if content.size == 0:
        return None
    header_at, rows = content[0], content[1:]
    used = filled.iloc[content].any(axis=0).to_numpy()
    body = cells.iloc[rows, used]
    header = ["" if v is None else str(v).strip() for v in cells.iloc[header_at, used]]
    return _Grid(
        header=header,
        columns=[_sheet_column(body.iloc[:, j]) for j in range(body.shape[1])],
        lines=rows + 1,
        header_line=int(header_at) + 1,
        sheet=sheet,
    )


def _cell(value):
    """A spreadsheet cell as read (``na_filter=False``: every text as written), None where it is empty."""
    if value is None or (isinstance(value, str) and not value.strip()):
        return None
    return None if isinstance(value, float) and np.isnan(value) else value


def _sheet_column(cells: pd.Series) -> pd.Series:
    """float64 if every cell is a number, else strings (numbers written exactly, empty cells ``""``)."""
    values = cells.to_numpy(dtype=object)
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return pd.Series(values.astype(np.float64), index=cells.index)
    return pd.Series(
        ["" if v is None else repr(v) if isinstance(v, float) else str(v).strip() for v in values], dtype=object
    )
