"""What an import did: per channel and overall, with a printable table."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

__all__ = ["ChannelReport", "ImportSummary"]


@dataclass(frozen=True)
class ChannelReport:
    """What became of one mapped channel.

    Attributes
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

    name: str
    source: str
    unit: str
    samples: int
    nonfinite: int
    saturated: int
    outside: int
    delay: float
    resampled: bool


@dataclass(frozen=True)
class ImportSummary:
    """The result of :func:`import_recording`; :meth:`summary` is the table the command line prints.

    Attributes
    ----------
    output, source_file : pathlib.Path
        Trace file written and recording read.
    channels : tuple of ChannelReport
        One per mapped channel, in map order.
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
    channels: tuple[ChannelReport, ...]
    samples: int
    sample_rate: float
    duration: float
    pump_speed_rpm: float
    pump_speed_estimated: bool
    resampling: str | None

    def to_dict(self) -> dict:
        """The import as JSON-ready data (SI: seconds, hertz; units as named)."""
        return {
            "output": str(self.output),
            "source_file": str(self.source_file),
            "samples": self.samples,
            "sample_rate_hz": self.sample_rate,
            "duration_s": self.duration,
            "pump_speed_rpm": self.pump_speed_rpm,
            "pump_speed_estimated": self.pump_speed_estimated,
            "resampling": self.resampling,
            "channels": {
                c.name: {
                    "source": c.source,
                    "unit": c.unit,
                    "samples": c.samples,
                    "nonfinite": c.nonfinite,
                    "saturated": c.saturated,
                    "outside": c.outside,
                    "delay_s": c.delay,
                    "resampled": c.resampled,
                }
                for c in self.channels
            },
        }

    def summary(self) -> str:
        """A short human-readable table of the import."""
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
