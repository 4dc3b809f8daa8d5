"""Trace files (HDF5): one format for simulated and measured pump data.

Root datasets, 1-D and of equal length, each with a ``units`` attribute (any unit that parses;
converted to SI on load):

=======================  =======  ==========================================================
dataset                  SI unit  meaning
=======================  =======  ==========================================================
time                     s        sample time, strictly increasing (0 at top dead centre in
                                  simulated files)
piston_position          m        piston travel from top dead centre (what the LVDT measures)
cylinder_pressure        Pa       absolute
load_pressure            Pa       absolute
tank_pressure            Pa       absolute
inlet_position           m        disc lift of the inlet valve (negative: seat compressed)
delivery_position        m        disc lift of the delivery valve
crank_angle              rad      optional; from top dead centre, wrapped to [0, 2 pi)
inlet_lts_voltage        V        optional; raw LTS output (a valve needs a position or this)
delivery_lts_voltage     V        optional
inlet_flow               m^3/s    optional (simulated files): valve flow, Eq. (23)
delivery_flow            m^3/s    optional (simulated files): valve flow, Eq. (24)
inlet_position_sigma     m        optional: standard uncertainty of inlet_position (from calibrate lts)
delivery_position_sigma  m        optional: standard uncertainty of delivery_position
=======================  =======  ==========================================================

Invalid samples: in a measured file (``source = "measured"``), NaN marks a sample the instrument did
not deliver (a dropout, a saturated reading, a DAQ gap; ``calibrate import`` writes them); ``time`` is
always finite, and a simulated file has no NaN. Infinite values are never valid.

Root attributes: ``pump_speed_rpm`` (float), ``source`` (``"simulated"`` or ``"measured"``) and, in
simulated files only, ``parameters`` (the parameter set as TOML text). Other root attributes (e.g.
``condition``, ``generator``) are kept as they are. Readers must not require ``parameters``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from checkvalve import units
from checkvalve.display import DisplayTable, HtmlDisplay
from checkvalve.errors import DatasetError
from checkvalve.io.output import write_files

__all__ = ["Traces", "REQUIRED_CHANNELS", "OPTIONAL_CHANNELS", "read_traces", "write_traces"]

REQUIRED_CHANNELS = {
    "time": "s",
    "piston_position": "m",
    "cylinder_pressure": "Pa",
    "load_pressure": "Pa",
    "tank_pressure": "Pa",
}
#: each valve needs its position or its LTS voltage
VALVE_CHANNELS = {
    "inlet": ("inlet_position", "inlet_lts_voltage"),
    "delivery": ("delivery_position", "delivery_lts_voltage"),
}
OPTIONAL_CHANNELS = {
    "inlet_position": "m",
    "delivery_position": "m",
    "crank_angle": "rad",
    "inlet_lts_voltage": "V",
    "delivery_lts_voltage": "V",
    "inlet_flow": "m^3/s",
    "delivery_flow": "m^3/s",
    "inlet_position_sigma": "m",
    "delivery_position_sigma": "m",
}
SOURCES = ("simulated", "measured")
MIN_SAMPLES = 10


@dataclass(frozen=True)
class Traces(HtmlDisplay):
    """Time series of one run, SI. ``channels`` holds ``time`` and every other dataset by name.

    Parameters
    ----------
    channels : dict of str to numpy.ndarray
        The datasets of the module docstring by name, each 1-D of shape ``(n,)`` and in its SI unit
        (``time`` [s], positions [m], pressures [Pa], ``crank_angle`` [rad], LTS voltages [V], flows
        [m^3/s]); ``time`` is always present.
    pump_speed_rpm : float
        Pump speed [rpm] (revolutions per minute), positive.
    source : str
        ``"simulated"`` or ``"measured"`` (only a measured file may hold NaN as an invalid sample).
    parameters : str or None, optional
        The parameter set as TOML text (simulated files); None when not recorded.
    attributes : dict of str to str or float, optional
        Other root attributes of the file (e.g. ``condition``, ``generator``), kept as they are.
    """

    channels: dict[str, np.ndarray]
    pump_speed_rpm: float
    source: str
    parameters: str | None = None
    attributes: dict[str, str | float] = field(default_factory=dict)

    @property
    def time(self) -> np.ndarray:
        """Sample times [s], shape ``(n,)``, strictly increasing (the ``time`` channel)."""
        return self.channels["time"]

    def __len__(self) -> int:
        return int(self.time.size)

    def to_dataframe(self):
        """The channels as a pandas DataFrame indexed by time.

        Returns
        -------
        pandas.DataFrame
            Index ``"time [s]"``; one column per other channel, named with its SI unit
            (``"cylinder_pressure [Pa]"``, ``"delivery_position [m]"``, ``"crank_angle [rad]"``); NaN
            where a measured sample is invalid.
        """
        import pandas as pd

        columns = {f"{n} [{_unit_of(n)}]": v for n, v in self.channels.items() if n != "time"}
        return pd.DataFrame(columns, index=pd.Index(self.time, name="time [s]"))

    def _display_table(self) -> DisplayTable:
        """The notebook's table (:class:`checkvalve.display.HtmlDisplay`): each channel's range and invalid samples."""
        rows = []
        for name, v in self.channels.items():
            ok = v[np.isfinite(v)]
            low, high = (float(ok.min()), float(ok.max())) if ok.size else (None, None)
            rows.append((name, low, high, int(v.size - ok.size), _unit_of(name)))
        title = (
            f"{self.source} traces: {len(self)} samples over {self.time[-1] - self.time[0]:.4g} s, "
            f"{self.pump_speed_rpm:.6g} rpm"
        )
        return DisplayTable(title, ("channel", "min", "max", "invalid samples", "unit"), tuple(rows))

    def plot(self):
        """The pressures [MPa] and the valve positions [mm] against time [s] (LTS voltages [V] where a valve
        has no position).

        Returns
        -------
        matplotlib.figure.Figure
            One panel per quantity, sharing the time axis; not managed by pyplot (nothing to close).
        """
        from matplotlib.figure import Figure

        ch = self.channels
        panels = [("pressure [MPa]", 1e-6, ("cylinder_pressure", "load_pressure", "tank_pressure"))]
        positions = [pos for pos, _ in VALVE_CHANNELS.values() if pos in ch]
        voltages = [volt for pos, volt in VALVE_CHANNELS.values() if pos not in ch]
        if positions:
            panels.append(("valve position [mm]", 1e3, positions))
        if voltages:
            panels.append(("LTS voltage [V]", 1.0, voltages))
        fig = Figure(figsize=(10, 2.8 * len(panels)))
        axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
        for ax, (label, scale, names) in zip(axes, panels, strict=True):
            for name in names:
                ax.plot(self.time, ch[name] * scale, lw=0.8, label=name)
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8, loc="upper right")
        axes[0].set_title(f"{self.source} traces, {self.pump_speed_rpm:.6g} rpm")
        axes[-1].set_xlabel("time [s]")
        fig.tight_layout()
        return fig


def write_traces(path: str | Path, traces: Traces, overwrite: bool = False) -> Path:
    """Write ``traces`` to ``path`` atomically (see :func:`checkvalve.io.output.write_files`).

    Each channel becomes a gzip-compressed float64 root dataset whose ``units`` attribute is its SI unit
    (the datasets table of the module docstring); ``pump_speed_rpm``, ``source``, ``parameters`` (if
    set) and the other attributes become root attributes.

    Parameters
    ----------
    path : str or pathlib.Path
        The HDF5 file to write.
    traces : Traces
        The time series, in SI.
    overwrite : bool, optional
        Replace an existing file (default: an existing file is an error).

    Returns
    -------
    pathlib.Path
        ``path``, as a :class:`~pathlib.Path`.

    Raises
    ------
    checkvalve.errors.OutputExistsError
        If the file exists and ``overwrite`` is false.
    checkvalve.errors.DatasetError
        If the traces are not valid (the same checks as :func:`read_traces`).
    """
    import h5py

    path = Path(path)
    _validate(traces.channels, traces, str(path))

    def write(tmp: Path) -> None:
        with h5py.File(tmp, "w") as f:
            for name, data in traces.channels.items():
                ds = f.create_dataset(name, data=np.asarray(data, dtype=float), compression="gzip", shuffle=True)
                ds.attrs["units"] = _unit_of(name)
            f.attrs["pump_speed_rpm"] = float(traces.pump_speed_rpm)
            f.attrs["source"] = traces.source
            if traces.parameters is not None:
                f.attrs["parameters"] = traces.parameters
            for key, value in traces.attributes.items():
                f.attrs[key] = value

    write_files({path: write}, overwrite)
    return path


def _unit_of(name: str) -> str:
    return REQUIRED_CHANNELS.get(name) or OPTIONAL_CHANNELS.get(name, "1")


def read_traces(path: str | Path) -> Traces:
    """Read and check a trace file; every problem is a one-line :class:`DatasetError` naming the file.

    Checks: the file opens as HDF5; required datasets present; each dataset of the format stored in the
    file itself (no external or soft link, no virtual dataset, no external raw storage), of real numbers,
    1-D, no larger than the file could hold (checked before it is read), readable, of the common length,
    with a ``units`` attribute of the right dimension; values finite (NaN allowed as an invalid sample in a
    measured file, except in time); time strictly increasing; at least 10 samples; ``source`` and
    ``pump_speed_rpm`` valid.

    Parameters
    ----------
    path : str or pathlib.Path
        The HDF5 trace file.

    Returns
    -------
    Traces
        Its known datasets converted to SI (datasets the format does not name are ignored), the root
        attributes ``pump_speed_rpm`` and ``source``, ``parameters`` if present, the others as they are.

    Raises
    ------
    checkvalve.errors.DatasetError
        If the file does not exist, is a directory or is not HDF5, a required dataset or a valve's position /
        LTS voltage is missing, a dataset is a link or virtual or stored outside the file, does not hold
        real numbers, declares more samples than the file could hold, cannot be read (a corrupt chunk), has
        no ``units`` attribute or a unit of the wrong dimension, is not 1-D or not of the common length,
        holds a non-finite value (NaN is allowed in a measured file except in ``time``), ``time`` is not
        strictly increasing, there are fewer than 10 samples, or ``source`` / ``pump_speed_rpm`` is missing
        or invalid.
    """
    import h5py

    path = Path(path)
    where = str(path)
    if not path.exists():
        raise DatasetError(f"{where}: no such file")
    if path.is_dir():
        raise DatasetError(f"{where}: is a directory, expected an HDF5 trace file")
    try:
        f = h5py.File(path, "r")
    except OSError:
        raise DatasetError(f"{where}: not an HDF5 file") from None
    with f:
        for name in f:  # the names only: no link is followed yet
            link = f.get(name, getlink=True)
            if _known(name) and not isinstance(link, h5py.HardLink):
                kind = "an external link" if isinstance(link, h5py.ExternalLink) else "a soft link"
                raise DatasetError(f"{where}: dataset {name!r} is {kind}; a trace file must hold its datasets itself")
        missing = [n for n in REQUIRED_CHANNELS if n not in f]
        if missing:
            raise DatasetError(
                f"{where}: missing dataset(s) {', '.join(missing)} (a trace file needs "
                f"{', '.join(REQUIRED_CHANNELS)} and a position or LTS voltage per valve)"
            )
        size = path.stat().st_size
        channels = {
            name: _read_channel(f[name], name, where, size)
            for name in f
            if _known(name) and isinstance(f[name], h5py.Dataset)
        }
        attrs = _root_attributes(f, where)
    source = attrs.pop("source", "")
    speed = attrs.pop("pump_speed_rpm", None)
    parameters = attrs.pop("parameters", None)
    traces = Traces(
        channels=channels,
        pump_speed_rpm=_speed(speed, where),
        source=str(source),
        parameters=str(parameters) if parameters is not None else None,
        attributes={k: (v.item() if isinstance(v, np.generic) else v) for k, v in attrs.items()},
    )
    _validate(channels, traces, where)
    return traces


def _known(name: str) -> bool:
    return name in REQUIRED_CHANNELS or name in OPTIONAL_CHANNELS


def _read_channel(obj, name: str, where: str, file_size: int) -> np.ndarray:
    """One dataset in SI, its storage, type, declared size and unit checked before any sample is read."""
    if obj.is_virtual or obj.external:
        kind = "a virtual dataset" if obj.is_virtual else "stored in an external file"
        raise DatasetError(f"{where}: dataset {name!r} is {kind}; a trace file must hold its samples itself")
    if obj.dtype.kind not in "iuf":
        raise DatasetError(f"{where}: dataset {name!r} holds {obj.dtype}, expected real numbers (float or integer)")
    # a filter (gzip) packs at most about 1032:1 (deflate's limit); unfiltered samples take their full size
    capacity = file_size * (_MAX_COMPRESSION if obj.id.get_create_plist().get_nfilters() else 1)
    if obj.size * obj.dtype.itemsize > capacity:
        raise DatasetError(
            f"{where}: dataset {name!r} declares {obj.size} samples ({obj.size * obj.dtype.itemsize:.3g} bytes), "
            f"more than a file of {file_size} bytes can hold"
        )
    if "units" not in obj.attrs:
        raise DatasetError(f"{where}: dataset {name!r} has no 'units' attribute (expected e.g. {_unit_of(name)!r})")
    unit = _text(obj.attrs["units"])
    try:
        ok = units.compatible(unit, _unit_of(name))
    except units.UnitError:
        raise DatasetError(f"{where}: dataset {name!r} has unknown unit {unit!r}") from None
    if not ok:
        raise DatasetError(f"{where}: dataset {name!r} is in {unit!r}, which is not convertible to {_unit_of(name)!r}")
    try:
        data = np.asarray(obj[()], dtype=float)
    except OSError as exc:
        raise DatasetError(f"{where}: dataset {name!r} cannot be read (corrupt or unreadable storage: {exc})") from None
    return units.to_si(data, unit)


#: deflate's largest compression ratio (1032:1), with a margin for the file's own structures
_MAX_COMPRESSION = 1100


def _text(value) -> str:
    """An attribute as text: bytes decoded (bytes that are not UTF-8 shown escaped), anything else by ``str``."""
    return value.decode("utf-8", errors="backslashreplace") if isinstance(value, bytes) else str(value)


def _root_attributes(f, where: str) -> dict:
    """The root attributes, bytes decoded; one that HDF5 cannot read is an error naming it."""
    out = {}
    for key in f.attrs:
        try:
            value = f.attrs[key]
        except (OSError, TypeError) as exc:
            raise DatasetError(f"{where}: root attribute {key!r} cannot be read ({exc})") from None
        out[key] = _text(value) if isinstance(value, bytes) else value
    return out


def _speed(value, where: str) -> float:
    """``pump_speed_rpm`` as a float; a missing one is NaN (refused by :func:`_validate`), a non-number an error."""
    if value is None:
        return float("nan")
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        shown = f"an array of shape {value.shape}" if isinstance(value, np.ndarray) else repr(value)
        raise DatasetError(f"{where}: root attribute 'pump_speed_rpm' must be a positive number, not {shown}")
    return float(value)


def _validate(channels: dict[str, np.ndarray], traces: Traces, where: str) -> None:
    for name in REQUIRED_CHANNELS:
        if name not in channels:
            raise DatasetError(f"{where}: missing dataset {name!r}")
    for valve, options in VALVE_CHANNELS.items():
        if not any(o in channels for o in options):
            raise DatasetError(f"{where}: the {valve} valve needs dataset {options[0]!r} or {options[1]!r}")
    for name, data in channels.items():
        if data.ndim != 1:
            raise DatasetError(f"{where}: dataset {name!r} must be 1-D, it has shape {data.shape}")
    n = channels["time"].size
    for name, data in channels.items():
        if data.size != n:
            raise DatasetError(f"{where}: dataset {name!r} has {data.size} samples, 'time' has {n}")
        invalid_allowed = traces.source == "measured" and name != "time"
        bad = np.nonzero(np.isinf(data) if invalid_allowed else ~np.isfinite(data))[0]
        if bad.size:
            hint = " (NaN marks an invalid sample, infinity never does)" if invalid_allowed else ""
            raise DatasetError(f"{where}: dataset {name!r} has a non-finite value at sample {int(bad[0])}{hint}")
    if n < MIN_SAMPLES:
        raise DatasetError(f"{where}: {n} samples, at least {MIN_SAMPLES} are needed")
    steps = np.diff(channels["time"])
    if np.any(steps <= 0):
        k = int(np.nonzero(steps <= 0)[0][0])
        raise DatasetError(f"{where}: dataset 'time' is not strictly increasing at sample {k + 1}")
    if traces.source not in SOURCES:
        raise DatasetError(
            f"{where}: root attribute 'source' is {traces.source!r}, expected one of {', '.join(SOURCES)}"
        )
    if not (np.isfinite(traces.pump_speed_rpm) and traces.pump_speed_rpm > 0):
        raise DatasetError(f"{where}: root attribute 'pump_speed_rpm' must be a positive number")
