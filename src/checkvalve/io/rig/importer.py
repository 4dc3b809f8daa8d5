"""``calibrate import``: a rig recording and a channel map to a measured trace file."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from checkvalve import tomlfile
from checkvalve.io.output import check_output_file, file_sha256
from checkvalve.io.rig.channel_map import ChannelMap, ChannelSpec, read_channel_map
from checkvalve.io.rig.convert import on_time_base, physical, time_problem
from checkvalve.io.rig.formats import Recording, read_recording
from checkvalve.io.rig.raw import RawChannel
from checkvalve.io.rig.speed import estimate_pump_speed
from checkvalve.io.rig.summary import ChannelReport, ImportSummary
from checkvalve.io.traces import Traces, write_traces

__all__ = ["import_recording"]

log = logging.getLogger(__name__)


def import_recording(
    file: str | Path, map_path: str | Path, out: str | Path, *, overwrite: bool = False
) -> ImportSummary:
    """Convert a rig recording to a measured trace file through a channel map.

    Parameters
    ----------
    file : str or pathlib.Path
        Recording: ``.tdms``, ``.mf4``/``.mdf``, ``.mat`` or ``.csv``/``.txt``.
    map_path : str or pathlib.Path
        Channel map (TOML; see :mod:`checkvalve.io.rig.channel_map`).
    out : str or pathlib.Path
        Trace file to write (HDF5).
    overwrite : bool
        Replace an existing ``out``.

    Returns
    -------
    ImportSummary
        What was written: per channel the source, unit, invalid-sample counts, delay and whether it was
        resampled; the time base's samples, rate [Hz] and duration [s]; the pump speed [rpm] and whether
        it was estimated from ``piston_position``.

    Raises
    ------
    checkvalve.errors.ParameterError
        A problem of the map (names the map file and the key), including a source the recording lacks,
        no time base, a time base that is not finite and strictly increasing, a delay not shorter than
        the record, and a pump speed neither given nor estimable.
    checkvalve.errors.DatasetError
        A problem of the recording (names the file), or traces that fail the checks of
        :func:`~checkvalve.io.traces.write_traces`.
    checkvalve.errors.OutputExistsError
        ``out`` exists and ``overwrite`` is false, or is not a regular file (a folder, a device, a pipe);
        checked before the recording is read (:func:`~checkvalve.io.output.check_output_file`), as is a
        folder that cannot be written (:class:`~checkvalve.errors.ParameterError`). Nothing is written
        on any error.
    """
    file, out = Path(file), check_output_file(out, overwrite)  # before any reading: a bad --out fails at once
    cmap = read_channel_map(map_path)
    recording = read_recording(file, {spec.source for spec in cmap.channels.values()})
    for spec in cmap.channels.values():
        if spec.source not in recording.channels:
            hint = tomlfile.did_you_mean(spec.source, recording.names, show_valid=True)
            raise cmap.error(f"{spec.key}.source", f"no channel {spec.source!r} in {file.name}{hint}")
    base, base_name = _time_base(cmap, recording)
    channels, reports = {"time": base}, []
    for spec in cmap.channels.values():
        raw = recording.channels[spec.source]
        conv = physical(spec, raw, cmap, recording)
        own_time = _own_time(cmap, spec, raw, base, recording)
        _check_delay(cmap, spec, own_time)
        values, outside = on_time_base(base, own_time, conv.values, spec.delay)
        channels[spec.name] = values
        reports.append(
            ChannelReport(
                name=spec.name,
                source=spec.source,
                unit=conv.unit,
                samples=raw.values.size,
                nonfinite=conv.nonfinite,
                saturated=conv.saturated,
                outside=outside,
                delay=spec.delay,
                resampled=not np.array_equal(own_time, base),
            )
        )
    moved = [r.name for r in reports if r.resampled]
    resampling = None
    if moved:
        resampling = f"{', '.join(moved)} onto the time base of {base_name} (linear interpolation; NaN outside)"
        log.info("%s: resampled %s", file, resampling)
    speed, estimated = _pump_speed(cmap, base, channels["piston_position"])
    attributes = dict(cmap.attributes) | {
        "source_file": file.name,
        "source_sha256": file_sha256(file),
        "channel_map": cmap.text,
        "invalid_samples": "nan",
    }
    if resampling:
        attributes["import_resampled"] = resampling
    write_traces(out, Traces(channels, speed, "measured", attributes=attributes), overwrite=overwrite)
    steps = np.diff(base)
    return ImportSummary(
        output=out,
        source_file=file,
        channels=tuple(reports),
        samples=int(base.size),
        sample_rate=float(1.0 / np.median(steps)),
        duration=float(base[-1] - base[0]),
        pump_speed_rpm=speed,
        pump_speed_estimated=estimated,
        resampling=resampling,
    )


def _time_base(cmap: ChannelMap, recording: Recording) -> tuple[np.ndarray, str]:
    """The time base [s] and the channel it comes from: the mapped time, else the first channel's own times."""
    if "time" in cmap.channels:
        spec = cmap.channels["time"]
        conv = physical(spec, recording.channels[spec.source], cmap, recording)
        return _checked_time(cmap, spec, conv.values, recording), "time"
    for spec in cmap.channels.values():
        if recording.channels[spec.source].time is None:
            raise cmap.error(
                "channels.time",
                f"missing: {recording.path.name} ({recording.kind}) has no timing of its own for {spec.source!r}; "
                "map the time channel",
            )
    first = next(iter(cmap.channels.values()))
    return _checked_time(cmap, first, recording.channels[first.source].time, recording), first.name


def _checked_time(cmap: ChannelMap, spec: ChannelSpec, time: np.ndarray, recording: Recording) -> np.ndarray:
    """``time`` [s] if it is finite and strictly increasing, else a :class:`ParameterError` at ``spec``."""
    problem = time_problem(time)
    if problem:
        what = "the time" if spec.name == "time" else "the time of"
        raise cmap.error(spec.key, f"{what} {spec.source!r} in {recording.path.name} is {problem}")
    return time


def _own_time(cmap: ChannelMap, spec: ChannelSpec, raw: RawChannel, base: np.ndarray, recording: Recording):
    """The times [s] of ``raw``'s samples: the mapped time channel's, else its own."""
    if "time" not in cmap.channels:
        return _checked_time(cmap, spec, raw.time, recording)
    if raw.values.size != base.size:
        raise cmap.error(
            f"{spec.key}.source", f"{spec.source!r} has {raw.values.size} samples, the time channel {base.size}"
        )
    return base


def _check_delay(cmap: ChannelMap, spec: ChannelSpec, time: np.ndarray) -> None:
    span = float(time[-1] - time[0])
    if spec.delay != 0.0 and abs(spec.delay) >= span:
        raise cmap.error(
            f"{spec.key}.delay", f"{spec.delay * 1e3:.6g} ms is not shorter than the record ({span * 1e3:.6g} ms)"
        )


def _pump_speed(cmap: ChannelMap, time: np.ndarray, piston: np.ndarray) -> tuple[float, bool]:
    """Pump speed [rpm] and whether it was estimated (from the piston position) rather than given."""
    if cmap.pump_speed_rpm is not None:
        return cmap.pump_speed_rpm, False
    try:
        return estimate_pump_speed(time, piston), True
    except ValueError as exc:
        raise cmap.error("attributes.pump_speed_rpm", f"not given, and not estimable: {exc}") from None
