"""The channel map of a rig import: which recorded channel becomes which trace channel, and how.

A TOML file with a table per trace channel under ``[channels]`` and optional ``[attributes]``::

    [channels.cylinder_pressure]
    source = "DAQ/PT_cyl"        # TDMS "group/channel", MDF channel name, MAT "struct.field", CSV header cell
    gain = 10.0                  # value = gain * raw + offset, in `unit` (default: the file's unit)
    offset = 1.01325
    unit = "bar"
    delay = "120 us"             # the channel lags the others by this much
    range = [-10.0, 9.99969]     # raw values at or beyond these limits are saturated: invalid

    [channels.time]              # only where the file has no timing of its own (CSV, MAT); when mapped it
    source = "Time [s]"          # is the time base of every channel (their own timing is then ignored)

    [attributes]                 # written as root attributes; pump_speed_rpm is estimated if absent
    pump_speed_rpm = 600.0

Without ``[channels.time]`` the time base is the first mapped channel's own times; channels on other
rasters are resampled onto it.

Every problem is a one-line :class:`~checkvalve.errors.ParameterError` naming the map file and the key.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

from checkvalve import tomlfile, units
from checkvalve.errors import ParameterError
from checkvalve.io.traces import OPTIONAL_CHANNELS, REQUIRED_CHANNELS, VALVE_CHANNELS

__all__ = ["ChannelSpec", "ChannelMap", "TRACE_CHANNELS", "read_channel_map", "unit_problem"]

#: trace channel name -> SI unit
TRACE_CHANNELS = {**REQUIRED_CHANNELS, **OPTIONAL_CHANNELS}
CHANNEL_KEYS = ("source", "gain", "offset", "unit", "delay", "range")
SECTIONS = ("channels", "attributes")
#: root attributes the importer writes itself
RESERVED_ATTRIBUTES = (
    "source",
    "parameters",
    "source_file",
    "source_sha256",
    "channel_map",
    "import_resampled",
    "invalid_samples",
)
_QUANTITY = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


@dataclass(frozen=True)
class ChannelSpec:
    """How one trace channel is made from one recorded channel.

    Parameters
    ----------
    name : str
        Trace channel name (``cylinder_pressure``, ...).
    source : str
        Channel name in the recording, as the map gives it.
    gain, offset : float
        ``value = gain * raw + offset`` [``unit``].
    unit : str or None
        Unit of ``value``; None: the file's unit.
    delay : float
        Lag of the channel behind the time base [s]; shifted back on import.
    range : tuple of float or None
        Raw limits ``(low, high)`` [raw unit]; raw values at or beyond either are saturated.
    """

    name: str
    source: str
    gain: float = 1.0
    offset: float = 0.0
    unit: str | None = None
    delay: float = 0.0
    range: tuple[float, float] | None = None

    @property
    def key(self) -> str:
        """The map key of this channel (``channels.<name>``)."""
        return f"channels.{self.name}"


@dataclass(frozen=True)
class ChannelMap:
    """A checked channel map: ``channels`` in map order, extra root ``attributes``, the file's ``text``.

    Parameters
    ----------
    path : pathlib.Path
        The map file.
    text : str
        Its text as read (kept with the imported traces as provenance).
    channels : dict of str to ChannelSpec
        Trace channel name -> how it is made, in map order.
    attributes : dict of str to str or float
        Extra root attributes for the trace file (``[attributes]`` without ``pump_speed_rpm``).
    pump_speed_rpm : float or None
        ``attributes.pump_speed_rpm`` [rpm] if the map gives it; None: estimated from the piston.
    """

    path: Path
    text: str
    channels: dict[str, ChannelSpec]
    attributes: dict[str, str | float]
    pump_speed_rpm: float | None

    def error(self, key: str, message: str) -> ParameterError:
        """A one-line error naming the map file and ``key``.

        Parameters
        ----------
        key : str
            Dotted key in the map (``"channels.cylinder_pressure.unit"``).
        message : str
            What is wrong with it.

        Returns
        -------
        checkvalve.errors.ParameterError
            ``"<path>: <key>: <message>"``, for the caller to raise.
        """
        return _error(self.path, key, message)


def _error(path: Path, key: str, message: str) -> ParameterError:
    return ParameterError(f"{path}: {key}: {message}")


def unit_problem(unit: str, name: str) -> str | None:
    """Why ``unit`` cannot be the unit of trace channel ``name`` (None if it can).

    Parameters
    ----------
    unit : str
        A unit string (anything :mod:`pint` parses).
    name : str
        A trace channel name, a key of :data:`TRACE_CHANNELS`.

    Returns
    -------
    str or None
        ``"unknown unit ..."`` or ``"... is not convertible to ..."``; None if ``unit`` has the
        dimension of the channel's SI unit.

    Raises
    ------
    KeyError
        If ``name`` is not a trace channel.
    """
    si = TRACE_CHANNELS[name]
    try:
        ok = units.compatible(unit, si)
    except units.UnitError:
        return f"unknown unit {unit!r}"
    return None if ok else f"{unit!r} is not convertible to {si!r}, the unit of {name}"


def read_channel_map(path: str | Path) -> ChannelMap:
    """Read and check a channel map (see the module docstring); raises :class:`ParameterError`.

    Parameters
    ----------
    path : str or pathlib.Path
        The map's TOML file.

    Returns
    -------
    ChannelMap
        The checked map: one :class:`ChannelSpec` per mapped trace channel (``delay`` in [s]), the
        extra attributes, ``pump_speed_rpm`` if given, and the file's text.

    Raises
    ------
    checkvalve.errors.ParameterError
        If the file is missing or not valid TOML, has a section other than ``channels`` / ``attributes``,
        maps no or an unknown trace channel, has an unknown channel key, a missing source, a non-finite
        gain or offset, a unit of the wrong dimension, a delay that is not a time with its unit, a range
        that is not ``[low, high]`` with low < high, a delay or range on ``time``, lacks a required
        channel (or a valve's position or LTS voltage), or has a non-positive ``pump_speed_rpm``, a
        reserved attribute or an attribute that is not a string or number.
    """
    path = Path(path)
    doc = tomlfile.read_toml(path, ParameterError, "channel map")
    for key in doc:
        if key not in SECTIONS:
            raise _error(path, key, f"not a section of a channel map{tomlfile.did_you_mean(key, SECTIONS)}")
    tables = doc.get("channels")
    if not isinstance(tables, dict) or not tables:
        raise _error(path, "channels", "missing: map at least the channels a trace file needs")
    channels = {}
    for name, table in tables.items():
        if name not in TRACE_CHANNELS:
            raise _error(path, f"channels.{name}", f"not a trace channel{tomlfile.did_you_mean(name, TRACE_CHANNELS)}")
        channels[name] = _channel(path, name, table)
    _check_complete(path, channels)
    attributes = doc.get("attributes", {})
    if not isinstance(attributes, dict):
        raise _error(path, "attributes", "expected a table of names and values")
    attributes = dict(attributes)
    speed = attributes.pop("pump_speed_rpm", None)
    if speed is not None and not (_is_number(speed) and speed > 0):
        raise _error(path, "attributes.pump_speed_rpm", f"expected a positive number [rpm], not {speed!r}")
    for key, value in attributes.items():
        if key in RESERVED_ATTRIBUTES:
            raise _error(path, f"attributes.{key}", "reserved: the importer writes this attribute itself")
        if not (isinstance(value, str) or _is_number(value)):
            raise _error(path, f"attributes.{key}", f"expected a string or a number, not {value!r}")
    text = path.read_text(encoding="utf-8")
    return ChannelMap(path, text, channels, attributes, None if speed is None else float(speed))


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _channel(path: Path, name: str, table) -> ChannelSpec:
    key = f"channels.{name}"
    if not isinstance(table, dict):
        raise _error(path, key, f"expected a table ([{key}] with source = ...), not {table!r}")
    for k in table:
        if k not in CHANNEL_KEYS:
            raise _error(path, f"{key}.{k}", f"not a channel key{tomlfile.did_you_mean(k, CHANNEL_KEYS)}")
    if name == "time":
        for k in ("delay", "range"):
            if k in table:
                raise _error(path, f"{key}.{k}", "not allowed on the time channel")
    source = table.get("source")
    if not isinstance(source, str) or not source:
        raise _error(path, f"{key}.source", f"expected the recorded channel's name, not {source!r}")
    for k in ("gain", "offset"):
        if k in table and not _is_number(table[k]):
            raise _error(path, f"{key}.{k}", f"expected a finite number, not {table[k]!r}")
    unit = table.get("unit")
    if unit is not None:
        problem = unit_problem(unit, name) if isinstance(unit, str) else f"expected a unit string, not {unit!r}"
        if problem:
            raise _error(path, f"{key}.unit", problem)
    return ChannelSpec(
        name=name,
        source=source,
        gain=float(table.get("gain", 1.0)),
        offset=float(table.get("offset", 0.0)),
        unit=unit,
        delay=_delay(path, f"{key}.delay", table.get("delay", "0 s")),
        range=_range(path, f"{key}.range", table.get("range")),
    )


def _delay(path: Path, key: str, value) -> float:
    match = _QUANTITY.match(value) if isinstance(value, str) else None
    if match is None:
        raise _error(path, key, f"expected a time with its unit, e.g. '120 us', not {value!r}")
    number, unit = match.groups()
    try:
        ok = units.compatible(unit, "s")
    except units.UnitError:
        ok = False
    if not ok:
        raise _error(path, key, f"expected a time with its unit, e.g. '120 us', not {value!r}")
    return float(units.to_si(float(number), unit))


def _range(path: Path, key: str, value) -> tuple[float, float] | None:
    if value is None:
        return None
    if not (isinstance(value, list) and len(value) == 2 and all(map(_is_number, value)) and value[0] < value[1]):
        raise _error(path, key, f"expected [low, high] raw limits with low < high, not {value!r}")
    return float(value[0]), float(value[1])


def _check_complete(path: Path, channels: dict[str, ChannelSpec]) -> None:
    for name in REQUIRED_CHANNELS:
        if name != "time" and name not in channels:  # time may come from the file
            raise _error(path, f"channels.{name}", "missing: a trace file needs it")
    for valve, options in VALVE_CHANNELS.items():
        if not any(o in channels for o in options):
            raise _error(
                path, f"channels.{options[0]}", f"missing: the {valve} valve needs {options[0]} or {options[1]}"
            )
