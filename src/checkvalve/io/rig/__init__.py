"""Importing rig recordings (TDMS, MDF, MAT, CSV) into the trace format through a channel map.

:func:`import_recording` is what ``calibrate import FILE --map MAP.toml --out TRACE.h5`` calls.
"""

from __future__ import annotations

from checkvalve.io.rig.channel_map import ChannelMap, ChannelSpec, read_channel_map
from checkvalve.io.rig.importer import import_recording
from checkvalve.io.rig.summary import ChannelReport, ImportSummary

__all__ = ["ChannelMap", "ChannelReport", "ChannelSpec", "ImportSummary", "import_recording", "read_channel_map"]
