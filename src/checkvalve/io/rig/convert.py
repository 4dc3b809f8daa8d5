"""The one conversion of every format's raw channels to trace channels (SI, on one time base).

Per channel: raw samples that are non-finite or at or beyond a ``range`` limit are invalid (NaN);
``value = gain * raw + offset`` in the map's unit (default: the file's) is converted to SI; then the
channel is put on the time base: ``value_out(t) = value_in(t + delay)`` by linear interpolation on the
channel's own times, NaN where ``t + delay`` lies outside them (this also resamples a channel recorded
on another raster).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from checkvalve import units
from checkvalve.io.rig.channel_map import TRACE_CHANNELS, ChannelMap, ChannelSpec, unit_problem
from checkvalve.io.rig.formats import Recording
from checkvalve.io.rig.raw import RawChannel

__all__ = ["Physical", "physical", "time_problem", "on_time_base"]


@dataclass(frozen=True)
class Physical:
    """A channel in SI on its own samples, with the invalid ones as NaN.

    Parameters
    ----------
    values : numpy.ndarray
        SI values [SI unit of the trace channel].
    unit : str
        The unit that ``gain * raw + offset`` was taken to be in.
    nonfinite, saturated : int
        Raw samples that were non-finite / at or beyond a ``range`` limit.
    """

    values: np.ndarray
    unit: str
    nonfinite: int
    saturated: int


def physical(spec: ChannelSpec, raw: RawChannel, cmap: ChannelMap, recording: Recording) -> Physical:
    """``gain * raw + offset`` of ``raw`` in SI, invalid samples as NaN (see the module docstring).

    Parameters
    ----------
    spec : ChannelSpec
        The map's entry for the channel: gain, offset, unit, range.
    raw : RawChannel
        The recorded samples, shape ``(n,)``, and the file's unit.
    cmap : ChannelMap
        The channel map, for messages naming its file and key.
    recording : Recording
        The recording, for messages naming its file.

    Returns
    -------
    Physical
        The values in the trace channel's SI unit, shape ``(n,)`` (NaN where the raw sample is
        non-finite or saturated), the unit used, and the counts of both kinds of invalid sample.

    Raises
    ------
    checkvalve.errors.ParameterError
        If neither the map nor the file gives a unit, or the file's unit has the wrong dimension.
    """
    unit = spec.unit or raw.unit
    if unit is None:
        raise cmap.error(
            f"{spec.key}.unit",
            f"{recording.path.name} gives no unit for {spec.source!r}: add unit = ... "
            f"(convertible to {TRACE_CHANNELS[spec.name]!r})",
        )
    if spec.unit is None and (problem := unit_problem(unit, spec.name)):
        raise cmap.error(f"{spec.key}.unit", f"the unit in {recording.path.name} for {spec.source!r}: {problem}")
    raw_values = raw.values
    nonfinite = ~np.isfinite(raw_values)
    saturated = np.zeros_like(nonfinite)
    if spec.range is not None:
        low, high = spec.range
        with np.errstate(invalid="ignore"):
            saturated = (raw_values <= low) | (raw_values >= high)
    values = spec.gain * raw_values + spec.offset
    values[nonfinite | saturated] = np.nan
    return Physical(units.to_si(values, unit), unit, int(nonfinite.sum()), int(saturated.sum()))


def time_problem(time: np.ndarray) -> str | None:
    """Why ``time`` [s] cannot be a time base (not finite, not strictly increasing), or None.

    Parameters
    ----------
    time : numpy.ndarray
        Candidate sample times [s], shape ``(n,)``.

    Returns
    -------
    str or None
        ``"not finite at sample k"`` or ``"not strictly increasing at sample k"`` (the first such
        sample), or None if ``time`` is a valid time base.
    """
    bad = np.nonzero(~np.isfinite(time))[0]
    if bad.size:
        return f"not finite at sample {int(bad[0])}"
    steps = np.diff(time)
    if np.any(steps <= 0):
        return f"not strictly increasing at sample {int(np.nonzero(steps <= 0)[0][0]) + 1}"
    return None


def on_time_base(base: np.ndarray, time: np.ndarray, values: np.ndarray, delay: float) -> tuple[np.ndarray, int]:
    """``values(base + delay)`` by linear interpolation on ``time``, and how many fell outside ``time``.

    Parameters
    ----------
    base : numpy.ndarray
        Output sample times [s].
    time, values : numpy.ndarray
        The channel's own sample times [s] (increasing) and values.
    delay : float
        Lag of the channel [s].

    Returns
    -------
    numpy.ndarray, int
        The values at ``base`` (NaN outside the span of ``time``), and the count of those NaN.
    """
    if delay == 0.0 and base.shape == time.shape and np.array_equal(base, time):
        return values, 0
    query = base + delay
    tol = 1e-9 * float(np.median(np.diff(time)))  # rounding of base + delay at the ends
    inside = (query >= time[0] - tol) & (query <= time[-1] + tol)
    out = np.interp(np.clip(query, time[0], time[-1]), time, values)
    out[~inside] = np.nan
    return out, int((~inside).sum())
