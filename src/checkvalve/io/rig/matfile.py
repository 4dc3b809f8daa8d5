"""MATLAB files: v4-v7 through scipy.io.loadmat, v7.3 (HDF5) through h5py; channels by dotted path.

A numeric array ``run.daq.p`` (field ``p`` of struct ``daq`` in struct ``run``) is the channel
``"run.daq.p"``. In a v7.3 file a struct is an HDF5 group and a field a dataset, stored transposed
(MATLAB is column-major); row and column vectors both become 1-D. MAT files carry neither units nor
a time base: the channel map gives both.
"""

from __future__ import annotations

from collections.abc import Collection
from pathlib import Path

import numpy as np

from checkvalve.io.rig.raw import RawChannel, raw_channel

__all__ = ["read_mat"]

_NUMERIC_KINDS = "biuf"  # bool, signed, unsigned, float
_NUMERIC_CLASSES = ("double", "single", "logical", "int8", "int16", "int32", "int64")
_NUMERIC_CLASSES += tuple("u" + c for c in _NUMERIC_CLASSES if c.startswith("int"))


def read_mat(path: Path, wanted: Collection[str]) -> tuple[list[str], dict[str, RawChannel]]:
    """The dotted paths of the numeric arrays in ``path`` and the ``wanted`` ones, read.

    Parameters
    ----------
    path : pathlib.Path
        A MAT file, v4 to v7 (read by :func:`scipy.io.loadmat`) or v7.3 (HDF5, read by h5py).
    wanted : collection of str
        Dotted paths to read (``"run.daq.p"``); paths the file lacks are skipped.

    Returns
    -------
    names : list of str
        Dotted path of every numeric array of more than one element, in file order.
    channels : dict of str to RawChannel
        The wanted ones found, squeezed to 1-D, without time or unit (MAT files carry neither).

    Raises
    ------
    checkvalve.errors.DatasetError
        If a wanted array is not a vector once squeezed.
    Exception
        Whatever scipy or h5py raise on a malformed file (:func:`~checkvalve.io.rig.formats.read_recording`
        turns it into a :class:`~checkvalve.errors.DatasetError`).
    """
    import scipy.io

    try:
        data = scipy.io.loadmat(path, simplify_cells=True)
    except NotImplementedError:  # v7.3: an HDF5 file
        return _read_hdf5(path, wanted)
    leaves: dict[str, np.ndarray] = {}
    _flatten(data, "", leaves)
    channels = {name: raw_channel(path, name, np.squeeze(leaves[name])) for name in wanted if name in leaves}
    return list(leaves), channels


def _flatten(node: dict, prefix: str, leaves: dict[str, np.ndarray]) -> None:
    for key, value in node.items():
        if key.startswith("__"):  # __header__, __version__, __globals__
            continue
        name = prefix + key
        if isinstance(value, dict):
            _flatten(value, name + ".", leaves)
        elif isinstance(value, np.ndarray) and value.dtype.kind in _NUMERIC_KINDS and value.size > 1:
            leaves[name] = value


def _read_hdf5(path: Path, wanted: Collection[str]) -> tuple[list[str], dict[str, RawChannel]]:
    import h5py

    with h5py.File(path, "r") as f:
        datasets: dict[str, h5py.Dataset] = {}
        _walk(f, "", datasets)
        channels = {
            name: raw_channel(path, name, np.squeeze(np.asarray(datasets[name][()]).T))
            for name in wanted
            if name in datasets
        }
    return list(datasets), channels


def _walk(group, prefix: str, datasets: dict) -> None:
    import h5py

    for key, obj in group.items():
        if key.startswith("#"):  # #refs#, #subsystem#: MATLAB's internal storage
            continue
        name = prefix + key
        if isinstance(obj, h5py.Group):
            _walk(obj, name + ".", datasets)
            continue
        matlab_class = obj.attrs.get("MATLAB_class", b"")
        matlab_class = matlab_class.decode() if isinstance(matlab_class, bytes) else str(matlab_class)
        if matlab_class in _NUMERIC_CLASSES and obj.size > 1:
            datasets[name] = obj
