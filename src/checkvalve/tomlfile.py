"""Reading TOML files with one-line errors that name the file."""

from __future__ import annotations

import difflib
import tomllib
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from checkvalve.errors import CheckvalveError, DatasetError

__all__ = ["read_toml", "did_you_mean"]


def read_toml(path: str | Path, error: type[CheckvalveError] = DatasetError, what: str = "file") -> dict[str, Any]:
    """The parsed file; a missing file or a syntax error raises ``error`` naming the file.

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
        An instance of ``error`` if the file does not exist or is not valid TOML.
    """
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise error(f"{path}: no such {what}") from None
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML ({exc})") from None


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
