"""The one place where units are parsed and converted. Inside checkvalve every number is SI.

Units are parsed by pint (any unit it understands: ``mm``, ``MPa``, ``L/min``, ``N*s/m``, ``rpm``,
``cc``; ``rev`` is added as a revolution). Angles are radians and count as dimensionless, so ``rpm``
converts to rad/s. The registry is built on first use (it takes about half a second).

A ``unit`` argument is a unit string as pint parses it (``"mm"``, ``"MPa"``, ``"L/min"``, ``"degC"``);
``""`` and ``"1"`` are dimensionless.
"""

from __future__ import annotations

import functools

import numpy as np

__all__ = ["UnitError", "registry", "parse_unit", "to_si", "from_si", "si_unit", "compatible"]


class UnitError(ValueError):
    """A unit string does not parse, or is not of the expected dimension."""


@functools.cache
def registry():
    """The shared pint ``UnitRegistry`` (built lazily)."""
    import pint

    ureg = pint.UnitRegistry(autoconvert_offset_to_baseunit=True)
    ureg.define("rev = revolution")
    return ureg


def parse_unit(unit: str):
    """Parse a unit string; ``""`` and ``"1"`` are dimensionless. Raises :class:`UnitError`.

    Parameters
    ----------
    unit : str
        The unit string (module docstring).

    Returns
    -------
    pint.Unit
        The parsed unit of the shared :func:`registry`.

    Raises
    ------
    UnitError
        If pint cannot parse ``unit``.
    """
    text = unit.strip() or "1"
    try:
        return registry().parse_units(text)
    except Exception as exc:  # pint raises several unrelated exception types
        raise UnitError(f"unknown unit {unit!r}") from exc


@functools.cache
def _factor(unit: str) -> tuple[float, str, bool]:
    """Factor to SI base units, the dimensionality string, and whether the unit is multiplicative.

    Offset units (degC, degF) are not multiplicative: they are converted through pint.
    """
    ureg = registry()
    u = parse_unit(unit)
    q = ureg.Quantity(1.0, u)
    multiplicative = bool(q._is_multiplicative)
    base = q.to_base_units()
    return float(base.magnitude), str(base.dimensionality), multiplicative


def _convert(value, unit: str, to_base: bool):
    factor, _, multiplicative = _factor(unit)
    scalar = isinstance(value, (int, float))
    arr = np.asarray(value, dtype=float)
    if multiplicative:
        out = arr * factor if to_base else arr / factor
    else:
        ureg = registry()
        if to_base:
            out = np.asarray(ureg.Quantity(arr, parse_unit(unit)).to_base_units().magnitude, dtype=float)
        else:
            base = ureg.Quantity(1.0, parse_unit(unit)).to_base_units().units
            out = np.asarray(ureg.Quantity(arr, base).to(parse_unit(unit)).magnitude, dtype=float)
    return float(out) if scalar else out


def to_si(value, unit: str):
    """Convert ``value`` (float or array) given in ``unit`` to SI base units (degC -> K with offset).

    Parameters
    ----------
    value : float or array_like
        The value(s) in ``unit``.
    unit : str
        The unit of ``value`` (module docstring).

    Returns
    -------
    float or numpy.ndarray
        The value in SI base units: a float for a Python number, else an array of the same shape.

    Raises
    ------
    UnitError
        If ``unit`` does not parse.
    """
    return _convert(value, unit, True)


def from_si(value, unit: str):
    """Convert an SI value to ``unit`` (for display and for writing files in a chosen unit).

    Parameters
    ----------
    value : float or array_like
        The value(s) in SI base units.
    unit : str
        The unit to convert to (module docstring).

    Returns
    -------
    float or numpy.ndarray
        The value in ``unit``: a float for a Python number, else an array of the same shape.

    Raises
    ------
    UnitError
        If ``unit`` does not parse.
    """
    return _convert(value, unit, False)


def si_unit(unit: str) -> str:
    """The SI base unit of ``unit`` as pint writes it (``"meter"``, ``"kilogram / second"``).

    Parameters
    ----------
    unit : str
        The unit to reduce (module docstring).

    Returns
    -------
    str
        The base unit, e.g. ``"meter"`` for ``"mm"``; ``"dimensionless"`` for ``"1"``.

    Raises
    ------
    UnitError
        If ``unit`` does not parse.
    """
    ureg = registry()
    return str(ureg.Quantity(1.0, parse_unit(unit)).to_base_units().units)


def compatible(unit: str, reference: str) -> bool:
    """True when ``unit`` has the dimension of ``reference`` (angles count as dimensionless).

    Parameters
    ----------
    unit : str
        The unit to check (module docstring).
    reference : str
        The unit to compare with, same syntax.

    Returns
    -------
    bool
        Whether both reduce to the same SI dimensionality (so ``rpm`` is compatible with ``rad/s``).

    Raises
    ------
    UnitError
        If either unit does not parse.
    """
    return _factor(unit)[1] == _factor(reference)[1]
