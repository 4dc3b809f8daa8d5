"""LTS voltages to disc positions: the manifolds of a geometry file or of a ``calibrate lts`` result
(``lts.json``), and the exact relation of Eqs. (37)-(40) inverted with its standard uncertainty.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from checkvalve.errors import DatasetError
from checkvalve.estimation.optics_inputs import LtsManifold, load_lts_geometry, load_lts_result
from checkvalve.physics import optics

__all__ = ["positions_from_voltages", "scale_factor_uncertainty", "lts_manifold", "load_lts_manifolds"]


def positions_from_voltages(dV: np.ndarray, manifold: LtsManifold) -> tuple[np.ndarray, np.ndarray]:
    """Disc positions [m] from LTS voltage changes [V] by the exact relation, and their standard uncertainty.

    The position is :func:`checkvalve.physics.optics.actual_displacement` (Eqs. 37-40 inverted). The
    per-sample standard uncertainty is GUM first order over the geometry and indices (their errors are
    common to all samples: fully correlated in time), with sensitivities by the complex step,
    evaluated for all samples at once.

    Parameters
    ----------
    dV : array_like
        Voltage changes from the reference position [V]; NaN samples stay NaN.
    manifold : LtsManifold
        The manifold whose geometry and indices (with their uncertainties) convert them.

    Returns
    -------
    x : numpy.ndarray
        Actual disc displacements [m], the shape of ``dV``.
    u_x : numpy.ndarray
        Their standard uncertainties [m] (GUM, first order).

    References
    ----------
    Eqs. (37)-(40) of the seed paper, inverted.
    """
    dV = np.asarray(dV, dtype=float)
    v = manifold.nominal()
    names = ("C1", "C2", "L_s", "n_a", "n_p", "n_o", "t_a", "t_p", "C_app")
    with np.errstate(invalid="ignore", divide="ignore"):  # an invalid sample (NaN) stays NaN, silently
        x = optics.actual_displacement(dV, *(v[n] for n in names))
        var = np.zeros_like(x)
        h = 1e-30
        for inp in manifold.inputs:
            u = inp.standard_uncertainty
            if u == 0.0:
                continue
            args = [complex(v[n]) + (1j * h if n == inp.name else 0.0) for n in names]
            dx = np.imag(optics.actual_displacement(dV.astype(complex), *args)) / h
            var += (dx * u) ** 2
    return x, np.sqrt(var)


def scale_factor_uncertainty(path: str | Path, manifold: str) -> float | None:
    """The relative standard uncertainty of a manifold's actual scale factor, from a ``calibrate lts``
    result (``lts.json``: its Monte Carlo value); None for a geometry TOML, which has no result yet.

    Parameters
    ----------
    path : str or pathlib.Path
        A ``calibrate lts`` result (``lts.json``) or a geometry TOML.
    manifold : str
        The manifold's name (``"inlet"``, ``"delivery"``).

    Returns
    -------
    float or None
        The relative standard uncertainty [1] (0.01 is 1 %), or None for a TOML file.

    Raises
    ------
    DatasetError
        If the JSON file is unreadable or not a ``calibrate lts`` result (as :func:`load_lts_manifolds`), or
        has no Monte Carlo result for the manifold.

    References
    ----------
    JCGM 101:2008, 7.6 (the standard uncertainty from the Monte Carlo distribution); Eq. (41) of the
    seed paper (the scale factor).
    """
    path = Path(path)
    if path.suffix == ".toml":
        return None
    spread = load_lts_result(path).get(manifold, (None, None))[1]
    if spread is None:
        raise DatasetError(f"{path}: no manifolds.{manifold}.monte_carlo.std_percent (a calibrate lts result)")
    return spread


def lts_manifold(path: str | Path | None, valve: str) -> LtsManifold | None:
    """The LTS manifold of ``valve`` from a geometry TOML or an ``lts.json`` (:func:`load_lts_manifolds`).

    Parameters
    ----------
    path : str or pathlib.Path or None
        The file; None gives None (no LTS conversion).
    valve : str
        ``"inlet"`` or ``"delivery"``.

    Returns
    -------
    LtsManifold or None
        The valve's manifold.

    Raises
    ------
    DatasetError
        If the file has no manifold of that name (the ones it has are listed).
    """
    if path is None:
        return None
    manifolds = load_lts_manifolds(path)
    if valve not in manifolds:
        raise DatasetError(f"{path}: no manifold {valve!r} (manifolds: {', '.join(manifolds)})")
    return manifolds[valve]


def load_lts_manifolds(path: str | Path) -> dict[str, LtsManifold]:
    """The LTS manifolds of a geometry TOML or of a ``calibrate lts`` result (``lts.json``), by name.

    Parameters
    ----------
    path : str or pathlib.Path
        A ``.toml`` geometry (read by :func:`load_lts_geometry`) or an ``lts.json``, whose manifolds
        keep their geometry inputs (value, tolerance, std [SI]).

    Returns
    -------
    dict of str to LtsManifold
        The manifolds by name, in file order.

    Raises
    ------
    DatasetError
        The file is missing or unreadable, not strict JSON or not of the layout of ``lts.json`` (the key is
        named), a manifold lacks an input or has one that is null or outside its physical range, or there is
        no manifold (:func:`checkvalve.estimation.optics_inputs.load_lts_result`).
    """
    path = Path(path)
    if path.suffix == ".toml":
        return {m.name: m for m in load_lts_geometry(path)[0]}
    return {name: manifold for name, (manifold, _) in load_lts_result(path).items()}
