"""Reading a user's input file: its bytes, or a one-line error that names it (the readers of TOML, CSV and
JSON inputs share this; HDF5 and workbooks are opened by their libraries)."""

from __future__ import annotations

from pathlib import Path

from checkvalve.errors import CheckvalveError, DatasetError

__all__ = ["read_input"]


def read_input(path: str | Path, what: str, kind: str, error: type[CheckvalveError] = DatasetError) -> bytes:
    """The bytes of the input file ``path``; a missing, directory or unreadable one raises ``error``.

    Parameters
    ----------
    path : str or pathlib.Path
        The file.
    what : str
        What the file is, for the messages (``"parameter file"``: "no such parameter file").
    kind : str
        Its format, for the message about a directory (``"TOML"``, ``"CSV/TXT"``, ``"JSON"``).
    error : type of CheckvalveError, optional
        The exception class raised (default :class:`~checkvalve.errors.DatasetError`).

    Returns
    -------
    bytes
        The file's content.

    Raises
    ------
    CheckvalveError
        An instance of ``error``: ``"<path>: no such <what>"``, ``"<path>: is a directory, expected a <what>
        (<kind>)"`` or ``"<path>: cannot be read (<reason>)"`` (a permission, an I/O error).
    """
    path = Path(path)
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise error(f"{path}: no such {what}") from None
    except IsADirectoryError:
        raise error(f"{path}: is a directory, expected a {what} ({kind})") from None
    except OSError as exc:
        raise error(f"{path}: cannot be read ({exc.strerror or exc})") from None
