"""Operating conditions (the paper's Table 5) as data.

A condition fixes the pump speed, the accumulator charge pressure and either ``vo_area`` (the VO's
``(Cd A)_vo``) or ``load_pressure_mean`` (a target for which the simulator solves ``(Cd A)_vo``).
``--set condition.KEY=VALUE`` overrides a field; setting one of ``vo_area`` and
``load_pressure_mean`` drops the other.

The functions read the conditions from ``path``, a TOML file with a ``[conditions.NAME]`` table per
condition; ``path = None`` reads the packaged ``conditions.toml`` (the paper's Table 5).
"""

from __future__ import annotations

import dataclasses
import difflib
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from checkvalve import tomlfile
from checkvalve.errors import ParameterError
from checkvalve.parameters.loader import apply_overlay, convert_entry, parse_assignment, read_toml, unknown_key_error
from checkvalve.parameters.schema import quantity, spec_of

__all__ = ["OperatingCondition", "load_condition", "condition_names", "vo_area_plausible_range"]

DEFAULT_CONDITION_FILE = "conditions.toml"
#: the top-level tables of a conditions file
_TOP_KEYS = ("conditions", "vo_area_plausible")
_EXCLUSIVE = ("vo_area", "load_pressure_mean")


@dataclass(frozen=True)
class OperatingCondition:
    """One operating point of the pump (SI: speed in rad/s, pressures in Pa, volumes in m^3)."""

    name: str
    description: str
    speed: float = quantity("rad/s", "omega", "pump speed", "rpm", gt=0)
    charge_pressure: float = quantity("Pa", "P_charge", "accumulator charge pressure", "MPa", gt=0)
    load_pressure_mean: float | None = quantity("Pa", "P_load", "target mean load pressure", "MPa", default=None, gt=0)
    vo_area: float | None = quantity("m^2", "(Cd A)_vo", "VO discharge coefficient times area", default=None, gt=0)
    paper_delivery_modelled: float | None = quantity(
        "m^3", "", "paper Table 6 modelled delivery per revolution", "cc", default=None, gt=0
    )
    paper_delivery_measured: float | None = quantity(
        "m^3", "", "paper Table 6 measured delivery per revolution", "cc", default=None, gt=0
    )

    @property
    def speed_rpm(self) -> float:
        """Pump speed [rpm]."""
        return self.speed * 60.0 / (2.0 * 3.141592653589793)

    @property
    def period(self) -> float:
        """Duration of one revolution [s]."""
        return 2.0 * 3.141592653589793 / self.speed


def _specs():
    return {
        f"condition.{f.name}": (spec_of(f), float)
        for f in dataclasses.fields(OperatingCondition)
        if "spec" in f.metadata
    }


def _document(path: str | Path | None) -> tuple[dict, str]:
    """The conditions file and its name, checked: known top-level keys, a ``[conditions.NAME]`` table per condition."""
    if path is None:
        text = resources.files("checkvalve.parameters").joinpath("data", DEFAULT_CONDITION_FILE).read_text("utf-8")
        doc, origin = tomllib.loads(text), f"checkvalve:{DEFAULT_CONDITION_FILE}"
    else:
        doc, origin = read_toml(path), str(path)
    tomlfile.check_keys(doc, _TOP_KEYS, origin, error=ParameterError)
    table = doc.get("conditions", {})
    if not isinstance(table, dict) or not all(isinstance(v, dict) for v in table.values()):
        raise ParameterError(f"{origin}: [conditions] must hold one table per condition ([conditions.NAME])")
    return doc, origin


def condition_names(path: str | Path | None = None) -> list[str]:
    """Names of the conditions in ``path`` (default: the packaged Table 5 conditions).

    Parameters
    ----------
    path : str, pathlib.Path or None, optional
        The conditions file to list (module docstring); None for the packaged one.

    Returns
    -------
    list of str
        The condition names in file order, e.g. ``["baseline", "high_pressure", "high_speed"]``.

    Raises
    ------
    ParameterError
        If ``path`` cannot be read or is not valid TOML, has a top-level key other than ``conditions`` and
        ``vo_area_plausible``, or a ``[conditions]`` entry that is not a table.

    References
    ----------
    Table 5 of the seed paper.
    """
    doc, _ = _document(path)
    return list(doc.get("conditions", {}))


def vo_area_plausible_range(path: str | Path | None = None) -> tuple[float, float]:
    """Table 1's plausible range of ``(Cd A)_vo`` [m^2]; a solved value outside it is warned about.

    Parameters
    ----------
    path : str, pathlib.Path or None, optional
        The conditions file with the ``[vo_area_plausible]`` table (module docstring); None for the
        packaged one.

    Returns
    -------
    tuple of float
        ``(min, max)`` of the ``[vo_area_plausible]`` table, converted to SI [m^2].

    Raises
    ------
    ParameterError
        If the file cannot be read or an end has a wrong type or unit.
    KeyError
        If the file has no ``[vo_area_plausible]`` table or it lacks ``min`` or ``max``.

    References
    ----------
    Table 1 of the seed paper.
    """
    doc, origin = _document(path)
    spec, typ = _specs()["condition.vo_area"]
    table = doc["vo_area_plausible"]
    return tuple(convert_entry(f"vo_area_plausible.{end}", table[end], spec, typ, origin) for end in ("min", "max"))


def load_condition(name: str, sets: Iterable[str] = (), path: str | Path | None = None) -> OperatingCondition:
    """Load the named condition and apply ``condition.KEY=VALUE`` assignments.

    Setting one of ``vo_area`` and ``load_pressure_mean`` drops the other, so that a condition always
    fixes exactly one of them.

    Parameters
    ----------
    name : str
        The condition, e.g. ``"baseline"``.
    sets : iterable of str, optional
        ``condition.KEY=VALUE`` assignments applied in order (see
        :func:`checkvalve.parameters.loader.parse_assignment`); a bare number is read in the field's SI unit.
    path : str, pathlib.Path or None, optional
        The conditions file to load from (module docstring); None for the packaged one.

    Returns
    -------
    OperatingCondition
        The condition in SI units (speed [rad/s], pressures [Pa], ``vo_area`` [m^2]).

    Raises
    ------
    ParameterError
        For an unknown name (listing the valid ones), an unknown key, a bad unit or value, or a condition
        that fixes neither or both of ``vo_area`` and ``load_pressure_mean``, or lacks a speed or charge
        pressure.

    References
    ----------
    Table 5 of the seed paper.
    """
    doc, origin = _document(path)
    table = doc.get("conditions", {})
    if name not in table:
        close = difflib.get_close_matches(name, list(table), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ParameterError(f"unknown condition {name!r}{hint}; valid conditions: {', '.join(table)}")
    entry = dict(table[name])
    description = str(entry.pop("description", name))
    specs = _specs()
    flat = apply_overlay({}, {"condition": entry}, f"{origin} [conditions.{name}]", specs)
    for text in sets:
        key, value = parse_assignment(text)
        if key not in specs:
            raise unknown_key_error(key, specs, "--set")
        short = key.split(".", 1)[1]
        if short in _EXCLUSIVE:
            for other in _EXCLUSIVE:
                flat.pop(f"condition.{other}", None)
        flat = apply_overlay(flat, {"condition": {short: value}}, "--set", specs)
    values = {}
    for key, (value, _, where) in flat.items():
        spec = specs[key][0]
        if not spec.admits(value):
            raise ParameterError(f"{where}: {spec.describe_violation(key, value)}")
        values[key.split(".", 1)[1]] = value
    fixed = [k for k in _EXCLUSIVE if values.get(k) is not None]
    if len(fixed) != 1:
        raise ParameterError(
            f"condition {name!r} must fix exactly one of vo_area and load_pressure_mean (it fixes "
            f"{', '.join(fixed) or 'neither'})"
        )
    for required in ("speed", "charge_pressure"):
        if required not in values:
            raise ParameterError(f"{origin}: condition {name!r} has no {required}")
    return OperatingCondition(name=name, description=description, **values)
