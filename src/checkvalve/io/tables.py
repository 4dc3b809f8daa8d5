"""CSV tables whose header cells are ``name [unit]``, read into SI arrays with strict checks.

- Lines starting with ``#`` are comments (anywhere in the file); blank lines are skipped.
- Every column needs a unit in brackets (any unit pint parses, of the dimension the schema expects),
  except the columns the schema declares as identifiers (e.g. ``run``). A column without a unit is an
  error, not a guess. Columns the schema does not know are ignored if they have a unit.
- ``mapping`` renames the file's columns to the schema's: ``{"flow_rate": "Q"}`` reads column ``Q``
  as ``flow_rate`` (the CLI's ``--columns flow_rate=Q``).

Every problem is a one-line :class:`~checkvalve.errors.DatasetError` naming the file, the column and
the line.
"""

from __future__ import annotations

import csv
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from checkvalve import units
from checkvalve.errors import DatasetError

__all__ = ["Column", "Table", "read_table", "parse_column_mapping"]

_HEADER = re.compile(r"^\s*([^\[\]]+?)\s*(?:\[([^\[\]]*)\])?\s*$")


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
    """Columns in SI by schema name, the identifier columns as strings, and each row's line number."""

    path: Path
    data: dict[str, np.ndarray]
    ids: dict[str, list[str]]
    lines: np.ndarray
    units: dict[str, str] = field(default_factory=dict)
    dropped: tuple[str, ...] = ()

    def __len__(self) -> int:
        return int(self.lines.size)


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


def read_table(
    path: str | Path,
    schema: Sequence[Column],
    mapping: Mapping[str, str] | None = None,
    drop_invalid: bool = False,
) -> Table:
    """Read a ``name [unit]`` CSV into SI (see the module docstring).

    With ``drop_invalid``, rows with a non-finite value or a non-positive value in a ``positive``
    column are dropped and listed in ``Table.dropped`` instead of being an error.
    """
    path = Path(path)
    where = str(path)
    mapping = dict(mapping or {})
    known = {c.name for c in schema}
    for ours in mapping:
        if ours not in known:
            raise DatasetError(f"--columns: {ours!r} is not a column of this table (known: {', '.join(sorted(known))})")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise DatasetError(f"{where}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DatasetError(f"{where}: cannot be read as text ({exc})") from None
    rows = [
        (i + 1, line) for i, line in enumerate(text.splitlines()) if line.strip() and not line.lstrip().startswith("#")
    ]
    if not rows:
        raise DatasetError(f"{where}: the file is empty (no header and no data)")
    header_line, header_text = rows[0]
    header = next(csv.reader([header_text]))
    parsed = []
    for cell in header:
        m = _HEADER.match(cell)
        if not m:
            raise DatasetError(
                f"{where}: line {header_line}: cannot read the header cell {cell!r} (expected 'name [unit]')"
            )
        parsed.append((m.group(1), m.group(2)))
    names = [n for n, _ in parsed]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise DatasetError(f"{where}: duplicate column(s) {', '.join(dupes)}")
    file_name = {c.name: mapping.get(c.name, c.name) for c in schema}
    missing = [c.name for c in schema if c.required and file_name[c.name] not in names]
    if missing:
        hint = "; map other names with --columns NAME=COLUMN" if not mapping else ""
        raise DatasetError(
            f"{where}: missing column(s) {', '.join(file_name[m] for m in missing)} "
            f"(columns found: {', '.join(names) or 'none'}){hint}"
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
        if unit is None or not unit.strip():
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
    data_rows = rows[1:]
    if not data_rows:
        raise DatasetError(f"{where}: no data rows after the header")
    values = {n: [] for n, (_, u) in columns.items() if not spec[n].identifier}
    ids = {n: [] for n in columns if spec[n].identifier}
    lines, dropped = [], []
    for line_no, line in data_rows:
        cells = next(csv.reader([line]))
        if len(cells) != len(header):
            raise DatasetError(f"{where}: line {line_no}: {len(cells)} cells, the header has {len(header)}")
        row, problem = {}, None
        for name, (index, _) in columns.items():
            cell = cells[index].strip()
            if spec[name].identifier:
                row[name] = cell
                continue
            try:
                v = float(cell)
            except ValueError:
                raise DatasetError(
                    f"{where}: line {line_no}, column {file_name[name]!r}: {cell!r} is not a number"
                ) from None
            if not np.isfinite(v):
                problem = problem or f"line {line_no}, column {file_name[name]!r}: {cell} is not finite"
            elif spec[name].positive and v <= 0:
                problem = problem or f"line {line_no}, column {file_name[name]!r}: {cell} must be positive"
            row[name] = v
        if problem:
            if not drop_invalid:
                raise DatasetError(f"{where}: {problem} (use --drop-invalid to skip such rows)")
            dropped.append(problem)
            continue
        lines.append(line_no)
        for name in values:
            values[name].append(row[name])
        for name in ids:
            ids[name].append(row[name])
    if not lines:
        raise DatasetError(f"{where}: no valid data rows ({len(dropped)} dropped)")
    data = {n: units.to_si(np.array(v), columns[n][1]) for n, v in values.items()}
    return Table(
        path=path,
        data=data,
        ids=ids,
        lines=np.array(lines),
        units={n: u for n, (_, u) in columns.items()},
        dropped=tuple(dropped),
    )
