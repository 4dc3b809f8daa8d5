"""Readers of rig recordings: each yields, per wanted channel, the raw samples, its own time and its unit.

==================  ============================================  ==========================================
extension           channel name                                  time and unit
==================  ============================================  ==========================================
``.tdms``           ``group/channel``                             ``wf_start_offset`` + k ``wf_increment``;
                                                                  ``unit_string``
``.mf4``, ``.mdf``  MDF channel name                              the channel's timestamps; its unit
``.mat``            dotted path ``struct.field`` (v5 and v7.3)    none (map ``time``); none
``.csv``, ``.txt``  header cell as written                        none (map ``time``); ``name [unit]`` header
==================  ============================================  ==========================================

The readers do no conversion: that is :mod:`checkvalve.io.rig.convert`'s, for every format alike.
"""

from __future__ import annotations

from collections.abc import Callable, Collection
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from checkvalve.errors import DatasetError
from checkvalve.io.rig.matfile import read_mat
from checkvalve.io.rig.raw import RawChannel, raw_channel

if TYPE_CHECKING:
    from checkvalve.io.delimited import DelimitedText

__all__ = ["Recording", "SUFFIXES", "read_recording"]


@dataclass(frozen=True)
class Recording:
    """The channel names of a recording (``names``, in file order) and the wanted ones read (``channels``).

    Parameters
    ----------
    path : pathlib.Path
        The recording file.
    kind : str
        Its format: ``"TDMS"``, ``"MDF"``, ``"MAT"`` or ``"CSV"``.
    names : tuple of str
        Every channel name in the file, in file order, as the module docstring's table spells them.
    channels : dict of str to RawChannel
        The wanted channels the file has, by name, as recorded (no conversion).
    """

    path: Path
    kind: str
    names: tuple[str, ...]
    channels: dict[str, RawChannel]


def _read_tdms(path: Path, wanted: Collection[str]) -> tuple[list[str], dict[str, RawChannel]]:
    from nptdms import TdmsFile

    tdms = TdmsFile.read(path)
    objects = {f"{g.name}/{c.name}": c for g in tdms.groups() for c in g.channels()}
    channels = {}
    for name in wanted:
        if name not in objects:
            continue
        obj = objects[name]
        props = obj.properties
        values = obj[:]
        time = None
        if "wf_increment" in props:
            start = float(props.get("wf_start_offset", 0.0))
            time = start + float(props["wf_increment"]) * np.arange(len(values))
        channels[name] = raw_channel(path, name, values, time, props.get("unit_string"))
    return list(objects), channels


def _read_mdf(path: Path, wanted: Collection[str]) -> tuple[list[str], dict[str, RawChannel]]:
    from asammdf import MDF

    with MDF(path) as mdf:
        names = list(mdf.channels_db)
        channels = {}
        for name in wanted:
            if name not in mdf.channels_db:
                continue
            group, index = mdf.channels_db[name][0]  # a name in several groups: the first
            signal = mdf.get(name, group, index)
            channels[name] = raw_channel(path, name, signal.samples, signal.timestamps, signal.unit)
    return names, channels


def _read_delimited(path: Path, wanted: Collection[str]) -> tuple[list[str], dict[str, RawChannel]]:
    from checkvalve.io.delimited import read_delimited_text, split_header

    text = read_delimited_text(path, what="recording")
    names = [str(c) for c in text.frame.columns]
    channels = {}
    for cell in names:
        if cell in wanted:
            try:
                unit = split_header(cell)[1]
            except ValueError as exc:
                raise DatasetError(f"{path}: {exc}") from None
            channels[cell] = raw_channel(path, cell, _numbers(path, text, cell), None, unit)
    return names, channels


def _numbers(path: Path, text: DelimitedText, cell: str) -> np.ndarray:
    """Column ``cell`` as float64: ``NaN`` and empty cells are invalid samples (NaN), other text an error."""
    from checkvalve.io.delimited import numbers

    values, not_number = numbers(text.frame[cell], text.decimal)
    bad = np.flatnonzero(not_number & (text.frame[cell].astype(str).str.strip() != "").to_numpy())
    if bad.size:
        k = int(bad[0])
        raise DatasetError(
            f"{path}: line {text.lines[k]}: column {cell!r}: {text.frame[cell].iloc[k]!r} is not a number"
        )
    return values


_Reader = Callable[[Path, Collection[str]], tuple[list[str], dict[str, RawChannel]]]
#: extension -> (format name, reader)
SUFFIXES: dict[str, tuple[str, _Reader]] = {
    ".tdms": ("TDMS", _read_tdms),
    ".mf4": ("MDF", _read_mdf),
    ".mdf": ("MDF", _read_mdf),
    ".mat": ("MAT", read_mat),
    ".csv": ("CSV", _read_delimited),
    ".txt": ("CSV", _read_delimited),
}


def read_recording(path: str | Path, wanted: Collection[str]) -> Recording:
    """The names of ``path``'s channels and the ``wanted`` ones that it has, read (format by extension).

    Raises a one-line :class:`DatasetError` naming the file when it is missing, of an unsupported type,
    or does not open as its format.

    Parameters
    ----------
    path : str or pathlib.Path
        A ``.tdms``, ``.mf4`` / ``.mdf``, ``.mat`` or ``.csv`` / ``.txt`` recording.
    wanted : collection of str
        Channel names to read (spelled as in the module docstring's table); names the file lacks are
        skipped, not an error.

    Returns
    -------
    Recording
        The format, all channel names and the wanted channels found.

    Raises
    ------
    checkvalve.errors.DatasetError
        If the suffix is not supported, the file does not exist, a wanted channel is not a numeric
        vector of 2 samples or more (or its times do not match it), a CSV cell is not a number, or
        the format library fails to read the file.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise DatasetError(f"{path}: unsupported file type {path.suffix!r} (supported: {', '.join(SUFFIXES)})")
    if not path.is_file():
        raise DatasetError(f"{path}: no such file")
    kind, reader = SUFFIXES[suffix]
    try:
        names, channels = reader(path, wanted)
    except DatasetError:
        raise
    except Exception as exc:  # the format libraries raise many unrelated types on a malformed file
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise DatasetError(f"{path}: not a valid {kind} file ({reason})") from None
    return Recording(path, kind, tuple(names), channels)
