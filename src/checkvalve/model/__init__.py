"""The paper's physics assembled into CasADi Functions: the pump ODE and the valve-only ODE."""

from checkvalve.model.layout import (
    CONDITION_KEYS,
    STATE_NAMES,
    STATE_SCALE,
    STATE_UNITS,
    ParameterView,
    parameter_names,
    parameter_vector,
)
from checkvalve.model.pump import OUTPUT_NAMES, QUADRATURE_NAMES, PumpModel, build_pump_model
from checkvalve.model.valve import FORCE_TERMS, VALVES, valve_only_model

__all__ = [
    "CONDITION_KEYS",
    "FORCE_TERMS",
    "OUTPUT_NAMES",
    "QUADRATURE_NAMES",
    "STATE_NAMES",
    "STATE_SCALE",
    "STATE_UNITS",
    "VALVES",
    "ParameterView",
    "PumpModel",
    "build_pump_model",
    "parameter_names",
    "parameter_vector",
    "valve_only_model",
]
