"""The table of one sheet of an ``.xlsx`` (openpyxl) or ``.ods`` (odfpy) workbook, for :mod:`checkvalve.io.tables`.

The table is the first sheet that has the schema's required columns, or the sheet named by ``sheet``; its
header is the first row that is not empty and not a ``#`` comment; rows are numbered as in the spreadsheet.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from checkvalve.errors import DatasetError
from checkvalve.io.tables import WORKBOOK_ENGINES, _Grid, _name_of

__all__ = ["read_workbook"]

#: rows of each sheet looked at to find its header when choosing the sheet
_HEADER_SEARCH_ROWS = 100


def read_workbook(path: Path, sheet: str | None, required: Sequence[str]) -> _Grid:
    """The table of one sheet of an ``.xlsx`` / ``.ods`` workbook, before the schema's checks.

    Parameters
    ----------
    path : pathlib.Path
        The workbook.
    sheet : str or None
        The sheet to read; None: the first whose header has every name in ``required``.
    required : sequence of str
        Column names (without units) the chosen sheet must have.

    Returns
    -------
    checkvalve.io.tables._Grid
        The header row, one column per header cell, each data row's spreadsheet row number.

    Raises
    ------
    checkvalve.errors.DatasetError
        If the file is missing or not a workbook, ``sheet`` names no sheet, no sheet has ``required``, or
        the sheet is empty.
    """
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
