"""Estimation: the least-squares engine and the calibration pipelines built on it."""

from checkvalve.estimation.least_squares import LOSSES, fit_curve
from checkvalve.estimation.result import FitResult

__all__ = ["LOSSES", "FitResult", "fit_curve"]
