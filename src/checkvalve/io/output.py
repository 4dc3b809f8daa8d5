"""Writing result files safely: all or nothing, never over an existing file unless asked."""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
from collections.abc import Callable, Mapping
from datetime import UTC, datetime
from pathlib import Path

from checkvalve.errors import OutputExistsError

__all__ = ["write_files", "json_safe", "file_sha256", "utc_now"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_files(targets: Mapping[str | Path, Callable[[Path], None]], overwrite: bool = False) -> list[Path]:
    """Write several files atomically: each writer fills a temporary file beside its target.

    Every target is checked first (an existing one without ``overwrite`` raises
    :class:`OutputExistsError` before anything is written); the temporary files are renamed into
    place only after all writers succeeded, and removed if any failed, so a failure leaves no file.

    Parameters
    ----------
    targets : mapping of str or pathlib.Path to callable
        Each target path and its writer, ``writer(tmp)`` filling the temporary file ``tmp`` (a path in
        the target's directory with the target's suffix). Missing parent directories are created.
    overwrite : bool, optional
        Replace existing targets (default: an existing target is an error).

    Returns
    -------
    list of pathlib.Path
        The targets written, in the order given.

    Raises
    ------
    checkvalve.errors.OutputExistsError
        If a target exists and ``overwrite`` is false (raised before any writer runs).
    Exception
        Whatever a writer raises, after the temporary files are removed.
    """
    paths = [Path(t) for t in targets]
    existing = [str(p) for p in paths if p.exists()]
    if existing and not overwrite:
        raise OutputExistsError(f"{', '.join(existing)}: already exist(s) (use --force to overwrite)")
    temps: list[tuple[Path, Path]] = []
    try:
        for path, writer in zip(paths, targets.values(), strict=True):
            path.parent.mkdir(parents=True, exist_ok=True)
            # the temporary name keeps the suffix: writers such as matplotlib infer the format from it
            fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".part{path.suffix}", dir=path.parent)
            os.close(fd)
            os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; results get the usual mode
            temps.append((Path(tmp), path))
            writer(Path(tmp))
        for tmp, path in temps:
            os.replace(tmp, path)
    finally:
        for tmp, _ in temps:
            if tmp.exists():
                tmp.unlink()
    return paths


def json_safe(obj):
    """``obj`` with every non-finite float (NaN, infinity) as None, tuples as lists: strict JSON.

    Parameters
    ----------
    obj : object
        A float, or a dict / list / tuple nesting them (walked recursively); anything else is kept.

    Returns
    -------
    object
        A copy of the containers with the replacements made; ``json.dumps`` of it is valid strict JSON
        (RFC 8259 has no NaN or infinity) if the leaves are JSON types.
    """
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a file's bytes (hex), read in 1 MiB chunks: the provenance of an input.

    Parameters
    ----------
    path : str or pathlib.Path
        The file.

    Returns
    -------
    str
        The digest, 64 lowercase hexadecimal characters (FIPS 180-4 SHA-256).

    Raises
    ------
    OSError
        If the file cannot be opened or read.
    """
    h = hashlib.sha256()
    with Path(path).open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def utc_now() -> str:
    """The current time as stage records and reports stamp it: ``YYYY-MM-DD HH:MM:SS UTC``.

    Returns
    -------
    str
        The current UTC time to the second, e.g. ``"2026-01-31 14:05:09 UTC"``.
    """
    return datetime.now(UTC).strftime("%Y-%m-%d %H:%M:%S UTC")
