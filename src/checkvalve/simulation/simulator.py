"""The public simulation API: a simulator of a parameter set runs its operating conditions (the model and its
integrators are built once per parameter layout and shared by the simulators of a thread).

>>> from checkvalve.parameters import load_parameters, load_condition
>>> sim = PumpSimulator(load_parameters())
>>> result = sim.steady_state(load_condition("baseline"))
>>> round(result.to_dict()["delivery_cc_per_rev"], 2)  # doctest: +SKIP
1.76
"""

from __future__ import annotations

import dataclasses
import functools
import math
import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from checkvalve.display import HtmlDisplay, figure_method
from checkvalve.io.traces import Traces
from checkvalve.model import OUTPUT_NAMES, STATE_NAMES, VALVES, build_pump_model, parameter_names, parameter_vector
from checkvalve.parameters import OperatingCondition, ParameterSet, to_toml, vo_area_plausible_range
from checkvalve.physics.kinematics import circle_area, displaced_volume
from checkvalve.schemas.strict import dumps
from checkvalve.simulation.integrate import Revolution, RevolutionIntegrator
from checkvalve.simulation.metrics import event_locator, flow_metrics, revolution_metrics
from checkvalve.simulation.periodic import PeriodicSolution, cyclic_steady_state, initial_guess
from checkvalve.simulation.settings import SolverSettings

__all__ = ["PumpSimulator", "SimulationResult", "rest_state"]


_CC = 1e6  # m^3 -> cm^3
_MPA = 1e-6  # Pa -> MPa


def _r(x: float | None, digits: int = 6) -> float | None:
    return None if x is None else float(f"{x:.{digits}g}")


@dataclass(frozen=True)
class SimulationResult(HtmlDisplay):
    """The cyclic steady state of one operating condition, with its metrics.

    ``revolution`` is the periodic revolution on the metrics grid (``tau`` from 0 at top dead centre
    to 1), ``outputs`` the model outputs on that grid (columns :data:`~checkvalve.model.OUTPUT_NAMES`),
    ``metrics`` the SI values from :func:`~checkvalve.simulation.metrics.revolution_metrics`.
    """

    condition: OperatingCondition
    parameters: ParameterSet
    periodic: PeriodicSolution
    revolution: Revolution
    outputs: np.ndarray
    metrics: dict
    displaced_volume: float
    warnings: tuple[str, ...] = ()

    def output(self, name: str) -> np.ndarray:
        """One model output along the periodic revolution, e.g. ``"delivery_Q"``.

        Parameters
        ----------
        name : str
            One of :data:`~checkvalve.model.OUTPUT_NAMES`.

        Returns
        -------
        numpy.ndarray
            The output on the metrics grid, shape (N+1,), SI.

        Raises
        ------
        ValueError
            If ``name`` is not an output.
        """
        return self.outputs[:, OUTPUT_NAMES.index(name)]

    def state(self, name: str) -> np.ndarray:
        """One state along the periodic revolution, e.g. ``"x_delivery"``, as :meth:`output` gives an output.

        Parameters
        ----------
        name : str
            One of :data:`~checkvalve.model.STATE_NAMES` (another raises ValueError, as in :meth:`output`).

        Returns
        -------
        numpy.ndarray
            The state on the metrics grid, shape (N+1,), SI.
        """
        return self.revolution.z[:, STATE_NAMES.index(name)]

    def to_dict(self) -> dict:
        """The metrics as a JSON-ready dict with stable keys (units in the key names).

        Returns
        -------
        dict
            Keys: ``condition``, ``speed_rpm``, ``delivery_cc_per_rev``, ``intake_cc_per_rev``,
            ``displaced_volume_cc``, ``volumetric_efficiency``, ``backflow_cc_per_rev`` (``inlet``,
            ``delivery``), ``valve_timing_deg`` (per valve: ``opens``, ``reaches_stop``, ``leaves_stop``,
            ``closes`` in degrees after top dead centre to 8 digits or null, and ``openings``), ``max_reynolds``,
            ``max_pressure_force_n``, ``force_budget_n`` and ``force_budget_open_n`` (per valve and force
            term; over the revolution and while the disc is between seat and stop), ``load_pressure_mpa``
            (``min``, ``mean``, ``max``), ``cylinder_pressure_mpa`` (``min``, ``max``), ``vo_area_m2``,
            ``vo_area_solved``, ``vo_area_plausible_m2``, ``paper_table6_cc_per_rev`` (``modelled``,
            ``measured``, ``error_vs_modelled_percent``), ``converged``, ``newton_iterations``,
            ``periodic_mismatch`` (the last one-revolution mismatch of the scaled state: 1e-6 is 1 Pa,
            1 nm, 1 um/s), ``periodic_slow_correction`` (the last Newton correction of the load pressure
            [MPa] and of ln (Cd A)_vo), ``wall_time_s``, ``warnings``.

        References
        ----------
        Table 6 of the seed paper, for ``paper_table6_cc_per_rev``.
        """
        m = self.metrics
        c = self.condition
        delivery = m["delivery_m3"]
        table6 = {
            "modelled": _r(c.paper_delivery_modelled * _CC) if c.paper_delivery_modelled else None,
            "measured": _r(c.paper_delivery_measured * _CC) if c.paper_delivery_measured else None,
            "error_vs_modelled_percent": (
                _r(100 * (delivery / c.paper_delivery_modelled - 1), 4) if c.paper_delivery_modelled else None
            ),
        }
        return {
            "condition": c.name,
            "speed_rpm": _r(c.speed_rpm),
            "delivery_cc_per_rev": _r(delivery * _CC),
            "intake_cc_per_rev": _r(m["intake_m3"] * _CC),
            "displaced_volume_cc": _r(self.displaced_volume * _CC),
            "volumetric_efficiency": _r(delivery / self.displaced_volume),
            "backflow_cc_per_rev": {v: _r(m["backflow_m3"][v] * _CC) for v in VALVES},
            "valve_timing_deg": {
                v: {k: (_r(val, 8) if k != "openings" else val) for k, val in dataclasses.asdict(t).items()}
                for v, t in m["valve_timing"].items()
            },
            "max_reynolds": {v: _r(val, 4) for v, val in m["max_reynolds"].items()},
            "max_pressure_force_n": {v: _r(val, 4) for v, val in m["max_pressure_force_n"].items()},
            "force_budget_n": {
                v: {t: _r(val, 4) for t, val in terms.items()} for v, terms in m["force_budget_n"].items()
            },
            "force_budget_open_n": {
                v: {t: _r(val, 4) for t, val in terms.items()} for v, terms in m["force_budget_open_n"].items()
            },
            "load_pressure_mpa": {k: _r(val * _MPA) for k, val in m["load_pressure_pa"].items()},
            "cylinder_pressure_mpa": {k: _r(val * _MPA) for k, val in m["cylinder_pressure_pa"].items()},
            "vo_area_m2": _r(self.periodic.vo_area),
            "vo_area_solved": c.load_pressure_mean is not None,
            "vo_area_plausible_m2": list(vo_area_plausible_range()),
            "paper_table6_cc_per_rev": table6,
            "converged": self.periodic.converged,
            "newton_iterations": self.periodic.iterations,
            "periodic_mismatch": _r(self.periodic.mismatch, 3),
            "periodic_slow_correction": _r(self.periodic.slow_correction, 3),
            "wall_time_s": _r(self.periodic.wall_time, 3),
            "warnings": list(self.warnings),
        }

    def to_json(self) -> str:
        """:meth:`to_dict` as indented strict JSON text (non-finite numbers as null)."""
        return dumps(self.to_dict())

    def summary(self) -> str:
        """A human-readable table of the metrics, with the comparison to the paper's Table 6."""
        d = self.to_dict()
        t6 = d["paper_table6_cc_per_rev"]

        def fmt(x, spec="{:.4f}"):
            return "-" if x is None else spec.format(x)

        lines = [
            f"condition {d['condition']}: {d['speed_rpm']:.1f} rpm, "
            f"(Cd A)_vo = {d['vo_area_m2']:.4g} m^2"
            + (" (solved for the target load pressure)" if d["vo_area_solved"] else ""),
            f"  cyclic steady state: {'converged' if d['converged'] else 'NOT CONVERGED'} in {d['newton_iterations']} "
            f"revolutions (mismatch {d['periodic_mismatch']:.1e}, slow correction "
            f"{d['periodic_slow_correction']:.1e}), {d['wall_time_s']:.3f} s",
            "",
            f"  {'':34s}{'model':>10s}{'paper model':>13s}{'paper meas.':>13s}",
            f"  {'delivery [cc/rev]':34s}{d['delivery_cc_per_rev']:10.4f}"
            f"{fmt(t6['modelled']):>13s}{fmt(t6['measured']):>13s}",
            f"  {'  error vs paper model [%]':34s}{fmt(t6['error_vs_modelled_percent'], '{:+.2f}'):>10s}",
            f"  {'intake [cc/rev]':34s}{d['intake_cc_per_rev']:10.4f}",
            f"  {'displaced volume [cc]':34s}{d['displaced_volume_cc']:10.4f}{'2.217':>13s}",
            f"  {'volumetric efficiency [-]':34s}{d['volumetric_efficiency']:10.4f}",
            f"  {'load pressure min/mean/max [MPa]':34s}"
            + "/".join(f"{d['load_pressure_mpa'][k]:.4f}" for k in ("min", "mean", "max")),
            f"  {'cylinder pressure min/max [MPa]':34s}"
            + "/".join(f"{d['cylinder_pressure_mpa'][k]:.4f}" for k in ("min", "max")),
            "",
            f"  {'valve':10s}{'opens':>8s}{'at stop':>9s}{'leaves':>9s}{'closes':>9s}{'openings':>9s}"
            f"{'backflow':>10s}{'max Re':>8s}{'max F_p':>9s}",
            f"  {'':10s}{'[deg]':>8s}{'[deg]':>9s}{'[deg]':>9s}{'[deg]':>9s}{'':>9s}"
            f"{'[cc/rev]':>10s}{'':>8s}{'[N]':>9s}",
        ]
        for v in VALVES:
            t = d["valve_timing_deg"][v]
            lines.append(
                f"  {v:10s}{fmt(t['opens'], '{:.1f}'):>8s}{fmt(t['reaches_stop'], '{:.1f}'):>9s}"
                f"{fmt(t['leaves_stop'], '{:.1f}'):>9s}{fmt(t['closes'], '{:.1f}'):>9s}{t['openings']:>9d}"
                f"{d['backflow_cc_per_rev'][v]:10.4f}{d['max_reynolds'][v]:8.1f}{d['max_pressure_force_n'][v]:9.1f}"
            )
        opts = self.parameters.model
        on = {
            "pressure": True,
            "spring": True,
            "contact": True,
            "stiction": opts.stiction,
            "steady_flow": opts.steady_flow_force,
            "transient_flow": opts.transient_flow_force,
        }
        terms = list(d["force_budget_n"]["inlet"])
        for key, title in (
            ("force_budget_n", "over the revolution"),
            ("force_budget_open_n", "with the disc off seat and stop"),
        ):
            lines += ["", f"  force budget, max |F| {title} [N] (* = in the dynamics):"]
            lines.append(f"  {'valve':10s}" + "".join(f"{t + ('*' if on[t] else ''):>16s}" for t in terms))
            for v in VALVES:
                lines.append(f"  {v:10s}" + "".join(f"{fmt(d[key][v][t], '{:.4g}'):>16s}" for t in terms))
        for w in d["warnings"]:
            lines.append(f"  warning: {w}")
        return "\n".join(lines)

    plot = figure_method("checkvalve.report.pump", {"revolution": "revolution_figure"})


def rest_state(pset: ParameterSet) -> np.ndarray:
    """The pump at rest: cylinder and load line at tank pressure, both discs seated and still.

    Parameters
    ----------
    pset : ParameterSet
        The parameter set (for the tank pressure).

    Returns
    -------
    numpy.ndarray
        State of shape (6,), SI, in the order of :data:`~checkvalve.model.STATE_NAMES`.
    """
    P = pset.circuit.P_tank
    return np.array([P, P, 0.0, 0.0, 0.0, 0.0])


@functools.cache
def _solver_parts(names: tuple, model_options, settings: SolverSettings, thread: int):
    """The model, its CVODES integrators and its output maps (by sample count) for a parameter layout, model
    options and solver settings, built once per thread: the parameter values are the integrators' inputs,
    so the parameter sets of a Monte Carlo run share them (per thread: a CasADi Function is not to be called
    from two threads at once, so a simulator is used in the thread that built it). Kept for the process's
    life: one entry per layout, options, settings and thread, a few MB each."""
    model = build_pump_model(names, model_options)
    return model, RevolutionIntegrator(model, settings), {}


class PumpSimulator:
    """The pump model for one parameter set, ready to run operating conditions.

    Building the first for a parameter layout, model options and solver settings assembles the CasADi
    Functions and the CVODES integrators (a fraction of a second); the next ones, in the same thread, share
    them. :meth:`steady_state` then solves a condition's cyclic steady state in well under a second.
    """

    def __init__(self, pset: ParameterSet, settings: SolverSettings | None = None):
        self.parameters = pset
        self.settings = settings or SolverSettings()
        self.names = parameter_names(pset)
        self.model, self.integrator, self._outputs = _solver_parts(
            self.names, pset.model, self.settings, threading.get_ident()
        )
        self._x_stop = {v: pset.valve(v).x_stop for v in VALVES}
        #: the volume the piston displaces per revolution [m^3]
        self.displaced_volume = displaced_volume(circle_area(pset.pump.d_piston), pset.pump.crank_radius)

    def parameter_vector(self, condition: OperatingCondition, vo_area: float | None = None) -> np.ndarray:
        """The numeric parameter vector of this simulator's parameter set at ``condition``.

        Parameters
        ----------
        condition : OperatingCondition
            The operating condition (speed, charge pressure, ``vo_area`` or a target load pressure).
        vo_area : float or None, optional
            ``(Cd A)_vo`` [m^2]; None for the condition's, or the initial guess when the condition fixes a
            target load pressure instead.

        Returns
        -------
        numpy.ndarray
            Shape (n_p,), in the order of :attr:`names`.
        """
        if vo_area is None and condition.vo_area is None:
            vo_area = initial_guess(self.parameters, condition)[1]
        return parameter_vector(self.parameters, condition, vo_area)

    def evaluate_outputs(self, z: np.ndarray, t: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Model outputs (rows: samples, columns: :data:`OUTPUT_NAMES`) at states ``z`` and times ``t``.

        Parameters
        ----------
        z : numpy.ndarray
            States, shape (n, 6), SI.
        t : numpy.ndarray
            Times after top dead centre [s], shape (n,).
        p : numpy.ndarray
            Parameter vector, shape (n_p,).

        Returns
        -------
        numpy.ndarray
            Shape (n, len(OUTPUT_NAMES)), SI.
        """
        n = len(t)
        if n not in self._outputs:
            self._outputs[n] = self.model.outputs.map(n)
        return np.asarray(self._outputs[n](z.T, np.asarray(t)[None, :], p)).T

    def _periodic(self, condition, z_guess, vo_guess, progress, jacobian_guess):
        """The periodic solution, its revolution on the metrics grid, the parameter vector there and the valves'
        event locators."""
        p = self.parameter_vector(condition)
        sol = cyclic_steady_state(
            self.integrator, self.parameters, condition, p, z_guess, vo_guess, progress, jacobian_guess
        )
        p = self.parameter_vector(condition, sol.vo_area)
        rev = self.integrator.revolution(sol.z0, p)
        locators = {v: event_locator(self.integrator, rev, p, STATE_NAMES.index(f"x_{v}")) for v in VALVES}
        return sol, rev, p, locators

    def steady_metrics(
        self,
        condition: OperatingCondition,
        z_guess: np.ndarray | None = None,
        vo_guess: float | None = None,
        jacobian_guess: np.ndarray | None = None,
    ) -> tuple[PeriodicSolution, dict]:
        """The cyclic steady state's periodic solution and the metrics that need no model outputs: what
        :meth:`steady_state` solves, without the outputs on the grid (a sixth of its time) and the metrics
        from them (the Reynolds numbers and force budgets). For many parameter points, e.g. Monte Carlo.

        Parameters
        ----------
        condition : OperatingCondition
            The operating condition.
        z_guess, vo_guess, jacobian_guess : optional
            As :meth:`steady_state` takes them.

        Returns
        -------
        periodic : PeriodicSolution
            The state at top dead centre and the iteration's record (``converged`` may be False).
        metrics : dict
            :func:`~checkvalve.simulation.metrics.flow_metrics` of the periodic revolution (SI).

        Raises
        ------
        SolverError
            If the integrator fails.
        ParameterError
            If the target load pressure cannot be reached.
        """
        sol, rev, _, locators = self._periodic(condition, z_guess, vo_guess, None, jacobian_guess)
        return sol, flow_metrics(rev, self._x_stop, condition.period, locators)

    def steady_state(
        self,
        condition: OperatingCondition,
        z_guess: np.ndarray | None = None,
        vo_guess: float | None = None,
        progress: Callable[[int, float], None] | None = None,
        jacobian_guess: np.ndarray | None = None,
    ) -> SimulationResult:
        """The cyclic steady state of ``condition`` and its metrics (see :class:`SimulationResult`).

        Warnings are recorded on the result, not raised: a solved ``(Cd A)_vo`` outside Table 1's plausible
        range, a Reynolds number above the range of the discharge-coefficient data, or a periodic
        iteration that did not converge.

        Parameters
        ----------
        condition : OperatingCondition
            The operating condition (speed, charge pressure, ``vo_area`` or a target load pressure).
        z_guess : numpy.ndarray or None, optional
            Start state at top dead centre, shape (6,), SI; default the initial guess of
            :func:`~checkvalve.simulation.periodic.initial_guess`.
        vo_guess : float or None, optional
            Start ``(Cd A)_vo`` [m^2] when solving for a target load pressure.
        progress : callable or None, optional
            Called as ``progress(iteration, residual)`` after each Newton iteration.
        jacobian_guess : numpy.ndarray or None, optional
            A nearby solution's slow-direction Jacobian to start the iteration with
            (:func:`~checkvalve.simulation.periodic.cyclic_steady_state`); default: computed.

        Returns
        -------
        SimulationResult
            The periodic revolution, its outputs and metrics.

        Raises
        ------
        SolverError
            If the integrator fails.
        ParameterError
            If the target load pressure cannot be reached.

        References
        ----------
        Tables 1, 5 and 6 of the seed paper.
        """
        sol, rev, p, locators = self._periodic(condition, z_guess, vo_guess, progress, jacobian_guess)
        outputs = self.evaluate_outputs(rev.z, rev.tau * condition.period, p)
        pset = self.parameters
        metrics = revolution_metrics(rev, outputs, self._x_stop, condition.period, locators)
        warnings = []
        lo, hi = vo_area_plausible_range()
        if condition.load_pressure_mean is not None and not lo <= sol.vo_area <= hi:
            warnings.append(
                f"the solved (Cd A)_vo = {sol.vo_area:.4g} m^2 is outside Table 1's plausible range "
                f"{lo:.3g}-{hi:.3g} m^2"
            )
        d = pset.discharge
        for v in VALVES:
            re_peak = metrics["max_reynolds"][v]
            if re_peak > d.re_max:
                warnings.append(
                    f"the {v} valve reaches Re = {re_peak:.1f}, above the range of the discharge-coefficient "
                    f"data (Re {d.re_min:.3g}-{d.re_max:.3g}): Eq. 27 is extrapolated there"
                )
        if not sol.converged:
            warnings.append(
                f"the cyclic steady state did not converge in {sol.iterations} revolutions (mismatch "
                f"{sol.mismatch:.2e}, tolerance {self.settings.periodic_tol:g}; slow correction "
                f"{sol.slow_correction:.2e}, tolerance {self.settings.slow_tol:g})"
            )
        return SimulationResult(
            condition=condition,
            parameters=pset,
            periodic=sol,
            revolution=rev,
            outputs=outputs,
            metrics=metrics,
            displaced_volume=self.displaced_volume,
            warnings=tuple(warnings),
        )

    def transient(
        self,
        condition: OperatingCondition,
        z0: np.ndarray,
        revolutions: int,
        vo_area: float | None = None,
        progress: Callable[[int, int], None] | None = None,
    ) -> list[Revolution]:
        """``revolutions`` revolutions from state ``z0`` at top dead centre (e.g. :func:`rest_state`).

        Parameters
        ----------
        condition : OperatingCondition
            The operating condition (speed, charge pressure, ``vo_area`` or a target load pressure).
        z0 : numpy.ndarray
            State at top dead centre, shape (6,), SI (e.g. :func:`rest_state`).
        revolutions : int
            Number of revolutions.
        vo_area : float or None, optional
            ``(Cd A)_vo`` [m^2]; None for the condition's, or the initial guess when the condition fixes a
            target load pressure instead.
        progress : callable or None, optional
            Called as ``progress(done, total)`` after each revolution.

        Returns
        -------
        list of Revolution
            One per revolution, on the settings' output grid.

        Raises
        ------
        SolverError
            If a revolution fails.
        """
        p = self.parameter_vector(condition, vo_area)
        return self.integrator.transient(z0, p, revolutions, progress=progress)

    def traces(
        self,
        condition: OperatingCondition,
        z0: np.ndarray,
        revolutions: int,
        vo_area: float | None = None,
        sample_rate: float | None = None,
        attributes: dict | None = None,
        progress: Callable[[int, int], None] | None = None,
    ) -> Traces:
        """Sampled traces of ``revolutions`` revolutions from ``z0`` (at top dead centre, t = 0).

        Sampled at ``sample_rate`` [Hz] (default the settings', 10 kHz as in the paper), in the
        trace-file format of :mod:`checkvalve.io.traces`.

        Parameters
        ----------
        condition, z0, revolutions, vo_area
            As for :meth:`transient`.
        sample_rate : float or None, optional
            Sample rate [Hz]; None for ``settings.trace_sample_rate``.
        attributes : dict or None, optional
            Extra attributes stored with the traces (besides ``condition`` and ``vo_area_m2``).
        progress : callable or None, optional
            Called as ``progress(done, total)`` after each revolution.

        Returns
        -------
        Traces
            Channels ``time`` [s], ``piston_position`` [m], cylinder, load and tank pressures [Pa], disc
            positions [m], ``crank_angle`` [rad] and valve flows [m^3/s], each of shape
            (revolutions * period * sample_rate,).

        Raises
        ------
        SolverError
            If the integrator fails.
        """
        p = self.parameter_vector(condition, vo_area)
        fs = sample_rate or self.settings.trace_sample_rate
        T = condition.period
        t = np.arange(0.0, revolutions * T, 1.0 / fs)
        z = self.integrator.sample(z0, p, t / T, progress)
        y = self.evaluate_outputs(z, t, p)
        col = {name: i for i, name in enumerate(OUTPUT_NAMES)}
        channels = {
            "time": t,
            "piston_position": y[:, col["piston_position"]],
            "cylinder_pressure": z[:, 0],
            "load_pressure": z[:, 1],
            "tank_pressure": np.full(t.size, self.parameters.circuit.P_tank),
            "inlet_position": z[:, 2],
            "delivery_position": z[:, 4],
            "crank_angle": np.mod(y[:, col["theta"]], 2 * math.pi),
            "inlet_flow": y[:, col["inlet_Q"]],
            "delivery_flow": y[:, col["delivery_Q"]],
        }
        attrs = {"condition": condition.name, "vo_area_m2": float(p[self.names.index("condition.vo_area")])}
        attrs.update(attributes or {})
        return Traces(
            channels=channels,
            pump_speed_rpm=condition.speed_rpm,
            source="simulated",
            parameters=to_toml(self.parameters),
            attributes=attrs,
        )
