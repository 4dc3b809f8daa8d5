"""Parameter sets and operating conditions: data (TOML) loaded into frozen, validated dataclasses."""

from checkvalve.parameters.conditions import (
    OperatingCondition,
    condition_names,
    load_condition,
    vo_area_plausible_range,
)
from checkvalve.parameters.loader import (
    load_parameters,
    overlay_toml,
    parameter_keys,
    to_toml,
    with_values,
)
from checkvalve.parameters.schema import ParameterSet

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
