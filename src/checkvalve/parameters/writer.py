"""Parameter sets written back as TOML: the whole set (``calibrate params``) or an overlay of fitted values."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from checkvalve import units
from checkvalve.parameters.loader import _SPECS, unknown_key_error
from checkvalve.parameters.schema import BLOCKS, ParameterSet, Spec, spec_of

__all__ = ["to_toml", "overlay_toml"]


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(float(value))


def _entry_line(name: str, value: Any, spec: Spec, source: str) -> str:
    if isinstance(value, (bool, str)):
        return f"{name} = {_toml_value(value)}"
    shown = float(f"{units.from_si(value, spec.display):.12g}")
    src = f", source = {_toml_value(source)}" if source else ""
    unit = f", unit = {_toml_value(spec.display)}" if spec.display not in ("", "1") else ""
    return f"{name} = {{ value = {shown!r}{unit}{src} }}"


def to_toml(p: ParameterSet) -> str:
    """The complete parameter set as TOML text (loadable by :func:`load_parameters`).

    Parameters
    ----------
    p : ParameterSet
        The parameter set.

    Returns
    -------
    str
        TOML text, values in each field's display unit with their unit and source.
    """
    lines = ["# checkvalve parameter set (values in display units; every entry says its source)"]
    for attr, (block, cls) in BLOCKS.items():
        obj = getattr(p, attr)
        lines += ["", f"[{block}]"]
        for f in dataclasses.fields(cls):
            key = f"{block}.{f.name}"
            lines.append(_entry_line(f.name, getattr(obj, f.name), spec_of(f), p.source(key)))
    return "\n".join(lines) + "\n"


def overlay_toml(values: Mapping[str, float], source: str, header: str = "") -> str:
    """A partial parameter file setting ``values`` (dotted key -> SI value), each with ``source``.

    Parameters
    ----------
    values : mapping of str to float
        Dotted key -> SI value.
    source : str
        The ``source`` written on every entry.
    header : str, optional
        Text written as ``#`` comment lines at the top.

    Returns
    -------
    str
        TOML text loadable as an overlay by :func:`load_parameters`.

    Raises
    ------
    ParameterError
        For an unknown key.
    """
    by_block: dict[str, list[str]] = {}
    for key, value in values.items():
        if key not in _SPECS:
            raise unknown_key_error(key, _SPECS, "overlay")
        block, _, name = key.rpartition(".")
        by_block.setdefault(block, []).append(_entry_line(name, value, _SPECS[key][0], source))
    lines = [f"# {line}" for line in header.splitlines()] if header else []
    for block, entries in by_block.items():
        lines += ["", f"[{block}]", *entries]
    return "\n".join(lines).lstrip("\n") + "\n"
