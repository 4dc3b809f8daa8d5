"""Reading TOML files with one-line errors that name the file."""

from __future__ import annotations

import difflib
import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from checkvalve.errors import CheckvalveError, DatasetError
from checkvalve.inputfile import read_input

__all__ = ["read_toml", "did_you_mean", "check_keys", "check_text"]

#: the integers TOML can hold (spec 1.0.0, "Integer": 64 bit signed; a reader must refuse others)
_INT_RANGE = (-(2**63), 2**63 - 1)


def read_toml(path: str | Path, error: type[CheckvalveError] = DatasetError, what: str = "file") -> dict[str, Any]:
    """The parsed file; a file that cannot be read or is not TOML raises ``error`` naming the file.

    Parameters
    ----------
    path : str or pathlib.Path
        The TOML file.
    error : type of CheckvalveError, optional
        The exception class raised on failure (default :class:`~checkvalve.errors.DatasetError`).
    what : str, optional
        What the file is, for the message (e.g. ``"parameter file"``: "no such parameter file").

    Returns
    -------
    dict of str to object
        The parsed document.

    Raises
    ------
    CheckvalveError
        An instance of ``error`` if the file does not exist, is a directory or cannot be read, is not
        UTF-8 text (Latin-1, binary), is not valid TOML (or nests too deeply to parse), or holds an integer
        outside TOML's 64-bit range (such as ``1`` followed by 400 zeros).
    """
    path = Path(path)
    raw = read_input(path, what, "TOML", error)
    try:
        doc = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise error(
            f"{path}: not a UTF-8 text file (byte 0x{exc.object[exc.start]:02x} at offset {exc.start}); "
            f"expected a {what} in TOML, which is UTF-8"
        ) from None
    except RecursionError:
        raise error(f"{path}: not valid TOML for a {what} (arrays or tables nested too deeply)") from None
    except ValueError as exc:  # tomllib.TOMLDecodeError, or an integer too long for int()
        raise error(f"{path}: not valid TOML ({exc})") from None
    _check_integers(doc, path, error)
    return doc


def _check_integers(doc: dict[str, Any], path: Path, error: type[CheckvalveError]) -> None:
    """Refuse an integer that TOML cannot hold (tomllib reads any length; later ``float()`` would overflow)."""
    stack: list[tuple[str, Any]] = [("", doc)]
    while stack:
        key, node = stack.pop()
        if isinstance(node, dict):
            stack += [(f"{key}.{k}" if key else str(k), v) for k, v in node.items()]
        elif isinstance(node, list):
            stack += [(f"{key}[{i}]", v) for i, v in enumerate(node)]
        elif isinstance(node, int) and not isinstance(node, bool) and not _INT_RANGE[0] <= node <= _INT_RANGE[1]:
            raise error(
                f"{path}: {key} is an integer of {len(str(abs(node)))} digits, outside the 64-bit range of TOML "
                f"integers ({_INT_RANGE[0]} to {_INT_RANGE[1]}); write a float such as 1.5e20"
            )


def check_keys(
    table: Mapping[str, Any],
    allowed: Iterable[str],
    where: str,
    prefix: str = "",
    error: type[CheckvalveError] = DatasetError,
) -> None:
    """Refuse a key of ``table`` that is not in ``allowed``, naming it with the close match (as recipes do).

    Parameters
    ----------
    table : mapping of str to object
        A TOML table as read.
    allowed : iterable of str
        The keys it may have.
    where : str
        The file, named first in the message.
    prefix : str, optional
        The table's dotted name with a trailing dot (``"materials.water."``), for the message.
    error : type of CheckvalveError, optional
        The exception class raised (default :class:`~checkvalve.errors.DatasetError`).

    Raises
    ------
    CheckvalveError
        An instance of ``error``: ``"<where>: unknown key 'materials.water.literatur_n'; did you mean
        'literature_n'? valid: ..."``.
    """
    allowed = list(allowed)
    for key in table:
        if key not in allowed:
            raise error(f"{where}: unknown key '{prefix}{key}'{did_you_mean(key, allowed, show_valid=True)}")


def check_text(
    table: Mapping[str, Any], key: str, where: str, full: str, example: str, error: type[CheckvalveError] = DatasetError
) -> None:
    """Refuse ``table[key]`` if it is there and not a string (a unit written ``unit = 3``).

    Parameters
    ----------
    table : mapping of str to object
        A TOML table as read.
    key : str
        The key that must hold text, if present.
    where : str
        The file, named first in the message.
    full : str
        The key's full dotted name, for the message (``"sensor.C1.unit"``).
    example : str
        A valid value, for the message (``"mm"``).
    error : type of CheckvalveError, optional
        The exception class raised (default :class:`~checkvalve.errors.DatasetError`).

    Raises
    ------
    CheckvalveError
        An instance of ``error``: ``"<where>: sensor.C1.unit must be a string such as 'mm', not 3"``.
    """
    if key in table and not isinstance(table[key], str):
        raise error(f"{where}: {full} must be a string such as {example!r}, not {table[key]!r}")


def did_you_mean(key: str, valid: Iterable[str], *, show_valid: bool = False, limit: int = 30, matches: int = 1) -> str:
    """A hint for an unknown ``key``, to append to an error message.

    ``"; did you mean 'x'?"`` when one of ``valid`` is close to ``key``, else ``"; valid: a, b, c"``;
    with ``show_valid`` both (``"; did you mean 'x'? valid: a, b, c"``). At most ``limit`` names are listed;
    ``limit=0`` lists none (the hint is then empty where no name is close).

    Parameters
    ----------
    key : str
        The unknown name that was given.
    valid : iterable of str
        The names that would have been accepted.
    show_valid : bool, optional
        List the valid names also when a close match is found.
    limit : int, optional
        Largest number of valid names listed; the rest are counted.
    matches : int, optional
        Largest number of close names suggested (``"'x' or 'y'"``).

    Returns
    -------
    str
        The hint, starting with ``"; "``; ``"; there are none"`` when ``valid`` is empty (and ``limit`` not 0).
    """
    names = list(valid)
    close = difflib.get_close_matches(key, names, n=matches)
    guess = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
    if not limit or (close and not show_valid):
        return guess
    if not names:
        return "; there are none"
    listing = ", ".join(names[:limit]) + (f", ... ({len(names)} in all)" if len(names) > limit else "")
    return f"{guess} valid: {listing}" if close else f"; valid: {listing}"
