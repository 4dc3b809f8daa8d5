"""Delimited text exports (CSV/TXT) as labs write them, read with pandas' C engine.

- Encoding: UTF-8 with or without BOM; a file that is not valid UTF-8 is read as Windows-1252
  (Latin-1 where 1252 leaves a byte undefined). UTF-16 with a BOM (Excel's "Unicode text") is read too.
- Lines end in LF, CRLF or a lone CR (classic Mac OS, read as LF).
- Lines whose first non-blank character is ``#`` are comments; blank lines are skipped.
- The delimiter is ``;``, tab or ``,``: the one that splits the header and the first data lines into
  the same number of cells (in that order of preference).
- The decimal separator is ``.``, or ``,`` in a ``;``- or tab-separated file whose numbers are written
  with a comma (``0,25``).
- Columns are named by the header cells as written (stripped). A column whose every cell is a number
  is float64; any other column is strings (stripped).

Every failure is a one-line :class:`~checkvalve.errors.DatasetError` naming the file and what was
expected; a row with the wrong number of cells names its line in the file.
"""

from __future__ import annotations

import csv
import io
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from checkvalve.errors import DatasetError
from checkvalve.inputfile import read_input

__all__ = ["DelimitedText", "numbers", "read_delimited", "read_delimited_text", "split_header"]

#: ``name [unit]`` or ``name (unit)``; the unit group is the last one in the cell
_UNIT = re.compile(r"^(?P<name>.*?)\s*(?:\[(?P<bracket>[^\[\]]*)\]|\((?P<paren>[^()]*)\))\s*$", re.DOTALL)
#: candidate delimiters in order of preference
_DELIMITERS = (";", "\t", ",")
#: a whole cell that is a number with a decimal comma / point
_COMMA_NUMBER = re.compile(r"^[+-]?\d*,\d+(?:[eE][+-]?\d+)?$")
_POINT_NUMBER = re.compile(r"^[+-]?\d*\.\d+(?:[eE][+-]?\d+)?$")
#: data lines looked at to choose the delimiter and the decimal separator
_SAMPLE_LINES = 50
#: C0 control bytes that do not occur in text (tab, newlines, form feed and DOS end-of-file do)
_CONTROL = bytes(sorted(set(range(32)) - {9, 10, 11, 12, 13, 26}))
_NOT_CONTROL = bytes(sorted(set(range(256)) - set(_CONTROL)))
_BLANK = frozenset(b" \t\r\x0b\x0c")
#: a carriage return that does not start a CRLF: a line end of classic Mac OS
_LONE_CR = re.compile(rb"\r(?!\n)")


def split_header(cell: str) -> tuple[str, str | None]:
    """Split a header cell into its name and unit.

    Parameters
    ----------
    cell : str
        A header cell: ``"opening [mm]"``, ``"Öffnung (mm)"`` or a bare name ``"run"``.

    Returns
    -------
    tuple
        ``(name, unit)``, with ``unit`` None for a bare name (and ``""`` for ``"name []"``).

    Raises
    ------
    ValueError
        If the name is empty or contains a stray bracket (``"a [mm"``, ``"[mm]"``).
    """
    text = cell.strip()
    m = _UNIT.match(text)
    name, unit = (m["name"].strip(), m["bracket"] if m["bracket"] is not None else m["paren"]) if m else (text, None)
    if not name or any(c in name for c in "[]"):
        raise ValueError(f"cannot read the header cell {cell!r} (expected 'name [unit]' or 'name (unit)')")
    return name, None if unit is None else unit.strip()


#: cells that spell NaN (a number: an invalid sample), whatever their case
_NAN_TOKENS = ("nan", "+nan", "-nan")


def numbers(cells: pd.Series, decimal: str) -> tuple[np.ndarray, np.ndarray]:
    """A column as float64 and the mask of its cells that are not numbers (NaN there).

    A column pandas read as numbers is returned as it is; a text column (one cell at least is not a
    number) is converted cell by cell with ``decimal`` as the decimal separator: ``NaN`` (any case) is
    a number, NaN; an empty cell or any other text is not a number.

    Parameters
    ----------
    cells : pandas.Series
        One column of a :class:`DelimitedText` frame (float64, or strings as written).
    decimal : str
        The file's decimal separator, ``"."`` or ``","``.

    Returns
    -------
    values : numpy.ndarray
        The cells as float64, shape ``(len(cells),)``; NaN where a cell is not a number (or spells NaN).
    not_number : numpy.ndarray
        Bool, same shape: true where a cell is empty or text that is not a number.
    """
    if cells.dtype == np.float64:
        values = cells.to_numpy()
        return values, np.zeros(values.size, dtype=bool)
    text = cells.astype(str).str.strip()
    spelled_nan = text.str.lower().isin(_NAN_TOKENS).to_numpy()
    if decimal != ".":
        text = text.str.replace(decimal, ".", regex=False)
    values = pd.to_numeric(text, errors="coerce").to_numpy(dtype=float)
    return values, np.isnan(values) & ~spelled_nan


@dataclass(frozen=True)
class DelimitedText:
    """A delimited file as read: the frame, each row's line in the file, and what was detected.

    Parameters
    ----------
    frame : pandas.DataFrame
        One column per header cell (named as written, stripped): float64 where every cell is a number
        (and the column is not kept as text), else stripped strings; ``n`` rows.
    lines : numpy.ndarray
        Line number in the file (1-based) of each row of ``frame``, shape ``(n,)``, int.
    header_line : int
        Line number of the header.
    delimiter : str
        The detected delimiter: ``";"``, ``"\\t"`` or ``","``.
    decimal : str
        The detected decimal separator: ``"."`` or ``","``.
    encoding : str
        The encoding the bytes were read in: ``"utf-8"``, ``"utf-8-sig"``, ``"utf-16"``, ``"cp1252"``
        or ``"latin-1"``.
    """

    frame: pd.DataFrame
    #: line number in the file (1-based) of each row of ``frame``
    lines: np.ndarray
    #: line number of the header
    header_line: int
    delimiter: str
    decimal: str
    encoding: str


def read_delimited(path: str | Path, *, what: str = "file") -> pd.DataFrame:
    """Read a CSV/TXT export into a DataFrame (see the module docstring).

    Parameters
    ----------
    path : str or pathlib.Path
        The file.
    what : str, optional
        What the file is, for messages (``"flow-bench file"``): ``"<path>: the flow-bench file is empty"``.

    Returns
    -------
    pandas.DataFrame
        One column per header cell (named as written, stripped): float64 where every cell is a
        number, else strings.

    Raises
    ------
    checkvalve.errors.DatasetError
        One line naming the file and what was expected.
    """
    return read_delimited_text(path, what=what).frame


def read_delimited_text(
    path: str | Path, *, what: str = "file", text: Callable[[str], bool] | None = None
) -> DelimitedText:
    """:func:`read_delimited` with each row's line number and the detected format.

    ``text(cell)`` is true for the header cells whose column stays strings even where every cell is a
    number (identifiers such as ``run``: ``"007"`` stays ``"007"``).

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV/TXT file.
    what : str, optional
        What the file is, for messages (``"flow-bench file"``).
    text : callable, optional
        ``text(cell) -> bool`` on each (stripped) header cell: true keeps that column as strings. None:
        every all-number column is float64.

    Returns
    -------
    DelimitedText
        The frame, each row's line number, the header's line, and the detected delimiter, decimal
        separator and encoding.

    Raises
    ------
    checkvalve.errors.DatasetError
        If the file does not exist, is a directory or cannot be read, is binary (a control byte) or
        undecodable UTF-16, has no header, repeats a header cell, has a row with a different number of
        cells than the header, a quoted cell spanning lines, or cannot be parsed as a table.
    """
    path = Path(path)
    raw, encoding = _decoded_bytes(path, what)
    buf = np.frombuffer(raw, dtype=np.uint8)
    newlines = np.flatnonzero(buf == 10)
    starts = np.concatenate(([0], newlines + 1))
    ends = np.concatenate((newlines, [buf.size]))
    if starts[-1] == buf.size:  # the file ends with a newline
        starts, ends = starts[:-1], ends[:-1]
    keep = _content_lines(raw, buf, starts, ends)
    kept = np.flatnonzero(keep)
    if kept.size == 0:
        raise DatasetError(f"{path}: the {what} is empty (no header and no data)")
    first, last = kept[0], kept[-1]
    if kept.size == last - first + 1:  # comments and blank lines only before the header or after the data
        body = memoryview(raw)[starts[first] : ends[last]]
    else:
        body = buf[np.repeat(keep, np.append(starts[1:], buf.size) - starts)].tobytes()
    lines = kept + 1
    sample = [raw[starts[i] : ends[i]].decode("utf-8").rstrip("\r") for i in kept[: _SAMPLE_LINES + 1]]
    delimiter = _delimiter(sample)
    rows = _cells(path, sample, delimiter)
    header = [c.strip() for c in rows[0]]
    for line, cells in zip(lines[1:], rows[1:], strict=False):  # pandas pads or cuts a first row that differs
        if len(cells) != len(header):
            raise DatasetError(f"{path}: line {line}: {len(cells)} cells, the header has {len(header)}")
    repeated = sorted({c for c in header if header.count(c) > 1})
    if repeated:
        raise DatasetError(f"{path}: line {lines[0]}: duplicate column(s) {', '.join(map(repr, repeated))}")
    decimal = _decimal(delimiter, sample[1:], body)
    as_text = [i for i, cell in enumerate(header) if text is not None and text(cell)]
    frame = _parse(path, body, header, delimiter, decimal, lines, as_text)
    if len(frame) != lines.size - 1:
        raise DatasetError(
            f"{path}: a quoted cell spans several lines after line {lines[0]}; expected one row per line"
        )
    _check_short_rows(path, frame, header, delimiter, raw, starts[kept[1:]], ends[kept[1:]], lines[1:])
    return DelimitedText(
        frame=frame,
        lines=lines[1:],
        header_line=int(lines[0]),
        delimiter=delimiter,
        decimal=decimal,
        encoding=encoding,
    )


def _decoded_bytes(path: Path, what: str) -> tuple[bytes, str]:
    """The file's bytes as UTF-8 (without BOM) and the encoding they were read in."""
    raw = read_input(path, what, "CSV/TXT")
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        try:
            raw, encoding = raw.decode("utf-16").encode("utf-8"), "utf-16"
        except UnicodeDecodeError:
            raise DatasetError(f"{path}: not a text {what}: the UTF-16 text does not decode") from None
    elif raw.startswith(b"\xef\xbb\xbf"):
        raw, encoding = raw[3:], "utf-8-sig"
    else:
        encoding = "utf-8"
    control = raw.translate(None, _NOT_CONTROL)
    if control:
        at = raw.find(control[:1])
        raise DatasetError(
            f"{path}: not a text {what} (binary byte 0x{control[0]:02x} at offset {at}); expected CSV/TXT"
        )
    raw = _LONE_CR.sub(b"\n", raw)
    if encoding != "utf-16" and not raw.isascii():
        try:
            raw.decode("utf-8")
        except UnicodeDecodeError:
            try:
                raw, encoding = raw.decode("cp1252").encode("utf-8"), "cp1252"
            except UnicodeDecodeError:
                raw, encoding = raw.decode("latin-1").encode("utf-8"), "latin-1"
    return raw, encoding


def _cells(path: Path, lines: list[str], delimiter: str) -> list[list[str]]:
    """The cells of ``lines`` as the csv module splits them; a line it cannot split is a DatasetError."""
    try:
        return list(csv.reader(lines, delimiter=delimiter))
    except csv.Error as exc:  # a cell beyond the csv module's field limit (128 KiB)
        raise DatasetError(f"{path}: cannot be parsed as a table ({exc})") from None


def _content_lines(raw: bytes, buf: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Which lines are neither blank nor comments (decided per line on its first bytes)."""
    first = np.where(starts < ends, buf[np.minimum(starts, buf.size - 1)], 10)
    keep = (first != 10) & (first != ord("#"))
    for i in np.flatnonzero(np.isin(first, list(_BLANK))):  # lines starting with a blank: rare
        text = raw[starts[i] : ends[i]].strip()
        keep[i] = bool(text) and not text.startswith(b"#")
    return keep


def _delimiter(sample: list[str]) -> str:
    """The delimiter that splits the header and the sample lines into the same number of cells."""
    header, data = sample[0], sample[1:]
    for d in _DELIMITERS:
        n = header.count(d)
        if n and all(line.count(d) == n for line in data):
            return d
    counts = [header.count(d) for d in _DELIMITERS]
    return _DELIMITERS[int(np.argmax(counts))] if max(counts) else ","


def _decimal(delimiter: str, data: list[str], body) -> str:
    """``","`` if the numbers of a ``;``/tab file are written with a decimal comma, else ``"."``."""
    if delimiter == ",":
        return "."
    cells = [c.strip() for line in data for c in line.split(delimiter)]
    comma = sum(bool(_COMMA_NUMBER.match(c)) for c in cells)
    point = sum(bool(_POINT_NUMBER.match(c)) for c in cells)
    if comma or point:
        return "," if comma > point else "."
    # the sample has only integers: look for a decimal-comma cell anywhere
    d = re.escape(delimiter.encode())
    cell = rb"(?:^|" + d + rb")[ \t]*[+-]?\d*,\d+(?:[eE][+-]?\d+)?[ \t]*(?=" + d + rb"|\r?$)"
    return "," if re.search(cell, bytes(body), re.MULTILINE) else "."


def _parse(
    path: Path, body, header: list[str], delimiter: str, decimal: str, lines: np.ndarray, as_text: list[int]
) -> pd.DataFrame:
    """The data rows by pandas' C engine: float64 for all-number columns, stripped strings otherwise."""

    def read(**kwargs) -> pd.DataFrame:
        return pd.read_csv(
            io.BytesIO(body),
            sep=delimiter,
            decimal=decimal,
            header=None,
            skiprows=1,
            names=list(range(len(header))),
            index_col=False,
            na_filter=False,
            engine="c",
            encoding="utf-8",
            **kwargs,
        )

    try:
        frame = read(dtype=dict.fromkeys(as_text, str))
    except pd.errors.ParserError as exc:
        m = re.search(r"Expected (\d+) fields in line (\d+), saw (\d+)", str(exc))
        if m is None:
            raise DatasetError(f"{path}: cannot be parsed as a table ({str(exc).strip().splitlines()[-1]})") from None
        line = lines[min(int(m[2]), lines.size) - 1]
        raise DatasetError(f"{path}: line {line}: {m[3]} cells, the header has {len(header)}") from None
    except pd.errors.EmptyDataError:
        frame = pd.DataFrame({i: pd.Series(dtype=float) for i in range(len(header))})
    booleans = [c for c in frame.columns if frame[c].dtype == bool]
    if booleans:  # pandas reads True/False as booleans: keep them as the strings written
        frame[booleans] = read(usecols=booleans, dtype=str)[booleans]
    out = {}
    for index, name in enumerate(header):
        col = frame[index]
        out[name] = col.astype(np.float64) if pd.api.types.is_numeric_dtype(col) else col.astype(str).str.strip()
    return pd.DataFrame(out, index=pd.RangeIndex(len(frame)))


def _check_short_rows(path, frame, header, delimiter, raw, starts, ends, lines) -> None:
    """Rows with fewer cells than the header (pandas pads them with empty cells)."""
    last = frame.iloc[:, -1] if len(header) > 1 else None
    if last is None or last.dtype == np.float64:
        return
    for i in np.flatnonzero((last == "").to_numpy()):
        [cells] = _cells(path, [raw[starts[i] : ends[i]].decode("utf-8").rstrip("\r")], delimiter)
        if len(cells) < len(header):
            raise DatasetError(f"{path}: line {lines[i]}: {len(cells)} cells, the header has {len(header)}")
