"""Uncertainty: the paper's Eq. (31), GUM first order and JCGM 101 Monte Carlo, one API for all three."""

from checkvalve.uncertainty.inputs import DISTRIBUTIONS, UncertainInput
from checkvalve.uncertainty.propagate import METHODS, numerical_tolerance, propagate, validate_gum
from checkvalve.uncertainty.result import BudgetEntry, UncertainValue

__all__ = [
    "DISTRIBUTIONS",
    "METHODS",
    "BudgetEntry",
    "UncertainInput",
    "UncertainValue",
    "numerical_tolerance",
    "propagate",
    "validate_gum",
]
