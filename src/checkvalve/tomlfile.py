"""Reading TOML files with one-line errors that name the file."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from checkvalve.errors import CheckvalveError, DatasetError

__all__ = ["read_toml"]


def read_toml(path: str | Path, error: type[CheckvalveError] = DatasetError, what: str = "file") -> dict[str, Any]:
    """The parsed file; a missing file or a syntax error raises ``error`` naming the file."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise error(f"{path}: no such {what}") from None
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML ({exc})") from None
