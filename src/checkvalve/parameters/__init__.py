"""Parameter sets and operating conditions: data (TOML) loaded into frozen, validated dataclasses."""

from checkvalve.parameters.conditions import (
    OperatingCondition,
    condition_names,
    load_condition,
    vo_area_plausible_range,
)
from checkvalve.parameters.loader import load_parameters, parameter_keys, with_values
from checkvalve.parameters.schema import ParameterSet
from checkvalve.parameters.writer import overlay_toml, to_toml

__all__ = [
    "OperatingCondition",
    "ParameterSet",
    "condition_names",
    "load_condition",
    "load_parameters",
    "overlay_toml",
    "parameter_keys",
    "to_toml",
    "vo_area_plausible_range",
    "with_values",
]
