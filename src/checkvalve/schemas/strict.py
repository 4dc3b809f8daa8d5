"""Strict JSON (RFC 8259) for the result files: written with undefined numbers as null, read without NaN.

A result file given as an input (``--indices refractive.json``, ``--lts lts.json``, ``--fit cd_fit.json``) is
read by :func:`read_record`: every problem is one line naming the file.
"""

from __future__ import annotations

import json
from pathlib import Path

from checkvalve.errors import DatasetError
from checkvalve.inputfile import read_input
from checkvalve.io.output import json_safe

__all__ = ["dumps", "loads", "read_record"]


def dumps(data, indent: int | None = 2) -> str:
    """Strict JSON text of ``data``: every non-finite float written as null, and nothing else non-finite let by.

    Parameters
    ----------
    data : object
        JSON-ready data (dicts, lists, tuples, str, int, float, bool, None).
    indent : int or None, optional
        The indent of :func:`json.dumps` (default 2; None: one line).

    Returns
    -------
    str
        The text; valid RFC 8259 JSON (``allow_nan=False``), NaN and infinity as null.
    """
    return json.dumps(json_safe(data), indent=indent, allow_nan=False)


def _not_json(constant: str):
    raise ValueError(f"{constant} is not a JSON number (RFC 8259); an undefined number is null")


def loads(text: str):
    """Strict JSON text parsed (a bare NaN or Infinity refused); a problem is a one-line DatasetError.

    Parameters
    ----------
    text : str
        The JSON text.

    Returns
    -------
    object
        The parsed data.

    Raises
    ------
    DatasetError
        The text is not RFC 8259 JSON (a syntax error, ``NaN``, ``Infinity``, or nesting too deep to parse).
    """
    try:
        return json.loads(text, parse_constant=_not_json)
    except RecursionError:
        raise DatasetError("not valid JSON (arrays or objects nested too deeply)") from None
    except ValueError as exc:  # json.JSONDecodeError, or a NaN / Infinity
        raise DatasetError(f"not valid JSON ({exc})") from None


def read_record(path: str | Path, record_type: type, what: str):
    """A result file given as an input, read into its record; any problem is one line naming the file.

    Parameters
    ----------
    path : str or pathlib.Path
        The JSON file (e.g. a ``refractive.json`` given as ``--indices``).
    record_type : type of checkvalve.schemas.Record
        The record it must hold (its layout and types are checked, :meth:`~checkvalve.schemas.Record.from_dict`).
    what : str
        What the file is, for messages (``"calibrate refractive result"``).

    Returns
    -------
    Record
        An instance of ``record_type``.

    Raises
    ------
    DatasetError
        ``"<path>: ..."``: the file does not exist, is a directory or cannot be read, is not UTF-8, is not
        strict JSON, or has another layout (the key and what was expected are named).
    """
    path = Path(path)
    try:
        text = read_input(path, what, "JSON").decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DatasetError(f"{path}: not a UTF-8 text file (byte at offset {exc.start}); a {what} is JSON") from None
    try:
        return record_type.from_dict(loads(text))
    except DatasetError as exc:
        raise DatasetError(f"{path}: not a {what}: {exc}") from None
