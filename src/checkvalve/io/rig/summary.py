"""What an import did: per channel and overall, with a printable table."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from checkvalve.schemas import Record, entry

__all__ = ["ChannelReport", "ImportSummary"]


@dataclass(frozen=True)
class ChannelReport(Record):
    """What became of one mapped channel.

    Parameters
    ----------
    name, source : str
        Trace channel and recorded channel.
    unit : str
        Unit of ``gain * raw + offset`` (before conversion to SI).
    samples : int
        Raw samples in the recording.
    nonfinite, saturated : int
        Raw samples that were non-finite / at or beyond a ``range`` limit (written as NaN).
    outside : int
        Output samples whose time plus ``delay`` fell outside the channel's record (NaN).
    delay : float
        Delay shifted back [s].
    resampled : bool
        Whether the channel was interpolated from its own raster onto the time base.
    """

    name: str = entry(name=True)
    source: str
    unit: str
    samples: int
    nonfinite: int
    saturated: int
    outside: int
    delay: float = entry("delay_s")
    resampled: bool


@dataclass(frozen=True)
class ImportSummary(Record):
    """The result of :func:`import_recording`; :meth:`summary` is the table the command line prints.

    A :class:`checkvalve.schemas.Record`: ``to_dict`` is the import as JSON-ready data (SI: seconds, hertz;
    units as named), ``from_json`` reads it back.

    Parameters
    ----------
    output, source_file : pathlib.Path
        Trace file written and recording read.
    channels : tuple of ChannelReport
        One per mapped channel, in map order (in the file: an object keyed by channel name).
    samples : int
        Samples on the time base.
    sample_rate : float
        Median sample rate of the time base [Hz].
    duration : float
        Span of the time base [s].
    pump_speed_rpm : float
        Pump speed [rpm].
    pump_speed_estimated : bool
        True when estimated from piston_position, False when given in the map.
    resampling : str or None
        Which channels were resampled onto which time base; None if none was.
    """

    output: Path
    source_file: Path
    samples: int
    sample_rate: float = entry("sample_rate_hz")
    duration: float = entry("duration_s")
    pump_speed_rpm: float
    pump_speed_estimated: bool
    resampling: str | None
    channels: tuple[ChannelReport, ...]

    def summary(self) -> str:
        """A short human-readable table of the import.

        Returns
        -------
        str
            A header line (files, samples, rate, duration, pump speed and where it came from), one row
            per channel (source, unit, sample counts, delay [us]), a note on NaN and the resampling.
        """
        how = "estimated from piston_position" if self.pump_speed_estimated else "from the map"
        lines = [
            f"{self.source_file.name} -> {self.output}: {self.samples} samples at {self.sample_rate:.6g} Hz, "
            f"{self.duration:.6g} s; pump speed {self.pump_speed_rpm:.5g} rpm ({how})"
        ]
        rows = [("channel", "source", "unit", "samples", "non-finite", "saturated", "outside", "delay")]
        for c in self.channels:
            counts = (c.samples, c.nonfinite, c.saturated, c.outside)
            rows.append((c.name, c.source, c.unit, *(str(n) for n in counts), f"{c.delay * 1e6:.6g} us"))
        widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
        lines += ["  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip() for row in rows]
        lines.append("non-finite and saturated samples, and samples outside a channel's record, are written as NaN")
        if self.resampling:
            lines.append(f"resampled: {self.resampling}")
        return "\n".join(lines)
