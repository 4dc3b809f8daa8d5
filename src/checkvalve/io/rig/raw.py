"""A recorded channel as a format reader yields it: raw samples, their own time (if any) and unit."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from checkvalve.errors import DatasetError

__all__ = ["RawChannel", "raw_channel"]


@dataclass(frozen=True)
class RawChannel:
    """One recorded channel as the file holds it.

    Parameters
    ----------
    values : numpy.ndarray
        Raw samples, 1-D float64 [``unit``].
    time : numpy.ndarray or None
        The channel's own sample times [s]; None when the file has no timing (CSV, MAT).
    unit : str or None
        The file's unit of ``values``; None when it gives none.
    """

    values: np.ndarray
    time: np.ndarray | None
    unit: str | None


def raw_channel(path: Path, name: str, values, time=None, unit: str | None = None) -> RawChannel:
    """A :class:`RawChannel`, checked to be a numeric vector of 2 samples or more (else a :class:`DatasetError`).

    Parameters
    ----------
    path : pathlib.Path
        The recording, for messages.
    name : str
        The channel's name in the recording, for messages.
    values : array_like
        Raw samples, converted to float64; shape ``(n,)`` with ``n >= 2``.
    time : array_like or None, optional
        The channel's own sample times [s], shape ``(n,)``; None when the file has no timing.
    unit : str or None, optional
        The file's unit of ``values``; blank or None: no unit.

    Returns
    -------
    RawChannel
        The samples, their times and the unit (stripped; None if blank).

    Raises
    ------
    checkvalve.errors.DatasetError
        If the values are not numeric, not 1-D, fewer than 2, or ``time`` has another shape.
    """
    try:
        data = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise DatasetError(f"{path}: channel {name!r} is not numeric") from None
    if data.ndim != 1:
        raise DatasetError(f"{path}: channel {name!r} is not a vector (shape {data.shape})")
    if data.size < 2:
        raise DatasetError(f"{path}: channel {name!r} has {data.size} sample(s), at least 2 are needed")
    if time is not None:
        time = np.asarray(time, dtype=float)
        if time.shape != data.shape:
            raise DatasetError(f"{path}: channel {name!r} has {data.size} samples but {time.size} times")
    unit = unit.strip() if isinstance(unit, str) else None
    return RawChannel(data, time, unit or None)
