"""Transient runs, the cyclic steady state and its metrics."""

from checkvalve.simulation.integrate import Revolution, RevolutionIntegrator
from checkvalve.simulation.metrics import ValveTiming, flow_metrics, revolution_metrics, valve_timing
from checkvalve.simulation.periodic import PeriodicSolution, cyclic_steady_state, initial_guess
from checkvalve.simulation.settings import SolverSettings, apply_solver_settings
from checkvalve.simulation.simulator import PumpSimulator, SimulationResult, rest_state

__all__ = [
    "PeriodicSolution",
    "PumpSimulator",
    "Revolution",
    "RevolutionIntegrator",
    "SimulationResult",
    "SolverSettings",
    "ValveTiming",
    "apply_solver_settings",
    "cyclic_steady_state",
    "flow_metrics",
    "initial_guess",
    "rest_state",
    "revolution_metrics",
    "valve_timing",
]
